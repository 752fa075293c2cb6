"""Frame helpers for the controllers (pure, plain floats).

World is ENU-like (x forward of the room, y left, z up); the command frame is
the yaw-aligned body FLU frame (docs/CONTRACTS.md).
"""

from __future__ import annotations

import math

_TWO_PI = 2.0 * math.pi


def world_to_body(vx: float, vy: float, yaw: float) -> tuple[float, float]:
    """Rotate a horizontal world vector into the yaw-aligned body frame.

    vx_b =  cos(psi) vx + sin(psi) vy
    vy_b = -sin(psi) vx + cos(psi) vy
    """
    c = math.cos(yaw)
    s = math.sin(yaw)
    return c * vx + s * vy, -s * vx + c * vy


def body_to_world(vx_b: float, vy_b: float, yaw: float) -> tuple[float, float]:
    """Inverse of :func:`world_to_body`."""
    c = math.cos(yaw)
    s = math.sin(yaw)
    return c * vx_b - s * vy_b, s * vx_b + c * vy_b


def wrap_angle(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (a + math.pi) % _TWO_PI - math.pi
