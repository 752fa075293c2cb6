"""Layered controller behaviour that needs no plant: command continuity, state, yaw."""

import math

import pytest

from gcs.control import make_controller
from gcs.control.supervisor import CAPTURE, SETTLE, TRANSIT
from gcs.types import Observation, Target


def obs_at(p, v=(0.0, 0.0, 0.0), yaw=0.0, t=0.0):
    return Observation(t, p, v, yaw)


def body_jump(a, b):
    return math.dist((a.vx, a.vy, a.vz), (b.vx, b.vy, b.vz))


def test_command_change_across_mode_switches_stays_under_the_bound():
    """Drive the vehicle (kinematically) through T -> C -> S -> C and jumps in between."""
    ctrl = make_controller("layered")
    bound = ctrl.params.max_cmd_jump_mps
    target = Target((1.5, 0.0, 1.0), 0.0)
    ctrl.reset(obs_at((0.0, 0.0, 1.0)), target)
    path = (
        [(0.01 * k, 0.0, 1.0) for k in range(120)]          # approach: T -> C
        + [(1.5, 0.0, 1.0)] * 40                             # calm on target: C -> S
        + [(1.5, 0.3, 1.0)] * 5                              # displaced (gust): S -> C
        + [(1.5, 1.2, 1.0)] * 5                              # beyond r_far: C -> T
        + [(1.5, 0.0, 1.0)] * 40
    )
    prev = None
    modes = []
    for k, p in enumerate(path):
        cmd = ctrl.step(obs_at(p, t=0.05 * k), target, 0.05)
        modes.append(ctrl.state.mode)
        if prev is not None:
            assert body_jump(prev, cmd) <= bound + 1e-12
        prev = cmd
    switches = {(a, b) for a, b in zip(modes, modes[1:]) if a != b}
    assert {(TRANSIT, CAPTURE), (CAPTURE, SETTLE), (SETTLE, CAPTURE), (CAPTURE, TRANSIT)} <= switches


def test_rate_limit_actually_binds_on_a_mode_switch_without_it():
    """Same scenario with a loose bound shows a bigger jump, so the bound above is doing work."""
    loose = make_controller("layered", max_cmd_jump_mps=10.0)
    target = Target((1.5, 0.0, 1.0), 0.0)
    loose.reset(obs_at((1.5, 0.0, 1.0)), target)
    for k in range(40):
        prev = loose.step(obs_at((1.5, 0.0, 1.0)), target, 0.05)
    cmd = loose.step(obs_at((1.5, 0.6, 1.0)), target, 0.05)  # sudden 0.6 m displacement
    assert body_jump(prev, cmd) > make_controller("layered").params.max_cmd_jump_mps


def test_state_reports_mode_fade_reference_and_bias():
    ctrl = make_controller("layered")
    target = Target((2.0, 0.0, 1.0), 0.0)
    start = obs_at((0.0, 0.0, 1.0))
    ctrl.reset(start, target)
    ctrl.step(start, target, 0.05)
    st = ctrl.state
    assert st.mode == TRANSIT and st.fade == 1.0
    assert 0.0 < st.reference[0] < 0.05  # reference just left the start
    assert st.bias == pytest.approx((0.0, 0.0, 0.0), abs=1e-5)  # slow integration in T
    near = obs_at((2.0, 0.0, 1.0))
    for _ in range(400):
        ctrl.step(near, target, 0.05)
    st = ctrl.state
    assert st.mode == SETTLE and st.fade == 0.0 and st.reference == pytest.approx(target.position)


def test_baselines_report_dash_and_full_fade():
    for name in ("compact", "aggressive"):
        c = make_controller(name)
        t = Target((1.0, 0.0, 1.0))
        c.reset(obs_at((0.0, 0.0, 1.0)), t)
        c.step(obs_at((0.0, 0.0, 1.0)), t, 0.05)
        assert c.state.mode == "-" and c.state.fade == 1.0


def test_yaw_takes_the_short_way_round_and_is_bounded():
    ctrl = make_controller("layered")
    target = Target((0.0, 0.0, 1.0), math.radians(170))
    o = obs_at((0.0, 0.0, 1.0), yaw=math.radians(-170))
    ctrl.reset(o, target)
    cmd = ctrl.step(o, target, 0.05)
    assert cmd.yaw_rate < 0  # -170 -> 170 deg is 20 deg clockwise
    assert abs(cmd.yaw_rate) <= ctrl.params.yaw_rate_max_radps


def test_yaw_authority_is_reduced_during_capture():
    ctrl = make_controller("layered", blend_time_s=0.0)
    target = Target((1.0, 0.0, 1.0), 0.3)
    o = obs_at((0.8, 0.0, 1.0))  # inside r_in, outside r_settle: capture
    ctrl.reset(o, target)
    cmd = ctrl.step(o, target, 0.05)
    assert ctrl.state.mode == CAPTURE
    p = ctrl.params
    assert cmd.yaw_rate == pytest.approx(min(p.yaw_rate_max_radps, p.kp_yaw_per_s * 0.3 * p.yaw_capture_scale))


def test_command_is_rotated_into_the_body_frame():
    """Target straight ahead in world +x while facing +y (yaw 90 deg): body command points right (-y)."""
    ctrl = make_controller("aggressive")
    target = Target((1.0, 0.0, 1.0), math.pi / 2)
    o = obs_at((0.0, 0.0, 1.0), yaw=math.pi / 2)
    ctrl.reset(o, target)
    cmd = ctrl.step(o, target, 0.05)
    assert cmd.vx == pytest.approx(0.0, abs=1e-12) and cmd.vy < 0


def test_target_switch_without_reset_replans():
    ctrl = make_controller("layered")
    a, b = Target((1.0, 0.0, 1.0)), Target((0.0, 1.0, 1.0))
    o = obs_at((0.0, 0.0, 1.0))
    ctrl.reset(o, a)
    for _ in range(5):
        ctrl.step(o, a, 0.05)
    ctrl.step(o, b, 0.05)
    assert ctrl.state.reference[1] > 0.0 and ctrl.state.reference[0] == pytest.approx(0.0)
