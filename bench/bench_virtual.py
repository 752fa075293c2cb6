"""Missions on the virtual clock (``--vehicle sim``): simulated seconds per wall second.

    .venv/bin/python bench/bench_virtual.py [--missions stage_a,stage_b] [--repeats 3]

Each mission is flown through the same composition as ``gcs dry-run --vehicle sim``
(sequencer, control loop, run log, trace recorder), best of ``--repeats``. The
baseline, measured in the same run, is the bare plant + controller loop of
``gcs.sim.run_trial`` over the same simulated time: the ratio shows what the
asyncio runtime, the safety layer and the logging cost on top of the physics.
"""

from __future__ import annotations

import argparse
import asyncio
import tempfile
import time
from pathlib import Path


def fly(mission_name: str, runs_dir: Path) -> tuple[float, float, str]:
    from gcs.commands.flight import FlightOptions, execute
    from gcs.commands.urls import build_dry_run_setup
    from gcs.mission.model import load_mission

    mission = load_mission(mission_name)

    async def main():
        setup = await build_dry_run_setup(mission, "sim", seed=0)
        t0 = time.perf_counter()
        result, _, _ = await execute(setup, FlightOptions(runs_dir=runs_dir, quiet=True))
        return time.perf_counter() - t0, setup.clock.now(), result.status
    return asyncio.run(main())


def bare(sim_s: float) -> float:
    from gcs.control import make_controller
    from gcs.sim import load_plant_preset, run_trial
    from gcs.types import Target
    t0 = time.perf_counter()
    run_trial(make_controller("layered"), load_plant_preset("tello"), "stochastic_wind",
              [Target((1.0, 0.0, 1.0)), Target((0.0, 0.0, 1.0))], seed=0, segment_s=sim_s / 2)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--missions", default="stage_a,stage_b")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.missions.split(","):
            runs = [fly(name, Path(tmp) / name) for _ in range(args.repeats)]
            wall, sim, status = min(runs)
            base = min(bare(sim) for _ in range(args.repeats))
            print(f"{name}: {sim:7.1f} s simulated in {wall:6.2f} s wall = {sim / wall:6.0f}x real time ({status}); "
                  f"bare run_trial over the same {sim:.0f} s: {sim / base:6.0f}x; runtime/bare cost ratio {wall / base:.2f}")


if __name__ == "__main__":
    main()
