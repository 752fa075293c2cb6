"""The two interfaces every adapter implements: a Vehicle and a PoseSource.

Shaped like httpx transports: the runtime only ever talks to these; the real
adapters (Tello UDP, MAVSDK), the in-process simulated vehicle and the test
doubles implement them, and the sequencer never knows which one it has.

Units and frames at this boundary are ours (world ENU-like, body FLU, metres,
radians); adapters convert from their native frames before anything gets here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from gcs.types import BodyVelocityCommand, Vec3


@dataclass(frozen=True, slots=True)
class PoseSample:
    """One pose measurement in the world frame.

    t_arrival is on the runtime's clock (Clock.now()) when the sample reached
    us; t_source is the producer's own timestamp or frame time if it has one.
    """

    t_arrival: float
    position: Vec3  # m, world
    yaw: float  # rad, CCW+
    velocity: Vec3 | None = None  # m/s world, if the source measures it
    t_source: float | None = None
    frame: int | None = None
    occluded: bool = False


@dataclass(frozen=True, slots=True)
class VehicleStatus:
    """Health as last seen by the adapter; ages are on the runtime clock, seconds."""

    connected: bool
    battery_pct: float | None = None
    flying: bool = False
    armed: bool = False
    link_age_s: float | None = None  # time since the vehicle was last heard
    mode: str = ""  # adapter-specific flight mode name, for logs
    extra: dict[str, float | int | str] = field(default_factory=dict)


class VehicleError(RuntimeError):
    """A vehicle refused or failed a command (the message says which and why)."""


@runtime_checkable
class Vehicle(Protocol):
    """A vehicle that accepts body-frame velocity + yaw-rate commands.

    Lifecycle: ``async with vehicle:`` connects (``__aenter__``) and always
    releases sockets on exit. Nothing starts in ``__init__``.
    """

    name: str

    async def __aenter__(self) -> "Vehicle": ...

    async def __aexit__(self, *exc: object) -> None: ...

    async def status(self) -> VehicleStatus:
        """Fresh health (may query the vehicle, e.g. ``battery?``)."""

    async def takeoff(self) -> None:
        """Take off and return once airborne and ready for velocity commands."""

    def send_velocity(self, cmd: BodyVelocityCommand) -> None:
        """Latest-value-wins velocity command; never blocks the control loop.

        The adapter streams it at its own rate (Tello rc, MAVLink setpoints)
        and keeps the vehicle's link alive.
        """

    async def hold(self) -> None:
        """Zero velocity now (hover in place)."""

    async def land(self) -> None:
        """Land and return once landed (or once the land command is confirmed)."""

    async def emergency(self) -> None:
        """Stop motors immediately (best effort, may get no reply)."""


@runtime_checkable
class PoseSource(Protocol):
    """Pushes pose samples into whatever the runtime gives it.

    ``async with source:`` starts receiving; ``latest()`` is the newest sample
    (newest-frame-wins) or None. Sources also keep counters for health logs.
    """

    name: str

    async def __aenter__(self) -> "PoseSource": ...

    async def __aexit__(self, *exc: object) -> None: ...

    def latest(self) -> PoseSample | None: ...

    def subscribe(self, callback: "PoseCallback") -> None:
        """Call ``callback(sample)`` for every accepted sample, in arrival order."""

    @property
    def counters(self) -> dict[str, int]:
        """e.g. {"received": n, "malformed": n, "frame_gaps": n, "occluded": n}."""


class PoseCallback(Protocol):
    def __call__(self, sample: PoseSample) -> None: ...
