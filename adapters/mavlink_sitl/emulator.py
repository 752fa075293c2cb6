"""A PX4-like multirotor on MAVLink 2 (pymavlink, common dialect) over UDP.

Enough of PX4 for MAVSDK's connect, arm, takeoff, offboard and land paths, and
for the offboard rules a GCS has to live with (DESIGN.md section 7):

* HEARTBEAT from sysid 1 / compid 1, QUADROTOR, autopilot PX4, base_mode
  CUSTOM_MODE_ENABLED (+SAFETY_ARMED), custom_mode = main<<16 | sub<<24; an
  extra heartbeat goes out at once on every mode or arming change so MAVSDK
  sees OFFBOARD well within its 3 s watchdog.
* Answers REQUEST_MESSAGE (AUTOPILOT_VERSION, HOME_POSITION and any streamed
  message), REQUEST_AUTOPILOT_CAPABILITIES, SET/GET_MESSAGE_INTERVAL, PING,
  TIMESYNC and the parameter protocol for a small PX4 parameter table
  (MIS_TAKEOFF_ALT, COM_OF_LOSS_T, COM_DISARM_LAND, ...); every other command
  is ACKed UNSUPPORTED.
* ARM_DISARM (400; disarm in the air only with the 21196 force code, which
  drops the vehicle), DO_SET_MODE (176), NAV_TAKEOFF (22; NaN altitude ->
  MIS_TAKEOFF_ALT, else param7 is AMSL like PX4), NAV_LAND (21).
* SET_POSITION_TARGET_LOCAL_NED velocity + yaw-rate setpoints in BODY_NED (8),
  BODY_FRD (12) or LOCAL_NED (1). Setpoints that use position or acceleration
  fields keep the offboard stream alive but command a hover (logged).
* Offboard rules: switching to OFFBOARD is TEMPORARILY_REJECTED unless a
  setpoint arrived within COM_OF_LOSS_T (1.0 s). Once in OFFBOARD, if the
  setpoints stop for COM_OF_LOSS_T the vehicle fails over to
  ``offboard_loss_action``. PX4's default without RC is RTL; this emulator is
  for indoor flight and defaults to LAND (AUTO_LAND), with HOLD (AUTO_LOITER)
  as the other choice.
* Hold (AUTO_LOITER, also entered after takeoff and by ``Offboard.stop()``)
  holds the position and heading where it was entered with a P loop on the
  estimate (PI, like PX4's position loop plus its velocity integral); steady
  wind does not push it away.
* After touchdown it disarms by itself after COM_DISARM_LAND (2 s); armed on
  the ground without a takeoff it disarms after COM_DISARM_PRFLT (10 s).

Physics is the shared ``gcs.sim.World`` with the ``px4`` plant preset and a
named disturbance scenario; telemetry is the world's delayed, noisy
observation (the estimator's view), converted to NED in ``frames``. Roll and
pitch are reported as zero (the reduced plant has no attitude dynamics).

Fault knobs (seeded): per-datagram loss in each direction, an added one-way
delay, and link-down windows on emulator time. Everything the vehicle did is
in ``events`` (mode changes, command results, failsafes, link state).
"""

from __future__ import annotations

import asyncio
import math
import random
import struct
from collections import deque
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator
from pymavlink.dialects.v20 import common as mavlink

from gcs.adapters.mavlink_sitl import frames
from gcs.adapters.mavlink_sitl.px4_modes import Px4Mode
from gcs.runtime.tasks import cancel_and_wait
from gcs.runtime.udp import DatagramEndpoint, counting_errors
from gcs.sim import FlightState, World, load_plant_preset
from gcs.types import BodyVelocityCommand

SYSTEM_ID = 1
COMPONENT_ID = 1
FORCE_DISARM_MAGIC = 21196

# SET_POSITION_TARGET type_mask bits ("ignore this field")
_IGNORE_POS = 0x0007
_IGNORE_VEL = 0x0038
_IGNORE_ACC = 0x01C0
_IGNORE_YAW = 0x0400
_IGNORE_YAW_RATE = 0x0800

_LANDED_STATE = {
    FlightState.LANDED: mavlink.MAV_LANDED_STATE_ON_GROUND,
    FlightState.TAKING_OFF: mavlink.MAV_LANDED_STATE_TAKEOFF,
    FlightState.FLYING: mavlink.MAV_LANDED_STATE_IN_AIR,
    FlightState.LANDING: mavlink.MAV_LANDED_STATE_LANDING,
}

# Streams and their default rates (Hz), close to what PX4 SIH sends on a
# companion link but trimmed to keep CPU low (ATTITUDE 50 instead of 90).
DEFAULT_STREAM_HZ: dict[str, float] = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 5.0,
    "EXTENDED_SYS_STATE": 1.0,
    "LOCAL_POSITION_NED": 30.0,
    "ATTITUDE": 50.0,
    "ATTITUDE_QUATERNION": 30.0,
    "ODOMETRY": 30.0,
    "GLOBAL_POSITION_INT": 30.0,
    "ALTITUDE": 10.0,
}


def _int_param(v: float, default: int = 0) -> int:
    """COMMAND_LONG params are floats and MAVSDK leaves unused ones NaN."""
    return int(v) if v == v and abs(v) < 2**31 else default


class FailsafeAction(str, Enum):
    """What the emulated vehicle does when the offboard setpoint stream stops."""

    LAND = "land"  # AUTO_LAND where it is (indoor default)
    HOLD = "hold"  # AUTO_LOITER at the current position


class Px4EmulatorConfig(BaseModel):
    """Everything the emulated PX4 vehicle needs; times in seconds of emulator time."""

    model_config = ConfigDict(extra="forbid")

    bind_host: str = "127.0.0.1"
    bind_port: int = Field(0, ge=0, le=65535, description="0 = ephemeral")
    gcs_host: str = "127.0.0.1"
    gcs_port: int = Field(14540, ge=1, le=65535, description="where telemetry goes until the GCS is heard")
    plant_preset: str = "px4"
    scenario: str = "none"
    seed: int = 0
    takeoff_alt_m: float = Field(2.5, gt=0.0, description="MIS_TAKEOFF_ALT")
    offboard_loss_timeout_s: float = Field(1.0, gt=0.0, description="COM_OF_LOSS_T")
    offboard_loss_action: FailsafeAction = FailsafeAction.LAND
    hold_kp_xy: float = Field(0.95, ge=0.0, description="MPC_XY_P: Hold's position gain, 1/s")
    hold_kp_z: float = Field(1.0, ge=0.0, description="MPC_Z_P, 1/s")
    hold_ki_xy: float = Field(0.4, ge=0.0, description="Hold's integral gain, 1/s^2 (stands in for PX4's velocity-loop integral against steady wind)")
    hold_kp_yaw: float = Field(1.0, ge=0.0, description="Hold's heading gain, 1/s")
    hold_max_mps: float = Field(1.0, gt=0.0, description="Hold's correction speed limit")
    disarm_after_land_s: float = Field(2.0, ge=0.0, description="COM_DISARM_LAND")
    disarm_preflight_s: float = Field(10.0, ge=0.0, description="COM_DISARM_PRFLT; 0 disables")
    gcs_timeout_s: float = Field(3.0, gt=0.0, description="GCS heartbeat age at which a link-loss event is logged")
    home_lat_deg: float = 47.397742
    home_lon_deg: float = 8.545594
    home_alt_m: float = 488.0
    battery_pct: float = Field(90.0, ge=0.0, le=100.0)
    tick_hz: float = Field(50.0, gt=0.0, le=200.0, description="physics + stream scheduler rate")
    stream_hz: dict[str, float] = Field(default_factory=lambda: dict(DEFAULT_STREAM_HZ))
    # faults
    loss_up: float = Field(0.0, ge=0.0, le=1.0, description="drop probability, GCS -> vehicle")
    loss_down: float = Field(0.0, ge=0.0, le=1.0, description="drop probability, vehicle -> GCS")
    delay_s: float = Field(0.0, ge=0.0, le=5.0, description="extra one-way delay, both directions")
    link_down: list[tuple[float, float]] = Field(
        default_factory=list, description="[start, end) windows of emulator time with no traffic either way"
    )

    @field_validator("stream_hz")
    @classmethod
    def _known_streams(cls, v: dict[str, float]) -> dict[str, float]:
        unknown = sorted(set(v) - set(DEFAULT_STREAM_HZ))
        if unknown:
            raise ValueError(f"unknown stream(s) {unknown}; known: {sorted(DEFAULT_STREAM_HZ)}")
        return {**DEFAULT_STREAM_HZ, **v}

    @field_validator("link_down")
    @classmethod
    def _ordered_windows(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        for start, end in v:
            if not end > start:
                raise ValueError(f"link_down window ({start}, {end}) must have end > start")
        return v


@dataclass(frozen=True, slots=True)
class EmulatorEvent:
    t: float  # emulator time, s
    kind: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class _Stream:
    msg_id: int
    period_s: float  # <= 0: off
    next_t: float = 0.0


class Px4Emulator:
    """``async with Px4Emulator(cfg) as emu:`` binds, starts telemetry and physics; exit stops both.

    ``emu.port`` is the bound UDP port. ``emu.world`` is the simulated world
    (tests read the truth from it), ``emu.now()`` the emulator time.
    """

    def __init__(self, config: Px4EmulatorConfig | None = None, world: World | None = None) -> None:
        # a private copy: PARAM_SET changes it, the caller's object stays as given
        self.config = (config or Px4EmulatorConfig()).model_copy(deep=True)
        cfg = self.config
        self.world = world or World(load_plant_preset(cfg.plant_preset), cfg.scenario, seed=cfg.seed)
        self.events: list[EmulatorEvent] = []
        self.counters: dict[str, int] = {
            "rx_datagrams": 0, "rx_messages": 0, "rx_bad": 0, "rx_dropped": 0,
            "tx_messages": 0, "tx_dropped": 0, "socket_errors": 0,
            "setpoints": 0, "setpoints_ignored": 0, "commands": 0,
        }
        # recent accepted setpoints (emulator time, command in our body FLU), for tests and logs
        self.setpoint_history: deque[tuple[float, BodyVelocityCommand]] = deque(maxlen=20_000)
        self.armed = False
        self.mode = Px4Mode.AUTO_LOITER
        self._params: dict[str, tuple[float, int]] = {
            "MIS_TAKEOFF_ALT": (cfg.takeoff_alt_m, mavlink.MAV_PARAM_TYPE_REAL32),
            "COM_OF_LOSS_T": (cfg.offboard_loss_timeout_s, mavlink.MAV_PARAM_TYPE_REAL32),
            "COM_DISARM_LAND": (cfg.disarm_after_land_s, mavlink.MAV_PARAM_TYPE_REAL32),
            "COM_DISARM_PRFLT": (cfg.disarm_preflight_s, mavlink.MAV_PARAM_TYPE_REAL32),
            # PX4 COM_OBL_RC_ACT: 4 = Land, 5 = Hold (int param, bytewise on the wire)
            "COM_OBL_RC_ACT": (4 if cfg.offboard_loss_action is FailsafeAction.LAND else 5, mavlink.MAV_PARAM_TYPE_INT32),
        }
        self._gcs_addr: tuple[str, int] = (cfg.gcs_host, cfg.gcs_port)
        self._rng = random.Random(f"px4-emulator-link:{cfg.seed}")
        self._tx = mavlink.MAVLink(None, srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
        self._rx = mavlink.MAVLink(None, srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
        self._rx.robust_parsing = True
        self._transport: asyncio.DatagramTransport | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._task: asyncio.Task[None] | None = None
        self._t0 = 0.0
        self._forced_link_down = False
        self._last_setpoint_t: float | None = None
        self._setpoint_cmd = BodyVelocityCommand.zero()
        self._last_gcs_heartbeat_t: float | None = None
        self._gcs_lost = False
        self._landed_since: float | None = 0.0
        self._armed_on_ground_since: float | None = None
        self._obs = None
        self._hold_at: tuple[tuple[float, float, float], float] | None = None
        self._hold_i = [0.0, 0.0]
        self._streams: dict[str, _Stream] = {}
        for name, hz in self.config.stream_hz.items():
            msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
            self._streams[name] = _Stream(msg_id, 1.0 / hz if hz > 0 else 0.0)
        self._stream_by_id = {s.msg_id: name for name, s in self._streams.items()}

    # -- lifecycle ---------------------------------------------------------
    @property
    def port(self) -> int:
        if self._transport is None:
            raise RuntimeError("Px4Emulator is not running")
        return self._transport.get_extra_info("sockname")[1]

    async def __aenter__(self) -> "Px4Emulator":
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        self._loop = loop
        self._transport, _ = await loop.create_datagram_endpoint(
            lambda: DatagramEndpoint(self._on_datagram, counting_errors(self.counters)), local_addr=(self.config.bind_host, self.config.bind_port)
        )
        self._t0 = loop.time() - self.world.t
        self._log("started", port=self.port, gcs=f"{self._gcs_addr[0]}:{self._gcs_addr[1]}",
                  scenario=self.config.scenario, failsafe=self.config.offboard_loss_action.value)
        self._task = asyncio.create_task(self._run(), name="px4-emulator")

    async def stop(self) -> None:
        await cancel_and_wait([self._task])
        self._task = None
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    def now(self) -> float:
        """Emulator time (s): the world's clock, mapped onto the event loop's."""
        assert self._loop is not None
        return self._loop.time() - self._t0

    # -- fault knobs -------------------------------------------------------
    def set_link_up(self, up: bool) -> None:
        """Cut or restore the link (both directions) from a test or the CLI."""
        if self._forced_link_down == (not up):
            return
        self._forced_link_down = not up
        self._log("link_forced_up" if up else "link_forced_down")

    def link_is_up(self, t: float | None = None) -> bool:
        if self._forced_link_down:
            return False
        t = self.now() if t is None else t
        return not any(a <= t < b for a, b in self.config.link_down)

    def events_of(self, kind: str) -> list[EmulatorEvent]:
        return [e for e in self.events if e.kind == kind]

    # -- main loop ---------------------------------------------------------
    async def _run(self) -> None:
        period = 1.0 / self.config.tick_hz
        next_tick = self.now()
        while True:
            next_tick += period
            delay = next_tick - self.now()
            if delay > 0:
                await asyncio.sleep(delay)
            else:
                next_tick = self.now()  # fell behind (loaded machine): don't try to catch up
            try:
                self._tick(self.now())
            except Exception as exc:  # never let one bad tick kill the vehicle
                self._log("tick_error", error=repr(exc))

    def _tick(self, t: float) -> None:
        world = self.world
        # the flight state machine before the physics step, like PX4's commander
        self._update_offboard(t)
        if world.state is FlightState.FLYING and self.mode is Px4Mode.OFFBOARD:
            world.set_command(self._setpoint_cmd)
        elif world.state is FlightState.FLYING and self.mode is Px4Mode.AUTO_LOITER:
            world.set_command(self._hold_command(t - world.t))
        else:
            world.set_command(BodyVelocityCommand.zero())
        before = world.state
        world.advance_to(t)
        after = world.state
        if before is not after:
            self._on_flight_state(before, after, t)
        self._auto_disarm(t)
        self._watch_gcs(t)
        self._obs = world.observe()
        for name, stream in self._streams.items():
            if stream.period_s > 0 and t >= stream.next_t:
                # keep the average rate even when ticks and periods do not divide
                stream.next_t = max(stream.next_t + stream.period_s, t - stream.period_s)
                self._send_stream(name)

    def _hold_command(self, dt: float) -> BodyVelocityCommand:
        """PX4 Hold: a PI loop on the estimate back to where Hold was entered (steady wind does not push it away)."""
        obs = self._obs or self.world.observe()
        if self._hold_at is None:
            self._hold_at = (obs.position, obs.yaw)
            self._hold_i = [0.0, 0.0]
        (hx, hy, hz), hyaw = self._hold_at
        cfg = self.config
        ex, ey = hx - obs.position[0], hy - obs.position[1]
        ix, iy = self._hold_i
        lim = cfg.hold_max_mps
        ix = max(-lim, min(lim, ix + cfg.hold_ki_xy * ex * dt))
        iy = max(-lim, min(lim, iy + cfg.hold_ki_xy * ey * dt))
        self._hold_i = [ix, iy]
        vx, vy = cfg.hold_kp_xy * ex + ix, cfg.hold_kp_xy * ey + iy
        n = math.hypot(vx, vy)
        if n > cfg.hold_max_mps:
            vx, vy = vx * cfg.hold_max_mps / n, vy * cfg.hold_max_mps / n
        vz = max(-cfg.hold_max_mps, min(cfg.hold_max_mps, cfg.hold_kp_z * (hz - obs.position[2])))
        c, s = math.cos(obs.yaw), math.sin(obs.yaw)
        yaw_err = frames.wrap_pi(hyaw - obs.yaw)
        return BodyVelocityCommand(c * vx + s * vy, -s * vx + c * vy, vz, cfg.hold_kp_yaw * yaw_err)

    def _update_offboard(self, t: float) -> None:
        if self.mode is not Px4Mode.OFFBOARD or not self.armed:  # PX4 fails over only when armed
            return
        age = math.inf if self._last_setpoint_t is None else t - self._last_setpoint_t
        if age > self.config.offboard_loss_timeout_s:
            action = self.config.offboard_loss_action
            self._log("failsafe_offboard_loss", action=action.value, setpoint_age_s=round(age, 3))
            if action is FailsafeAction.LAND and self.world.airborne:
                self.world.land()
                self._set_mode(Px4Mode.AUTO_LAND, reason="failsafe")
            else:
                self._set_mode(Px4Mode.AUTO_LOITER, reason="failsafe")

    def _on_flight_state(self, before: FlightState, after: FlightState, t: float) -> None:
        self._log("flight_state", state=after.value, was=before.value)
        if after is FlightState.FLYING and self.mode is Px4Mode.AUTO_TAKEOFF:
            self._set_mode(Px4Mode.AUTO_LOITER, reason="takeoff_complete")
        if after is FlightState.LANDED:
            self._landed_since = t
        else:
            self._landed_since = None
            self._armed_on_ground_since = None
        self._send_stream("EXTENDED_SYS_STATE")

    def _auto_disarm(self, t: float) -> None:
        if not self.armed or self.world.state is not FlightState.LANDED:
            return
        cfg = self.config
        if self._armed_on_ground_since is not None:  # armed, never took off
            if cfg.disarm_preflight_s > 0 and t - self._armed_on_ground_since >= cfg.disarm_preflight_s:
                self._set_armed(False, reason="preflight_timeout")
        elif self._landed_since is not None and t - self._landed_since >= cfg.disarm_after_land_s:
            self._set_armed(False, reason="landed")

    def _watch_gcs(self, t: float) -> None:
        last = self._last_gcs_heartbeat_t
        if last is None:
            return
        lost = t - last > self.config.gcs_timeout_s
        if lost and not self._gcs_lost:
            self._gcs_lost = True
            self._log("gcs_link_lost", heartbeat_age_s=round(t - last, 3), mode=self.mode.name,
                      state=self.world.state.value)

    # -- state changes -----------------------------------------------------
    def _set_mode(self, mode: Px4Mode, reason: str) -> None:
        if mode is self.mode:
            return
        self._log("mode", mode=mode.name, was=self.mode.name, reason=reason)
        self.mode = mode
        self._hold_at = None  # Hold holds where it is entered
        self._send_stream("HEARTBEAT")

    def _set_armed(self, armed: bool, reason: str) -> None:
        if armed == self.armed:
            return
        self.armed = armed
        self._armed_on_ground_since = self.now() if armed and self.world.state is FlightState.LANDED else None
        self._log("armed" if armed else "disarmed", reason=reason)
        self._send_stream("HEARTBEAT")

    def _log(self, kind: str, **data: Any) -> None:
        t = self.now() if self._loop is not None else 0.0
        self.events.append(EmulatorEvent(round(t, 4), kind, data))

    # -- receive -----------------------------------------------------------
    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        self.counters["rx_datagrams"] += 1
        if not self.link_is_up() or (self.config.loss_up and self._rng.random() < self.config.loss_up):
            self.counters["rx_dropped"] += 1
            return
        if self.config.delay_s > 0 and self._loop is not None:
            self._loop.call_later(self.config.delay_s, self._parse, data, addr)
        else:
            self._parse(data, addr)

    def _parse(self, data: bytes, addr: tuple[str, int]) -> None:
        try:
            msgs = self._rx.parse_buffer(data) or []
        except Exception as exc:  # pymavlink raises on some garbage even in robust mode
            msgs = []
            self.counters["rx_bad"] += 1
            self._log("rx_bad", source=f"{addr[0]}:{addr[1]}", error=str(exc)[:120])
        if self._rx.buf_len() > 0:
            # a datagram holds whole messages: a leftover partial one is garbage and
            # must not swallow the start of the next datagram
            self.counters["rx_bad"] += 1
            self._rx.buf = bytearray()
            self._rx.buf_index = 0
            self._rx.expected_length = mavlink.HEADER_LEN_V1 + 2
        for msg in msgs:
            if msg.get_type() == "BAD_DATA":
                self.counters["rx_bad"] += 1
                continue
            self.counters["rx_messages"] += 1
            if addr != self._gcs_addr:
                self._log("gcs_address", address=f"{addr[0]}:{addr[1]}")
                self._gcs_addr = addr
            try:
                self._handle(msg)
            except Exception as exc:
                self.counters["rx_bad"] += 1
                self._log("handler_error", message=msg.get_type(), error=repr(exc)[:160])

    def _handle(self, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS:
                t = self.now()
                if self._gcs_lost:
                    self._gcs_lost = False
                    self._log("gcs_link_regained", mode=self.mode.name, state=self.world.state.value)
                self._last_gcs_heartbeat_t = t
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self._on_setpoint(msg)
        elif kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._on_command(msg)
        elif kind == "PING":
            if msg.target_system == 0:  # a ping request; answer to the sender
                self._send(mavlink.MAVLink_ping_message(msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()))
        elif kind == "TIMESYNC":
            if msg.tc1 == 0:
                self._send(mavlink.MAVLink_timesync_message(int(self.now() * 1e9), msg.ts1))
        elif kind == "PARAM_REQUEST_READ":
            self._on_param_read(msg)
        elif kind == "PARAM_REQUEST_LIST":
            for i, name in enumerate(self._params):
                self._send_param(name, i)
        elif kind == "PARAM_SET":
            self._on_param_set(msg)

    def _on_setpoint(self, msg: Any) -> None:
        if msg.target_system not in (0, SYSTEM_ID):
            return
        t = self.now()
        mask, frame = msg.type_mask, msg.coordinate_frame
        uses_vel = (mask & _IGNORE_VEL) != _IGNORE_VEL
        uses_other = (mask & _IGNORE_POS) != _IGNORE_POS or (mask & _IGNORE_ACC) != _IGNORE_ACC
        yaw_rate = 0.0 if mask & _IGNORE_YAW_RATE else msg.yaw_rate
        if not uses_vel or uses_other or frame not in (
            mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_FRD, mavlink.MAV_FRAME_LOCAL_NED
        ):
            cmd = BodyVelocityCommand.zero()
            self.counters["setpoints_ignored"] += 1
            if self.counters["setpoints_ignored"] == 1:
                self._log("setpoint_unsupported", frame=frame, type_mask=hex(mask), note="hovering")
        elif frame == mavlink.MAV_FRAME_LOCAL_NED:
            yaw_ned = frames.world_yaw_to_ned(self.world.truth().yaw)
            fwd, left, up = frames.ned_velocity_to_body_flu((msg.vx, msg.vy, msg.vz), yaw_ned)
            cmd = BodyVelocityCommand(fwd, left, up, -yaw_rate)
        else:
            cmd = frames.body_frd_to_flu(msg.vx, msg.vy, msg.vz, yaw_rate)
        if not cmd.is_finite():
            self.counters["setpoints_ignored"] += 1
            self._log("setpoint_not_finite")
            return
        if self._last_setpoint_t is None or t - self._last_setpoint_t > self.config.offboard_loss_timeout_s:
            self._log("setpoint_stream_started", frame=frame, type_mask=hex(mask))
        self.counters["setpoints"] += 1
        self._last_setpoint_t = t
        self._setpoint_cmd = cmd
        self.setpoint_history.append((t, cmd))

    # -- commands ----------------------------------------------------------
    def _on_command(self, msg: Any) -> None:
        if msg.target_system not in (0, SYSTEM_ID) or msg.target_component not in (0, COMPONENT_ID):
            return
        self.counters["commands"] += 1
        cmd = msg.command
        params = (msg.param1, msg.param2, msg.param3, msg.param4,
                  float(msg.x) if msg.get_type() == "COMMAND_INT" else msg.param5,
                  float(msg.y) if msg.get_type() == "COMMAND_INT" else msg.param6,
                  msg.z if msg.get_type() == "COMMAND_INT" else msg.param7)
        handler = {
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._cmd_request_capabilities,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_set_message_interval,
            mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: self._cmd_get_message_interval,
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm_disarm,
            mavlink.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            mavlink.MAV_CMD_NAV_TAKEOFF: self._cmd_takeoff,
            mavlink.MAV_CMD_NAV_LAND: self._cmd_land,
        }.get(cmd)
        if handler is None:
            result, after = mavlink.MAV_RESULT_UNSUPPORTED, None
        else:
            result, after = handler(params)
        name = mavlink.enums["MAV_CMD"][cmd].name if cmd in mavlink.enums["MAV_CMD"] else str(cmd)
        result_name = mavlink.enums["MAV_RESULT"][result].name
        if cmd not in (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                       mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, mavlink.MAV_CMD_GET_MESSAGE_INTERVAL):
            self._log("command", command=name, result=result_name,
                      params=[None if p != p else round(p, 4) for p in params[:3] + params[6:]])
        self._send(mavlink.MAVLink_command_ack_message(cmd, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        if after is not None:
            after()  # replies PX4 sends after the ACK (the requested message)

    def _cmd_request_message(self, p: tuple[float, ...]) -> tuple[int, Any]:
        msg_id = _int_param(p[0], -1)
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return mavlink.MAV_RESULT_ACCEPTED, self._send_autopilot_version
        if msg_id == mavlink.MAVLINK_MSG_ID_HOME_POSITION:
            return mavlink.MAV_RESULT_ACCEPTED, self._send_home
        name = self._stream_by_id.get(msg_id)
        if name is not None:
            return mavlink.MAV_RESULT_ACCEPTED, lambda: self._send_stream(name)
        return mavlink.MAV_RESULT_UNSUPPORTED, None

    def _cmd_request_capabilities(self, p: tuple[float, ...]) -> tuple[int, Any]:
        return mavlink.MAV_RESULT_ACCEPTED, self._send_autopilot_version

    def _cmd_set_message_interval(self, p: tuple[float, ...]) -> tuple[int, Any]:
        name = self._stream_by_id.get(_int_param(p[0], -1))
        if name is None:
            return mavlink.MAV_RESULT_UNSUPPORTED, None
        interval_us = p[1]
        stream = self._streams[name]
        if interval_us == 0:
            hz = DEFAULT_STREAM_HZ[name]
            stream.period_s = 1.0 / hz
        elif interval_us < 0:
            stream.period_s = 0.0
        else:  # the scheduler cannot go faster than its tick
            stream.period_s = max(interval_us * 1e-6, 1.0 / self.config.tick_hz)
        self._log("message_interval", message=name, interval_s=round(stream.period_s, 4))
        return mavlink.MAV_RESULT_ACCEPTED, None

    def _cmd_get_message_interval(self, p: tuple[float, ...]) -> tuple[int, Any]:
        msg_id = _int_param(p[0], -1)
        name = self._stream_by_id.get(msg_id)
        interval_us = -1 if name is None or self._streams[name].period_s <= 0 else int(self._streams[name].period_s * 1e6)
        return mavlink.MAV_RESULT_ACCEPTED, lambda: self._send(mavlink.MAVLink_message_interval_message(msg_id, interval_us))

    def _cmd_arm_disarm(self, p: tuple[float, ...]) -> tuple[int, Any]:
        arm = p[0] >= 0.5
        force = _int_param(p[1]) == FORCE_DISARM_MAGIC
        if arm:
            if self.armed:
                return mavlink.MAV_RESULT_ACCEPTED, None
            if self.world.state is not FlightState.LANDED:
                return mavlink.MAV_RESULT_DENIED, None
            self._set_armed(True, reason="command")
            return mavlink.MAV_RESULT_ACCEPTED, None
        if not self.armed:
            return mavlink.MAV_RESULT_ACCEPTED, None
        if self.world.airborne:
            if not force:  # PX4 refuses to disarm in the air unless forced (kill)
                return mavlink.MAV_RESULT_DENIED, None
            self.world.emergency()
            self._log("motors_killed", state="dropped")
        self._set_armed(False, reason="forced" if force else "command")
        return mavlink.MAV_RESULT_ACCEPTED, None

    def _cmd_set_mode(self, p: tuple[float, ...]) -> tuple[int, Any]:
        if not _int_param(p[0]) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mavlink.MAV_RESULT_UNSUPPORTED, None
        mode = Px4Mode.from_main_sub(_int_param(p[1]), _int_param(p[2]))
        if mode is None:
            return mavlink.MAV_RESULT_DENIED, None
        if mode is self.mode:
            return mavlink.MAV_RESULT_ACCEPTED, None
        if mode is Px4Mode.OFFBOARD:
            t = self.now()
            if self._last_setpoint_t is None or t - self._last_setpoint_t > self.config.offboard_loss_timeout_s:
                self._log("offboard_rejected", reason="no recent setpoint")
                return mavlink.MAV_RESULT_TEMPORARILY_REJECTED, None
        elif mode is Px4Mode.AUTO_LAND:
            if self.world.airborne:
                self.world.land()
        elif mode is Px4Mode.AUTO_TAKEOFF:
            return self._cmd_takeoff((math.nan,) * 7)
        elif mode is not Px4Mode.AUTO_LOITER:
            # manual modes need RC, mission/RTL are not emulated: say so instead of pretending
            return mavlink.MAV_RESULT_UNSUPPORTED, None
        self._set_mode(mode, reason="command")
        return mavlink.MAV_RESULT_ACCEPTED, None

    def _cmd_takeoff(self, p: tuple[float, ...]) -> tuple[int, Any]:
        if not self.armed or self.world.state is not FlightState.LANDED:
            return mavlink.MAV_RESULT_DENIED, None
        alt_amsl = p[6]
        height = self._params["MIS_TAKEOFF_ALT"][0] if alt_amsl != alt_amsl else alt_amsl - self.config.home_alt_m
        if not height > 0.0:
            return mavlink.MAV_RESULT_DENIED, None
        self.world.takeoff(height)
        self._armed_on_ground_since = None
        self._set_mode(Px4Mode.AUTO_TAKEOFF, reason="command")
        self._log("takeoff", height_m=round(height, 3))
        return mavlink.MAV_RESULT_ACCEPTED, None

    def _cmd_land(self, p: tuple[float, ...]) -> tuple[int, Any]:
        if not self.world.airborne:
            return mavlink.MAV_RESULT_DENIED, None
        self.world.land()
        self._set_mode(Px4Mode.AUTO_LAND, reason="command")
        return mavlink.MAV_RESULT_ACCEPTED, None

    # -- parameters --------------------------------------------------------
    def _on_param_read(self, msg: Any) -> None:
        names = list(self._params)
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else msg.param_id
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self._send_param(names[msg.param_index], msg.param_index)
        elif name in self._params:
            self._send_param(name, names.index(name))

    def _on_param_set(self, msg: Any) -> None:
        name = msg.param_id.rstrip("\x00")
        if name not in self._params:
            self._log("param_unknown", name=name)
            return
        _, ptype = self._params[name]
        value = msg.param_value
        if ptype == mavlink.MAV_PARAM_TYPE_INT32:
            value = float(struct.unpack("<i", struct.pack("<f", value))[0])
        if name == "MIS_TAKEOFF_ALT" and not value > 0:
            self._log("param_rejected", name=name, value=value)
        else:
            self._params[name] = (value, ptype)
            self._apply_param(name, value)
            self._log("param_set", name=name, value=round(value, 4))
        self._send_param(name, list(self._params).index(name))

    def _apply_param(self, name: str, value: float) -> None:
        cfg = self.config
        if name == "COM_OF_LOSS_T":
            cfg.offboard_loss_timeout_s = max(0.01, value)
        elif name == "COM_DISARM_LAND":
            cfg.disarm_after_land_s = max(0.0, value)
        elif name == "COM_DISARM_PRFLT":
            cfg.disarm_preflight_s = max(0.0, value)
        elif name == "COM_OBL_RC_ACT":
            cfg.offboard_loss_action = FailsafeAction.HOLD if int(value) == 5 else FailsafeAction.LAND

    def _send_param(self, name: str, index: int) -> None:
        value, ptype = self._params[name]
        wire = value
        if ptype == mavlink.MAV_PARAM_TYPE_INT32:  # PX4 encodes ints bytewise
            wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]
        self._send(mavlink.MAVLink_param_value_message(name.encode(), wire, ptype, len(self._params), index))

    # -- transmit ----------------------------------------------------------
    def _send(self, msg: Any) -> None:
        if self._transport is None:
            return
        buf = msg.pack(self._tx)
        self.counters["tx_messages"] += 1
        if not self.link_is_up() or (self.config.loss_down and self._rng.random() < self.config.loss_down):
            self.counters["tx_dropped"] += 1
            return
        addr = self._gcs_addr
        if self.config.delay_s > 0 and self._loop is not None:
            self._loop.call_later(self.config.delay_s, self._sendto, buf, addr)
        else:
            self._transport.sendto(buf, addr)

    def _sendto(self, buf: bytes, addr: tuple[str, int]) -> None:
        if self._transport is not None:
            self._transport.sendto(buf, addr)

    def _time_boot_ms(self) -> int:
        return int(self.now() * 1000.0) & 0xFFFFFFFF

    def _send_stream(self, name: str) -> None:
        obs = self._obs or self.world.observe()
        m = mavlink
        cfg = self.config
        if name == "HEARTBEAT":
            base = m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (m.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
            status = m.MAV_STATE_ACTIVE if self.armed else m.MAV_STATE_STANDBY
            self._send(m.MAVLink_heartbeat_message(m.MAV_TYPE_QUADROTOR, m.MAV_AUTOPILOT_PX4, base,
                                                   self.mode.custom_mode, status, 3))
            return
        if name == "SYS_STATUS":
            sensors = (m.MAV_SYS_STATUS_SENSOR_3D_GYRO | m.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                       | m.MAV_SYS_STATUS_SENSOR_3D_MAG | m.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                       | m.MAV_SYS_STATUS_SENSOR_GPS | m.MAV_SYS_STATUS_PREARM_CHECK)
            self._send(m.MAVLink_sys_status_message(sensors, sensors, sensors, 150, 16000, 1000,
                                                    int(cfg.battery_pct), 0, 0, 0, 0, 0, 0))
            return
        if name == "EXTENDED_SYS_STATE":
            self._send(m.MAVLink_extended_sys_state_message(m.MAV_VTOL_STATE_UNDEFINED, _LANDED_STATE[self.world.state]))
            return
        pos_ned = frames.world_to_ned(obs.position)
        vel_ned = frames.world_to_ned(obs.velocity)
        yaw_ned = frames.world_yaw_to_ned(obs.yaw)
        yawspeed = -obs.yaw_rate
        if name == "LOCAL_POSITION_NED":
            self._send(m.MAVLink_local_position_ned_message(self._time_boot_ms(), *pos_ned, *vel_ned))
        elif name == "ATTITUDE":
            self._send(m.MAVLink_attitude_message(self._time_boot_ms(), 0.0, 0.0, yaw_ned, 0.0, 0.0, yawspeed))
        elif name == "ATTITUDE_QUATERNION":
            q = frames.quaternion_ned_from_euler(0.0, 0.0, yaw_ned)
            self._send(m.MAVLink_attitude_quaternion_message(self._time_boot_ms(), *q, 0.0, 0.0, yawspeed, [0.0] * 4))
        elif name == "ODOMETRY":
            q = frames.quaternion_ned_from_euler(0.0, 0.0, yaw_ned)
            # PX4: pose in LOCAL_NED, velocity in BODY_FRD (child frame)
            c, s = math.cos(yaw_ned), math.sin(yaw_ned)
            v_frd = (c * vel_ned[0] + s * vel_ned[1], -s * vel_ned[0] + c * vel_ned[1], vel_ned[2])
            nan21 = [math.nan] + [0.0] * 20
            self._send(m.MAVLink_odometry_message(int(self.now() * 1e6), m.MAV_FRAME_LOCAL_NED, m.MAV_FRAME_BODY_FRD,
                                                  *pos_ned, list(q), *v_frd, 0.0, 0.0, yawspeed, nan21, nan21,
                                                  0, m.MAV_ESTIMATOR_TYPE_VIO, 100))
        elif name == "GLOBAL_POSITION_INT":
            lat, lon, alt = frames.ned_to_geodetic(pos_ned, cfg.home_lat_deg, cfg.home_lon_deg, cfg.home_alt_m)
            hdg = int(round(math.degrees(yaw_ned) % 360.0 * 100)) % 36000
            self._send(m.MAVLink_global_position_int_message(
                self._time_boot_ms(), int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)),
                int(round(-pos_ned[2] * 1000)), *(max(-32768, min(32767, int(round(v * 100)))) for v in vel_ned), hdg))
        elif name == "ALTITUDE":
            amsl = cfg.home_alt_m - pos_ned[2]
            self._send(m.MAVLink_altitude_message(int(self.now() * 1e6), amsl, amsl, -pos_ned[2], -pos_ned[2],
                                                  math.nan, -pos_ned[2]))

    def _send_autopilot_version(self) -> None:
        m = mavlink
        caps = (m.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | m.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | m.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | m.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | m.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET)
        # flight_sw_version 1.15.0 release (0xFF type byte), like PX4 reports it
        version = (1 << 24) | (15 << 16) | (0 << 8) | 0xFF
        self._send(m.MAVLink_autopilot_version_message(caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                       0x26AC, 0x0011, 0x4743530000000001 & 0xFFFFFFFFFFFFFFFF, [0] * 18))

    def _send_home(self) -> None:
        cfg = self.config
        q = [1.0, 0.0, 0.0, 0.0]
        self._send(mavlink.MAVLink_home_position_message(
            int(round(cfg.home_lat_deg * 1e7)), int(round(cfg.home_lon_deg * 1e7)), int(round(cfg.home_alt_m * 1000)),
            0.0, 0.0, 0.0, q, 0.0, 0.0, 0.0, int(self.now() * 1e6)))
