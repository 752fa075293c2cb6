"""Persistent-bias compensation state of the layered controller (eq. 3b).

The paper writes  d_hat' = -Lambda d_hat + Gamma e,  v_dist = -d_hat.
Sign convention used here: d_hat is an estimate of the disturbance velocity
itself (world, m/s: the drift the wind adds), so it must grow in the direction
the vehicle is pushed. With the error e = p_r - p (the reference, which is the
target p_t once the approach has arrived), a vehicle pushed along +x has
e < 0, hence

    d_hat' = -Lambda d_hat - Gamma e        (= -Lambda d_hat + Gamma (p - p_r))
    v_dist = -d_hat

which commands against the drift, i.e. towards the target. (Using +Gamma e
with v_dist = -d_hat would be positive feedback; tests/control pins this with
a closed loop under a constant disturbance.) Lambda > 0 makes it leak to zero
without an error; the norm is clamped to bias_max so it stays bounded.
"""

from __future__ import annotations

import math

from gcs.types import Vec3


class BiasState:
    __slots__ = ("lam", "gamma", "bound", "x", "y", "z")

    def __init__(self, lambda_per_s: float, gamma_per_s2: float, bound_mps: float) -> None:
        self.lam = lambda_per_s
        self.gamma = gamma_per_s2
        self.bound = bound_mps
        self.x = self.y = self.z = 0.0

    @property
    def value(self) -> Vec3:
        return (self.x, self.y, self.z)

    def set(self, d: Vec3) -> None:
        self.x, self.y, self.z = d
        self._clamp()

    def update(self, ex: float, ey: float, ez: float, dt: float, scale: float = 1.0) -> None:
        """Advance by dt with error e = p_r - p = (ex, ey, ez); ``scale`` in [0, 1] slows integration.

        Exact for an error held over the step (zero-order hold).
        """
        lam = self.lam
        if lam > 0.0:
            leak = math.exp(-lam * dt)
            g = self.gamma * scale * (1.0 - leak) / lam
        else:
            leak = 1.0
            g = self.gamma * scale * dt
        self.x = self.x * leak - g * ex
        self.y = self.y * leak - g * ey
        self.z = self.z * leak - g * ez
        self._clamp()

    def _clamp(self) -> None:
        n = math.sqrt(self.x * self.x + self.y * self.y + self.z * self.z)
        if n > self.bound:
            if n == math.inf:
                self.x = self.y = self.z = 0.0
                return
            k = self.bound / n
            self.x *= k
            self.y *= k
            self.z *= k
        elif n != n:  # NaN never enters through clipped inputs; recover anyway
            self.x = self.y = self.z = 0.0
