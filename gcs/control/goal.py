"""The active target as the baselines hold it, and their shared heading law."""

from __future__ import annotations

from gcs.control.frames import wrap_angle
from gcs.control.saturation import bound_angle, bound_position
from gcs.types import Target, Vec3


class Goal:
    """The target position/heading, bounded once per waypoint switch."""

    __slots__ = ("raw", "position", "yaw")

    def __init__(self) -> None:
        self.raw: Vec3 | None = None  # the target as given, to notice a switch
        self.position: Vec3 | None = None  # bounded; None when the target is not finite
        self.yaw = 0.0

    def set(self, target: Target) -> None:
        self.raw = target.position
        self.position = bound_position(target.position)
        self.yaw = bound_angle(target.yaw)

    def is_current(self, target: Target) -> bool:
        return target.position == self.raw


def heading_rate(goal_yaw: float, yaw: float, yaw_rate: float, kp: float, kd: float, rmax: float) -> float:
    """Yaw-rate command: wrapped heading error with rate damping, bounded to ±rmax (rad/s)."""
    r = kp * wrap_angle(goal_yaw - yaw) - kd * yaw_rate
    return rmax if r > rmax else (-rmax if r < -rmax else r)
