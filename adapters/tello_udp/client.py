"""Tello SDK 2.0 client over UDP: a ``gcs.runtime.interfaces.Vehicle``.

Sockets: commands leave from an EPHEMERAL local port (never 8889, so a drone
and an emulator, or two drones, can share a host) to ``(host, 8889)``; state
arrives on ``state_port`` (8890 on a real drone, which always sends there;
0 = ephemeral for tests, then tell the emulator ``client.state_port``).

Reply matching. The protocol has no sequence numbers, so the client enforces
them itself:

* one command in flight at a time (a lock), each attempt with its own
  generation number and future;
* a reply completes the pending attempt only if its shape fits the command
  (``ok``/``error`` for control and manoeuvres, the bare-value pattern for
  ``battery?`` etc.): a stray ``ok`` can never answer a read;
* every reply-expecting datagram sent is counted until a reply comes back.
  If an attempt times out its reply may still be in the air, so before a
  *different* command is sent the client waits (up to ``late_reply_guard_s``)
  for the outstanding replies; what arrives meanwhile is discarded and counted
  as ``late_replies``. A re-send of the same command skips the wait: a late
  reply to the first attempt means the same thing.

Retries. ``command``, ``speed x`` and read commands are idempotent and are
re-sent on timeout. ``takeoff``, ``land`` and moves are not: sending
``forward 50`` twice flies 1 m. Before re-sending one the client asks the
state stream (the drone's own height ``h``, yaw and ground speeds) whether
the first attempt started: if the state shows the manoeuvre under way (or
done) the reply was lost and nothing is re-sent; only when fresh state shows
no sign of it after ``manoeuvre_start_s`` is the command assumed lost and
sent again. If the drone answers a re-send with ``error Not joystick`` it is
busy with the first attempt, and the client keeps waiting for that one; the
same refusal of a first attempt means it did not run, so it is re-sent after
``busy_retry_s``. An ``ok`` the state contradicts (``takeoff`` answered while
``h`` is still low, a turn answered before the yaw moved) is not accepted.
Limits: horizontal moves are judged from ``vgx``/``vgy``, so strong wind
drift can look like motion; without fresh state no manoeuvre is re-sent.

Streaming. After takeoff, ``rc a b c d`` goes out at ``rc_rate_hz`` from a
latest-value-wins slot filled by ``send_velocity`` (non-blocking); a value
older than ``velocity_hold_s`` is replaced by zero sticks. The rc stream is
the keep-alive in flight; when it is off (on the ground, during manoeuvres)
a harmless ``battery?`` goes out every ``keepalive_s`` if nothing else did.
"""

from __future__ import annotations

import asyncio
import math
import socket
from dataclasses import dataclass
from typing import Callable, Protocol

from pydantic import BaseModel, ConfigDict, Field

from gcs.adapters.tello_udp import protocol as P
from gcs.runtime.interfaces import VehicleError, VehicleStatus
from gcs.runtime.tasks import cancel_and_wait
from gcs.runtime.udp import DatagramEndpoint, counting_errors
from gcs.types import BodyVelocityCommand


class _Clock(Protocol):
    def now(self) -> float: ...


class TelloClientConfig(BaseModel):
    """Every timing and calibration constant of the Tello link (units in the names)."""

    model_config = ConfigDict(extra="forbid")

    host: str = "192.168.10.1"
    command_port: int = Field(P.COMMAND_PORT, ge=1, le=65535)
    local_host: str = "0.0.0.0"
    local_port: int = Field(0, ge=0, le=65535, description="0 = ephemeral (default; never bind 8889)")
    state_host: str = "0.0.0.0"
    state_port: int = Field(P.STATE_PORT, ge=0, le=65535, description="the real drone sends to 8890; 0 = ephemeral")
    k_stick_per_mps: float = Field(100.0, gt=0, description="rc stick units per m/s (calibrate per drone)")
    k_yaw_stick_per_radps: float = Field(100.0 / 1.7, gt=0, description="rc yaw stick units per rad/s")
    rc_rate_hz: float = Field(20.0, gt=0, le=100)
    velocity_hold_s: float = Field(0.5, gt=0, description="a velocity older than this is streamed as zero")
    keepalive_s: float = Field(5.0, gt=0, lt=15, description="harmless command when nothing was sent this long")
    control_timeout_s: float = Field(1.5, gt=0)
    read_timeout_s: float = Field(1.0, gt=0)
    takeoff_timeout_s: float = Field(20.0, gt=0)
    land_timeout_s: float = Field(15.0, gt=0)
    move_base_timeout_s: float = Field(5.0, gt=0)
    move_assumed_speed_mps: float = Field(0.5, gt=0, description="for the move timeout: base + distance / this")
    turn_assumed_rate_dps: float = Field(45.0, gt=0)
    attempts: int = Field(3, ge=1, description="tries for idempotent commands and for re-sending lost manoeuvres")
    late_reply_guard_s: float = Field(1.0, ge=0, description="wait this long for a timed-out command's reply")
    manoeuvre_start_s: float = Field(3.0, gt=0, description="fresh state showing no motion this long = command lost")
    lost_reply_quiet_s: float = Field(3.0, gt=0, description="state showing the manoeuvre done this long = its reply was lost")
    busy_retry_s: float = Field(0.5, gt=0, description="wait before re-sending a manoeuvre the drone refused as busy")
    state_fresh_s: float = Field(0.5, gt=0)
    airborne_h_cm: float = Field(20.0, gt=0, description="state h at or above this means airborne")
    landed_h_cm: float = Field(5.0, ge=0, description="state h at or below this means on the ground")
    activity_h_cm: float = Field(5.0, gt=0)
    activity_yaw_deg: float = Field(3.0, gt=0)
    activity_speed_dmps: float = Field(2.0, gt=0)


@dataclass(slots=True)
class _Attempt:
    gen: int
    command: P.ParsedCommand
    text: str
    future: asyncio.Future[str]
    accept: Callable[[str], bool] | None = None  # extra plausibility test (manoeuvres)


@dataclass(slots=True)
class _Watch:
    """What the state stream showed during one attempt of a manoeuvre."""

    before: dict[str, float | str]
    t_sent: float
    moved: bool = False
    done_since: float | None = None
    resent: bool = False


StateDict = dict[str, float | str]


@dataclass(frozen=True, slots=True)
class _StateCheck:
    """How the state stream tells a manoeuvre started, finished, and whether an `ok` is believable."""

    started: Callable[[StateDict, StateDict], bool]
    done: Callable[[StateDict, StateDict], bool]
    plausible: Callable[[_Watch, StateDict], bool]


class TelloVehicle:
    """``async with TelloVehicle(config) as tello:`` enters SDK mode; exit stops rc and closes sockets."""

    def __init__(self, config: TelloClientConfig | None = None, *, name: str = "tello", clock: _Clock | None = None) -> None:
        self.config = config or TelloClientConfig()
        self.name = name
        self._clock = clock
        self.counters: dict[str, int] = {
            k: 0 for k in (
                "commands_sent", "retries", "timeouts", "late_replies", "stray_replies", "rejected_replies",
                "garbage_replies", "implausible_replies", "foreign_datagrams", "busy_refusals",
                "manoeuvre_resends", "lost_replies_confirmed_by_state", "rc_sent", "keepalives",
                "state_received", "state_malformed", "socket_errors",
            )
        }
        self.last_state_error: str | None = None
        self._cmd_transport: asyncio.DatagramTransport | None = None
        self._state_transport: asyncio.DatagramTransport | None = None
        self._lock = asyncio.Lock()
        self._gen = 0
        self._attempt: _Attempt | None = None
        self._unanswered = 0  # reply-expecting datagrams sent and not answered yet
        self._late_window_open = False
        self._peer_ip: str | None = None
        self._answered = asyncio.Event()
        self._last_text: str | None = None
        self._last_send_t = -math.inf  # any datagram (rc included): for the keep-alive
        self._last_command_t = -math.inf  # last reply-expecting command: for the late-reply guard
        self._last_heard_t: float | None = None
        self._state: dict[str, float | str] = {}
        self._state_t: float | None = None
        self._state_listeners: list[Callable[[dict[str, float | str]], None]] = []
        self._velocity = BodyVelocityCommand.zero()
        self._velocity_t = -math.inf
        self._rc_enabled = False
        self._in_manoeuvre = False
        self._flying = False
        self._tasks: list[asyncio.Task[None]] = []

    # ----------------------------------------------------------- lifecycle
    def now(self) -> float:
        return self._clock.now() if self._clock is not None else asyncio.get_running_loop().time()

    @property
    def clock(self) -> _Clock:
        """The clock this adapter stamps with (the one given, else the event loop's wall clock)."""
        if self._clock is None:
            from gcs.runtime.clock import WallClock
            self._clock = WallClock()
        return self._clock

    @property
    def local_port(self) -> int:
        if self._cmd_transport is None:
            raise RuntimeError("TelloVehicle is not open")
        return self._cmd_transport.get_extra_info("sockname")[1]

    @property
    def state_port(self) -> int:
        if self._state_transport is None:
            raise RuntimeError("TelloVehicle is not open")
        return self._state_transport.get_extra_info("sockname")[1]

    async def open(self) -> None:
        """Bind both sockets (no traffic yet). ``__aenter__`` = ``open`` + ``connect``."""
        if self._cmd_transport is not None:
            return
        loop = asyncio.get_running_loop()
        cfg = self.config
        try:
            infos = await loop.getaddrinfo(cfg.host, cfg.command_port, family=socket.AF_INET, type=socket.SOCK_DGRAM)
            self._peer_ip = infos[0][4][0]
        except (OSError, IndexError) as exc:
            raise VehicleError(f"Tello {self.name}: cannot resolve drone host {cfg.host!r}: {exc}") from None
        try:
            self._cmd_transport, _ = await loop.create_datagram_endpoint(
                lambda: DatagramEndpoint(self._on_reply, counting_errors(self.counters)), local_addr=(cfg.local_host, cfg.local_port)
            )
        except OSError as exc:
            raise VehicleError(f"Tello {self.name}: cannot bind the command socket {cfg.local_host}:{cfg.local_port}: {exc}") from None
        try:
            self._state_transport, _ = await loop.create_datagram_endpoint(
                lambda: DatagramEndpoint(lambda data, addr: self._on_state(data)), local_addr=(cfg.state_host, cfg.state_port)
            )
        except OSError as exc:
            self._cmd_transport.close()
            self._cmd_transport = None
            raise VehicleError(
                f"Tello {self.name}: cannot bind the state port {cfg.state_host}:{cfg.state_port} "
                f"(another Tello client running?): {exc}"
            ) from None

    async def connect(self) -> None:
        """Enter SDK mode (``command``, retried on garbage or silence) and start the background tasks."""
        await self.open()
        await self.command("command")
        loop = asyncio.get_running_loop()
        self._tasks = [loop.create_task(self._rc_loop()), loop.create_task(self._keepalive_loop())]

    async def __aenter__(self) -> "TelloVehicle":
        try:
            await self.connect()
        except BaseException:
            await self.close()
            raise
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def close(self) -> None:
        self._rc_enabled = False
        await cancel_and_wait(self._tasks)
        self._tasks = []
        if self._attempt is not None and not self._attempt.future.done():
            self._attempt.future.cancel()
        for tr in (self._cmd_transport, self._state_transport):
            if tr is not None:
                tr.close()
        self._cmd_transport = self._state_transport = None

    # --------------------------------------------------------------- state
    @property
    def state(self) -> dict[str, float | str]:
        """The last state datagram, parsed by key (a copy)."""
        return dict(self._state)

    def state_age(self, now: float | None = None) -> float | None:
        if self._state_t is None:
            return None
        return (self.now() if now is None else now) - self._state_t

    def on_state(self, listener: Callable[[dict[str, float | str]], None]) -> None:
        self._state_listeners.append(listener)

    def _state_fresh(self) -> bool:
        age = self.state_age()
        return age is not None and age <= self.config.state_fresh_s

    def _on_state(self, data: bytes) -> None:
        try:
            values = P.parse_state(data)
        except P.StateParseError as exc:
            self.counters["state_malformed"] += 1
            self.last_state_error = str(exc)
            return
        self.counters["state_received"] += 1
        self._state = values
        self._state_t = self.now()
        self._last_heard_t = self._state_t
        for listener in self._state_listeners:
            try:
                listener(values)
            except Exception as exc:  # a listener's bug must not stop the reader
                self.last_state_error = f"state listener {listener!r} failed: {exc!r}"

    # ----------------------------------------------------- reply matching
    def _on_reply(self, data: bytes, addr: tuple[str, int]) -> None:
        if addr[1] != self.config.command_port or (self._peer_ip is not None and addr[0] != self._peer_ip):
            self.counters["foreign_datagrams"] += 1  # not from the drone's command port: never a reply
            return
        self._last_heard_t = self.now()
        outstanding = self._unanswered > 0 or self._late_window_open
        if self._unanswered > 0:
            self._unanswered -= 1
            if self._unanswered == 0:
                self._answered.set()
        text = P.decode_reply(data)
        attempt = self._attempt
        pending = attempt is not None and not attempt.future.done()
        if text is None:
            self.counters["garbage_replies"] += 1
            return
        if not pending:
            # nothing is waiting: a reply to a timed-out attempt (late), or a duplicate/stray
            self.counters["late_replies" if outstanding else "stray_replies"] += 1
            return
        assert attempt is not None
        if not P.is_valid_reply(attempt.command, text):
            self.counters["rejected_replies"] += 1
            return
        if attempt.accept is not None and not attempt.accept(text):
            return
        attempt.future.set_result(text)

    def _send_raw(self, text: str) -> None:
        if self._cmd_transport is None:
            raise VehicleError(f"Tello {self.name}: not connected, cannot send {text!r}")
        self._cmd_transport.sendto(text.encode("ascii"), (self.config.host, self.config.command_port))
        self._last_send_t = self.now()

    async def _drain_late_replies(self, text: str) -> None:
        """Before a different command, let replies to timed-out attempts arrive (and discard them)."""
        if self._unanswered <= 0 or text == self._last_text:
            return
        self._late_window_open = True
        try:
            remaining = self.config.late_reply_guard_s - (self.now() - self._last_command_t)
            if remaining > 0:
                self._answered.clear()
                try:
                    await asyncio.wait_for(self._answered.wait(), remaining)
                except asyncio.TimeoutError:
                    pass
            self._unanswered = 0  # whatever is still missing is taken as lost
        finally:
            self._late_window_open = False

    async def _attempt_once(self, text: str, parsed: P.ParsedCommand, timeout: float,
                            give_up: Callable[[], bool] | None = None,
                            accept: Callable[[str], bool] | None = None) -> str | None:
        """Send once and wait for a matching reply; None on timeout (or when ``give_up()`` says so)."""
        await self._drain_late_replies(text)
        # one pass of the event loop first, so a duplicate of the previous reply that is
        # already in the socket buffer is read (and counted as stray) before we send
        await asyncio.sleep(0)
        loop = asyncio.get_running_loop()
        self._gen += 1
        attempt = _Attempt(self._gen, parsed, text, loop.create_future(), accept)
        self._attempt = attempt
        self._send_raw(text)
        self._last_command_t = self._last_send_t
        self._unanswered += 1
        self._answered.clear()
        self._last_text = text
        self.counters["commands_sent"] += 1
        try:
            if give_up is None:
                return await asyncio.wait_for(asyncio.shield(attempt.future), timeout)
            deadline = self.now() + timeout
            while self.now() < deadline:
                try:
                    return await asyncio.wait_for(asyncio.shield(attempt.future), min(0.05, deadline - self.now()))
                except asyncio.TimeoutError:
                    if give_up():
                        break
            return None
        except asyncio.TimeoutError:
            return None
        finally:
            if not attempt.future.done():
                attempt.future.cancel()
                self.counters["timeouts"] += 1
            self._attempt = None

    # ------------------------------------------------------------ commands
    def _timeout_for(self, parsed: P.ParsedCommand) -> float:
        cfg = self.config
        K = P.CommandKind
        if parsed.kind is K.READ:
            return cfg.read_timeout_s
        if parsed.kind is K.TAKEOFF:
            return cfg.takeoff_timeout_s
        if parsed.kind is K.LAND:
            return cfg.land_timeout_s
        if parsed.kind is K.MOVE:
            return cfg.move_base_timeout_s + parsed.args[0] / 100.0 / cfg.move_assumed_speed_mps
        if parsed.kind is K.TURN:
            return cfg.move_base_timeout_s + parsed.args[0] / cfg.turn_assumed_rate_dps
        return cfg.control_timeout_s

    async def command(self, text: str, *, timeout: float | None = None, attempts: int | None = None) -> str:
        """Send an idempotent command (control or read), re-sending on silence; returns the reply.

        Raises VehicleError on an ``error``/``out of range`` reply or when all attempts time out.
        Manoeuvres go through ``takeoff``/``land``/``move``/``rotate`` instead.
        """
        parsed = P.parse_command(text)
        if parsed.kind not in (P.CommandKind.CONTROL, P.CommandKind.READ):
            raise ValueError(f"{text!r} is a {parsed.kind.value} command; use the matching method, not command()")
        tries = attempts or self.config.attempts
        wait = timeout or self._timeout_for(parsed)
        async with self._lock:
            for i in range(tries):
                if i:
                    self.counters["retries"] += 1
                reply = await self._attempt_once(text, parsed, wait)
                if reply is None:
                    continue
                if P.is_error(reply):
                    raise VehicleError(f"Tello {self.name}: {text!r} refused: {reply!r}")
                return reply
        raise VehicleError(f"Tello {self.name}: no valid reply to {text!r} after {tries} attempts of {wait:.1f} s")

    async def query(self, text: str) -> str:
        """A read command (``battery?`` ...): the bare value as text."""
        return await self.command(text)

    async def _manoeuvre(self, text: str, check: "_StateCheck") -> None:
        """Run a non-idempotent command exactly once (see the module docstring)."""
        parsed = P.parse_command(text)
        timeout = self._timeout_for(parsed)
        cfg = self.config
        async with self._lock:
            self._in_manoeuvre = True
            try:
                resent = False
                busy_deadline = self.now() + timeout
                attempt_no = 0
                while attempt_no < cfg.attempts:
                    attempt_no += 1
                    watch = _Watch(before=dict(self._state), t_sent=self.now(), resent=resent)

                    def observe() -> None:
                        st, now = self._state, self.now()
                        if not (watch.before and st and self._state_fresh()):
                            watch.done_since = None
                            return
                        if check.started(watch.before, st):
                            watch.moved = True
                        if watch.moved and check.done(watch.before, st):
                            watch.done_since = now if watch.done_since is None else watch.done_since
                        else:
                            watch.done_since = None

                    def plausible(reply: str) -> bool:
                        # an `ok` the state contradicts (a stray, or a late one) is not ours
                        if not P.is_ok(reply) or not watch.before or not self._state_fresh():
                            return True
                        observe()
                        if check.plausible(watch, self._state):
                            return True
                        self.counters["implausible_replies"] += 1
                        return False

                    def give_up() -> bool:
                        observe()
                        now = self.now()
                        if watch.done_since is not None and now - watch.done_since >= cfg.lost_reply_quiet_s:
                            return True  # the state shows it ran and finished: the reply was lost
                        return (not watch.moved and bool(watch.before) and self._state_fresh()
                                and now - watch.t_sent > cfg.manoeuvre_start_s)

                    reply = await self._attempt_once(text, parsed, timeout, give_up, plausible)
                    while reply is not None and _is_busy(reply) and watch.resent:
                        # busy with our earlier attempt: it is running after all, its own reply is to come
                        watch.moved = True
                        reply = await self._wait_reply_only(parsed, text, timeout, plausible)
                    if reply is not None and _is_busy(reply):
                        # refused because the drone is still finishing something: not executed, safe to re-send
                        self.counters["busy_refusals"] += 1
                        if self.now() > busy_deadline:
                            raise VehicleError(f"Tello {self.name}: {text!r} refused as busy for {timeout:.1f} s: {reply!r}")
                        attempt_no -= 1  # a refusal is not an attempt that may have run
                        await asyncio.sleep(cfg.busy_retry_s)
                        continue
                    if reply is not None:
                        if P.is_ok(reply):
                            return
                        raise VehicleError(f"Tello {self.name}: {text!r} refused: {reply!r}")
                    observe()
                    if watch.moved:
                        self.counters["lost_replies_confirmed_by_state"] += 1
                        await self._wait_state(lambda st: check.done(watch.before, st), timeout)
                        return
                    if not self._state_fresh() or not watch.before:
                        raise VehicleError(
                            f"Tello {self.name}: no reply to {text!r} within {timeout:.1f} s and no fresh state "
                            "to tell whether it ran; not re-sending a non-idempotent command"
                        )
                    self.counters["manoeuvre_resends"] += 1
                    resent = True
                raise VehicleError(f"Tello {self.name}: {text!r} not confirmed after {cfg.attempts} attempts")
            finally:
                self._in_manoeuvre = False

    async def _wait_reply_only(self, parsed: P.ParsedCommand, text: str, timeout: float,
                               accept: Callable[[str], bool] | None) -> str | None:
        """Wait for a reply without sending (the drone is still executing an earlier attempt)."""
        loop = asyncio.get_running_loop()
        self._gen += 1
        attempt = _Attempt(self._gen, parsed, text, loop.create_future(), accept)
        self._attempt = attempt
        try:
            return await asyncio.wait_for(asyncio.shield(attempt.future), timeout)
        except asyncio.TimeoutError:
            return None
        finally:
            attempt.future.cancel()
            self._attempt = None

    async def _wait_state(self, done: Callable[[dict[str, float | str]], bool], timeout: float) -> None:
        """After a lost reply: wait until the state shows the manoeuvre finished."""
        deadline = self.now() + timeout
        while self.now() < deadline:
            if self._state_fresh() and done(self._state):
                return
            await asyncio.sleep(0.05)
        raise VehicleError(f"Tello {self.name}: manoeuvre under way but the state never showed it finished")

    # ---------------------------------------------------- Vehicle interface
    async def takeoff(self) -> None:
        """``takeoff`` once; returns airborne with the rc stream running."""
        cfg = self.config
        self._rc_enabled = False
        check = _StateCheck(
            started=lambda b, s: _num(s, "h") - _num(b, "h") >= cfg.activity_h_cm,
            done=lambda b, s: _num(s, "h") >= cfg.airborne_h_cm and abs(_num(s, "vgz")) <= 1,
            plausible=lambda w, s: _num(s, "h") >= cfg.airborne_h_cm,
        )
        await self._manoeuvre("takeoff", check)
        self._flying = True
        self._velocity = BodyVelocityCommand.zero()
        self._velocity_t = self.now()
        self._rc_enabled = True

    async def land(self) -> None:
        """Stop the rc stream, ``land`` once, return when landed."""
        cfg = self.config
        self._rc_enabled = False
        check = _StateCheck(
            started=lambda b, s: _num(b, "h") - _num(s, "h") >= cfg.activity_h_cm or _num(s, "h") <= cfg.landed_h_cm,
            done=lambda b, s: _num(s, "h") <= cfg.landed_h_cm,
            plausible=lambda w, s: _num(s, "h") <= cfg.airborne_h_cm,
        )
        await self._manoeuvre("land", check)
        self._flying = False

    async def move(self, verb: str, distance_cm: int) -> None:
        """``up/down/left/right/forward/back x`` (20..500 cm), executed once; rc paused meanwhile."""
        if verb not in P.MOVE_VERBS:
            raise ValueError(f"move verb must be one of {P.MOVE_VERBS}, got {verb!r}")
        cfg = self.config
        if verb in ("up", "down"):
            sign = 1.0 if verb == "up" else -1.0
            check = _StateCheck(
                started=lambda b, s: abs(_num(s, "h") - _num(b, "h")) >= cfg.activity_h_cm,
                done=lambda b, s: abs(_num(s, "h") - _num(b, "h") - sign * distance_cm) <= 10 and abs(_num(s, "vgz")) <= 1,
                plausible=lambda w, s: sign * (_num(s, "h") - _num(w.before, "h")) >= 0.5 * distance_cm,
            )
        else:
            # the drone's top speed is 1 m/s (`speed` 10..100 cm/s): an `ok` sooner than that is not ours.
            # (Slow moves may never show as motion in vgx/vgy; the time bound still accepts them.)
            fastest_s = distance_cm / 100.0 / 1.0
            check = _StateCheck(
                started=lambda b, s: _speed_dmps(s) - _speed_dmps(b) >= cfg.activity_speed_dmps,
                done=lambda b, s: _speed_dmps(s) <= 1,
                plausible=lambda w, s: w.moved or self.now() - w.t_sent >= fastest_s,
            )
        await self._manoeuvre(f"{verb} {int(distance_cm)}", check)

    async def rotate(self, verb: str, degrees: int) -> None:
        """``cw/ccw x`` (1..360 deg), executed once. cw = clockwise from above = yaw decreasing in our frame."""
        if verb not in P.TURN_VERBS:
            raise ValueError(f"rotate verb must be one of {P.TURN_VERBS}, got {verb!r}")
        cfg = self.config

        def turned(b: dict[str, float | str], s: dict[str, float | str]) -> float:
            return abs((_num(s, "yaw") - _num(b, "yaw") + 180.0) % 360.0 - 180.0)

        small_or_full = degrees < 10 or degrees > 180  # the yaw difference cannot tell these apart
        check = _StateCheck(
            started=lambda b, s: turned(b, s) >= min(cfg.activity_yaw_deg, 0.5 * degrees),
            done=lambda b, s: small_or_full or turned(b, s) >= degrees - 5,
            plausible=lambda w, s: (w.moved or self.now() - w.t_sent >= degrees / 360.0) if small_or_full
            else turned(w.before, s) >= 0.5 * degrees,
        )
        await self._manoeuvre(f"{verb} {int(degrees)}", check)

    async def emergency(self) -> None:
        """Motors off now. Bypasses the command lock (it must not queue behind a 20 s takeoff)."""
        self._rc_enabled = False
        self._flying = False
        attempt = self._attempt
        if attempt is not None and not attempt.future.done():
            attempt.future.set_exception(VehicleError(f"Tello {self.name}: emergency stop while {attempt.text!r} was pending"))
        for _ in range(2):  # best effort over a lossy link; repeating is harmless (motors already off)
            self._send_raw("emergency")
            self.counters["commands_sent"] += 1
            await asyncio.sleep(0.02)

    def send_velocity(self, cmd: BodyVelocityCommand) -> None:
        """Latest value wins; the rc task streams it. Never blocks."""
        self._velocity = cmd if cmd.is_finite() else BodyVelocityCommand.zero()
        self._velocity_t = self.now()

    async def hold(self) -> None:
        self.send_velocity(BodyVelocityCommand.zero())
        if self._rc_enabled and self._cmd_transport is not None:
            self._send_raw(P.format_rc((0, 0, 0, 0)))
            self.counters["rc_sent"] += 1

    def sticks(self, cmd: BodyVelocityCommand | None = None) -> tuple[int, int, int, int]:
        """Stick values for ``cmd`` (default: what the rc stream would send now)."""
        if cmd is None:
            fresh = self.now() - self._velocity_t <= self.config.velocity_hold_s
            cmd = self._velocity if fresh else BodyVelocityCommand.zero()
        return P.velocity_to_sticks(cmd, self.config.k_stick_per_mps, self.config.k_yaw_stick_per_radps)

    async def status(self) -> VehicleStatus:
        now = self.now()
        bat: float | None = None
        if "bat" in self._state and self._state_fresh():
            bat = _num(self._state, "bat")
        elif self._cmd_transport is not None:
            try:
                bat = float(await self.query("battery?"))
            except VehicleError:
                bat = None
        age = None if self._last_heard_t is None else now - self._last_heard_t
        return VehicleStatus(
            connected=age is not None and age < 2.0,
            battery_pct=bat,
            flying=self._flying,
            armed=self._flying,
            link_age_s=age,
            mode="rc" if self._rc_enabled else "sdk",
            extra={**self.counters, "state_age_s": self.state_age() if self._state_t is not None else -1.0},
        )

    # --------------------------------------------------- background tasks
    async def _rc_loop(self) -> None:
        period = 1.0 / self.config.rc_rate_hz
        loop = asyncio.get_running_loop()
        next_t = loop.time()
        while True:
            next_t += period
            delay = next_t - loop.time()
            if delay < -period:  # fell behind (e.g. a stalled loop): don't burst to catch up
                next_t = loop.time()
                delay = 0.0
            await asyncio.sleep(max(0.0, delay))
            if self._rc_enabled and not self._in_manoeuvre and self._cmd_transport is not None:
                self._send_raw(P.format_rc(self.sticks()))
                self.counters["rc_sent"] += 1

    async def _keepalive_loop(self) -> None:
        cfg = self.config
        while True:
            await asyncio.sleep(min(1.0, cfg.keepalive_s / 2))
            if self._rc_enabled or self._lock.locked():
                continue
            if self.now() - self._last_send_t >= cfg.keepalive_s:
                self.counters["keepalives"] += 1
                try:
                    await self.query("battery?")
                except VehicleError:
                    pass


def _is_busy(reply: str) -> bool:
    return reply.startswith("error Not joystick")


def _num(state: dict[str, float | str], key: str, default: float = 0.0) -> float:
    v = state.get(key, default)
    return v if isinstance(v, float) else default


def _speed_dmps(state: dict[str, float | str]) -> float:
    return math.hypot(_num(state, "vgx"), _num(state, "vgy"))
