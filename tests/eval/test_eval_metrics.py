"""Metrics on synthetic traces with known values."""

import json
import math

import numpy as np
import pytest

from evalcase import make_protocol
from gcs.eval.metrics import (
    TrialResult,
    evaluate_trace,
    hold_rms,
    late_stage_stats,
    pooled_mean_std,
    pooled_rms,
    reach_counts,
    reach_rate,
    segment_metrics,
)
from gcs.eval.trace import SegmentInfo, Trace
from gcs.types import Target

DT = 0.05


def clock(t0, t_end):
    n = int(round((t_end - t0) / DT))
    return t0 + DT * np.arange(1, n + 1)  # like run_trial: first sample one period after the switch


def test_constant_offset_gives_late_mean_offset_and_zero_std(protocol):
    t = clock(0.0, 8.0)
    target = Target((1.0, 2.0, 1.0), yaw=0.3)
    pos = np.tile([1.0, 2.0 + 0.04, 1.0], (t.size, 1))  # 4 cm to the left, always
    yaw = np.full(t.size, 0.3 - 0.05)
    m = segment_metrics(t, pos, yaw, np.zeros((t.size, 3)), target, protocol, t_start=0.0, t_end=8.0)
    assert m.late_mean_m == pytest.approx(0.04)
    assert m.late_std_m == pytest.approx(0.0, abs=1e-12)
    assert m.late_yaw_mean_rad == pytest.approx(0.05)
    assert m.terminal_position_error_m == pytest.approx(0.04)
    assert m.final_position_error_m == pytest.approx(0.04)
    assert m.final_yaw_error_rad == pytest.approx(0.05)
    assert m.hold_rms_speed_mps == 0.0
    # late window = last 2 s of an 8 s segment at 20 Hz: samples at 6.0 ... 8.0
    assert m.late_n == 41
    assert m.reached and m.time_to_reach_s == pytest.approx(DT)
    assert math.isnan(m.overshoot_m)  # started inside the tolerance: no approach


def test_late_std_of_a_square_wave(protocol):
    t = clock(0.0, 8.0)
    target = Target((0.0, 0.0, 1.0))
    # error alternates 0.02 / 0.06 m along x: mean 0.04, population std 0.02
    ex = np.where(np.arange(t.size) % 2 == 0, 0.02, 0.06)
    pos = np.column_stack([ex, np.zeros(t.size), np.ones(t.size)])
    m = segment_metrics(t, pos, np.zeros(t.size), np.zeros((t.size, 3)), target, protocol, t_start=0.0, t_end=8.0)
    late = t >= 6.0 - 1e-9
    assert m.late_mean_m == pytest.approx(ex[late].mean())
    assert m.late_std_m == pytest.approx(ex[late].std())
    assert m.late_std_m == pytest.approx(0.02, rel=0.03)


def test_approach_time_to_reach_overshoot_and_hold(protocol):
    """A straight 2 m approach along +x at 1 m/s that runs 0.3 m past and comes back."""
    t = clock(0.0, 8.0)
    target = Target((2.0, 0.0, 1.0))
    x = np.where(t <= 2.3, t, np.maximum(2.0, 2.3 - (t - 2.3)))
    pos = np.column_stack([x, np.zeros(t.size), np.ones(t.size)])
    vel = np.zeros((t.size, 3))
    vel[:, 1] = 0.2  # constant 0.2 m/s sideways speed (hold RMS known)
    m = segment_metrics(t, pos, np.zeros(t.size), vel, target, protocol, t_start=0.0, t_end=8.0)
    assert m.time_to_reach_s == pytest.approx(1.5)  # x = 1.5 m is the first sample within 0.5 m
    assert m.overshoot_m == pytest.approx(0.3, abs=1e-9)
    assert m.hold_rms_speed_mps == pytest.approx(0.2)
    assert m.final_position_error_m == pytest.approx(0.0, abs=1e-9)
    assert m.min_position_error_m == pytest.approx(0.0, abs=1e-9)


def test_overshoot_is_measured_along_the_approach_direction(protocol):
    """Sliding past the target sideways (perpendicular to the approach) is not overshoot."""
    t = clock(0.0, 4.0)
    target = Target((0.0, 2.0, 1.0))  # approach along +y from the origin
    y = np.minimum(t, 2.0)
    x = np.where(t > 2.0, 0.2, 0.0)  # after arrival it slides 0.2 m along x
    pos = np.column_stack([x, y, np.ones(t.size)])
    pos[0] = (0.0, 0.0, 1.0)
    m = segment_metrics(t, pos, np.zeros(t.size), np.zeros((t.size, 3)), target, protocol, t_start=0.0, t_end=4.0)
    assert m.overshoot_m == pytest.approx(0.0, abs=1e-12)
    assert m.final_position_error_m == pytest.approx(0.2)


def test_never_reached_has_nan_time_and_overshoot(protocol):
    t = clock(0.0, 8.0)
    pos = np.tile([0.0, 0.0, 1.0], (t.size, 1))
    m = segment_metrics(t, pos, np.zeros(t.size), np.zeros((t.size, 3)), Target((3.0, 0.0, 1.0)), protocol)
    assert not m.reached
    assert math.isnan(m.time_to_reach_s) and math.isnan(m.overshoot_m)
    assert m.failure == "never reached"


def test_window_longer_than_segment_is_not_computed():
    proto = make_protocol(late_window_s=5.0)
    t = clock(0.0, 3.0)
    pos = np.tile([0.0, 0.0, 1.0], (t.size, 1))
    m = segment_metrics(t, pos, np.zeros(t.size), np.zeros((t.size, 3)), Target((0.0, 0.0, 1.0)), proto,
                        t_start=0.0, t_end=3.0)
    assert m.late_n == 0 and math.isnan(m.late_mean_m)
    assert not math.isnan(m.terminal_position_error_m)  # 1 s terminal window fits


def test_length_mismatch_is_an_error(protocol):
    with pytest.raises(ValueError, match="differ in length"):
        segment_metrics(np.arange(3.0), np.zeros((2, 3)), np.zeros(3), np.zeros((3, 3)), Target((0, 0, 0)), protocol)


def two_segment_trace() -> Trace:
    """Segment 0: hold 0.02 m off target A for 8 s; segment 1: hold 0.06 m off target B for 8 s."""
    t0 = clock(0.0, 8.0)
    t1 = clock(8.0, 16.0)
    a, b = Target((0.0, 0.0, 1.0)), Target((1.0, 0.0, 1.0), yaw=1.0)
    pos = np.vstack([np.tile([0.02, 0.0, 1.0], (t0.size, 1)), np.tile([1.0, 0.06, 1.0], (t1.size, 1))])
    yaw = np.concatenate([np.zeros(t0.size), np.ones(t1.size)])
    seg = np.concatenate([np.zeros(t0.size, int), np.ones(t1.size, int)])
    return Trace(
        t=np.concatenate([t0, t1]), position=pos, yaw=yaw, velocity=np.zeros((pos.shape[0], 3)),
        segment=seg, segments=[SegmentInfo(0, a, 0.0, 8.0, "wp0"), SegmentInfo(1, b, 8.0, 16.0, "wp1")],
        controller="p", scenario="none", seed=3,
    )


def test_evaluate_trace_and_pooling(protocol):
    r = evaluate_trace(two_segment_trace(), protocol, trial=2)
    assert (r.controller, r.scenario, r.trial, r.seed, r.wind) == ("p", "none", 2, 3, False)
    assert r.mission_time_s == pytest.approx(16.0)
    assert r.segments_total == 2 and r.segments_reached == 2
    assert [s.label for s in r.segments] == ["wp0", "wp1"]
    # segment 0 settles inside eps_p (0.02 <= 0.1), segment 1 too (0.06): both Strict
    assert r.strict_passed == 2 and r.strict_success and r.grace_success and r.failure is None
    mean, std = late_stage_stats(r.segments)
    # equal sample counts: pooled mean 0.04, pooled std 0.02 (two constant groups)
    assert mean == pytest.approx(0.04) and std == pytest.approx(0.02)
    assert reach_counts(r.segments) == (2, 2)
    assert hold_rms(r.segments) == 0.0
    assert r.final_position_error_m == pytest.approx(0.06)


def test_pooled_stats_match_direct_computation():
    rng = np.random.default_rng(1)
    groups = [rng.normal(0.05, 0.01, n) for n in (10, 37, 3)]
    mean, std = pooled_mean_std([g.size for g in groups], [g.mean() for g in groups], [g.std() for g in groups])
    allv = np.concatenate(groups)
    assert mean == pytest.approx(allv.mean()) and std == pytest.approx(allv.std())
    assert pooled_rms([g.size for g in groups], [np.sqrt(np.mean(g**2)) for g in groups]) == pytest.approx(
        np.sqrt(np.mean(allv**2))
    )
    assert all(math.isnan(x) for x in pooled_mean_std([0], [1.0], [1.0]))


def test_trial_result_json_round_trip(protocol):
    r = evaluate_trace(two_segment_trace(), protocol, scenario="stochastic_wind")
    assert r.wind
    text = json.dumps(r.to_dict(), allow_nan=False)  # NaN written as null: strict JSON
    back = TrialResult.from_dict(json.loads(text))
    assert back.segments[1].late_mean_m == r.segments[1].late_mean_m
    assert math.isnan(back.segments[0].overshoot_m) and math.isnan(r.segments[0].overshoot_m)
    assert back.segments[0].target_position == r.segments[0].target_position
    assert back.strict_success == r.strict_success


def test_reach_rate_at_another_tolerance(protocol):
    r = evaluate_trace(two_segment_trace(), protocol)  # holds 0.02 m and 0.06 m off
    assert reach_counts(r.segments) == (2, 2)  # protocol tolerance 0.5 m
    assert reach_counts(r.segments, 0.05) == (1, 2)
    assert reach_rate(r.segments, 0.01) == 0.0 and reach_rate(r.segments, 0.1) == 1.0
