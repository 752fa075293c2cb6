"""T/C/S supervisor of the layered controller (Section III-D, eqs. 5-6).

Modes: T (transit), C (capture), S (settle).

- T -> C when rho <= r_in; the rebound flag b is set on that first entry.
- While b = 1 the mode stays C even if rho grows past r_in (rebound or
  gust-driven re-separation after an apparent arrival), unless rho > r_far,
  which returns to T (C -> T of eq. 6) and clears b.
- C -> S once rho <= r_s and s <= s_s have held together for T_h >= T_s
  (dwell timer).
- S -> C if rho > r_out or s > s_out (hysteresis: r_out > r_s, s_out > s_s).

Authority is not switched: each mode has a weight that ramps towards its
indicator at 1/blend_time per second, and the law blends gains by the weights.
"""

from __future__ import annotations

TRANSIT = "T"
CAPTURE = "C"
SETTLE = "S"


class Supervisor:
    __slots__ = (
        "r_in", "r_s", "s_s", "T_s", "r_out", "s_out", "r_far", "blend_time",
        "mode", "rebound", "dwell", "w_t", "w_c", "w_s", "transitions",
    )

    def __init__(
        self, *, r_in: float, r_s: float, s_s: float, T_s: float, r_out: float, s_out: float,
        r_far: float, blend_time: float,
    ) -> None:
        self.r_in = r_in
        self.r_s = r_s
        self.s_s = s_s
        self.T_s = T_s
        self.r_out = r_out
        self.s_out = s_out
        self.r_far = r_far
        self.blend_time = blend_time
        self.transitions = 0
        self.reset(TRANSIT)

    def reset(self, mode: str = TRANSIT) -> None:
        """New waypoint: start in ``mode`` with its weight at 1 (no blend from the old target)."""
        self.mode = mode
        self.rebound = mode != TRANSIT
        self.dwell = 0.0
        self.w_t = 1.0 if mode == TRANSIT else 0.0
        self.w_c = 1.0 if mode == CAPTURE else 0.0
        self.w_s = 1.0 if mode == SETTLE else 0.0

    def update(self, rho: float, speed: float, dt: float) -> str:
        """Advance the mode logic and the blend weights by one step; returns the mode."""
        mode = self.mode
        new = mode
        if mode == TRANSIT:
            if rho <= self.r_in:
                new = CAPTURE
                self.rebound = True
        elif mode == CAPTURE:
            if rho > self.r_far:
                new = TRANSIT
                self.rebound = False
            elif rho <= self.r_s and speed <= self.s_s:
                self.dwell += dt
                if self.dwell >= self.T_s - 1e-9:  # float sums of dt fall just short
                    new = SETTLE
            else:
                self.dwell = 0.0
        else:  # SETTLE
            if rho > self.r_out or speed > self.s_out:
                new = CAPTURE
        if new != mode:
            self.mode = new
            self.dwell = 0.0
            self.transitions += 1

        # time blending of authority
        if self.blend_time <= 0.0:
            step = 1.0
        else:
            step = dt / self.blend_time
        w_t = _toward(self.w_t, 1.0 if new == TRANSIT else 0.0, step)
        w_c = _toward(self.w_c, 1.0 if new == CAPTURE else 0.0, step)
        w_s = _toward(self.w_s, 1.0 if new == SETTLE else 0.0, step)
        total = w_t + w_c + w_s
        if total > 0.0:
            w_t /= total
            w_c /= total
            w_s /= total
        else:  # cannot happen with step > 0; keep the active mode in charge
            w_t, w_c, w_s = (new == TRANSIT) * 1.0, (new == CAPTURE) * 1.0, (new == SETTLE) * 1.0
        self.w_t = w_t
        self.w_c = w_c
        self.w_s = w_s
        return new


def _toward(w: float, goal: float, step: float) -> float:
    if w < goal:
        w += step
        return goal if w > goal else w
    w -= step
    return goal if w < goal else w
