"""The reduced plant of eq. (1) with the delays, limits and noise real loops add.

    p' = v,    tau v' = -v + sat(v_cmd) + d(t)

integrated exactly over each substep (first-order hold of d and the command).
The body-frame command is rotated to the world frame with the vehicle's true
heading at the moment it takes effect, like an onboard velocity loop does.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass

from gcs.sim.disturbance import Scenario
from gcs.sim.params import PlantParams
from gcs.types import BodyVelocityCommand, Observation, Vec3


@dataclass(frozen=True, slots=True)
class TrueState:
    t: float
    position: Vec3
    velocity: Vec3
    yaw: float
    yaw_rate: float


def wrap_angle(a: float) -> float:
    """Wrap to (-pi, pi]."""
    return math.atan2(math.sin(a), math.cos(a))


class Plant:
    """Deterministic from (params, scenario, seed); time starts at 0."""

    def __init__(
        self,
        params: PlantParams,
        scenario: Scenario,
        seed: int = 0,
        position: Vec3 = (0.0, 0.0, 0.0),
        yaw: float = 0.0,
    ) -> None:
        self.params = params
        self.scenario = scenario
        self._rng = random.Random(f"plant-noise:{seed}")
        self.t = 0.0
        self._p = list(position)
        self._v = [0.0, 0.0, 0.0]
        self._yaw = yaw
        self._r = 0.0
        self.grounded = False  # World sets this; frozen on the ground
        self._wind_t0 = 0.0  # the scenario's own clock starts here
        self._h = params.substep_s
        self._ax = math.exp(-self._h / params.tau_xy_s)
        self._az = math.exp(-self._h / params.tau_z_s)
        self._ar = math.exp(-self._h / params.tau_yaw_s)
        self._cmd_delay = params.cmd_delay_s + scenario.extra_cmd_delay_s
        self._obs_delay = params.obs_delay_s + scenario.extra_obs_delay_s
        self._pending: deque[tuple[float, BodyVelocityCommand]] = deque()
        self._cmd = BodyVelocityCommand.zero()
        # history for the delayed observation: bounded to the delay plus margin
        n = int(math.ceil(self._obs_delay / self._h)) + 4
        self._hist: deque[tuple[float, float, float, float, float, float, float, float, float]] = deque(maxlen=n)
        self._record()

    # -- inputs -----------------------------------------------------------
    def set_command(self, cmd: BodyVelocityCommand) -> None:
        """Issue a command now; it takes effect after the command delay."""
        if self._cmd_delay <= 0.0:
            self._cmd = cmd
        else:
            self._pending.append((self.t + self._cmd_delay, cmd))

    def teleport(self, position: Vec3, yaw: float | None = None) -> None:
        """Place the vehicle (used by emulators for the ground state); resets velocity."""
        self._p = list(position)
        self._v = [0.0, 0.0, 0.0]
        self._r = 0.0
        if yaw is not None:
            self._yaw = yaw
        self._hist.clear()
        self._record()

    # -- integration -------------------------------------------------------
    def advance_to(self, t_end: float) -> None:
        h = self._h
        while self.t + 0.5 * h <= t_end:
            self._substep(h)
        if t_end - self.t > 1e-9:
            # a final partial step keeps arbitrary control periods exact
            self._substep(t_end - self.t)

    def _substep(self, h: float) -> None:
        pr = self.params
        pend = self._pending
        while pend and pend[0][0] <= self.t + 1e-12:
            self._cmd = pend.popleft()[1]
        if h == self._h:
            ax, az, ar = self._ax, self._az, self._ar
        else:
            ax = math.exp(-h / pr.tau_xy_s)
            az = math.exp(-h / pr.tau_z_s)
            ar = math.exp(-h / pr.tau_yaw_s)
        p, v = self._p, self._v
        if self.grounded:
            v[0] = v[1] = v[2] = 0.0
            self._r = 0.0
            self.t += h
            self._record()
            return
        c = self._cmd
        # saturation of the command interface (horizontal norm, vertical, yaw rate)
        bx, by = c.vx, c.vy
        n = math.hypot(bx, by)
        if n > pr.v_max_xy_mps:
            s = pr.v_max_xy_mps / n
            bx *= s
            by *= s
        uz = min(pr.v_max_z_mps, max(-pr.v_max_z_mps, c.vz))
        ur = min(pr.yaw_rate_max_radps, max(-pr.yaw_rate_max_radps, c.yaw_rate))
        cy, sy = math.cos(self._yaw), math.sin(self._yaw)
        ux = cy * bx - sy * by
        uy = sy * bx + cy * by
        w = self.scenario.wind(self.t + 0.5 * h - self._wind_t0)
        k = pr.wind_coupling
        # exact solution of tau v' = -v + u + d over h, and of p' = v
        for i, (u, a, tau) in enumerate(((ux + k * w[0], ax, pr.tau_xy_s),
                                         (uy + k * w[1], ax, pr.tau_xy_s),
                                         (uz + k * w[2], az, pr.tau_z_s))):
            dv = v[i] - u
            p[i] += u * h + dv * tau * (1.0 - a)
            v[i] = u + dv * a
        dr = self._r - ur
        self._yaw = wrap_angle(self._yaw + ur * h + dr * pr.tau_yaw_s * (1.0 - ar))
        self._r = ur + dr * ar
        if p[2] < 0.0:  # the floor
            p[2] = 0.0
            if v[2] < 0.0:
                v[2] = 0.0
        self.t += h
        self._record()

    def _record(self) -> None:
        p, v = self._p, self._v
        self._hist.append((self.t, p[0], p[1], p[2], v[0], v[1], v[2], self._yaw, self._r))

    # -- outputs -----------------------------------------------------------
    def truth(self) -> TrueState:
        p, v = self._p, self._v
        return TrueState(self.t, (p[0], p[1], p[2]), (v[0], v[1], v[2]), self._yaw, self._r)

    def wind_now(self) -> Vec3:
        return self.scenario.wind(self.t - self._wind_t0)

    def restart_disturbance(self, scenario: Scenario | None = None) -> None:
        """Start the (given or current) scenario's clock now: each trial meets its gusts afresh.

        Delays stay those the plant was built with.
        """
        if scenario is not None:
            self.scenario = scenario
        self._wind_t0 = self.t

    def observe(self) -> Observation:
        """The state as a sensor sees it: read at a fixed delay offset, with noise."""
        target_t = self.t - self._obs_delay
        sample = self._hist[0]
        for rec in reversed(self._hist):
            if rec[0] <= target_t + 1e-9:
                sample = rec
                break
        pr, g = self.params, self._rng.gauss
        sp, sv, syaw = pr.pos_noise_std_m, pr.vel_noise_std_mps, pr.yaw_noise_std_rad
        t, px, py, pz, vx, vy, vz, yaw, r = sample
        return Observation(
            t=self.t,
            position=(px + g(0.0, sp), py + g(0.0, sp), pz + g(0.0, sp)) if sp else (px, py, pz),
            velocity=(vx + g(0.0, sv), vy + g(0.0, sv), vz + g(0.0, sv)) if sv else (vx, vy, vz),
            yaw=wrap_angle(yaw + g(0.0, syaw)) if syaw else yaw,
            yaw_rate=r,
        )
