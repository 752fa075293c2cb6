"""MQTT topic layout and JSON payloads (schema_version 1); see docs/telemetry.md.

``<prefix>/<vehicle>/telemetry``  GCS → bus, decimated ticks          (TelemetryMessage)
``<prefix>/<vehicle>/events``     GCS → bus, every mission event      (EventMessage)
``<prefix>/<vehicle>/status``     GCS → bus, retained online/offline  (StatusMessage)
``<prefix>/<vehicle>/cmd``        operator → GCS: abort | land | hold | resume (CommandMessage)
``<prefix>/<vehicle>/ack``        GCS → bus, one reply per command    (AckMessage)

Non-finite floats are sent as ``null`` so any JSON parser can read the payloads.
"""

from __future__ import annotations

import json
import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from gcs.config import describe_validation_error
from gcs.telemetry.base import Event, TickRecord

SCHEMA_VERSION = 1
COMMAND_KINDS = ("abort", "land", "hold", "resume")  # resume ends a hold
CommandKind = Literal["abort", "land", "hold", "resume"]

_OPEN = ConfigDict(extra="allow")  # consumers must accept fields added later in version 1
_CLOSED = ConfigDict(extra="forbid")

OptFloat = float | None
OptVec3 = tuple[OptFloat, OptFloat, OptFloat]


class Topics:
    """The five topics of one vehicle."""

    def __init__(self, prefix: str, vehicle: str) -> None:
        for what, value in (("topic prefix", prefix), ("vehicle name", vehicle)):
            if not value or any(c in value for c in "+#\0") or (what == "vehicle name" and "/" in value):
                raise ValueError(f"{what} {value!r} is not usable in an MQTT topic (empty, or holds / + # NUL)")
        base = f"{prefix.rstrip('/')}/{vehicle}"
        self.telemetry = f"{base}/telemetry"
        self.events = f"{base}/events"
        self.status = f"{base}/status"
        self.cmd = f"{base}/cmd"
        self.ack = f"{base}/ack"


class TelemetryMessage(BaseModel):
    model_config = _OPEN
    schema_version: Literal[1]
    run_id: str
    vehicle: str
    t: float = Field(description="s since run start (runtime clock)")
    controller: str
    trial: int
    waypoint: int
    segment: int
    position: OptVec3 = Field(description="measured position, world ENU, m")
    yaw: OptFloat = Field(description="rad, CCW+")
    velocity: OptVec3 = Field(description="m/s, world")
    speed: OptFloat = Field(description="|velocity|, m/s")
    target: OptVec3
    target_yaw: OptFloat
    reference: OptVec3 = Field(description="approach reference p_r, m")
    command: tuple[OptFloat, OptFloat, OptFloat, OptFloat] = Field(description="body vx, vy, vz m/s, yaw_rate rad/s")
    mode: str = Field(description='"T", "C", "S", "-" or "HOLD"')
    fade: OptFloat
    bias: OptVec3 = Field(description="persistent-bias estimate, m/s")
    e_pos: OptFloat = Field(description="m")
    e_yaw: OptFloat = Field(description="rad")
    pose_age: OptFloat = Field(description="s")
    link_ok: bool
    pose_ok: bool
    true_position: OptVec3 | None = None


class EventMessage(BaseModel):
    model_config = _OPEN
    schema_version: Literal[1]
    run_id: str
    vehicle: str
    t: float
    kind: str
    data: dict[str, Any]


class StatusMessage(BaseModel):
    model_config = _OPEN
    schema_version: Literal[1]
    vehicle: str
    state: Literal["online", "offline"]
    run_id: str = ""


class CommandMessage(BaseModel):
    """What an operator publishes on ``.../cmd``. A bare word (``abort``) is accepted too."""

    model_config = _CLOSED
    schema_version: Literal[1] = 1
    kind: CommandKind
    id: str | None = Field(default=None, description="echoed in the ack")
    reason: str = ""
    vehicle: str | None = Field(default=None, description="when given, must name this vehicle")
    sent_utc: str | None = None


class AckMessage(BaseModel):
    model_config = _OPEN
    schema_version: Literal[1]
    vehicle: str
    id: str | None
    kind: str | None
    accepted: bool
    error: str | None = None


class CommandError(ValueError):
    """An operator command payload that cannot be obeyed; the message says why."""


def _finite(x: Any) -> Any:
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    return x


def encode(obj: dict[str, Any]) -> bytes:
    return json.dumps(_finite(obj), separators=(",", ":"), allow_nan=False, default=str).encode()


def telemetry_payload(rec: TickRecord) -> bytes:
    d = rec.as_dict()
    d["speed"] = math.sqrt(sum(v * v for v in rec.velocity))
    d["schema_version"] = SCHEMA_VERSION
    return encode(d)


def event_payload(ev: Event, vehicle: str) -> bytes:
    return encode({
        "schema_version": SCHEMA_VERSION, "run_id": ev.run_id, "vehicle": vehicle,
        "t": ev.t, "kind": ev.kind, "data": dict(ev.data),
    })


def status_payload(vehicle: str, state: str, run_id: str) -> bytes:
    return encode({"schema_version": SCHEMA_VERSION, "vehicle": vehicle, "state": state, "run_id": run_id})


def ack_payload(vehicle: str, cmd_id: str | None, kind: str | None, error: str | None) -> bytes:
    return encode({
        "schema_version": SCHEMA_VERSION, "vehicle": vehicle, "id": cmd_id, "kind": kind,
        "accepted": error is None, "error": error,
    })


def parse_command(payload: bytes, vehicle: str, topic: str) -> CommandMessage:
    """Decode one ``.../cmd`` payload; raises CommandError naming the topic and the problem."""
    try:
        text = payload.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise CommandError(f"{topic}: payload is not UTF-8") from None
    if text in COMMAND_KINDS:
        return CommandMessage(kind=text)  # type: ignore[arg-type]
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise CommandError(f"{topic}: payload is neither a command word {COMMAND_KINDS} nor JSON: {exc}") from None
    if not isinstance(data, dict):
        raise CommandError(f"{topic}: JSON payload must be an object, got {type(data).__name__}")
    try:
        cmd = CommandMessage.model_validate(data)
    except ValidationError as exc:
        raise CommandError(describe_validation_error(topic, exc)) from None
    if cmd.vehicle is not None and cmd.vehicle != vehicle:
        raise CommandError(f"{topic}: command names vehicle {cmd.vehicle!r}, this bridge serves {vehicle!r}")
    return cmd
