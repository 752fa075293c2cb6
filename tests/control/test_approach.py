"""Approach generator (eq. 2): minimum-jerk end conditions and the fade-out alpha(rho)."""

import math

import pytest

from gcs.control.approach import (
    MINJERK_PEAK_ACC, MINJERK_PEAK_VEL, MinJerkReference, approach_duration, fade_alpha, min_jerk_profile,
)


def test_min_jerk_profile_end_conditions():
    assert min_jerk_profile(0.0) == (0.0, 0.0, 0.0)
    assert min_jerk_profile(1.0) == (1.0, 0.0, 0.0)
    # the polynomial itself (not only the clamp) meets the end conditions
    for tau in (1e-9, 1.0 - 1e-9):
        s, ds, dds = min_jerk_profile(tau)
        assert s == pytest.approx(round(s), abs=1e-8)
        assert ds == pytest.approx(0.0, abs=1e-6)
        assert dds == pytest.approx(0.0, abs=1e-6)


def test_min_jerk_profile_derivatives_match_finite_differences():
    h = 1e-6
    for tau in (0.1, 0.33, 0.5, 0.8):
        s0, ds0, dds0 = min_jerk_profile(tau)
        sp, dsp, _ = min_jerk_profile(tau + h)
        sm, dsm, _ = min_jerk_profile(tau - h)
        assert ds0 == pytest.approx((sp - sm) / (2 * h), rel=1e-5)
        assert dds0 == pytest.approx((dsp - dsm) / (2 * h), rel=1e-4, abs=1e-6)
    # peak speed and acceleration constants
    assert min_jerk_profile(0.5)[1] == pytest.approx(MINJERK_PEAK_VEL)
    assert min_jerk_profile(0.5 - math.sqrt(3) / 6)[2] == pytest.approx(MINJERK_PEAK_ACC)


def test_reference_starts_and_ends_at_rest_on_the_endpoints():
    p0, pt, T = (0.2, -1.0, 1.0), (1.7, 0.5, 1.5), 3.0
    ref = MinJerkReference(p0, pt, T)
    p, v = ref.at(0.0)
    assert p == pytest.approx(p0) and v == pytest.approx((0, 0, 0))
    p, v = ref.at(T)
    assert p == pytest.approx(pt) and v == pytest.approx((0, 0, 0))
    p, v = ref.at(T + 5.0)
    assert p == pytest.approx(pt) and v == (0.0, 0.0, 0.0)
    # acceleration (finite difference of v_r) vanishes at both ends
    h = 1e-4
    assert ref.at(h)[1] == pytest.approx((0, 0, 0), abs=1e-6)
    assert ref.at(T - h)[1] == pytest.approx((0, 0, 0), abs=1e-6)
    # and halfway it is at the midpoint with the peak speed 1.875 D / T
    p, v = ref.at(T / 2)
    assert p == pytest.approx(tuple((a + b) / 2 for a, b in zip(p0, pt)))
    assert math.dist(v, (0, 0, 0)) == pytest.approx(MINJERK_PEAK_VEL * math.dist(p0, pt) / T)


def test_duration_respects_speed_and_acceleration_limits():
    start, goal = (0.0, 0.0, 1.0), (2.0, 0.0, 1.6)
    T = approach_duration(start, goal, v_xy_mps=0.8, v_z_mps=0.3, a_mps2=1.0, t_min_s=0.5)
    ref = MinJerkReference(start, goal, T)
    peak_xy = max(math.hypot(*ref.at(T * k / 200)[1][:2]) for k in range(201))
    peak_z = max(abs(ref.at(T * k / 200)[1][2]) for k in range(201))
    assert peak_xy <= 0.8 + 1e-9 and peak_z <= 0.3 + 1e-9
    assert MINJERK_PEAK_ACC * math.dist(start, goal) / T**2 <= 1.0 + 1e-9
    # at least one bound is active (T is the shortest admissible duration)
    assert max(peak_xy / 0.8, peak_z / 0.3, MINJERK_PEAK_ACC * math.dist(start, goal) / T**2) == pytest.approx(1.0, rel=1e-3)
    assert approach_duration(start, start, 0.8, 0.3, 1.0, 0.5) == 0.5


def test_fade_is_zero_inside_terminal_radius_one_outside_and_monotone():
    r_term, r_fade = 0.05, 0.4
    assert fade_alpha(0.0, r_term, r_fade) == 0.0
    assert fade_alpha(r_term, r_term, r_fade) == 0.0
    assert fade_alpha(r_term * 0.999, r_term, r_fade) == 0.0
    assert fade_alpha(r_fade, r_term, r_fade) == 1.0
    assert fade_alpha(50.0, r_term, r_fade) == 1.0
    rhos = [k * 0.001 for k in range(600)]
    alphas = [fade_alpha(r, r_term, r_fade) for r in rhos]
    assert all(0.0 <= a <= 1.0 for a in alphas)
    assert all(b >= a for a, b in zip(alphas, alphas[1:]))
    assert 0.0 < fade_alpha(0.2, r_term, r_fade) < 1.0
