"""Persistent-bias state (eq. 3b): bounded, leaking, and with the sign that rejects drift."""

import math

import pytest

from gcs.control.bias_state import BiasState


def test_bounded_under_a_constant_error():
    b = BiasState(lambda_per_s=0.0, gamma_per_s2=5.0, bound_mps=0.4)
    for _ in range(10_000):
        b.update(3.0, -4.0, 1.0, 0.05)
        assert math.dist(b.value, (0, 0, 0)) <= 0.4 + 1e-12
    assert math.dist(b.value, (0, 0, 0)) == pytest.approx(0.4)


def test_with_leak_it_settles_at_gamma_over_lambda_times_the_error():
    b = BiasState(lambda_per_s=0.5, gamma_per_s2=1.0, bound_mps=10.0)
    for _ in range(2000):
        b.update(-0.1, 0.0, 0.0, 0.01)
    assert b.value[0] == pytest.approx(0.1 * 1.0 / 0.5, rel=1e-3)


def test_decays_to_zero_without_error():
    b = BiasState(lambda_per_s=0.2, gamma_per_s2=1.0, bound_mps=1.0)
    b.set((0.3, -0.2, 0.1))
    for _ in range(2000):  # 100 s at 20 Hz = 20 time constants
        b.update(0.0, 0.0, 0.0, 0.05)
    assert math.dist(b.value, (0, 0, 0)) < 1e-8
    # frozen (scale 0) still leaks
    b.set((0.3, 0.0, 0.0))
    b.update(1.0, 1.0, 1.0, 1.0, scale=0.0)
    assert b.value == pytest.approx((0.3 * math.exp(-0.2), 0.0, 0.0))


def test_sign_convention_rejects_a_constant_disturbance():
    """Closed loop p' = u + d, u = k e_t - d_hat (v_dist = -d_hat): the error goes to ~0
    and d_hat converges to the disturbance d itself."""
    d = (0.3, -0.2, 0.05)
    b = BiasState(lambda_per_s=0.0, gamma_per_s2=1.0, bound_mps=1.0)
    p = [0.0, 0.0, 0.0]
    dt, k = 0.01, 1.5
    for _ in range(6000):
        e = [-x for x in p]  # target at the origin
        u = [k * e[i] - b.value[i] for i in range(3)]
        b.update(*e, dt)
        for i in range(3):
            p[i] += (u[i] + d[i]) * dt
    assert math.dist(p, (0, 0, 0)) < 1e-4
    assert b.value == pytest.approx(d, abs=1e-4)


def test_clamp_survives_an_infinite_input():
    b = BiasState(0.0, 1.0, 0.5)
    b.update(math.inf, 0.0, 0.0, 1.0)
    assert all(math.isfinite(x) for x in b.value)
    assert math.dist(b.value, (0, 0, 0)) <= 0.5
