"""PX4 over MAVLink through MAVSDK (the ``mavsdk`` 4.x native binding).

``MavsdkVehicle`` implements ``gcs.runtime.interfaces.Vehicle``; its
``pose_source`` (a ``MavsdkPoseSource``) implements ``PoseSource`` from the
same MAVSDK System: position and velocity from LOCAL_POSITION_NED (MAVSDK's
``position_velocity_ned``; not ``velocity_ned``, which is GLOBAL_POSITION_INT at
1 cm/s), heading from ATTITUDE_QUATERNION. NED/FRD is converted to our
frames in ``frames`` only.

Offboard: a zero setpoint is streamed before ``Offboard.start()`` (PX4 rejects
the switch otherwise); then a sender task pushes the latest command with
``set_velocity_body`` as soon as it changes (at most twice per period) and at
least at ``setpoint_rate_hz``. ``send_velocity`` only stores the command
(latest value wins), wakes the sender and never blocks. A command older than
``command_timeout_s`` is replaced by zero: MAVSDK keeps re-sending its last
setpoint at 20 Hz by itself, so a stalled control loop must not leave the
vehicle flying at its last velocity. (If the whole Python process freezes,
MAVSDK's own C++ thread still re-sends the last setpoint: a limit of MAVSDK's
offboard design that only the vehicle's own failsafes cover.)

Safety (last line; the runtime clamps first): every setpoint is clamped to the
configured limits and the clamps are counted. When no telemetry arrives for
``link_timeout_s`` the link is declared lost: the sender stops and offboard is
stopped (zero setpoint first, so any MAVSDK re-send is a hover), the vehicle's
own failsafe takes over; when the link returns and the vehicle is still in the
air, land is commanded. All of it lands in ``events`` with what the vehicle
was seen doing (mode, landed state, displacement over the outage).
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Coroutine

from pydantic import BaseModel, ConfigDict, Field

from gcs.adapters.mavlink_sitl import frames
from gcs.runtime.clock import Clock, WallClock
from gcs.runtime.interfaces import PoseCallback, PoseSample, VehicleError, VehicleStatus
from gcs.runtime.tasks import cancel_and_wait
from gcs.telemetry.base import Event
from gcs.types import BodyVelocityCommand

log = logging.getLogger("gcs.adapters.mavlink")


class MavsdkVehicleConfig(BaseModel):
    """How to reach and fly a PX4 vehicle. Times in seconds, limits in m/s and rad/s."""

    model_config = ConfigDict(extra="forbid")

    url: str = Field("udpin://0.0.0.0:14540", description="MAVSDK connection URL")
    takeoff_alt_m: float = Field(2.5, gt=0.0, le=50.0, description="written to MIS_TAKEOFF_ALT before takeoff")
    takeoff_tolerance_m: float = Field(0.2, gt=0.0)
    connect_timeout_s: float = Field(10.0, gt=0.0)
    position_timeout_s: float = Field(10.0, gt=0.0, description="wait for a valid local position after connect")
    takeoff_timeout_s: float = Field(30.0, gt=0.0)
    land_timeout_s: float = Field(60.0, gt=0.0)
    setpoint_rate_hz: float = Field(20.0, ge=2.0, le=100.0, description="offboard setpoint stream (PX4 needs > 2 Hz)")
    command_timeout_s: float = Field(0.5, gt=0.0, description="older commands are replaced by zero")
    link_timeout_s: float = Field(1.5, gt=0.0, description="no telemetry for this long = link lost")
    land_on_link_regain: bool = True
    regain_settle_s: float = Field(1.2, ge=0.0, description="after regain, wait this long (PX4 heartbeats are 1 Hz) before judging the vehicle's state")
    max_xy_mps: float = Field(2.0, gt=0.0)
    max_z_mps: float = Field(1.0, gt=0.0)
    max_yaw_rate_radps: float = Field(1.0, gt=0.0)
    mavsdk_log_level: str = Field("WARN", pattern="^(DEBUG|INFO|WARN|ERROR)$")


@dataclass(frozen=True, slots=True)
class VehicleEvent:
    """Something the adapter did or saw the vehicle do (link loss, mode change, failsafe landing, ...)."""

    t: float  # runtime clock
    kind: str
    data: dict[str, Any] = field(default_factory=dict)

    def to_event(self, run_id: str, t0: float = 0.0) -> Event:
        """As a run-log ``Event`` (kind prefixed ``mavlink.``; ``t0`` = the run's start on the same clock)."""
        return Event(self.t - t0, run_id, f"mavlink.{self.kind}", dict(self.data))


def clamp_command(cmd: BodyVelocityCommand, cfg: MavsdkVehicleConfig) -> tuple[BodyVelocityCommand, bool]:
    """Saturate to the limits (horizontal norm keeps its direction); True when anything was cut.

    A non-finite command becomes zero (and counts as clamped).
    """
    if not cmd.is_finite():
        return BodyVelocityCommand.zero(), True
    vx, vy, vz, r = cmd.vx, cmd.vy, cmd.vz, cmd.yaw_rate
    clamped = False
    h = math.hypot(vx, vy)
    if h > cfg.max_xy_mps:
        k = cfg.max_xy_mps / h
        vx, vy, clamped = vx * k, vy * k, True
    if abs(vz) > cfg.max_z_mps:
        vz, clamped = math.copysign(cfg.max_z_mps, vz), True
    if abs(r) > cfg.max_yaw_rate_radps:
        r, clamped = math.copysign(cfg.max_yaw_rate_radps, r), True
    return (BodyVelocityCommand(vx, vy, vz, r) if clamped else cmd), clamped


class MavsdkPoseSource:
    """PoseSource view of the vehicle's telemetry; fed by ``MavsdkVehicle`` (it owns the link).

    Entering it does not connect anything: samples arrive once the vehicle is connected.
    """

    name = "mavlink"

    def __init__(self) -> None:
        self._latest: PoseSample | None = None
        self._subscribers: list[PoseCallback] = []
        self._counters = {"received": 0, "malformed": 0, "frame_gaps": 0, "occluded": 0}

    async def __aenter__(self) -> "MavsdkPoseSource":
        return self

    async def __aexit__(self, *exc: object) -> None:
        return None

    def latest(self) -> PoseSample | None:
        return self._latest

    def subscribe(self, callback: PoseCallback) -> None:
        self._subscribers.append(callback)

    @property
    def counters(self) -> dict[str, int]:
        return dict(self._counters)

    def _push(self, sample: PoseSample) -> None:
        self._counters["received"] += 1
        self._latest = sample
        for cb in self._subscribers:
            try:
                cb(sample)
            except Exception:  # a broken subscriber must not stop the telemetry feed
                log.exception("pose subscriber failed")

    def _malformed(self) -> None:
        self._counters["malformed"] += 1


class MavsdkVehicle:
    """``async with MavsdkVehicle(cfg) as v:`` connects and waits for a local position.

    Then ``await v.takeoff()`` (arm, take off, offboard with a zero setpoint),
    ``v.send_velocity(cmd)`` from the control loop, ``await v.land()``.
    """

    name = "mavlink"

    def __init__(
        self,
        config: MavsdkVehicleConfig | None = None,
        clock: Clock | None = None,
        on_event: Callable[[VehicleEvent], None] | None = None,
    ) -> None:
        self.config = config or MavsdkVehicleConfig()
        self.clock: Clock = clock or WallClock()
        self.pose_source = MavsdkPoseSource()
        self.events: list[VehicleEvent] = []
        self._on_event = on_event
        self.counters: dict[str, int] = {
            "setpoints_sent": 0, "setpoint_errors": 0, "clamped": 0, "stale_commands": 0,
            "link_losses": 0, "telemetry": 0,
        }
        # latest-value-wins command slot: (command, runtime time it was given)
        self._slot: tuple[BodyVelocityCommand, float] | None = None
        self._sdk: Any = None
        self._system: Any = None
        self._telemetry: Any = None
        self._action: Any = None
        self._offboard: Any = None
        self._tasks: list[asyncio.Task[Any]] = []
        self._sender: asyncio.Task[None] | None = None
        self._position_seen = asyncio.Event()
        self._wake = asyncio.Event()
        self._last_heard: float | None = None
        self._link_ok = False
        self._loss_snapshot: dict[str, Any] | None = None
        self._armed = False
        self._in_air = False
        self._landed_state = "UNKNOWN"
        self._mode = ""
        self._battery_pct: float | None = None
        self._yaw_ned = math.nan
        self._position_ned: tuple[float, float, float] | None = None
        # send timestamps (loop time) of the last setpoints, for the bench
        self.setpoint_times: deque[float] = deque(maxlen=10_000)

    # -- lifecycle ---------------------------------------------------------
    async def __aenter__(self) -> "MavsdkVehicle":
        try:
            await self._connect()
        except BaseException:
            await self.__aexit__(None, None, None)
            raise
        return self

    async def _connect(self) -> None:
        from mavsdk import LogLevel, log_subscribe
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, MavsdkConnectionError
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        cfg = self.config
        floor = LogLevel[cfg.mavsdk_log_level]
        log_subscribe(lambda level, msg, file, line: _route_mavsdk_log(level, msg, floor))
        self._sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            await self._sdk.add_any_connection(cfg.url)
        except MavsdkConnectionError as exc:
            raise VehicleError(f"mavlink: cannot open connection {cfg.url!r}: {exc}") from None
        self._system = await self._sdk.first_autopilot(timeout_s=cfg.connect_timeout_s)
        if self._system is None:
            raise VehicleError(f"mavlink: no autopilot heard on {cfg.url} within {cfg.connect_timeout_s:g} s")
        self._telemetry = TelemetryAsync(self._system)
        self._action = ActionAsync(self._system)
        self._offboard = OffboardAsync(self._system)
        self._last_heard = self.clock.now()
        self._link_ok = True
        self._event("connected", url=cfg.url)
        tel = self._telemetry
        self._spawn(self._follow(tel.subscribe_position_velocity_ned(), self._on_position_velocity), "position")
        self._spawn(self._follow(tel.subscribe_attitude_quaternion(), self._on_quaternion), "attitude")
        self._spawn(self._follow(tel.subscribe_armed(), self._on_armed), "armed")
        self._spawn(self._follow(tel.subscribe_in_air(), self._on_in_air), "in_air")
        self._spawn(self._follow(tel.subscribe_landed_state(), self._on_landed_state), "landed_state")
        self._spawn(self._follow(tel.subscribe_flight_mode(), self._on_flight_mode), "flight_mode")
        self._spawn(self._follow(tel.subscribe_battery(), self._on_battery), "battery")
        self._spawn(self._supervise_link(), "link")
        try:
            await asyncio.wait_for(self._position_seen.wait(), cfg.position_timeout_s)
        except asyncio.TimeoutError:
            raise VehicleError(
                f"mavlink: connected to {cfg.url} but no valid LOCAL_POSITION_NED + attitude within {cfg.position_timeout_s:g} s"
            ) from None

    async def __aexit__(self, *exc: object) -> None:
        await cancel_and_wait([self._sender, *self._tasks])
        self._sender = None
        self._tasks.clear()
        for plugin in (self._offboard, self._action, self._telemetry):
            if plugin is not None:
                plugin.destroy()
        self._offboard = self._action = self._telemetry = None
        if self._sdk is not None:
            self._sdk.destroy()
            self._sdk = None
        self._system = None
        self._link_ok = False

    # -- Vehicle interface -------------------------------------------------
    async def status(self) -> VehicleStatus:
        age = None if self._last_heard is None else self.clock.now() - self._last_heard
        return VehicleStatus(
            connected=self._link_ok,
            battery_pct=self._battery_pct,
            flying=self._in_air,
            armed=self._armed,
            link_age_s=age,
            mode=self._mode,
            extra={**self.counters, "landed_state": self._landed_state, "offboard_streaming": int(self._sender is not None)},
        )

    async def takeoff(self) -> None:
        """Arm, climb to ``takeoff_alt_m`` (PX4 Takeoff mode), then enter offboard holding zero velocity."""
        from mavsdk.asyncio.plugins.action import ActionError

        self._require_link("takeoff")
        cfg = self.config
        try:
            await self._action.set_takeoff_altitude(cfg.takeoff_alt_m)
            await self._action.arm()
            self._event("arm_accepted")
            await self._action.takeoff()
        except ActionError as exc:
            raise VehicleError(f"mavlink: {exc.origin} refused by the vehicle: {exc.result.name}") from None
        self._event("takeoff_accepted", altitude_m=cfg.takeoff_alt_m)
        target_down = -cfg.takeoff_alt_m + cfg.takeoff_tolerance_m

        def climbed() -> bool:
            p = self._position_ned
            # PX4 switches to Hold when its takeoff is done
            return p is not None and p[2] <= target_down and self._in_air and self._mode == "HOLD"

        await self._wait_for(climbed, cfg.takeoff_timeout_s, f"reach {cfg.takeoff_alt_m:g} m and Hold after takeoff")
        await self.start_offboard()

    async def start_offboard(self) -> None:
        """Stream a zero setpoint, then switch to offboard (PX4 refuses without a stream)."""
        from mavsdk.asyncio.plugins.offboard import OffboardError

        self._require_link("start offboard")
        self._slot = (BodyVelocityCommand.zero(), self.clock.now())
        self._start_sender()
        sent0 = self.counters["setpoints_sent"]
        await self._wait_for(lambda: self.counters["setpoints_sent"] - sent0 >= 3, 5.0, "stream setpoints before offboard")
        try:
            await self._offboard.start()
        except OffboardError as exc:
            await self._stop_sender()
            raise VehicleError(f"mavlink: offboard start refused: {exc.result.name}") from None
        self._event("offboard_started")

    def send_velocity(self, cmd: BodyVelocityCommand) -> None:
        safe, clamped = clamp_command(cmd, self.config)
        if clamped:
            self.counters["clamped"] += 1
        self._slot = (safe, self.clock.now())
        self._wake.set()  # the sender forwards it now instead of at its next tick

    async def hold(self) -> None:
        self._slot = (BodyVelocityCommand.zero(), self.clock.now())
        if self._sender is not None and self._link_ok:
            await self._push_setpoint(BodyVelocityCommand.zero())

    async def land(self) -> None:
        """Leave offboard, land (PX4 Land mode) and wait until on the ground and disarmed."""
        from mavsdk.asyncio.plugins.action import ActionError

        if self._system is None:
            raise VehicleError("mavlink: cannot land: not connected (use 'async with')")
        if not self._link_ok:  # nothing can reach the vehicle; its failsafe is flying it now
            self._event("land_waits_for_link")
            await self._wait_for(lambda: self._link_ok, self.config.land_timeout_s, "regain the link to land")
        if not self._in_air and self._landed_state in ("ON_GROUND", "UNKNOWN"):
            await self._stop_sender()
            if self._armed:
                await self._wait_for_landed_and_disarmed()
            return
        await self._leave_offboard()
        try:
            await self._action.land()
        except ActionError as exc:
            raise VehicleError(f"mavlink: land refused by the vehicle: {exc.result.name}") from None
        self._event("land_accepted")
        await self._wait_for_landed_and_disarmed()

    async def emergency(self) -> None:
        """Kill the motors (MAVSDK kill: forced disarm). Best effort."""
        await self._stop_sender()
        self._event("emergency")
        if self._action is None:
            return
        try:
            await asyncio.wait_for(self._action.kill(), 2.0)
        except Exception as exc:  # no reply is expected to be possible here
            self._event("emergency_unconfirmed", error=str(exc))

    # -- offboard setpoint stream ------------------------------------------
    def _start_sender(self) -> None:
        if self._sender is None:
            self._sender = asyncio.create_task(self._stream_setpoints(), name="mavlink-setpoints")

    async def _stop_sender(self) -> None:
        task, self._sender = self._sender, None
        await cancel_and_wait([task])

    async def _stream_setpoints(self) -> None:
        """Send the latest command when it changes (at most every half period) and at least every period."""
        loop = asyncio.get_running_loop()
        period = 1.0 / self.config.setpoint_rate_hz
        min_gap = 0.5 * period
        wake = self._wake
        last_sent = -math.inf
        while True:
            try:
                await asyncio.wait_for(wake.wait(), max(0.0, last_sent + period - loop.time()))
            except asyncio.TimeoutError:
                pass
            wake.clear()
            gap = last_sent + min_gap - loop.time()
            if gap > 0:  # a burst of new commands: latest value wins, rate stays bounded
                await asyncio.sleep(gap)
            cmd = BodyVelocityCommand.zero()
            slot = self._slot
            if slot is not None:
                if self.clock.now() - slot[1] <= self.config.command_timeout_s:
                    cmd = slot[0]
                else:
                    self.counters["stale_commands"] += 1
            last_sent = loop.time()
            await self._push_setpoint(cmd)

    async def _push_setpoint(self, cmd: BodyVelocityCommand) -> None:
        from mavsdk.asyncio.plugins.offboard import OffboardError, VelocityBodyYawspeed

        fwd, right, down, yaw_deg_s = frames.body_flu_to_frd(cmd)
        try:
            await self._offboard.set_velocity_body(VelocityBodyYawspeed(fwd, right, down, yaw_deg_s))
        except OffboardError as exc:
            self.counters["setpoint_errors"] += 1
            if self.counters["setpoint_errors"] == 1:
                self._event("setpoint_error", result=exc.result.name)
            return
        self.counters["setpoints_sent"] += 1
        self.setpoint_times.append(asyncio.get_running_loop().time())

    async def _leave_offboard(self) -> None:
        """Zero setpoint, stop our stream, ask PX4 for Hold (which also stops MAVSDK's re-sends)."""
        from mavsdk.asyncio.plugins.offboard import OffboardError

        if self._sender is None:
            return
        self._slot = (BodyVelocityCommand.zero(), self.clock.now())
        await self._push_setpoint(BodyVelocityCommand.zero())
        await self._stop_sender()
        try:
            await self._offboard.stop()
            self._event("offboard_stopped")
        except OffboardError as exc:
            self._event("offboard_stop_unconfirmed", result=exc.result.name)

    # -- link supervision (issue 4, item 4) --------------------------------
    async def _supervise_link(self) -> None:
        from mavsdk.asyncio.plugins.action import ActionError

        cfg = self.config
        while True:
            await asyncio.sleep(min(0.1, cfg.link_timeout_s / 5.0))
            if self._last_heard is None:
                continue
            age = self.clock.now() - self._last_heard
            if self._link_ok and age > cfg.link_timeout_s:
                self._link_ok = False
                self.counters["link_losses"] += 1
                self._loss_snapshot = self._snapshot()
                self._event("link_lost", telemetry_age_s=round(age, 3), **self._loss_snapshot)
                if self._sender is not None:
                    # stop offboard; the vehicle's own failsafe takes over
                    await self._leave_offboard()
            elif not self._link_ok and age <= cfg.link_timeout_s:
                self._link_ok = True
                # give the other subscriptions a moment to report the vehicle's present state
                await asyncio.sleep(cfg.regain_settle_s)
                now = self._snapshot()
                before = self._loss_snapshot or {}
                moved = None
                if before.get("position") and now.get("position"):
                    moved = round(math.dist(before["position"], now["position"]), 3)
                self._event("link_restored", during_outage_moved_m=moved, was=before, **now)
                if cfg.land_on_link_regain and self._in_air and self._mode != "LAND":
                    try:
                        await self._action.land()
                        self._event("land_after_link_loss", result="accepted")
                    except ActionError as exc:
                        self._event("land_after_link_loss", result=exc.result.name)

    def _snapshot(self) -> dict[str, Any]:
        p = self._position_ned
        return {
            "mode": self._mode, "armed": self._armed, "in_air": self._in_air, "landed_state": self._landed_state,
            "position": None if p is None else tuple(round(c, 3) for c in frames.ned_to_world(p)),
        }

    # -- telemetry ---------------------------------------------------------
    def _spawn(self, coro: Coroutine[Any, Any, Any], name: str) -> None:
        self._tasks.append(asyncio.create_task(coro, name=f"mavlink-{name}"))

    async def _follow(self, stream: Any, handler: Callable[[Any], None]) -> None:
        try:
            async for item in stream:
                self._last_heard = self.clock.now()
                self.counters["telemetry"] += 1
                try:
                    handler(item)
                except Exception as exc:  # bad data must not end the subscription
                    self.pose_source._malformed()
                    log.warning("mavlink telemetry %s: %r", type(item).__name__, exc)
        finally:
            await stream.aclose()

    def _on_position_velocity(self, pv: Any) -> None:
        p = (pv.position.north_m, pv.position.east_m, pv.position.down_m)
        v = (pv.velocity.north_m_s, pv.velocity.east_m_s, pv.velocity.down_m_s)
        if not all(math.isfinite(c) for c in p + v):
            self.pose_source._malformed()
            return
        self._position_ned = p
        if math.isnan(self._yaw_ned):
            return  # no heading yet: a pose without yaw is no pose
        self._position_seen.set()
        self.pose_source._push(PoseSample(
            t_arrival=self.clock.now(),
            position=frames.ned_to_world(p),
            yaw=frames.ned_yaw_to_world(self._yaw_ned),
            velocity=frames.ned_to_world(v),
        ))

    def _on_quaternion(self, q: Any) -> None:
        if all(math.isfinite(c) for c in (q.w, q.x, q.y, q.z)):
            self._yaw_ned = frames.yaw_from_quaternion_ned(q.w, q.x, q.y, q.z)

    def _on_armed(self, armed: bool) -> None:
        if armed != self._armed:
            self._event("vehicle_armed" if armed else "vehicle_disarmed")
        self._armed = bool(armed)

    def _on_in_air(self, in_air: bool) -> None:
        self._in_air = bool(in_air)

    def _on_landed_state(self, state: Any) -> None:
        self._landed_state = state.name

    def _on_flight_mode(self, mode: Any) -> None:
        if mode.name != self._mode:
            self._event("vehicle_mode", mode=mode.name, was=self._mode)
        self._mode = mode.name

    def _on_battery(self, battery: Any) -> None:
        pct = battery.remaining_percent
        if math.isfinite(pct):
            self._battery_pct = pct

    # -- helpers -----------------------------------------------------------
    def _event(self, kind: str, **data: Any) -> None:
        ev = VehicleEvent(self.clock.now(), kind, data)
        self.events.append(ev)
        log.info("mavlink %s %s", kind, data)
        if self._on_event is not None:
            try:
                self._on_event(ev)
            except Exception:
                log.exception("event callback failed")

    def _require_link(self, what: str) -> None:
        if self._system is None:
            raise VehicleError(f"mavlink: cannot {what}: not connected (use 'async with')")
        if not self._link_ok:
            raise VehicleError(f"mavlink: cannot {what}: link lost (no telemetry for > {self.config.link_timeout_s:g} s)")

    async def _wait_for(self, condition: Callable[[], bool], timeout_s: float, what: str) -> None:
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while not condition():
            if loop.time() > deadline:
                raise VehicleError(f"mavlink: timed out after {timeout_s:g} s waiting to {what} "
                                   f"(mode={self._mode or '?'}, landed={self._landed_state}, armed={self._armed})")
            await asyncio.sleep(0.05)

    async def _wait_for_landed_and_disarmed(self) -> None:
        from mavsdk.asyncio.plugins.action import ActionError

        await self._wait_for(lambda: self._landed_state == "ON_GROUND" and not self._in_air,
                             self.config.land_timeout_s, "touch down")
        try:  # PX4 disarms by itself (COM_DISARM_LAND); disarm ourselves if it has not after a while
            await self._wait_for(lambda: not self._armed, 5.0, "auto-disarm")
        except VehicleError:
            try:
                await self._action.disarm()
            except ActionError as exc:
                raise VehicleError(f"mavlink: disarm after landing refused: {exc.result.name}") from None
            await self._wait_for(lambda: not self._armed, 3.0, "disarm")
        self._event("landed")


def _route_mavsdk_log(level: Any, message: str, floor: Any) -> bool:
    """MAVSDK's C++ log goes to our logger; below ``floor`` it is dropped. True = MAVSDK prints nothing."""
    if level >= floor:
        log.log({0: logging.DEBUG, 1: logging.INFO, 2: logging.WARNING, 3: logging.ERROR}.get(int(level), logging.INFO),
                "mavsdk: %s", message)
    return True
