"""A Tello SDK 2.0 drone on a UDP socket, with physics from ``gcs.sim.World``.

What it reproduces (DESIGN.md §7): SDK-mode gating (nothing but ``command``
is answered before ``command``), the real reply strings, bare values for read
commands, no reply to ``rc``, manoeuvres that reply ``ok`` only when done,
state datagrams at ~10 Hz in the real format once in SDK mode, the 15 s
auto-land, battery drain, and fault knobs (seeded) for loss, delay,
duplicated and garbage replies.

Where state goes: the real drone sends state to port 8890 of the IP that sent
``command``. The emulator does the same, with the port taken from
``state_port`` (default 8890), which a test or ``gcs dry-run`` may set at any
time to the port the client actually bound.

World time: the emulator owns the wall-clock → world-time mapping
(``world.t = loop.time() - t0``) and advances the world at ``physics_rate_hz``.
A Vicon emulator on the same ``World`` only reads ``world.truth()``.

Behaviours the SDK guide does not pin down, chosen here and documented:
rc is ignored on the ground and during a manoeuvre (but still counts as
activity for the auto-land timer); the last rc value is held for
``rc_hold_s`` and then decays to hover; a manoeuvre that cannot reach its
goal within ``manoeuvre_timeout_s`` replies ``error`` and hovers; a
manoeuvre sent while another runs gets ``error Not joystick``; moves and
turns on the ground get ``error Motor stop``; state ``yaw`` is degrees,
clockwise positive, and ``vgx/vgy/vgz`` are dm/s on body forward/right/down
(the guide fixes neither). The auto-land timer restarts when a manoeuvre
ends. Takeoff spins the motors up for ``takeoff_spinup_s`` before climbing.

The execution log ``executed`` lists every command the drone acted on (not
reads, not rc), ``completed`` the manoeuvres that finished, ``replies`` what
was put on the wire; ``counters`` count faults and traffic.
"""

from __future__ import annotations

import asyncio
import math
import random
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, AsyncIterator

from pydantic import BaseModel, ConfigDict, Field

from gcs.adapters.tello_udp import protocol as P
from gcs.runtime.tasks import cancel_and_wait
from gcs.runtime.udp import DatagramEndpoint, counting_errors
from gcs.sim import FlightState, World, load_plant_preset
from gcs.sim.plant import wrap_angle
from gcs.types import BodyVelocityCommand

if TYPE_CHECKING:
    from gcs.adapters.vicon_stream.emulator import ViconEmulator, ViconEmulatorConfig


class TelloFaults(BaseModel):
    """Fault knobs; each knob draws from its own RNG derived from ``seed`` (reproducible per knob)."""

    model_config = ConfigDict(extra="forbid")

    seed: int = 0
    command_loss: float = Field(0.0, ge=0, le=1, description="probability a received command datagram is dropped unseen")
    reply_loss: float = Field(0.0, ge=0, le=1, description="probability a reply is dropped after the command ran")
    reply_delay_s: float = Field(0.0, ge=0, description="extra delay added to every reply (s)")
    duplicate_reply: float = Field(0.0, ge=0, le=1, description="probability a reply is sent twice")
    garbage_reply: float = Field(0.0, ge=0, le=1, description="probability a reply is replaced by garbage bytes")
    state_loss: float = Field(0.0, ge=0, le=1, description="probability a state datagram is dropped")
    garbage_first_command_reply: bool = Field(False, description="the first reply to `command` is garbage (seen on real drones)")


class TelloEmulatorConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    host: str = "127.0.0.1"
    command_port: int = Field(P.COMMAND_PORT, ge=0, le=65535, description="0 = ephemeral (tests)")
    state_port: int = Field(P.STATE_PORT, ge=1, le=65535, description="port on the client's IP that gets state")
    physics_rate_hz: float = Field(200.0, gt=0)
    state_rate_hz: float = Field(10.0, gt=0)
    takeoff_height_m: float = Field(0.8, gt=0)
    takeoff_spinup_s: float = Field(1.0, ge=0, description="motor spin-up before the climb starts (s)")
    takeoff_settle_s: float = Field(0.5, ge=0, description="hover after the climb before `ok` (s)")
    autoland_after_s: float = Field(15.0, gt=0, description="land after this long without any command while flying (s)")
    rc_hold_s: float = Field(0.5, gt=0, description="an rc value is held this long, then hover (s)")
    true_stick_per_mps: float = Field(100.0, gt=0, description="stick units per m/s of this airframe ('true' calibration)")
    true_yaw_stick_per_radps: float = Field(100.0 / 1.7, gt=0, description="stick units per rad/s of yaw")
    move_speed_mps: float = Field(1.0, gt=0, description="speed of up/down/... moves until `speed x` changes it")
    turn_rate_radps: float = Field(math.radians(90.0), gt=0)
    move_tolerance_m: float = Field(0.05, gt=0)
    turn_tolerance_rad: float = Field(math.radians(2.0), gt=0)
    manoeuvre_timeout_s: float = Field(15.0, gt=0)
    battery_start_pct: float = Field(87.0, ge=0, le=100)
    battery_drain_pct_per_min_flying: float = Field(7.0, ge=0)
    battery_drain_pct_per_min_idle: float = Field(0.5, ge=0)
    faults: TelloFaults = Field(default_factory=TelloFaults)


@dataclass(slots=True)
class _Manoeuvre:
    text: str
    kind: P.CommandKind
    addr: tuple[str, int]
    t_start: float
    target_xyz: tuple[float, float, float] | None = None
    target_yaw: float | None = None
    integral: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    settle_until: float | None = None
    climb_at: float | None = None  # takeoff: when the motors have spun up


@dataclass(frozen=True, slots=True)
class Executed:
    """One command the emulated drone actually acted on (emulator wall time, s since start)."""

    t: float
    command: str


def make_tello_world(scenario: str = "none", seed: int = 0, preset: str = "tello") -> World:
    return World(load_plant_preset(preset), scenario, seed)


class TelloEmulator:
    """``async with TelloEmulator(world, config) as emu:`` serves on ``emu.command_port``."""

    def __init__(self, world: World | None = None, config: TelloEmulatorConfig | None = None) -> None:
        self.config = config or TelloEmulatorConfig()
        self.world = world if world is not None else make_tello_world()
        self.state_port = self.config.state_port
        self.executed: list[Executed] = []  # every command acted on, in order
        self.completed: list[Executed] = []  # manoeuvres that finished (their `ok` was produced)
        self.replies: list[tuple[float, str, str]] = []  # (t, command, reply) as put on the wire (after faults)
        self.counters: dict[str, int] = {
            k: 0 for k in (
                "received", "dropped_commands", "dropped_replies", "duplicated_replies", "garbage_replies",
                "ignored_before_sdk", "undecodable", "unknown", "rc", "rc_ignored", "replies", "state_sent",
                "state_dropped", "autolands", "socket_errors",
            )
        }
        # one RNG per knob, so e.g. the rc stream's packet count cannot shift which commands get lost
        seed = self.config.faults.seed
        self._rng = {k: random.Random(f"tello-emulator:{seed}:{k}") for k in
                     ("command_loss", "rc_loss", "reply_loss", "garbage", "duplicate", "state_loss")}
        self._transport: asyncio.DatagramTransport | None = None
        self._state_transport: asyncio.DatagramTransport | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._t0 = 0.0
        self._sdk_mode = False
        self._client_ip: str | None = None
        self._first_command_reply = True
        self._last_activity = 0.0
        self._rc_cmd = BodyVelocityCommand.zero()
        self._rc_time = -math.inf
        self._manoeuvre: _Manoeuvre | None = None
        self._speed_mps = self.config.move_speed_mps
        self._battery = self.config.battery_start_pct
        self._motor_time_s = 0.0
        self._delay_once: dict[str, float] = {}
        self.last_rc: tuple[int, ...] | None = None  # sticks of the last rc acted on

    # ------------------------------------------------------------ lifecycle
    @property
    def command_port(self) -> int:
        if self._transport is None:
            raise RuntimeError("TelloEmulator is not started")
        return self._transport.get_extra_info("sockname")[1]

    @property
    def address(self) -> tuple[str, int]:
        return (self.config.host, self.command_port)

    @property
    def battery_pct(self) -> float:
        return self._battery

    def now(self) -> float:
        """Emulator time: seconds since start, on the event loop's clock."""
        return asyncio.get_running_loop().time() - self._t0

    async def __aenter__(self) -> "TelloEmulator":
        loop = asyncio.get_running_loop()
        self._t0 = loop.time() - self.world.t
        self._transport, _ = await loop.create_datagram_endpoint(
            lambda: DatagramEndpoint(self._on_datagram, counting_errors(self.counters)), local_addr=(self.config.host, self.config.command_port)
        )
        # state leaves from its own socket, as the drone's does (source port is not 8889)
        self._state_transport, _ = await loop.create_datagram_endpoint(
            asyncio.DatagramProtocol, local_addr=(self.config.host, 0)
        )
        self._tasks = [loop.create_task(self._physics_loop()), loop.create_task(self._state_loop())]
        return self

    async def __aexit__(self, *exc: object) -> None:
        await cancel_and_wait(self._tasks)
        self._tasks = []
        for tr in (self._transport, self._state_transport):
            if tr is not None:
                tr.close()
        self._transport = self._state_transport = None

    # --------------------------------------------------------- test hooks
    def delay_next_reply(self, command: str, delay_s: float) -> None:
        """Delay the next reply to ``command`` (exact text, or just its verb) by ``delay_s`` (late-reply tests)."""
        self._delay_once[command] = delay_s

    def inject(self, data: bytes, addr: tuple[str, int]) -> None:
        """Send an unsolicited datagram from the command port (a stray reply)."""
        if self._transport is not None:
            self._transport.sendto(data, addr)

    def executed_count(self, command: str) -> int:
        return sum(1 for e in self.executed if e.command == command)

    # ---------------------------------------------------------- receiving
    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        self.counters["received"] += 1
        faults = self.config.faults
        if faults.command_loss:
            rng = self._rng["rc_loss" if data.startswith(b"rc ") else "command_loss"]
            if rng.random() < faults.command_loss:
                self.counters["dropped_commands"] += 1
                return
        text = P.decode_reply(data)  # same rule as replies: printable ASCII
        if text is None:
            self.counters["undecodable"] += 1
            return
        try:
            cmd = P.parse_command(text)
        except P.CommandSyntaxError:
            if self._sdk_mode:
                self.counters["unknown"] += 1
                self._reply(f"unknown command: {text[:40]}", addr, text)
            else:
                self.counters["ignored_before_sdk"] += 1
            return
        if not self._sdk_mode and cmd.verb != "command":
            self.counters["ignored_before_sdk"] += 1
            return
        self._last_activity = self.now()
        self._handle(cmd, text, addr)

    def _handle(self, cmd: P.ParsedCommand, text: str, addr: tuple[str, int]) -> None:
        K = P.CommandKind
        world = self.world
        if cmd.verb == "command":
            self._sdk_mode = True
            self._client_ip = addr[0]
            self._log(text)
            if self._first_command_reply and self.config.faults.garbage_first_command_reply:
                self._first_command_reply = False
                self.replies.append((self.now(), text, "<garbage>"))
                self._send(b"\xcc\x18\x01\xb9\x88V\x00", addr)
                return
            self._first_command_reply = False
            self._reply("ok", addr, text)
            return
        if cmd.kind is K.RC:
            self.counters["rc"] += 1
            if world.state is not FlightState.FLYING or self._manoeuvre is not None:
                self.counters["rc_ignored"] += 1
                return
            if any(abs(s) > P.STICK_LIMIT for s in cmd.args):
                self.counters["rc_ignored"] += 1
                return
            self.last_rc = cmd.args
            self._rc_cmd = P.sticks_to_velocity(*cmd.args, self.config.true_stick_per_mps, self.config.true_yaw_stick_per_radps)
            self._rc_time = self.now()
            return
        if cmd.kind is K.READ:
            self._reply(self._read_value(cmd.verb), addr, text)
            return
        if cmd.kind is K.EMERGENCY:
            self._log(text)
            self._manoeuvre = None
            world.emergency()
            self._reply("ok", addr, text)
            return
        if cmd.verb in ("streamon", "streamoff"):
            self._reply("ok", addr, text)
            return
        if cmd.verb == "speed":
            lo, hi = P.SPEED_RANGE_CMPS
            if not lo <= cmd.args[0] <= hi:
                self._reply("out of range", addr, text)
                return
            self._log(text)
            self._speed_mps = cmd.args[0] / 100.0
            self._reply("ok", addr, text)
            return
        # manoeuvres
        if self._manoeuvre is not None:
            self._reply("error Not joystick", addr, text)
            return
        if cmd.kind is K.TAKEOFF:
            if world.state is not FlightState.LANDED:
                self._reply("error", addr, text)
                return
            if self._battery < 10.0:
                self._reply("error No valid battery", addr, text)
                return
            self._log(text)
            # motors spin up first; the climb (and the state's h) starts takeoff_spinup_s later
            self._manoeuvre = _Manoeuvre(text, cmd.kind, addr, self.now(),
                                         settle_until=None, climb_at=self.now() + self.config.takeoff_spinup_s)
            return
        if world.state is not FlightState.FLYING:
            self._reply("error Motor stop" if world.state is FlightState.LANDED else "error Not joystick", addr, text)
            return
        if cmd.kind is K.LAND:
            self._log(text)
            world.land()
            self._manoeuvre = _Manoeuvre(text, cmd.kind, addr, self.now())
            return
        if cmd.kind is K.MOVE:
            lo, hi = P.MOVE_RANGE_CM
            if not lo <= cmd.args[0] <= hi:
                self._reply("out of range", addr, text)
                return
            self._log(text)
            self._manoeuvre = self._start_move(cmd, text, addr)
            return
        if cmd.kind is K.TURN:
            lo, hi = P.TURN_RANGE_DEG
            if not lo <= cmd.args[0] <= hi:
                self._reply("out of range", addr, text)
                return
            self._log(text)
            yaw0 = world.truth().yaw
            delta = math.radians(cmd.args[0]) * (-1.0 if cmd.verb == "cw" else 1.0)  # cw = yaw decreasing (CCW+)
            self._manoeuvre = _Manoeuvre(text, cmd.kind, addr, self.now(), target_yaw=yaw0 + delta)
            return
        self._reply("error", addr, text)

    def _start_move(self, cmd: P.ParsedCommand, text: str, addr: tuple[str, int]) -> _Manoeuvre:
        s = self.world.truth()
        d = cmd.args[0] / 100.0
        fwd, left, up = {
            "forward": (d, 0.0, 0.0), "back": (-d, 0.0, 0.0), "left": (0.0, d, 0.0),
            "right": (0.0, -d, 0.0), "up": (0.0, 0.0, d), "down": (0.0, 0.0, -d),
        }[cmd.verb]
        c, sn = math.cos(s.yaw), math.sin(s.yaw)
        target = (s.position[0] + c * fwd - sn * left, s.position[1] + sn * fwd + c * left, s.position[2] + up)
        return _Manoeuvre(text, cmd.kind, addr, self.now(), target_xyz=target, target_yaw=s.yaw)

    def _read_value(self, verb: str) -> str:
        s = self.world.truth()
        if verb == "battery?":
            return str(int(round(self._battery)))
        if verb == "speed?":
            return f"{self._speed_mps * 100.0:.1f}"
        if verb == "time?":
            return f"{int(self._motor_time_s)}s"
        if verb == "height?":
            return f"{int(round(s.position[2] * 10.0))}dm"
        if verb == "temp?":
            return "63~65C"
        if verb == "attitude?":
            return f"pitch:0;roll:0;yaw:{_tello_yaw_deg(s.yaw)};"
        if verb == "baro?":
            return f"{s.position[2] * 100.0:.2f}"
        if verb == "acceleration?":
            return "agx:0.00;agy:0.00;agz:-1000.00;"
        if verb == "tof?":
            return f"{max(100, int(round(s.position[2] * 1000.0)))}mm"
        if verb == "wifi?":
            return "90"
        if verb == "sdk?":
            return "20"
        if verb == "sn?":
            return "0TQZGANED0021X"
        return "error"

    # ----------------------------------------------------------- replying
    def _log(self, text: str) -> None:
        self.executed.append(Executed(self.now(), text))

    def _reply(self, reply: str, addr: tuple[str, int], command_text: str) -> None:
        faults = self.config.faults
        self.counters["replies"] += 1
        if faults.reply_loss and self._rng["reply_loss"].random() < faults.reply_loss:
            self.counters["dropped_replies"] += 1
            return
        data = reply.encode("ascii")
        if faults.garbage_reply and self._rng["garbage"].random() < faults.garbage_reply:
            self.counters["garbage_replies"] += 1
            g = self._rng["garbage"]
            data = bytes(g.randrange(128, 256) for _ in range(g.randrange(1, 12)))
        copies = 1
        if faults.duplicate_reply and self._rng["duplicate"].random() < faults.duplicate_reply:
            self.counters["duplicated_replies"] += 1
            copies = 2
        delay = faults.reply_delay_s
        for key in (command_text, command_text.split(" ", 1)[0]):
            if key in self._delay_once:
                delay += self._delay_once.pop(key)
                break
        self.replies.append((self.now() + delay, command_text, reply if data == reply.encode("ascii") else "<garbage>"))
        for _ in range(copies):
            if delay > 0:
                asyncio.get_running_loop().call_later(delay, self._send, data, addr)
            else:
                self._send(data, addr)

    def _send(self, data: bytes, addr: tuple[str, int]) -> None:
        if self._transport is not None:
            self._transport.sendto(data, addr)

    # ------------------------------------------------------------ physics
    async def _physics_loop(self) -> None:
        dt = 1.0 / self.config.physics_rate_hz
        loop = asyncio.get_running_loop()
        next_t = loop.time()
        last = self.now()
        while True:
            next_t += dt
            await asyncio.sleep(max(0.0, next_t - loop.time()))
            now = self.now()
            step = max(0.0, now - last)
            last = now
            self._tick(now, step)

    def _tick(self, now: float, step: float) -> None:
        world = self.world
        cfg = self.config
        if world.airborne:
            self._motor_time_s += step
            self._battery = max(0.0, self._battery - cfg.battery_drain_pct_per_min_flying * step / 60.0)
        else:
            self._battery = max(0.0, self._battery - cfg.battery_drain_pct_per_min_idle * step / 60.0)
        if world.state is FlightState.FLYING and self._manoeuvre is None:
            if now - self._last_activity > cfg.autoland_after_s:
                self.counters["autolands"] += 1
                self.executed.append(Executed(now, "auto-land"))
                world.land()
            elif now - self._rc_time <= cfg.rc_hold_s:
                world.set_command(self._rc_cmd)
            else:
                world.set_command(BodyVelocityCommand.zero())
        if self._manoeuvre is not None:
            self._step_manoeuvre(now, step)
        world.advance_to(now)

    def _step_manoeuvre(self, now: float, step: float) -> None:
        m = self._manoeuvre
        assert m is not None
        K = P.CommandKind
        world = self.world
        cfg = self.config
        if now - m.t_start > cfg.manoeuvre_timeout_s:
            world.set_command(BodyVelocityCommand.zero())
            self._finish(m, "error")
            return
        if m.kind is K.TAKEOFF:
            if m.climb_at is not None:
                if now < m.climb_at:
                    return
                m.climb_at = None
                world.takeoff(cfg.takeoff_height_m)
            if world.state is FlightState.FLYING:
                if m.settle_until is None:
                    m.settle_until = now + cfg.takeoff_settle_s
                world.set_command(BodyVelocityCommand.zero())
                if now >= m.settle_until:
                    self._finish(m, "ok")
            elif world.state is FlightState.LANDED:  # emergency during the climb
                self._finish(m, "error")
            return
        if m.kind is K.LAND:
            if world.state is FlightState.LANDED:
                self._finish(m, "ok")
            return
        if world.state is not FlightState.FLYING:
            self._finish(m, "error")
            return
        s = world.truth()
        if m.kind is K.MOVE:
            assert m.target_xyz is not None
            err = [m.target_xyz[i] - s.position[i] for i in range(3)]
            dist = math.sqrt(sum(e * e for e in err))
            speed = math.sqrt(sum(v * v for v in s.velocity))
            if dist < cfg.move_tolerance_m and speed < 0.05:
                world.set_command(BodyVelocityCommand.zero())
                self._finish(m, "ok")
                return
            # PD toward the goal, damped on the measured velocity (about critically damped for
            # tau ~0.35 s), plus an integral that grows only while the drone is stuck, so steady
            # wind cannot park it short (the real drone's optical-flow loop holds position).
            for i in range(3):
                if speed < 0.15:  # only when stuck, so it does not wind up during the approach
                    m.integral[i] = max(-1.5, min(1.5, m.integral[i] + 2.0 * err[i] * step))
            v = [2.5 * err[i] - 0.9 * s.velocity[i] + 1.0 * m.integral[i] for i in range(3)]
            norm = math.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2)
            if norm > self._speed_mps:
                v = [x * self._speed_mps / norm for x in v]
            c, sn = math.cos(s.yaw), math.sin(s.yaw)
            world.set_command(BodyVelocityCommand(c * v[0] + sn * v[1], -sn * v[0] + c * v[1], v[2], 0.0))
            return
        if m.kind is K.TURN:
            assert m.target_yaw is not None
            err = wrap_angle(m.target_yaw - s.yaw)
            if abs(err) < cfg.turn_tolerance_rad and abs(s.yaw_rate) < 0.1:
                world.set_command(BodyVelocityCommand.zero())
                self._finish(m, "ok")
                return
            rate = max(-cfg.turn_rate_radps, min(cfg.turn_rate_radps, 3.0 * err))
            world.set_command(BodyVelocityCommand(0.0, 0.0, 0.0, rate))

    def _finish(self, m: _Manoeuvre, reply: str) -> None:
        self._manoeuvre = None
        self._last_activity = self.now()  # the auto-land timer runs from the end of a manoeuvre
        if reply == "ok":
            self.completed.append(Executed(self.now(), m.text))
        self._reply(reply, m.addr, m.text)

    # -------------------------------------------------------------- state
    def state_values(self) -> dict[str, float | int | str]:
        """The state datagram's fields, in the real drone's order."""
        s = self.world.truth()
        c, sn = math.cos(s.yaw), math.sin(s.yaw)
        vx_b = c * s.velocity[0] + sn * s.velocity[1]
        vy_b = -sn * s.velocity[0] + c * s.velocity[1]
        h_cm = int(round(s.position[2] * 100.0))
        return {
            "mid": -1, "x": -100, "y": -100, "z": -100, "mpry": "0,0,0",
            "pitch": 0, "roll": 0, "yaw": _tello_yaw_deg(s.yaw),
            # vg* in dm/s; the SDK guide does not fix their axes: we send body
            # forward, right, down. Our client only uses their magnitude.
            "vgx": int(round(vx_b * 10.0)), "vgy": int(round(-vy_b * 10.0)), "vgz": int(round(-s.velocity[2] * 10.0)),
            "templ": 63, "temph": 65, "tof": max(10, h_cm + 10), "h": h_cm,
            "bat": int(round(self._battery)), "baro": round(s.position[2] * 100.0, 2),
            "time": int(self._motor_time_s), "agx": 0.0, "agy": 0.0, "agz": -1000.0,
        }

    async def _state_loop(self) -> None:
        period = 1.0 / self.config.state_rate_hz
        loop = asyncio.get_running_loop()
        next_t = loop.time()
        while True:
            next_t += period
            await asyncio.sleep(max(0.0, next_t - loop.time()))
            if not self._sdk_mode or self._client_ip is None or self._state_transport is None:
                continue
            faults = self.config.faults
            if faults.state_loss and self._rng["state_loss"].random() < faults.state_loss:
                self.counters["state_dropped"] += 1
                continue
            self._state_transport.sendto(P.format_state(self.state_values()), (self._client_ip, self.state_port))
            self.counters["state_sent"] += 1


def _tello_yaw_deg(yaw_rad: float) -> int:
    """Tello reports yaw in degrees, clockwise positive (compass-like)."""
    return int(round(-math.degrees(wrap_angle(yaw_rad))))


@dataclass(slots=True)
class EmulatedTelloWorld:
    """One simulated world with the Tello emulator (which advances it) and optionally a Vicon emulator on it."""

    world: World
    tello: TelloEmulator
    vicon: "ViconEmulator | None"


@asynccontextmanager
async def start_tello_world(
    scenario: str = "none",
    seed: int = 0,
    tello: TelloEmulatorConfig | None = None,
    vicon: "ViconEmulatorConfig | None" = None,
    preset: str = "tello",
) -> AsyncIterator[EmulatedTelloWorld]:
    """Build one ``World`` and serve a Tello emulator (and a Vicon stream if ``vicon`` is given) over it.

    The Tello emulator drives the world on the wall clock; the Vicon emulator
    only reads its true pose, so both always agree on where the drone is.
    """
    from gcs.adapters.vicon_stream.emulator import ViconEmulator

    world = make_tello_world(scenario, seed, preset)
    async with TelloEmulator(world, tello) as tello_emu:
        if vicon is None:
            yield EmulatedTelloWorld(world, tello_emu, None)
            return
        if vicon.drive_world:
            raise ValueError("the Vicon emulator must not drive a world the Tello emulator already drives")
        async with ViconEmulator(world, vicon) as vicon_emu:
            yield EmulatedTelloWorld(world, tello_emu, vicon_emu)
