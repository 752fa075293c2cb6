"""Strict (eq. 8) and Grace (eq. 9) on hand-made traces whose answers are known.

The test protocol (conftest): eps_p 0.1 m, eps_yaw 0.1 rad, eps_v 0.1 m/s over
[4 s, 6 s]; tube R_p 0.3 m, R_yaw 0.3 rad, dwell 1 s; max sample gap 0.25 s.
"""

import numpy as np

from evalcase import make_protocol
from gcs.eval.completion import (
    LATE_SETTLING,
    NEVER_REACHED,
    NEVER_SETTLED,
    NOT_COVERED,
    RESEPARATION,
    failure_label,
    grace,
    grace_check,
    strict,
    strict_check,
    worst_label,
)

DT = 0.05


def clock(t_end=8.0):
    return np.round(np.arange(0.0, t_end + DT / 2, DT), 10)


def settled_trace(t, e_value=0.05):
    """Approach from 1 m to e_value by t = 2 s, then constant."""
    e_p = np.where(t < 2.0, 1.0 - (1.0 - e_value) * t / 2.0, e_value)
    e_yaw = np.full_like(t, 0.02)
    speed = np.where(t < 2.0, 0.5, 0.01)
    return e_p, e_yaw, speed


def test_strict_passes_when_every_window_sample_is_inside(protocol):
    t = clock()
    e_p, e_yaw, speed = settled_trace(t)
    r = strict_check(t, e_p, e_yaw, speed, protocol)
    assert r.passed and r.covered and r.reason == ""
    assert strict(t, e_p, e_yaw, speed, protocol) is True


def test_strict_fails_on_one_sample_just_above_each_bound(protocol):
    t = clock()
    k = int(np.flatnonzero(np.isclose(t, 5.0))[0])
    for channel, bound in ((0, 0.1), (1, 0.1), (2, 0.1)):
        arrays = list(settled_trace(t))
        arrays[channel] = arrays[channel].copy()
        arrays[channel][k] = bound + 1e-6
        r = strict_check(t, *arrays, protocol)
        assert not r.passed and r.covered
        assert "t = 5.000 s" in r.reason
    # the same spike outside [T1, T2] does not matter
    arrays = list(settled_trace(t))
    arrays[0] = arrays[0].copy()
    arrays[0][int(np.flatnonzero(np.isclose(t, 6.5))[0])] = 0.2
    assert strict(t, *arrays, protocol)


def test_strict_bound_is_inclusive(protocol):
    t = clock()
    e_p, e_yaw, speed = settled_trace(t, e_value=0.1)
    assert strict(t, e_p, e_yaw, speed, protocol)


def test_strict_nan_sample_fails(protocol):
    t = clock()
    e_p, e_yaw, speed = settled_trace(t)
    e_p[int(np.flatnonzero(np.isclose(t, 4.5))[0])] = np.nan
    assert not strict(t, e_p, e_yaw, speed, protocol)


def test_strict_window_not_covered_fails_with_reason(protocol):
    # data ends at 5 s: the window [4, 6] is only half observed
    t = clock(5.0)
    e_p, e_yaw, speed = settled_trace(t)
    r = strict_check(t, e_p, e_yaw, speed, protocol)
    assert not r.passed and not r.covered
    assert "ends early" in r.reason
    assert failure_label(t, e_p, e_yaw, speed, protocol) == NOT_COVERED
    # a 0.5 s dropout inside the window
    t = clock()
    keep = ~((t > 4.7) & (t < 5.2))
    e_p, e_yaw, speed = settled_trace(t[keep])
    r = strict_check(t[keep], e_p, e_yaw, speed, protocol)
    assert not r.covered and "gap of 0.500 s" in r.reason
    # no sample at all in the window
    t = np.array([0.0, 1.0, 2.0, 7.0])
    r = strict_check(t, np.zeros(4), np.zeros(4), np.zeros(4), protocol)
    assert not r.covered and "no samples" in r.reason


def test_strict_last_sample_one_period_before_t2_still_covers(protocol):
    t = clock(6.0 - DT)
    assert strict(t, *settled_trace(t), protocol)


def test_grace_found_at_known_entry_time(protocol):
    t = clock()
    # outside the tube until 3.0 s, inside from then on
    e_p = np.where(t < 3.0 - 1e-9, 0.5, 0.2)
    e_yaw = np.zeros_like(t)
    r = grace_check(t, e_p, e_yaw, protocol)
    assert r.passed and abs(r.t_g_s - 3.0) < 1e-9
    assert grace(t, e_p, e_yaw, protocol) == (True, r.t_g_s)


def test_grace_skips_a_visit_shorter_than_the_dwell(protocol):
    t = clock()
    # a 0.5 s visit at [1.0, 1.5], out again, then in for good from 4.0 s
    inside = ((t >= 1.0 - 1e-9) & (t <= 1.5 + 1e-9)) | (t >= 4.0 - 1e-9)
    e_p = np.where(inside, 0.1, 0.6)
    passed, t_g = grace(t, e_p, np.zeros_like(t), protocol)
    assert passed and abs(t_g - 4.0) < 1e-9


def test_grace_dwell_must_be_fully_held(protocol):
    t = clock()
    # inside exactly from 7.05 s to 8.0 s: 0.95 s < 1 s dwell
    e_p = np.where(t >= 7.05 - 1e-9, 0.1, 0.6)
    r = grace_check(t, e_p, np.zeros_like(t), protocol)
    assert not r.passed and r.t_g_s is None and "0.950 s" in r.reason
    # yaw outside the tube also breaks it
    e_p = np.full_like(t, 0.1)
    e_yaw = np.full_like(t, 0.31)
    assert grace(t, e_p, e_yaw, protocol) == (False, None)


def test_grace_run_broken_by_data_gap(protocol):
    t = np.concatenate((clock(2.0), clock(2.0) + 2.6))  # 0.6 s hole at 2.0-2.6 s
    e_p = np.full_like(t, 0.1)
    # each half lasts 2 s, so Grace still passes at 0 s; with a 3 s dwell it must not
    assert grace(t, e_p, np.zeros_like(t), protocol) == (True, 0.0)
    long_dwell = make_protocol(grace={"dwell_s": 3.0})
    assert grace(t, e_p, np.zeros_like(t), long_dwell) == (False, None)


def test_failure_labels(protocol):
    t = clock(10.0)
    z = np.zeros_like(t)
    # never inside the tube
    e_p = np.full_like(t, 0.5)
    assert failure_label(t, e_p, z, z, protocol) == NEVER_REACHED
    # in the tube by 2 s, pushed out at [5, 6] s, back and settled afterwards
    e_p = np.where(t < 2.0, 1.0, 0.05)
    e_p = np.where((t >= 5.0) & (t <= 6.0), 0.4, e_p)
    assert failure_label(t, e_p, z, z, protocol) == RESEPARATION
    # in the tube (never left) but only settles to Strict bounds at 7 s
    e_p = np.where(t < 2.0, 1.0, np.where(t < 7.0, 0.2, 0.05))
    assert not strict(t, e_p, z, z, protocol)
    assert failure_label(t, e_p, z, z, protocol) == LATE_SETTLING
    # stays in the tube at 0.2 m: never meets eps_p = 0.1 m
    e_p = np.where(t < 2.0, 1.0, 0.2)
    assert failure_label(t, e_p, z, z, protocol) == NEVER_SETTLED
    # settles only at 9.5 s: the settled stretch is shorter than the 2 s window
    e_p = np.where(t < 2.0, 1.0, np.where(t < 9.5, 0.2, 0.05))
    assert failure_label(t, e_p, z, z, protocol) == NEVER_SETTLED
    # a passing trace has no label
    e_p = np.where(t < 2.0, 1.0, 0.05)
    assert failure_label(t, e_p, z, z, protocol) is None


def test_worst_label_order():
    assert worst_label([None, LATE_SETTLING, RESEPARATION]) == RESEPARATION
    assert worst_label([LATE_SETTLING, NEVER_REACHED]) == NEVER_REACHED
    assert worst_label([None, None]) is None
