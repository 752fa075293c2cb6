"""Aggressive fast-approach baseline: high P gain straight at the target.

    u = Kp e_t - Kd v_hat,   e_t = p_t - p (world), saturated at the speed limit

High authority, little damping, no reference shaping, no integral and no
terminal logic: fast to arrive, prone to overshoot and rebound, and left with
a steady offset (d / Kp) under a persistent disturbance.
"""

from __future__ import annotations

from gcs.control.frames import world_to_body, wrap_angle
from gcs.control.params import AggressiveParams
from gcs.control.saturation import bound_angle, bound_inputs, bound_position, saturate_velocity
from gcs.types import BodyVelocityCommand, ControllerState, Observation, Target, Vec3


class AggressiveController:
    def __init__(self, params: AggressiveParams, name: str = "aggressive") -> None:
        self.params = params
        self.name = name
        p = params
        self._kp, self._kd = p.kp_per_s, p.kd
        self._vxy, self._vz, self._rmax = p.v_max_xy_mps, p.v_max_z_mps, p.yaw_rate_max_radps
        self._kyaw, self._kdyaw = p.kp_yaw_per_s, p.kd_yaw
        self._target_raw: Vec3 | None = None
        self._goal: Vec3 | None = None
        self._goal_yaw = 0.0

    def reset(self, obs: Observation, target: Target) -> None:
        self._target_raw = target.position
        self._goal = bound_position(target.position)
        self._goal_yaw = bound_angle(target.yaw)

    def step(self, obs: Observation, target: Target, dt: float) -> BodyVelocityCommand:
        if target.position != self._target_raw:
            self.reset(obs, target)
        inputs = bound_inputs(obs)
        goal = self._goal
        if inputs is None or goal is None:
            return BodyVelocityCommand(0.0, 0.0, 0.0, 0.0)
        (px, py, pz), (vx, vy, vz), yaw, yaw_rate = inputs
        kp, kd = self._kp, self._kd
        ux = kp * (goal[0] - px) - kd * vx
        uy = kp * (goal[1] - py) - kd * vy
        uz = kp * (goal[2] - pz) - kd * vz
        ux, uy, uz, _ = saturate_velocity(ux, uy, uz, self._vxy, self._vz)
        r = self._kyaw * wrap_angle(self._goal_yaw - yaw) - self._kdyaw * yaw_rate
        rmax = self._rmax
        r = rmax if r > rmax else (-rmax if r < -rmax else r)
        bx, by = world_to_body(ux, uy, yaw)
        return BodyVelocityCommand(bx, by, uz, r)

    @property
    def state(self) -> ControllerState:
        g = self._goal or (0.0, 0.0, 0.0)
        return ControllerState("-", 1.0, g, (0.0, 0.0, 0.0))
