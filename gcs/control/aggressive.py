"""Aggressive fast-approach baseline: high P gain straight at the target.

    u = Kp e_t - Kd v_hat,   e_t = p_t - p (world), saturated at the speed limit

High authority, little damping, no reference shaping, no integral and no
terminal logic: fast to arrive, prone to overshoot and rebound, and left with
a steady offset (d / Kp) under a persistent disturbance.
"""

from __future__ import annotations

from gcs.control.frames import world_to_body
from gcs.control.goal import Goal, heading_rate
from gcs.control.params import AggressiveParams
from gcs.control.saturation import bound_inputs, saturate_velocity
from gcs.types import BodyVelocityCommand, ControllerState, Observation, Target


class AggressiveController:
    def __init__(self, params: AggressiveParams, name: str = "aggressive") -> None:
        self.params = params
        self.name = name
        p = params
        self._kp, self._kd = p.kp_per_s, p.kd
        self._vxy, self._vz, self._rmax = p.v_max_xy_mps, p.v_max_z_mps, p.yaw_rate_max_radps
        self._kyaw, self._kdyaw = p.kp_yaw_per_s, p.kd_yaw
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
        kp, kd = self._kp, self._kd
        ux = kp * (goal[0] - px) - kd * vx
        uy = kp * (goal[1] - py) - kd * vy
        uz = kp * (goal[2] - pz) - kd * vz
        ux, uy, uz, _ = saturate_velocity(ux, uy, uz, self._vxy, self._vz)
        r = heading_rate(self._goal.yaw, yaw, yaw_rate, self._kyaw, self._kdyaw, self._rmax)
        bx, by = world_to_body(ux, uy, yaw)
        return BodyVelocityCommand(bx, by, uz, r)

    @property
    def state(self) -> ControllerState:
        g = self._goal.position or (0.0, 0.0, 0.0)
        return ControllerState("-", 1.0, g, (0.0, 0.0, 0.0))
