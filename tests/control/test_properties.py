"""Property test: the command is finite and within limits for any finite input."""

import math

import pytest
from hypothesis import given, settings, strategies as st

from gcs.control import available_controllers, make_controller
from gcs.types import Observation, Target

finite = st.floats(allow_nan=False, allow_infinity=False)
moderate = st.floats(min_value=-50.0, max_value=50.0, allow_nan=False)
value = st.one_of(finite, moderate)
vec = st.tuples(value, value, value)
obs_st = st.builds(Observation, t=finite, position=vec, velocity=vec, yaw=value, yaw_rate=value)
target_st = st.builds(Target, position=vec, yaw=value)
dt_st = st.one_of(finite, st.floats(min_value=0.0, max_value=0.2))

CONTROLLERS = [n for n in available_controllers() if n != "layered+map"]


def assert_within_limits(ctrl, cmd):
    p = ctrl.params
    assert cmd.is_finite(), cmd
    assert math.hypot(cmd.vx, cmd.vy) <= p.v_max_xy_mps * (1 + 1e-9)
    assert abs(cmd.vz) <= p.v_max_z_mps * (1 + 1e-9)
    assert abs(cmd.yaw_rate) <= p.yaw_rate_max_radps * (1 + 1e-9)


@settings(max_examples=150, deadline=None)
@given(
    name=st.sampled_from(CONTROLLERS),
    vehicle=st.sampled_from(["tello", "px4"]),
    first=obs_st,
    target=target_st,
    steps=st.lists(st.tuples(obs_st, dt_st, st.booleans()), min_size=1, max_size=12),
    other=target_st,
)
def test_command_finite_and_within_limits_for_any_finite_input(name, vehicle, first, target, steps, other):
    ctrl = make_controller(name, vehicle=vehicle)
    ctrl.reset(first, target)
    for obs, dt, switch in steps:
        tgt = other if switch else target  # includes target switches without reset
        cmd = ctrl.step(obs, tgt, dt)
        assert_within_limits(ctrl, cmd)
        s = ctrl.state
        assert all(math.isfinite(x) for x in (*s.reference, *s.bias, s.fade))


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(CONTROLLERS), target=target_st, obs=obs_st)
def test_nan_observation_gives_a_hold_and_does_not_poison_the_state(name, target, obs):
    ctrl = make_controller(name)
    ctrl.reset(obs, target)
    bad = Observation(0.0, (math.nan, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    assert ctrl.step(bad, target, 0.05) == ctrl.step(bad, target, 0.05)
    cmd = ctrl.step(bad, target, 0.05)
    assert (cmd.vx, cmd.vy, cmd.vz, cmd.yaw_rate) == (0.0, 0.0, 0.0, 0.0)
    assert_within_limits(ctrl, ctrl.step(obs, target, 0.05))


@pytest.mark.parametrize("name", CONTROLLERS)
def test_nan_pose_at_reset_then_valid_pose_plans_from_there(name):
    ctrl = make_controller(name)
    target = Target((1.0, 0.0, 1.0))
    ctrl.reset(Observation(0.0, (math.nan, 0.0, 1.0), (0.0, 0.0, 0.0), 0.0), target)
    cmd = ctrl.step(Observation(0.05, (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), 0.0), target, 0.05)
    assert_within_limits(ctrl, cmd)
    assert cmd.vx >= 0.0
