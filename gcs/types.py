"""Value types shared by every layer.

Frames (see docs/CONTRACTS.md): world is ENU-like (x forward of the room,
y left, z up), metres, radians, yaw counter-clockwise positive. Body is the
yaw-aligned FLU frame. Everything here is plain floats so the control hot path
never touches numpy for 3-vectors.
"""

from __future__ import annotations

from dataclasses import dataclass

Vec3 = tuple[float, float, float]

ZERO3: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class Observation:
    """What the controller sees at one step (world frame)."""

    t: float  # s, on the clock of whoever produced it
    position: Vec3  # m
    velocity: Vec3  # m/s
    yaw: float  # rad, CCW positive
    yaw_rate: float = 0.0  # rad/s


@dataclass(frozen=True, slots=True)
class Target:
    """An active waypoint: position (world, m) and heading (rad)."""

    position: Vec3
    yaw: float = 0.0


@dataclass(frozen=True, slots=True)
class BodyVelocityCommand:
    """Outer-loop command: yaw-aligned body FLU velocity (m/s) and yaw rate (rad/s, CCW+)."""

    vx: float
    vy: float
    vz: float
    yaw_rate: float

    @staticmethod
    def zero() -> "BodyVelocityCommand":
        return BodyVelocityCommand(0.0, 0.0, 0.0, 0.0)

    def is_finite(self) -> bool:
        return all(v == v and abs(v) != float("inf") for v in (self.vx, self.vy, self.vz, self.yaw_rate))


@dataclass(frozen=True, slots=True)
class ControllerState:
    """Read-only view of a controller's internals for logging.

    mode is "T", "C" or "S" for the layered supervisor; baselines report "-".
    """

    mode: str
    fade: float  # alpha(rho) in [0, 1]; 1.0 for controllers without fade-out
    reference: Vec3  # approach reference position p_r (world, m)
    bias: Vec3  # persistent-bias estimate d_hat (world, m/s)
