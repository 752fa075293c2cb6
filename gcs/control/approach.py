"""Approach generator of the layered controller (Section III-C, eq. 2).

A minimum-jerk reference p_r(t), v_r(t) runs from the pose at the waypoint
switch to the target; its feedforward velocity is faded out near the target by
alpha(rho) so the reference cannot keep injecting motion once the vehicle
should be braking and holding.
"""

from __future__ import annotations

import math

from gcs.types import Vec3

# Peak |s'(tau)| and |s''(tau)| of the quintic s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5.
MINJERK_PEAK_VEL = 1.875
MINJERK_PEAK_ACC = 10.0 / math.sqrt(3.0)  # 5.7735...


def min_jerk_profile(tau: float) -> tuple[float, float, float]:
    """Normalized minimum-jerk profile at tau = t/T.

    Returns (s, ds/dtau, d2s/dtau2) with s(0)=0, s(1)=1 and zero first and
    second derivatives at both ends; tau is clamped to [0, 1].
    """
    if tau <= 0.0:
        return 0.0, 0.0, 0.0
    if tau >= 1.0:
        return 1.0, 0.0, 0.0
    t2 = tau * tau
    s = t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
    u = 1.0 - tau
    ds = 30.0 * t2 * u * u
    dds = 60.0 * tau * u * (1.0 - 2.0 * tau)
    return s, ds, dds


def approach_duration(
    start: Vec3, goal: Vec3, v_xy_mps: float, v_z_mps: float, a_mps2: float, t_min_s: float
) -> float:
    """Shortest reference duration T (s) whose peak speeds and acceleration stay in bounds.

    Peak speed of a min-jerk move of length D in time T is 1.875 D / T; peak
    acceleration is 5.77 D / T^2.
    """
    d_xy = math.hypot(goal[0] - start[0], goal[1] - start[1])
    d_z = abs(goal[2] - start[2])
    d = math.hypot(d_xy, d_z)
    return max(
        t_min_s,
        MINJERK_PEAK_VEL * d_xy / v_xy_mps,
        MINJERK_PEAK_VEL * d_z / v_z_mps,
        math.sqrt(MINJERK_PEAK_ACC * d / a_mps2),
    )


def fade_alpha(rho: float, r_term: float, r_fade: float) -> float:
    """alpha(rho) of eq. (2): 0 for rho <= r_term, 1 for rho >= r_fade, smoothstep between.

    Monotone nondecreasing in rho; requires r_fade > r_term.
    """
    if rho <= r_term:
        return 0.0
    if rho >= r_fade:
        return 1.0
    x = (rho - r_term) / (r_fade - r_term)
    return x * x * (3.0 - 2.0 * x)


class MinJerkReference:
    """p_r(t), v_r(t) from ``start`` to ``goal`` over ``duration`` seconds."""

    __slots__ = ("start", "goal", "duration", "_d")

    def __init__(self, start: Vec3, goal: Vec3, duration: float) -> None:
        self.start = start
        self.goal = goal
        self.duration = duration
        self._d = (goal[0] - start[0], goal[1] - start[1], goal[2] - start[2])

    def at(self, t: float) -> tuple[Vec3, Vec3]:
        """(p_r, v_r) at time t since the waypoint switch."""
        T = self.duration
        if T <= 0.0 or t >= T:
            return self.goal, (0.0, 0.0, 0.0)
        s, ds, _ = min_jerk_profile(t / T)
        d = self._d
        p0 = self.start
        k = ds / T
        return (
            (p0[0] + d[0] * s, p0[1] + d[1] * s, p0[2] + d[2] * s),
            (d[0] * k, d[1] * k, d[2] * k),
        )
