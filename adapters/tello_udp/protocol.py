"""Tello SDK 2.0 text protocol: pure parsing, formatting and unit conversion.

No sockets here. The client and the emulator both build on these functions,
so the wire format has one source of truth.

Facts (DESIGN.md §7): commands are ASCII text to drone port 8889, replies go
back to the sender's address; state datagrams are ``key:value;`` pairs ending
``;\\r\\n`` sent to port 8890 of the client at about 10 Hz after ``command``.
``rc a b c d`` gets no reply; manoeuvres reply when done.

Sticks (DESIGN.md §3): a = right(+), b = forward(+), c = up(+),
d = yaw clockwise(+), each an int in -100..100. Our body frame is FLU with yaw
CCW+, hence a = -vy·k, b = vx·k, c = vz·k, d = -yaw_rate·k_yaw.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from enum import Enum

from gcs.types import BodyVelocityCommand

COMMAND_PORT = 8889
STATE_PORT = 8890
STICK_LIMIT = 100

MOVE_VERBS = ("up", "down", "left", "right", "forward", "back")
TURN_VERBS = ("cw", "ccw")
MOVE_RANGE_CM = (20, 500)
TURN_RANGE_DEG = (1, 360)
SPEED_RANGE_CMPS = (10, 100)

# Read commands and the shape of a valid reply to each (bare values).
_INT = r"-?\d+"
_NUM = r"-?\d+(?:\.\d+)?"
READ_REPLY_PATTERNS: dict[str, re.Pattern[str]] = {
    "battery?": re.compile(rf"^{_INT}$"),
    "speed?": re.compile(rf"^{_NUM}$"),
    "time?": re.compile(rf"^{_INT}s$"),
    "height?": re.compile(rf"^{_INT}dm$"),
    "temp?": re.compile(rf"^{_INT}~{_INT}C$"),
    "attitude?": re.compile(rf"^pitch:{_INT};roll:{_INT};yaw:{_INT};?$"),
    "baro?": re.compile(rf"^{_NUM}$"),
    "acceleration?": re.compile(rf"^agx:{_NUM};agy:{_NUM};agz:{_NUM};?$"),
    "tof?": re.compile(rf"^{_INT}mm$"),
    "wifi?": re.compile(rf"^{_INT}$"),
    "sdk?": re.compile(rf"^{_INT}$"),
    "sn?": re.compile(r"^[0-9A-Za-z]{6,20}$"),
}


class CommandKind(str, Enum):
    """How a command is waited on and whether it may be re-sent blindly."""

    CONTROL = "control"  # command, speed x, streamon...: quick ok/error, idempotent
    READ = "read"  # battery? ...: bare value, idempotent
    TAKEOFF = "takeoff"
    LAND = "land"
    MOVE = "move"  # up/down/left/right/forward/back x
    TURN = "turn"  # cw/ccw x
    EMERGENCY = "emergency"
    RC = "rc"  # never replied


@dataclass(frozen=True, slots=True)
class ParsedCommand:
    kind: CommandKind
    verb: str
    args: tuple[int, ...] = ()


class CommandSyntaxError(ValueError):
    """Text that is not a Tello command we understand."""


def parse_command(text: str) -> ParsedCommand:
    """Classify one command string (used by the emulator and by the client's timeouts)."""
    words = text.strip().split()
    if not words:
        raise CommandSyntaxError("empty command")
    verb, rest = words[0], words[1:]
    if verb in READ_REPLY_PATTERNS:
        if rest:
            raise CommandSyntaxError(f"{verb!r} takes no arguments, got {rest}")
        return ParsedCommand(CommandKind.READ, verb)
    if verb in ("command", "streamon", "streamoff"):
        if rest:
            raise CommandSyntaxError(f"{verb!r} takes no arguments, got {rest}")
        return ParsedCommand(CommandKind.CONTROL, verb)
    if verb in ("takeoff", "land", "emergency"):
        if rest:
            raise CommandSyntaxError(f"{verb!r} takes no arguments, got {rest}")
        kind = {"takeoff": CommandKind.TAKEOFF, "land": CommandKind.LAND, "emergency": CommandKind.EMERGENCY}[verb]
        return ParsedCommand(kind, verb)
    ints = _ints(text, rest)
    if verb == "speed" and len(ints) == 1:
        return ParsedCommand(CommandKind.CONTROL, verb, ints)
    if verb in MOVE_VERBS and len(ints) == 1:
        return ParsedCommand(CommandKind.MOVE, verb, ints)
    if verb in TURN_VERBS and len(ints) == 1:
        return ParsedCommand(CommandKind.TURN, verb, ints)
    if verb == "rc" and len(ints) == 4:
        return ParsedCommand(CommandKind.RC, verb, ints)
    raise CommandSyntaxError(f"unknown command or wrong argument count: {text.strip()!r}")


def _ints(text: str, words: list[str]) -> tuple[int, ...]:
    try:
        return tuple(int(w) for w in words)
    except ValueError:
        raise CommandSyntaxError(f"non-integer argument in {text.strip()!r}") from None


# ---------------------------------------------------------------- replies


def is_ok(reply: str) -> bool:
    return reply == "ok"


def is_error(reply: str) -> bool:
    return reply == "error" or reply.startswith("error ") or reply == "out of range" or reply.startswith("unknown command")


def is_valid_reply(command: ParsedCommand, reply: str) -> bool:
    """Could ``reply`` be the drone's answer to ``command``?

    Used to reject stray or garbage datagrams: an ``ok`` can never answer
    ``battery?``, and a bare number can never answer ``takeoff``.
    """
    if command.kind is CommandKind.READ:
        return bool(READ_REPLY_PATTERNS[command.verb].match(reply)) or is_error(reply)
    if command.kind is CommandKind.RC:
        return False
    return is_ok(reply) or is_error(reply)


def decode_reply(data: bytes) -> str | None:
    """Reply datagram → text, or None for bytes that are not printable ASCII."""
    try:
        text = data.decode("ascii").strip()
    except UnicodeDecodeError:
        return None
    if not text or not text.isprintable():
        return None
    return text


# ------------------------------------------------------------------ state

STATE_INT_KEYS = ("mid", "x", "y", "z", "pitch", "roll", "yaw", "vgx", "vgy", "vgz",
                  "templ", "temph", "tof", "h", "bat", "time")
STATE_FLOAT_KEYS = ("baro", "agx", "agy", "agz")


class StateParseError(ValueError):
    """A state datagram with no usable ``key:value`` pair."""


def parse_state(data: bytes | str) -> dict[str, float | str]:
    """Parse ``key:value;`` pairs by key.

    Numeric values become floats; ``mpry`` and unknown keys stay strings.
    Broken pairs (no colon, empty key, unparsable number) are skipped so one
    truncated field does not lose the rest; a datagram with no usable pair at
    all raises StateParseError.
    """
    if isinstance(data, bytes):
        text = data.decode("ascii", errors="replace")
    else:
        text = data
    out: dict[str, float | str] = {}
    for field in text.strip().split(";"):
        key, sep, value = field.strip().partition(":")
        key = key.strip()
        value = value.strip()
        if not sep or not key or not value or not key.isidentifier():
            continue
        if key in STATE_INT_KEYS or key in STATE_FLOAT_KEYS:
            try:
                number = float(value)
            except ValueError:
                continue
            if not math.isfinite(number):
                continue
            out[key] = number
        else:
            out[key] = value
    if not out:
        raise StateParseError(f"no key:value pairs in state datagram {text[:60]!r}")
    return out


def format_state(values: dict[str, float | int | str]) -> bytes:
    """Inverse of parse_state for the emulator: ``k:v;`` ... ``;\\r\\n``."""
    parts = []
    for key, value in values.items():
        if isinstance(value, float) and key in STATE_INT_KEYS:
            value = int(round(value))
        if isinstance(value, float):
            value = f"{value:.2f}"
        parts.append(f"{key}:{value};")
    return ("".join(parts) + "\r\n").encode("ascii")


# ----------------------------------------------------------------- sticks


def _stick(value: float) -> int:
    if value != value:  # NaN
        return 0
    return int(max(-STICK_LIMIT, min(STICK_LIMIT, round(value))))


def velocity_to_sticks(cmd: BodyVelocityCommand, k_stick_per_mps: float, k_yaw_stick_per_radps: float) -> tuple[int, int, int, int]:
    """Body FLU m/s and CCW rad/s → (a, b, c, d) stick ints, clamped to ±100."""
    return (
        _stick(-cmd.vy * k_stick_per_mps),
        _stick(cmd.vx * k_stick_per_mps),
        _stick(cmd.vz * k_stick_per_mps),
        _stick(-cmd.yaw_rate * k_yaw_stick_per_radps),
    )


def sticks_to_velocity(a: int, b: int, c: int, d: int, k_stick_per_mps: float, k_yaw_stick_per_radps: float) -> BodyVelocityCommand:
    """Inverse of velocity_to_sticks (sticks clamped to ±100 first)."""
    a, b, c, d = (max(-STICK_LIMIT, min(STICK_LIMIT, s)) for s in (a, b, c, d))
    return BodyVelocityCommand(
        vx=b / k_stick_per_mps,
        vy=-a / k_stick_per_mps,
        vz=c / k_stick_per_mps,
        yaw_rate=-d / k_yaw_stick_per_radps,
    )


def format_rc(sticks: tuple[int, int, int, int]) -> str:
    return "rc {} {} {} {}".format(*sticks)
