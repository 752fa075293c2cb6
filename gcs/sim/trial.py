"""Headless, in-process trials: the Phase-I benchmark loop (no asyncio, no sockets)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gcs.control.base import Controller
from gcs.eval.trace import SegmentInfo, Trace
from gcs.sim.disturbance import Scenario, make_disturbance
from gcs.sim.params import PlantParams
from gcs.sim.plant import Plant
from gcs.types import Target, Vec3


def run_trial(
    controller: Controller,
    plant_params: PlantParams,
    scenario: Scenario | str,
    targets: Sequence[Target],
    seed: int,
    dt: float = 0.05,
    segment_s: float = 10.0,
    start_position: Vec3 = (0.0, 0.0, 1.0),
    start_yaw: float = 0.0,
    record_extras: bool = True,
) -> Trace:
    """Fly ``targets`` in order, ``segment_s`` seconds each, at a control period ``dt``.

    The controller sees the delayed, noisy observation; the trace records the
    true state (what evaluation judges) and the measured position.
    """
    if isinstance(scenario, str):
        scenario = make_disturbance(scenario, seed)
    plant = Plant(plant_params, scenario, seed=seed, position=start_position, yaw=start_yaw)
    steps = int(round(segment_s / dt))
    n = steps * len(targets)
    t_a = np.empty(n)
    pos = np.empty((n, 3))
    vel = np.empty((n, 3))
    yaw = np.empty(n)
    meas = np.empty((n, 3))
    seg = np.empty(n, dtype=np.int64)
    modes: list[str] = []
    fade = np.empty(n) if record_extras else None
    cmd_a = np.empty((n, 4)) if record_extras else None
    bias = np.empty((n, 3)) if record_extras else None
    ref = np.empty((n, 3)) if record_extras else None
    segments: list[SegmentInfo] = []
    k = 0
    for i, target in enumerate(targets):
        t0 = plant.t
        controller.reset(plant.observe(), target)
        for _ in range(steps):
            obs = plant.observe()
            cmd = controller.step(obs, target, dt)
            plant.set_command(cmd)
            plant.advance_to(plant.t + dt)
            tr = plant.truth()
            t_a[k] = tr.t
            pos[k] = tr.position
            vel[k] = tr.velocity
            yaw[k] = tr.yaw
            meas[k] = obs.position
            seg[k] = i
            if record_extras:
                st = controller.state
                modes.append(st.mode)
                fade[k] = st.fade
                cmd_a[k] = (cmd.vx, cmd.vy, cmd.vz, cmd.yaw_rate)
                bias[k] = st.bias
                ref[k] = st.reference
            k += 1
        segments.append(SegmentInfo(i, target, t0, plant.t, label=f"wp{i}"))
    extras: dict[str, np.ndarray] = {}
    if record_extras:
        extras = {"mode": np.asarray(modes), "fade": fade, "command": cmd_a, "bias": bias, "reference": ref}
    return Trace(
        t=t_a, position=pos, yaw=yaw, velocity=vel, segment=seg, segments=segments,
        controller=getattr(controller, "name", type(controller).__name__),
        scenario=scenario.name, seed=seed, measured=meas, extras=extras,
    )
