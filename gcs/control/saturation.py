"""Saturation of the bounded command interface, and input bounding.

Every controller ends in :func:`saturate_velocity` and :func:`clamp`, so the
command is finite and within the vehicle's limits for any input. Inputs are
bounded first (:func:`bound_inputs`) so no product in the law can overflow.
"""

from __future__ import annotations

import math

from gcs.types import Observation, Vec3

# Nothing physical lies beyond these; they only keep the arithmetic finite.
POSITION_BOUND_M = 1.0e6
VELOCITY_BOUND_MPS = 1.0e3
ANGLE_BOUND_RAD = 1.0e6


def clamp(x: float, lo: float, hi: float) -> float:
    """Clamp to [lo, hi]; NaN maps to 0 clamped into the interval."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    if x != x:
        return min(max(0.0, lo), hi)
    return x


def saturate_velocity(ux: float, uy: float, uz: float, v_xy: float, v_z: float) -> tuple[float, float, float, bool]:
    """Horizontal norm clamp to v_xy, vertical clamp to v_z; returns (ux, uy, uz, saturated)."""
    n = math.hypot(ux, uy)
    sat = False
    if n > v_xy:
        k = v_xy / n
        ux *= k
        uy *= k
        sat = True
    elif n != n:
        ux = uy = 0.0
    if uz > v_z:
        uz = v_z
        sat = True
    elif uz < -v_z:
        uz = -v_z
        sat = True
    elif uz != uz:
        uz = 0.0
    return ux, uy, uz, sat


def _bound3(v: Vec3, lim: float) -> Vec3:
    return (clamp(v[0], -lim, lim), clamp(v[1], -lim, lim), clamp(v[2], -lim, lim))


def bound_inputs(obs: Observation) -> tuple[Vec3, Vec3, float, float] | None:
    """(position, velocity, yaw, yaw_rate) of ``obs`` clipped to finite physical bounds.

    Fast path: values already in bounds are returned untouched. Returns None if
    anything is NaN: there is no sensible command for an unknown state, and the
    controllers then hold (zero command) without touching their state.
    """
    p = obs.position
    v = obs.velocity
    yaw = obs.yaw
    r = obs.yaw_rate
    P = POSITION_BOUND_M
    V = VELOCITY_BOUND_MPS
    A = ANGLE_BOUND_RAD
    if (-P < p[0] < P and -P < p[1] < P and -P < p[2] < P
            and -V < v[0] < V and -V < v[1] < V and -V < v[2] < V
            and -A < yaw < A and -A < r < A):
        return p, v, yaw, r
    if any(x != x for x in (*p, *v, yaw, r)):
        return None
    return _bound3(p, P), _bound3(v, V), clamp(yaw, -A, A), clamp(r, -A, A)


def bound_position(p: Vec3) -> Vec3 | None:
    """A target position clipped to finite bounds; None if any coordinate is NaN."""
    P = POSITION_BOUND_M
    if -P < p[0] < P and -P < p[1] < P and -P < p[2] < P:
        return p
    if p[0] != p[0] or p[1] != p[1] or p[2] != p[2]:
        return None
    return _bound3(p, P)


def bound_angle(a: float) -> float:
    """An angle clipped to finite bounds (NaN gives 0)."""
    return clamp(a, -ANGLE_BOUND_RAD, ANGLE_BOUND_RAD)


def bound_dt(dt: float, max_dt: float) -> float:
    """dt clipped to [0, max_dt]; NaN or negative gives 0 (no integration)."""
    if 0.0 <= dt <= max_dt:
        return dt
    if dt > max_dt:
        return max_dt
    return 0.0
