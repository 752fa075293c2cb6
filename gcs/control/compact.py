"""Compact classical baseline: a PID on the target error with velocity damping.

    u = Kp e_t + I - Kd v_hat,          e_t = p_t - p (world)
    I' = Ki e_t          while u is not saturated and (|e_t| <= i_zone or |v| <= i_speed),
    I' = -K_aw I         while u saturates (conditional integration with bleed),
    |I| <= i_max

Anti-windup: the integral stops integrating and bleeds towards zero while the
command saturates (transit), only integrates inside the integration zone or
once the vehicle is nearly still (so the approach itself does not charge it,
which keeps overshoot low, while a steady drift that holds the vehicle outside
the zone is still integrated away), and the norm clamp bounds it. (Textbook
back-calculation, I' = K_aw (sat(u) - u), drives I far negative when the P
term alone exceeds the limit and then undershoots; we tried it.) the integral is kept across waypoint
switches because it mostly holds the steady wind. One fixed law everywhere: no
reference shaping, no fade-out, no supervisor. Tuned slow-ish with low
overshoot, which is what this class of controller is good at.
"""

from __future__ import annotations

import math

from gcs.control.frames import world_to_body
from gcs.control.goal import Goal, heading_rate
from gcs.control.params import CompactParams
from gcs.control.saturation import bound_dt, bound_inputs, saturate_velocity
from gcs.types import BodyVelocityCommand, ControllerState, Observation, Target


class CompactController:
    def __init__(self, params: CompactParams, name: str = "compact") -> None:
        self.params = params
        self.name = name
        p = params
        self._kp, self._ki, self._kd = p.kp_per_s, p.ki_per_s2, p.kd
        self._imax, self._kaw = p.i_max_mps, p.k_aw_per_s
        self._izone2 = p.i_zone_m * p.i_zone_m
        self._ispeed2 = p.i_speed_mps * p.i_speed_mps
        self._vxy, self._vz, self._rmax, self._max_dt = p.v_max_xy_mps, p.v_max_z_mps, p.yaw_rate_max_radps, p.max_dt_s
        self._kyaw, self._kdyaw = p.kp_yaw_per_s, p.kd_yaw
        self._ix = self._iy = self._iz = 0.0
        self._goal = Goal()

    def reset(self, obs: Observation, target: Target) -> None:
        self._goal.set(target)

    def step(self, obs: Observation, target: Target, dt: float) -> BodyVelocityCommand:
        if not self._goal.is_current(target):
            self.reset(obs, target)
        inputs = bound_inputs(obs)
        goal = self._goal.position
        if inputs is None or goal is None:
            return BodyVelocityCommand(0.0, 0.0, 0.0, 0.0)
        (px, py, pz), (vx, vy, vz), yaw, yaw_rate = inputs
        dt = bound_dt(dt, self._max_dt)
        ex, ey, ez = goal[0] - px, goal[1] - py, goal[2] - pz
        kp, kd = self._kp, self._kd
        ux = kp * ex + self._ix - kd * vx
        uy = kp * ey + self._iy - kd * vy
        uz = kp * ez + self._iz - kd * vz
        sx, sy, sz, saturated = saturate_velocity(ux, uy, uz, self._vxy, self._vz)

        # integral: conditional integration with bleed while saturated, then the norm clamp
        if saturated:
            k = math.exp(-self._kaw * dt)
            ix, iy, iz = self._ix * k, self._iy * k, self._iz * k
        elif ex * ex + ey * ey + ez * ez <= self._izone2 or vx * vx + vy * vy + vz * vz <= self._ispeed2:
            ki = self._ki * dt
            ix, iy, iz = self._ix + ki * ex, self._iy + ki * ey, self._iz + ki * ez
        else:
            ix, iy, iz = self._ix, self._iy, self._iz
        n = math.sqrt(ix * ix + iy * iy + iz * iz)
        if n > self._imax:
            k = self._imax / n
            ix, iy, iz = ix * k, iy * k, iz * k
        self._ix, self._iy, self._iz = ix, iy, iz

        r = heading_rate(self._goal.yaw, yaw, yaw_rate, self._kyaw, self._kdyaw, self._rmax)
        bx, by = world_to_body(sx, sy, yaw)
        return BodyVelocityCommand(bx, by, sz, r)

    @property
    def state(self) -> ControllerState:
        g = self._goal.position or (0.0, 0.0, 0.0)
        return ControllerState("-", 1.0, g, (-self._ix, -self._iy, -self._iz))
