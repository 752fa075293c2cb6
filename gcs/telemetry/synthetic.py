"""Synthetic flights for sink tests and benchmarks.

A point mass flown by a PD law per controller name toward each waypoint, with
a seeded gusty wind, emitted as the TickRecord/Event stream the runtime would
produce (same event kinds and fields as the sequencer). It is a test fixture
for the telemetry layer, not a model of any vehicle: it only has to be
deterministic and to look like a flight to the logs, tables and figures.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from gcs.telemetry.base import Event, TickRecord
from gcs.types import Vec3

# (kp 1/s^2, kd 1/s, speed limit m/s): slow+damped, fast+ringing, in between.
_GAINS: dict[str, tuple[float, float, float]] = {
    "compact": (0.8, 1.8, 0.6),
    "aggressive": (4.0, 1.2, 1.5),
    "layered": (2.0, 2.4, 1.0),
}


@dataclass(frozen=True)
class SyntheticMission:
    waypoints: Sequence[Vec3] = ((1.0, 0.0, 1.0), (1.0, 1.0, 1.0))
    target_yaw: float = 0.0
    segment_s: float = 6.0
    dt: float = 0.05
    tolerance_m: float = 0.5
    wind_mps: float = 0.0
    mission: str = "synthetic"
    mission_kind: str = "stage_a"
    scenario: str = "none"
    vehicle: str = "sim1"


def synthetic_flight(
    run_id: str,
    mission: SyntheticMission = SyntheticMission(),
    *,
    controllers: Sequence[str] = ("layered",),
    trials: int = 1,
    seed: int = 0,
) -> Iterator[TickRecord | Event]:
    """Yield ticks and events in time order for ``trials`` repetitions per controller."""
    rng = random.Random(seed)
    m = mission
    t = 0.0
    yield Event(t, run_id, "run_start", {
        "mission": m.mission, "mission_kind": m.mission_kind, "vehicle": m.vehicle,
        "seed": seed, "scenario": m.scenario,
    })
    segment = 0
    for controller in controllers:
        kp, kd, vmax = _GAINS.get(controller, _GAINS["layered"])
        for trial in range(trials):
            yield Event(t, run_id, "trial_start", {"trial": trial, "controller": controller})
            yield Event(t, run_id, "takeoff", {})
            p = [0.0, 0.0, 1.0]
            v = [0.0, 0.0, 0.0]
            yaw = 0.0
            t_trial = t
            for wp, target in enumerate(m.waypoints):
                yield Event(t, run_id, "segment_start", {
                    "segment": segment, "waypoint": wp, "trial": trial, "controller": controller,
                    "target": list(target), "target_yaw": m.target_yaw, "tolerance_m": m.tolerance_m,
                    "label": f"wp{wp}",
                })
                t_seg = t
                reach: float | None = None
                gust = 0.0
                for _ in range(int(round(m.segment_s / m.dt))):
                    t += m.dt
                    gust = 0.9 * gust + 0.1 * rng.gauss(0.0, m.wind_mps)
                    e = [target[i] - p[i] for i in range(3)]
                    cmd = [max(-vmax, min(vmax, kp * e[i] / 2.0 - kd * v[i] / 4.0 + v[i])) for i in range(3)]
                    for i in range(3):
                        v[i] += (kp * e[i] - kd * v[i] + (m.wind_mps + gust if i == 1 else 0.0)) * m.dt
                    sp = math.hypot(*v)
                    if sp > vmax:
                        v = [c * vmax / sp for c in v]
                    for i in range(3):
                        p[i] += v[i] * m.dt
                    yaw += (m.target_yaw - yaw) * min(1.0, 2.0 * m.dt)
                    e_pos = math.dist(p, target)
                    if reach is None and e_pos <= m.tolerance_m:
                        reach = t - t_seg
                    mode = "T" if e_pos > 0.5 else ("C" if e_pos > 0.15 else "S")
                    noise = [rng.gauss(0.0, 0.003) for _ in range(3)]
                    yield TickRecord(
                        t=t, run_id=run_id, vehicle=m.vehicle, controller=controller, trial=trial,
                        waypoint=wp, segment=segment,
                        position=(p[0] + noise[0], p[1] + noise[1], p[2] + noise[2]), yaw=yaw,
                        velocity=(v[0], v[1], v[2]), target=tuple(target), target_yaw=m.target_yaw,  # type: ignore[arg-type]
                        reference=tuple(target),  # type: ignore[arg-type]
                        command=(cmd[0], cmd[1], cmd[2], 0.0), mode=mode if controller == "layered" else "-",
                        fade=min(1.0, e_pos / 1.0), bias=(0.0, -0.5 * (m.wind_mps + gust), 0.0),
                        e_pos=e_pos, e_yaw=abs(yaw - m.target_yaw), pose_age=0.01, link_ok=True, pose_ok=True,
                        true_position=(p[0], p[1], p[2]),
                    )
                yield Event(t, run_id, "segment_end", {
                    "segment": segment, "reached": reach is not None, "reach_time_s": reach,
                    "duration_s": t - t_seg, "reason": "timeout",
                })
                segment += 1
            yield Event(t, run_id, "land", {})
            yield Event(t, run_id, "trial_end", {"trial": trial, "controller": controller, "mission_time_s": t - t_trial})
    yield Event(t, run_id, "run_end", {"status": "completed", "reason": ""})
