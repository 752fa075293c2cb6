"""Controller and benchmark-runner speed, against baselines measured in the same run.

    .venv/bin/python bench/bench_controller.py [--steps 20000] [--batch-seeds 10] [--repeats 5]

Prints:
1. controller step time (median, p99, in microseconds; time.perf_counter_ns
   around each step) for every controller on realistic observations (replayed
   from flights of that controller through the Tello-like plant under
   stochastic wind, target switches included), and the ratio to a bare
   proportional controller's step on the same observations;
2. one Phase-I trial's simulated seconds per wall second (layered, Tello-like
   plant, stochastic wind, the default 5-waypoint list), and the same trial
   with the bare P controller (how much of a trial is plant vs controller);
3. `gcs bench --workers 2` vs `--workers 1` on a batch (end to end, with
   process start-up, as a user sees it) and with warm worker processes.

Targets (issue 2): step median <= 20 us, p99 <= 60 us; one trial >= 500x real
time; workers 2 close to 2x. Timings on a shared machine are noisy.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from gcs.control import make_controller
from gcs.eval.benchmark import DEFAULT_TARGETS, TrialSpec, load_targets, make_specs, run_benchmark, run_spec
from gcs.eval.protocol import load_protocol
from gcs.sim import load_plant_preset, run_trial
from gcs.types import BodyVelocityCommand, ControllerState, Observation, Target

CONTROLLERS = ("layered", "compact", "aggressive")
SCENARIO = "stochastic_wind"


class BareP:
    """The baseline: a proportional world-frame law, rotated to body and clipped."""

    name = "bare-P"
    kp = 1.0  # 1/s
    k_yaw = 1.5  # 1/s
    v_max = 1.0  # m/s
    r_max = 1.7  # rad/s

    def reset(self, obs: Observation, target: Target) -> None:
        pass

    def step(self, obs: Observation, target: Target, dt: float) -> BodyVelocityCommand:
        p, q = obs.position, target.position
        vx, vy, vz = self.kp * (q[0] - p[0]), self.kp * (q[1] - p[1]), self.kp * (q[2] - p[2])
        c, s = math.cos(obs.yaw), math.sin(obs.yaw)
        e_yaw = math.atan2(math.sin(target.yaw - obs.yaw), math.cos(target.yaw - obs.yaw))
        clip = lambda v, m: m if v > m else (-m if v < -m else v)  # noqa: E731
        return BodyVelocityCommand(
            clip(c * vx + s * vy, self.v_max), clip(-s * vx + c * vy, self.v_max), clip(vz, self.v_max),
            clip(self.k_yaw * e_yaw, self.r_max),
        )

    @property
    def state(self) -> ControllerState:
        return ControllerState("-", 1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def make(name: str):
    return BareP() if name == "bare-P" else make_controller(name, None, "tello")


def recorded_observations(name: str, steps: int, targets, protocol) -> list[tuple[Observation, Target, bool]]:
    """(observation, target, is_switch) replayed from flights of ``name`` until ``steps`` are collected."""
    plant = load_plant_preset("tello")
    out: list[tuple[Observation, Target, bool]] = []
    seed = 0
    while len(out) < steps:
        tr = run_trial(make(name), plant, SCENARIO, targets, seed, segment_s=protocol.segment_s, record_extras=False)
        prev = -1
        for k in range(len(tr)):
            seg = int(tr.segment[k])
            obs = Observation(
                float(tr.t[k]), tuple(map(float, tr.measured[k])), tuple(map(float, tr.velocity[k])), float(tr.yaw[k])
            )
            out.append((obs, tr.segments[seg].target, seg != prev))
            prev = seg
        seed += 1
    return out[:steps]


def step_times_us(name: str, samples, dt: float) -> np.ndarray:
    ctrl = make(name)
    ns = np.empty(len(samples), dtype=np.int64)
    clock = time.perf_counter_ns
    for i, (obs, target, switch) in enumerate(samples):
        if switch:
            ctrl.reset(obs, target)
        t0 = clock()
        ctrl.step(obs, target, dt)
        ns[i] = clock() - t0
    return ns / 1000.0


def trial_speed(name: str, targets, protocol, repeats: int) -> tuple[float, float]:
    """(simulated seconds per wall second, median over repeats; simulated seconds per trial)."""
    plant = load_plant_preset("tello")
    sim_s = protocol.segment_s * len(targets)
    walls = []
    for seed in range(repeats):
        ctrl = make(name)
        t0 = time.perf_counter()
        run_trial(ctrl, plant, SCENARIO, targets, seed, segment_s=protocol.segment_s, record_extras=False)
        walls.append(time.perf_counter() - t0)
    return sim_s / statistics.median(walls), sim_s


def batch_wall(specs: list[TrialSpec], workers: int) -> float:
    t0 = time.perf_counter()
    run_benchmark(specs, workers=workers)
    return time.perf_counter() - t0


def warm_batch_wall(specs: list[TrialSpec], workers: int) -> float:
    """Same batch on an already started, already imported pool (start-up excluded)."""
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(run_spec, specs[:workers]))  # import everything in every worker
        t0 = time.perf_counter()
        list(pool.map(run_spec, specs))
        return time.perf_counter() - t0


def burn(n: int) -> int:
    """Pure-Python CPU work: what two processes can get out of this machine right now."""
    s = 0
    for i in range(n):
        s += i * i % 7
    return s


def machine_walls(workers: int, tasks: int = 8, n: int = 1_500_000) -> tuple[float, float]:
    """(serial, parallel) wall time of the same pure-Python work."""
    t0 = time.perf_counter()
    for _ in range(tasks):
        burn(n)
    serial = time.perf_counter() - t0
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(burn, [10] * workers))
        t0 = time.perf_counter()
        list(pool.map(burn, [n] * tasks))
        parallel = time.perf_counter() - t0
    return serial, parallel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20000, help="controller steps timed per controller")
    ap.add_argument("--repeats", type=int, default=5, help="trials timed for the real-time factor")
    ap.add_argument("--batch-seeds", type=int, default=10, help="seeds per controller x scenario in the worker batch")
    ap.add_argument("--batch-repeats", type=int, default=3, help="interleaved repeats of the worker comparison")
    args = ap.parse_args()

    protocol = load_protocol("phase1")
    targets = load_targets(DEFAULT_TARGETS)
    dt = 0.05
    print(f"python {sys.version.split()[0]}, {os.cpu_count()} cpus (shared), scenario {SCENARIO}, "
          f"{len(targets)} waypoints x {protocol.segment_s:g} s")

    print(f"\n1. controller step time over {args.steps} steps (us)")
    print(f"   {'controller':<12}{'median':>8}{'p99':>8}{'max':>9}{'median/bare-P':>15}{'p99/bare-P':>12}")
    base = None
    for name in ("bare-P", *CONTROLLERS):
        us = step_times_us(name, recorded_observations(name, args.steps, targets, protocol), dt)
        med, p99 = float(np.median(us)), float(np.percentile(us, 99))
        if base is None:
            base = (med, p99)
        print(f"   {name:<12}{med:8.2f}{p99:8.2f}{us.max():9.1f}{med / base[0]:15.2f}{p99 / base[1]:12.2f}")
    print("   targets: median <= 20 us, p99 <= 60 us")

    print(f"\n2. one trial, simulated seconds per wall second (median of {args.repeats})")
    rt_layered, sim_s = trial_speed("layered", targets, protocol, args.repeats)
    rt_p, _ = trial_speed("bare-P", targets, protocol, args.repeats)
    print(f"   layered: {rt_layered:8.0f}x real time ({sim_s:g} s simulated)")
    print(f"   bare-P : {rt_p:8.0f}x real time (same plant; ratio layered/bare-P {rt_layered / rt_p:.2f})")
    print("   target: >= 500x")

    print(f"\n3. gcs bench batch, workers 2 vs 1 (best of {args.batch_repeats}, interleaved, to see through load)")
    specs = make_specs(CONTROLLERS, ("stochastic_wind", "none"), range(args.batch_seeds), targets, protocol)
    walls: dict[str, list[float]] = {k: [] for k in ("w1", "w2", "h1", "h2", "m1", "m2")}
    for _ in range(args.batch_repeats):
        walls["w1"].append(batch_wall(specs, 1))
        walls["w2"].append(batch_wall(specs, 2))
        walls["h1"].append(warm_batch_wall(specs, 1))
        walls["h2"].append(warm_batch_wall(specs, 2))
        m1, m2 = machine_walls(2)
        walls["m1"].append(m1)
        walls["m2"].append(m2)
    w1, w2, h1, h2, m1, m2 = (min(walls[k]) for k in ("w1", "w2", "h1", "h2", "m1", "m2"))
    m = m1 / m2
    print(f"   {len(specs)} trials end to end: workers 1 {w1:.2f} s, workers 2 {w2:.2f} s -> speed-up {w1 / w2:.2f}x")
    print(f"   warm pools (start-up excluded): workers 1 {h1:.2f} s, workers 2 {h2:.2f} s -> speed-up {h1 / h2:.2f}x")
    print(f"   baseline, same run: a pure-Python loop in 2 processes gets {m:.2f}x on this machine now;")
    print(f"   the warm batch reaches {h1 / h2 / m:.0%} of that, end to end {w1 / w2 / m:.0%}")
    print("   target: close to 2x (the cores are shared with other work right now)")


if __name__ == "__main__":
    main()
