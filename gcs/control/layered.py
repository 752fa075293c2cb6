"""The layered outer-loop controller (Section III of the paper).

One step, in the order the paper builds it:

1. approach reference p_r(t), v_r(t): minimum jerk from the pose at the
   waypoint switch to the target (:mod:`gcs.control.approach`);
2. fade-out v_ref = alpha(rho) v_r, rho = |p_t - p| (eq. 2);
3. supervisor mode sigma in {T, C, S} with blended weights (eqs. 5-6,
   :mod:`gcs.control.supervisor`);
4. persistent-bias state d_hat (eq. 3b, :mod:`gcs.control.bias_state`)
   driven by e_p = p_r - p, integrated with full gain in C and S, slowed by
   bias_transit_scale in T, and frozen while the command is saturated
   (anti-windup). Integrating somewhat in T matters: with a frozen bias a
   steady drift d > Kp_T r_in would park the vehicle outside r_in for ever;
5. translational law (eq. 3) with the terminal term (eq. 4):
       v_cmd = v_ref + Kp(sigma) e_p - Kd(sigma) v_hat + v_dist + v_term(sigma)
       v_term = w_C (K_C e_t - K_Cv v_hat) + w_S (K_S e_t - K_Sv v_hat)
   where e_p = p_r - p, e_t = p_t - p, v_dist = -d_hat and every
   mode-dependent gain is the weight-blended sum over modes;
6. yaw channel: wrapped error with damping, authority scaled down while
   capture is active, bounded rate;
7. saturation (horizontal norm, vertical, yaw rate), world -> body rotation,
   and a bound on the per-step change of the body command, so the command
   stays continuous across mode switches and waypoint switches.

The step is plain floats and ``math``: parameters are copied out of the
pydantic model at construction.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from gcs.control.approach import MinJerkReference, approach_duration, fade_alpha
from gcs.control.bias_state import BiasState
from gcs.control.frames import world_to_body, wrap_angle
from gcs.control.params import LayeredParams
from gcs.control.saturation import bound_angle, bound_dt, bound_inputs, bound_position, saturate_velocity
from gcs.control.supervisor import TRANSIT, Supervisor
from gcs.types import BodyVelocityCommand, ControllerState, Observation, Target, Vec3

if TYPE_CHECKING:
    from gcs.control.bias_map import TargetBiasMap


class LayeredController:
    """Layered terminal controller; see the module docstring for the law."""

    def __init__(self, params: LayeredParams, bias_map: TargetBiasMap | None = None, name: str | None = None) -> None:
        self.params = params
        self.name = name or ("layered+map" if bias_map is not None else "layered")
        self.bias_map = bias_map  # TargetBiasMap (benchmark-only extension) or None
        p = params
        # limits
        self._vxy = p.v_max_xy_mps
        self._vz = p.v_max_z_mps
        self._rmax = p.yaw_rate_max_radps
        self._max_dt = p.max_dt_s
        self._jump = p.max_cmd_jump_mps
        # approach
        self._r_term = p.r_term_m
        self._r_fade = p.r_fade_m
        # per-mode gains (T, C, S)
        self._kp = (p.kp_transit_per_s, p.kp_capture_per_s, p.kp_settle_per_s)
        self._kd = (p.kd_transit, p.kd_capture, p.kd_settle)
        self._kc, self._kcv = p.k_capture_per_s, p.k_capture_v
        self._ks, self._ksv = p.k_settle_per_s, p.k_settle_v
        self._bias_t = p.bias_transit_scale
        self._kyaw, self._kdyaw, self._yaw_c = p.kp_yaw_per_s, p.kd_yaw, p.yaw_capture_scale
        self.bias = BiasState(p.lambda_bias_per_s, p.gamma_bias_per_s2, p.bias_max_mps)
        self.supervisor = Supervisor(
            r_in=p.r_in_m, r_s=p.r_settle_m, s_s=p.s_settle_mps, T_s=p.T_settle_s,
            r_out=p.r_out_m, s_out=p.s_out_mps, r_far=p.r_far_m, blend_time=p.blend_time_s,
        )
        # run state
        self._target_raw: Vec3 | None = None
        self._goal: Vec3 | None = None
        self._goal_yaw = 0.0
        self._ref: MinJerkReference | None = None
        self._t = 0.0
        self._alpha = 1.0
        self._pr: Vec3 = (0.0, 0.0, 0.0)
        self._prev = (0.0, 0.0, 0.0)  # last body command (vx, vy, vz)
        self._saturated = False

    # ------------------------------------------------------------------ API
    def reset(self, obs: Observation, target: Target) -> None:
        """New active waypoint: plan the approach from the current pose (eq. 2) and start in T.

        The bias estimate is kept (the wind outlives a waypoint) unless
        bias_keep_on_reset is off; ``layered+map`` seeds it from the map instead.
        The last command is kept too, so the rate bound spans the switch.
        """
        self._target_raw = target.position
        goal = bound_position(target.position)
        self._goal = goal
        self._goal_yaw = bound_angle(target.yaw)
        start = bound_position(obs.position)
        self._t = 0.0
        self.supervisor.reset(TRANSIT)
        if not self.params.bias_keep_on_reset:
            self.bias.set((0.0, 0.0, 0.0))
        if goal is None or start is None:
            self._ref = None
            return
        self._plan(start, goal)
        if self.bias_map is not None:
            self.bias.set(self.bias_map.lookup(goal))

    def _plan(self, start: Vec3, goal: Vec3) -> None:
        p = self.params
        T = approach_duration(start, goal, p.v_approach_xy_mps, p.v_approach_z_mps, p.a_approach_mps2,
                              p.T_approach_min_s)
        self._ref = MinJerkReference(start, goal, T)
        self._t = 0.0
        self._pr = start

    def step(self, obs: Observation, target: Target, dt: float) -> BodyVelocityCommand:
        """One control step (eqs. 2-6); returns the saturated body FLU command."""
        if target.position != self._target_raw:
            self.reset(obs, target)  # a caller that forgot reset still gets a planned approach
        inputs = bound_inputs(obs)
        goal = self._goal
        if inputs is None or goal is None:
            return self._hold()
        (px, py, pz), (vx, vy, vz), yaw, yaw_rate = inputs
        dt = bound_dt(dt, self._max_dt)
        tx, ty, tz = goal

        if self._ref is None:  # the pose at reset was unusable (NaN): plan from here
            self._plan((px, py, pz), goal)

        # 1-2. approach reference and fade-out
        self._t += dt
        (prx, pry, prz), (vrx, vry, vrz) = self._ref.at(self._t)
        etx, ety, etz = tx - px, ty - py, tz - pz
        rho = math.sqrt(etx * etx + ety * ety + etz * etz)
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        alpha = fade_alpha(rho, self._r_term, self._r_fade)
        self._alpha = alpha

        # 3. supervisor and authority weights
        sup = self.supervisor
        was = sup.mode
        mode = sup.update(rho, speed, dt)
        if mode == TRANSIT and was != TRANSIT:
            # C -> T (rho > r_far): re-approach from where the vehicle is now
            self._plan((px, py, pz), goal)
            prx, pry, prz = px, py, pz
            vrx = vry = vrz = 0.0
        self._pr = (prx, pry, prz)
        wt, wc, ws = sup.w_t, sup.w_c, sup.w_s
        kpt, kpc, kps = self._kp
        kdt, kdc, kds = self._kd
        kp = wt * kpt + wc * kpc + ws * kps
        kt = wc * self._kc + ws * self._ks
        kv = wt * kdt + wc * kdc + ws * kds + wc * self._kcv + ws * self._ksv

        # 4. persistent bias on e_p = p_r - p, the paper's eq. (3b) input (it equals
        # e_t once the reference has arrived); frozen while saturated (anti-windup)
        epx, epy, epz = prx - px, pry - py, prz - pz
        b = self.bias
        if not self._saturated:
            b.update(epx, epy, epz, dt, wt * self._bias_t + wc + ws)

        # 5. translational law, world frame
        ux = alpha * vrx + kp * epx + kt * etx - kv * vx - b.x
        uy = alpha * vry + kp * epy + kt * ety - kv * vy - b.y
        uz = alpha * vrz + kp * epz + kt * etz - kv * vz - b.z
        ux, uy, uz, self._saturated = saturate_velocity(ux, uy, uz, self._vxy, self._vz)

        # 6. yaw channel
        r = (self._kyaw * wrap_angle(self._goal_yaw - yaw) - self._kdyaw * yaw_rate) * (wt + ws + wc * self._yaw_c)
        rmax = self._rmax
        r = rmax if r > rmax else (-rmax if r < -rmax else r)

        # 7. world -> body, then bound the per-step change of the command
        bx, by = world_to_body(ux, uy, yaw)
        qx, qy, qz = self._prev
        jx, jy, jz = bx - qx, by - qy, uz - qz
        jn = math.sqrt(jx * jx + jy * jy + jz * jz)
        if jn > self._jump:
            k = self._jump / jn
            bx, by, uz = qx + jx * k, qy + jy * k, qz + jz * k
        self._prev = (bx, by, uz)
        return BodyVelocityCommand(bx, by, uz, r)

    def _hold(self) -> BodyVelocityCommand:
        """Unknown state (NaN pose or target): hover, and restart rate limiting from zero."""
        self._prev = (0.0, 0.0, 0.0)
        return BodyVelocityCommand(0.0, 0.0, 0.0, 0.0)

    @property
    def state(self) -> ControllerState:
        b = self.bias
        return ControllerState(self.supervisor.mode, self._alpha, self._pr, (b.x, b.y, b.z))

    @property
    def last_command_saturated(self) -> bool:
        return self._saturated
