"""The telemetry-sink interface the runtime feeds every control tick.

Adding a sink (log, rerun, MQTT, ...) touches no control or adapter code.
Rule for implementers: ``on_tick``/``on_event`` are called synchronously from
the control loop and must return in microseconds: put the record in a bounded
queue and drain it elsewhere (task or thread); when the queue is full, drop and
count (``dropped``) rather than stall.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Protocol, runtime_checkable

from gcs.types import Vec3


@dataclass(frozen=True, slots=True)
class TickRecord:
    """Everything one control tick knew and did. World frame unless noted."""

    t: float  # s since run start, runtime clock
    run_id: str
    vehicle: str
    controller: str
    trial: int  # repetition index within the mission (0-based)
    waypoint: int  # index of the active waypoint within its segment list, -1 when none
    segment: int  # global segment counter within the run (0-based), -1 when none
    position: Vec3  # measured (as used by the controller)
    yaw: float
    velocity: Vec3  # estimate used by the controller
    target: Vec3
    target_yaw: float
    reference: Vec3  # approach reference p_r
    command: tuple[float, float, float, float]  # body vx, vy, vz (m/s), yaw_rate (rad/s) as sent
    mode: str  # T/C/S or "-"; "HOLD" when the safety layer overrides
    fade: float
    bias: Vec3
    e_pos: float  # ||p_t - p||, m
    e_yaw: float  # |wrap(psi - psi_t)|, rad
    pose_age: float  # s since the pose used was received
    link_ok: bool
    pose_ok: bool
    true_position: Vec3 | None = None  # ground truth when known (sim/emulators)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True, slots=True)
class Event:
    """A mission or safety event (takeoff, waypoint_start, waypoint_done, stale_pose, land, abort, ...)."""

    t: float
    run_id: str
    kind: str
    data: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@runtime_checkable
class TelemetrySink(Protocol):
    name: str

    async def __aenter__(self) -> "TelemetrySink": ...

    async def __aexit__(self, *exc: object) -> None:
        """Flush and close; called even when the flight aborts."""

    def on_tick(self, rec: TickRecord) -> None: ...

    def on_event(self, ev: Event) -> None: ...

    @property
    def dropped(self) -> int: ...


class SinkBase:
    """No-op defaults for in-process sinks that keep no queue (recorders, hooks, status lines).

    Sinks with their own I/O (run log, rerun, MQTT) implement the protocol in full.
    """

    name = "sink"

    async def __aenter__(self):
        return self

    async def __aexit__(self, *exc: object) -> None:
        return None

    def on_tick(self, rec: TickRecord) -> None:
        return None

    def on_event(self, ev: Event) -> None:
        return None

    @property
    def dropped(self) -> int:
        return 0
