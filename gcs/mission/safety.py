"""Safety rules applied in the GCS before anything is sent (DESIGN.md §8)."""

from __future__ import annotations

import math

from gcs.mission.model import Geofence, Limits
from gcs.types import BodyVelocityCommand, Vec3


def limit_command(cmd: BodyVelocityCommand, limits: Limits) -> BodyVelocityCommand:
    """Clamp to the mission's speed limits; a non-finite command becomes a hover."""
    if not cmd.is_finite():
        return BodyVelocityCommand.zero()
    vx, vy = cmd.vx, cmd.vy
    n = math.hypot(vx, vy)
    if n > limits.max_xy_speed_mps:
        s = limits.max_xy_speed_mps / n
        vx, vy = vx * s, vy * s
    vz = max(-limits.max_z_speed_mps, min(limits.max_z_speed_mps, cmd.vz))
    r = max(-limits.max_yaw_rate_radps, min(limits.max_yaw_rate_radps, cmd.yaw_rate))
    return BodyVelocityCommand(vx, vy, vz, r)


def fence_command(cmd: BodyVelocityCommand, position: Vec3, yaw: float, fence: Geofence) -> BodyVelocityCommand:
    """Cap the velocity towards each fence face so the vehicle can stop at the face.

    Towards a face at distance d the world-frame speed is limited to
    d / brake_time_s (zero at or beyond the face); motion back inside and
    along the faces is untouched.
    """
    c, s = math.cos(yaw), math.sin(yaw)
    w = [c * cmd.vx - s * cmd.vy, s * cmd.vx + c * cmd.vy, cmd.vz]
    brake = fence.brake_time_s
    changed = False
    for k in range(3):
        if w[k] > 0.0:
            cap = max(0.0, (fence.max[k] - position[k]) / brake)
            if w[k] > cap:
                w[k] = cap
                changed = True
        elif w[k] < 0.0:
            cap = max(0.0, (position[k] - fence.min[k]) / brake)
            if -w[k] > cap:
                w[k] = -cap
                changed = True
    if not changed:
        return cmd
    return BodyVelocityCommand(c * w[0] + s * w[1], -s * w[0] + c * w[1], w[2], cmd.yaw_rate)


def fence_breached(position: Vec3, fence: Geofence) -> bool:
    """True when the vehicle is further outside than the breach margin: land."""
    return not fence.contains(position, margin=fence.breach_margin_m)
