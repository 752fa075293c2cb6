"""The fixed-rate control loop: pose → controller → safety → vehicle, every tick.

One segment (one active target) at a time; the mission sequencer calls
``ControlLoop.fly`` for each. Safety lives here, not only in the drone:
stale pose → hover (zero command) → land if still stale; geofence and speed
limits applied before anything is sent; link loss and low battery → land.
"""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable

from gcs.control.base import Controller
from gcs.mission.model import Completion, Mission
from gcs.mission.safety import fence_breached, fence_command, limit_command
from gcs.runtime.clock import Clock
from gcs.runtime.interfaces import PoseSample, Vehicle
from gcs.runtime.operator import OperatorChannel
from gcs.runtime.pose_buffer import PoseBuffer
from gcs.telemetry.base import Event, TelemetrySink, TickRecord
from gcs.types import BodyVelocityCommand, Observation, Target, Vec3


class AbortFlight(RuntimeError):
    """Something the safety rules don't fly through; the sequencer lands."""


class Telemetry:
    """Fans records out to every sink; a failing sink is counted, never fatal."""

    def __init__(self, sinks: list[TelemetrySink], run_id: str, t0: float) -> None:
        self.sinks = sinks
        self.run_id = run_id
        self.t0 = t0
        self.errors: dict[str, int] = {}

    def tick(self, rec: TickRecord) -> None:
        for s in self.sinks:
            try:
                s.on_tick(rec)
            except Exception:  # noqa: BLE001 - a sink must never take the flight down
                self.errors[s.name] = self.errors.get(s.name, 0) + 1

    def event(self, t: float, kind: str, **data: Any) -> None:
        ev = Event(t=t - self.t0, run_id=self.run_id, kind=kind, data=data)
        for s in self.sinks:
            try:
                s.on_event(ev)
            except Exception:  # noqa: BLE001
                self.errors[s.name] = self.errors.get(s.name, 0) + 1


@dataclass
class SegmentOutcome:
    reached: bool
    reach_time_s: float | None
    duration_s: float
    reason: str  # held | fixed_window | timeout | operator
    final_error_m: float


@dataclass
class LoopStats:
    """Timing of the loop itself (for bench/), on the runtime clock."""

    lateness_s: deque = field(default_factory=lambda: deque(maxlen=200_000))  # tick start - scheduled
    compute_s: deque = field(default_factory=lambda: deque(maxlen=200_000))  # pose read → command handed over
    pose_to_send_s: deque = field(default_factory=lambda: deque(maxlen=200_000))  # pose arrival → command sent
    overruns: int = 0
    ticks: int = 0
    stale_ticks: int = 0


@dataclass(frozen=True)
class SegmentIds:
    segment: int  # global segment counter, -1 for unscored repositioning
    waypoint: int
    trial: int
    controller: str


def wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


def target_errors(position: Vec3, yaw: float, target: Target) -> tuple[float, float]:
    """(e_p, e_psi) of eq. (7): distance to the target (m) and wrapped heading error (rad)."""
    tp = target.position
    e_pos = math.sqrt((position[0] - tp[0]) ** 2 + (position[1] - tp[1]) ** 2 + (position[2] - tp[2]) ** 2)
    return e_pos, abs(wrap(yaw - target.yaw))


class ControlLoop:
    def __init__(
        self,
        *,
        vehicle: Vehicle,
        pose: PoseBuffer,
        clock: Clock,
        mission: Mission,
        telemetry: Telemetry,
        operator: OperatorChannel,
        vehicle_name: str,
        pose_delay_samples: int | None = None,
        truth: Callable[[], Vec3] | None = None,
        perf_clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.vehicle = vehicle
        self.pose = pose
        self.clock = clock
        self.mission = mission
        self.telemetry = telemetry
        self.operator = operator
        self.vehicle_name = vehicle_name
        self.period = 1.0 / mission.rate_hz
        self.offset = mission.pose_delay_samples if pose_delay_samples is None else pose_delay_samples
        self.stats = LoopStats()
        self._perf = perf_clock
        self._truth = truth  # ground truth when known (simulation, emulators), for logs only
        self._stale_since: float | None = None
        self._last_status_t = -math.inf
        self._link_ok = True
        self._t_next: float | None = None

    # ------------------------------------------------------------------
    def observation(self, sample: PoseSample) -> Observation:
        return Observation(t=sample.t_arrival, position=sample.position,
                           velocity=self.pose.velocity(self.offset), yaw=sample.yaw)

    async def _check_vehicle(self, now: float) -> None:
        """Link and battery, about once a second."""
        if now - self._last_status_t < 1.0:
            return
        self._last_status_t = now
        st = await self.vehicle.status()
        sf = self.mission.safety
        self._link_ok = st.connected and (st.link_age_s is None or st.link_age_s <= sf.link_timeout_s)
        if not self._link_ok:
            raise AbortFlight(f"vehicle link lost (last heard {st.link_age_s:.1f} s ago)"
                              if st.link_age_s is not None else "vehicle disconnected")
        if st.battery_pct is not None and st.battery_pct < sf.min_battery_pct:
            raise AbortFlight(f"battery {st.battery_pct:.0f}% below safety.min_battery_pct={sf.min_battery_pct:.0f}")

    async def fly(self, controller: Controller, target: Target, completion: Completion, ids: SegmentIds) -> SegmentOutcome:
        m = self.mission
        clock, tel = self.clock, self.telemetry
        period = self.period
        now = clock.now()
        if self._t_next is None or self._t_next < now - period:
            self._t_next = now
        t_start = self._t_next
        first = self.pose.get(self.offset)
        if first is None:
            raise AbortFlight("no pose available at segment start")
        controller.reset(self.observation(first), target)
        tol, ytol, hold_r = completion.tolerance_m, completion.yaw_tolerance_rad, completion.hold_radius_m
        inside_since: float | None = None
        reach_time: float | None = None
        e_pos = math.inf
        resume_reset = False
        while True:
            await clock.sleep_until(self._t_next)
            now = clock.now()
            tick_perf = self._perf()
            st = self.stats
            st.ticks += 1
            st.lateness_s.append(now - self._t_next)
            self._t_next += period
            if now > self._t_next:  # fell behind by more than a period: resync, count it
                st.overruns += 1
                self._t_next = now + period
            elapsed = now - t_start
            if self.operator.stop_reason is not None:
                self.vehicle.send_velocity(BodyVelocityCommand.zero())
                return SegmentOutcome(reach_time is not None, reach_time, elapsed, "operator", e_pos)
            await self._check_vehicle(now)

            sample = self.pose.get(self.offset)
            age = math.inf if sample is None else now - sample.t_arrival
            pose_ok = age <= m.safety.stale_pose_s
            if not pose_ok:
                # stale pose: hover now, land if it stays stale
                st.stale_ticks += 1
                self.vehicle.send_velocity(BodyVelocityCommand.zero())
                if self._stale_since is None:
                    self._stale_since = now
                    tel.event(now, "stale_pose", age_s=age, segment=ids.segment)
                elif now - self._stale_since > m.safety.stale_land_s:
                    raise AbortFlight(f"pose stale for {now - self._stale_since:.2f} s (safety.stale_land_s={m.safety.stale_land_s})")
                resume_reset = True
                if sample is not None:
                    pos, yaw, vel = sample.position, sample.yaw, (0.0, 0.0, 0.0)
                else:
                    pos, yaw, vel = (math.nan, math.nan, math.nan), math.nan, (0.0, 0.0, 0.0)
                self._record(now, ids, pos, yaw, vel, target_errors(pos, yaw, target), target,
                             BodyVelocityCommand.zero(), "HOLD", age, pose_ok, controller)
                continue
            if self._stale_since is not None:
                tel.event(now, "pose_recovered", stale_s=now - self._stale_since)
                self._stale_since = None
            obs = self.observation(sample)
            if resume_reset:
                controller.reset(obs, target)  # the approach reference is stale too
                resume_reset = False
            if fence_breached(obs.position, m.geofence):
                raise AbortFlight(f"geofence breached at {tuple(round(v, 2) for v in obs.position)}")
            if self.operator.holding:
                cmd = BodyVelocityCommand.zero()
                mode = "HOLD"
            else:
                cmd = controller.step(obs, target, period)
                cmd = fence_command(limit_command(cmd, m.limits), obs.position, obs.yaw, m.geofence)
                mode = controller.state.mode
            self.vehicle.send_velocity(cmd)
            t_sent = self._perf()
            st.compute_s.append(t_sent - tick_perf)
            st.pose_to_send_s.append((now - sample.t_arrival) + (t_sent - tick_perf))
            e_pos, e_yaw = errors = target_errors(obs.position, obs.yaw, target)
            self._record(now, ids, obs.position, obs.yaw, obs.velocity, errors, target, cmd, mode, age, pose_ok,
                         controller)
            if e_pos <= tol and reach_time is None:
                reach_time = elapsed
            if completion.advance == "fixed":
                if elapsed >= completion.segment_s - 1e-9:
                    return SegmentOutcome(reach_time is not None, reach_time, elapsed, "fixed_window", e_pos)
                continue
            if e_pos <= hold_r and e_yaw <= ytol:
                if inside_since is None:
                    inside_since = now
                if now - inside_since >= completion.hold_s - 1e-9:
                    return SegmentOutcome(True, reach_time, elapsed, "held", e_pos)
            else:
                inside_since = None
            if elapsed >= completion.timeout_s:
                return SegmentOutcome(reach_time is not None, reach_time, elapsed, "timeout", e_pos)

    def _record(self, now: float, ids: SegmentIds, pos: Vec3, yaw: float, vel: Vec3, errors: tuple[float, float],
                target: Target, cmd: BodyVelocityCommand, mode: str, age: float, pose_ok: bool,
                controller: Controller) -> None:
        if not self.telemetry.sinks:
            return
        cs = controller.state
        self.telemetry.tick(TickRecord(
            t=now - self.telemetry.t0, run_id=self.telemetry.run_id, vehicle=self.vehicle_name,
            controller=ids.controller, trial=ids.trial, waypoint=ids.waypoint, segment=ids.segment,
            position=pos, yaw=yaw, velocity=vel, target=target.position, target_yaw=target.yaw,
            reference=cs.reference, command=(cmd.vx, cmd.vy, cmd.vz, cmd.yaw_rate), mode=mode,
            fade=cs.fade, bias=cs.bias, e_pos=errors[0], e_yaw=errors[1],
            pose_age=age if math.isfinite(age) else -1.0, link_ok=self._link_ok, pose_ok=pose_ok,
            true_position=self._truth() if self._truth is not None else None,
        ))
