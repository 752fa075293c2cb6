"""The mission sequencer: connect → preflight → takeoff → blocks/trials/waypoints → land.

Whatever happens (a safety abort, an operator command, Ctrl-C, an exception
in the loop), the vehicle is sent a hover and a land command and the run's
events are closed before this returns or re-raises.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass, field

from gcs.control.base import Controller
from gcs.mission.model import Block, Mission
from gcs.runtime.clock import Clock
from gcs.runtime.interfaces import PoseSource, Vehicle, VehicleError
from gcs.runtime.loop import AbortFlight, ControlLoop, SegmentIds, SegmentOutcome, Telemetry
from gcs.runtime.operator import OperatorChannel
from gcs.runtime.pose_buffer import PoseBuffer
from gcs.telemetry.base import TelemetrySink
from gcs.types import Vec3


class PreflightError(AbortFlight):
    """Preflight refused: nothing took off."""


@dataclass
class SegmentResult:
    ids: SegmentIds
    block: int
    label: str
    name: str
    outcome: SegmentOutcome


@dataclass
class MissionResult:
    status: str  # completed | aborted | error
    reason: str
    segments: list[SegmentResult] = field(default_factory=list)
    took_off: bool = False
    landed: bool = False
    loop_stats: object | None = None  # gcs.runtime.loop.LoopStats

    @property
    def reached(self) -> int:
        return sum(1 for s in self.segments if s.outcome.reached)


ControllerFactory = Callable[[Block], Controller]
ProgressFn = Callable[[dict], None]


async def _preflight(mission: Mission, vehicle: Vehicle, buffer: PoseBuffer, clock: Clock) -> None:
    pf = mission.preflight
    deadline = clock.now() + pf.pose_wait_s
    while buffer.get() is None or clock.now() - buffer.get().t_arrival > pf.max_pose_age_s:  # type: ignore[union-attr]
        if clock.now() > deadline:
            s = buffer.get()
            why = "no pose received" if s is None else f"pose is {clock.now() - s.t_arrival:.2f} s old"
            raise PreflightError(f"preflight: {why} after {pf.pose_wait_s} s (preflight.max_pose_age_s={pf.max_pose_age_s})")
        await clock.sleep(0.05)
    st = await vehicle.status()
    if not st.connected:
        raise PreflightError("preflight: vehicle not connected")
    if st.battery_pct is not None and st.battery_pct < pf.min_battery_pct:
        raise PreflightError(f"preflight: battery {st.battery_pct:.0f}% below preflight.min_battery_pct={pf.min_battery_pct:.0f}")
    p = buffer.get().position  # type: ignore[union-attr]
    lo, hi = mission.geofence.min, mission.geofence.max
    ground_ok = all(lo[k] <= p[k] <= hi[k] for k in range(2))
    if not ground_ok:
        raise PreflightError(f"preflight: vehicle at {tuple(round(v, 2) for v in p)} is outside the geofence {lo}..{hi}")


async def run_mission(
    mission: Mission,
    vehicle: Vehicle,
    pose_source: PoseSource,
    clock: Clock,
    *,
    controller_factory: ControllerFactory,
    sinks: list[TelemetrySink],
    operator: OperatorChannel,
    run_id: str,
    vehicle_name: str,
    seed: int | None = None,
    truth: Callable[[], Vec3] | None = None,
    progress: ProgressFn | None = None,
    land_timeout_s: float = 30.0,
) -> MissionResult:
    buffer = PoseBuffer()
    pose_source.subscribe(buffer.push)
    tel = Telemetry(sinks, run_id, t0=clock.now())
    loop = ControlLoop(vehicle=vehicle, pose=buffer, clock=clock, mission=mission, telemetry=tel,
                       operator=operator, vehicle_name=vehicle_name, truth=truth)
    result = MissionResult(status="error", reason="not started")
    tel.event(clock.now(), "run_start", mission=mission.name, mission_kind=mission.kind,
              vehicle=vehicle_name, seed=seed, scenario=mission.scenario, rate_hz=mission.rate_hz,
              segments_planned=mission.segment_count())
    try:
        await _preflight(mission, vehicle, buffer, clock)
        tel.event(clock.now(), "takeoff")
        result.took_off = True
        await vehicle.takeoff()
        seg_counter = 0
        trial = 0
        for bi, block in enumerate(mission.blocks):
            controller = controller_factory(block)
            name = getattr(controller, "name", block.controller)
            for _rep in range(block.repeats):
                tel.event(clock.now(), "trial_start", trial=trial, controller=name, block=bi, label=block.label)
                if progress:
                    progress({"phase": "reposition", "trial": trial, "controller": name})
                await loop.fly(controller, mission.start.target, mission.start.completion,
                               SegmentIds(-1, -1, trial, name))
                if operator.stop_reason:
                    raise AbortFlight(operator.stop_reason)
                t_trial = clock.now()
                for wi, wp in enumerate(block.waypoints):
                    comp = wp.completion(mission.completion)
                    ids = SegmentIds(seg_counter, wi, trial, name)
                    tgt = wp.target
                    tel.event(clock.now(), "segment_start", segment=seg_counter, waypoint=wi, trial=trial,
                              controller=name, block=bi, target=list(tgt.position), target_yaw=tgt.yaw,
                              tolerance_m=comp.tolerance_m, label=wp.name or f"wp{wi}")
                    if progress:
                        progress({"phase": "segment", "segment": seg_counter, "waypoint": wi, "trial": trial,
                                  "controller": name, "label": wp.name or f"wp{wi}"})
                    out = await loop.fly(controller, tgt, comp, ids)
                    tel.event(clock.now(), "segment_end", segment=seg_counter, reached=out.reached,
                              reach_time_s=out.reach_time_s, duration_s=out.duration_s, reason=out.reason,
                              final_error_m=out.final_error_m)
                    result.segments.append(SegmentResult(ids, bi, block.label, wp.name, out))
                    if progress:
                        progress({"phase": "segment_done", "segment": seg_counter, "reached": out.reached,
                                  "error": out.final_error_m, "reach_time_s": out.reach_time_s})
                    seg_counter += 1
                    if operator.stop_reason:
                        raise AbortFlight(operator.stop_reason)
                tel.event(clock.now(), "trial_end", trial=trial, controller=name,
                          mission_time_s=clock.now() - t_trial)
                trial += 1
        result.status, result.reason = "completed", "all blocks flown"
    except PreflightError as exc:
        result.status, result.reason = "aborted", str(exc)
        tel.event(clock.now(), "abort", reason=str(exc))
    except AbortFlight as exc:
        result.status, result.reason = "aborted", str(exc)
        tel.event(clock.now(), "abort", reason=str(exc))
    except asyncio.CancelledError:
        result.status, result.reason = "aborted", "cancelled"
        tel.event(clock.now(), "abort", reason="cancelled")
        raise
    except (VehicleError, Exception) as exc:  # noqa: BLE001 - any failure in the loop → land
        result.status, result.reason = "error", f"{type(exc).__name__}: {exc}"
        tel.event(clock.now(), "abort", reason=result.reason)
        raise
    finally:
        if result.took_off:
            await _land(vehicle, clock, tel, result, land_timeout_s)
        tel.event(clock.now(), "run_end", status=result.status, reason=result.reason,
                  reached=result.reached, segments=len(result.segments),
                  overruns=loop.stats.overruns, stale_ticks=loop.stats.stale_ticks,
                  sink_errors=dict(tel.errors))
    result.loop_stats = loop.stats
    return result


async def _land(vehicle: Vehicle, clock: Clock, tel: Telemetry, result: MissionResult, timeout_s: float) -> None:
    """Hover, then land; never raises (the log must still be written)."""
    try:
        await vehicle.hold()
    except Exception as exc:  # noqa: BLE001
        tel.event(clock.now(), "hold_failed", error=f"{type(exc).__name__}: {exc}")
    tel.event(clock.now(), "land")
    try:
        await asyncio.wait_for(vehicle.land(), timeout=timeout_s)
        result.landed = True
        tel.event(clock.now(), "landed")
    except Exception as exc:  # noqa: BLE001
        tel.event(clock.now(), "land_failed", error=f"{type(exc).__name__}: {exc}")


__all__ = ["run_mission", "MissionResult", "SegmentResult", "PreflightError"]
