"""T/C/S supervisor (eqs. 5-6): entry, dwell, hysteresis, rebound flag, blending."""

import math

import pytest

from gcs.control.supervisor import CAPTURE, SETTLE, TRANSIT, Supervisor


def make(**kw):
    args = dict(r_in=0.3, r_s=0.08, s_s=0.1, T_s=0.5, r_out=0.15, s_out=0.25, r_far=0.8, blend_time=0.4)
    args.update(kw)
    return Supervisor(**args)


def run(sup, rhos, speed=0.0, dt=0.05):
    return [sup.update(r, speed, dt) for r in rhos]


def test_transit_capture_settle_sequence_with_dwell():
    sup = make()
    assert run(sup, [1.0, 0.5]) == [TRANSIT, TRANSIT]
    assert sup.update(0.29, 0.5, 0.05) == CAPTURE
    assert sup.rebound
    # inside r_s but too fast: no dwell
    assert run(sup, [0.05] * 20, speed=0.2) == [CAPTURE] * 20
    # calm: S after T_s = 0.5 s = 10 steps of 0.05 s
    modes = run(sup, [0.05] * 12, speed=0.05)
    assert modes[:9] == [CAPTURE] * 9
    assert modes[9] == SETTLE and modes[-1] == SETTLE


def test_dwell_restarts_when_the_candidate_region_is_left():
    sup = make()
    run(sup, [0.2])
    run(sup, [0.05] * 8, speed=0.0)
    run(sup, [0.1])  # out of r_s: dwell resets
    modes = run(sup, [0.05] * 9, speed=0.0)
    assert SETTLE not in modes
    assert sup.update(0.05, 0.0, 0.05) == SETTLE


def test_no_chatter_when_distance_oscillates_inside_the_hysteresis_band():
    sup = make()
    run(sup, [0.2] + [0.02] * 20)
    assert sup.mode == SETTLE
    before = sup.transitions
    # rho oscillates across r_s (0.08) but stays below r_out (0.15); speed across s_s but below s_out
    for k in range(2000):
        rho = 0.11 + 0.035 * math.sin(0.7 * k)
        speed = 0.15 + 0.08 * math.sin(1.3 * k)
        assert sup.update(rho, speed, 0.05) == SETTLE
    assert sup.transitions == before
    # and in capture, rho oscillating across r_in (0.3) while below r_far never returns to T
    sup2 = make()
    run(sup2, [0.25])
    before = sup2.transitions
    for k in range(2000):
        assert sup2.update(0.3 + 0.2 * math.sin(0.9 * k), 0.5, 0.05) == CAPTURE
    assert sup2.transitions == before


def test_settle_exits_on_distance_or_speed_and_capture_exits_beyond_r_far():
    sup = make()
    run(sup, [0.2] + [0.02] * 20)
    assert sup.update(0.16, 0.0, 0.05) == CAPTURE
    run(sup, [0.02] * 20)
    assert sup.mode == SETTLE
    assert sup.update(0.02, 0.3, 0.05) == CAPTURE
    assert sup.update(0.81, 0.3, 0.05) == TRANSIT
    assert not sup.rebound


def test_weights_blend_over_blend_time_and_sum_to_one():
    sup = make(blend_time=0.4)
    sup.update(0.2, 0.5, 0.05)  # T -> C
    assert sup.w_c == pytest.approx(0.125) and sup.w_t == pytest.approx(0.875)
    for _ in range(7):
        sup.update(0.2, 0.5, 0.05)
        assert sup.w_t + sup.w_c + sup.w_s == pytest.approx(1.0)
    assert sup.w_c == pytest.approx(1.0) and sup.w_t == pytest.approx(0.0)
    sup0 = make(blend_time=0.0)
    sup0.update(0.2, 0.5, 0.05)
    assert sup0.w_c == 1.0
