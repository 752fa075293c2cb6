"""Short closed loops on the reference plant (gcs.sim): settling and drift rejection."""

import numpy as np
import pytest

from gcs.control import make_controller
from gcs.sim import load_plant_preset, run_trial
from gcs.sim.disturbance import Scenario
from gcs.types import Target

TARGETS = [Target((1.5, 0.0, 1.0), 0.0), Target((0.5, -1.0, 1.4), -1.5708)]


def final_errors(trace, seg):
    view = trace.segment_slice(seg)
    target = trace.segments[seg].target
    tail = slice(-20, None)  # last second at 20 Hz
    e_p = np.linalg.norm(view.position[tail] - np.asarray(target.position), axis=1)
    speed = np.linalg.norm(view.velocity[tail], axis=1)
    e_yaw = np.abs((view.yaw[tail] - target.yaw + np.pi) % (2 * np.pi) - np.pi)
    return e_p.max(), speed.max(), e_yaw.max()


@pytest.mark.parametrize("name", ["layered", "compact", "aggressive"])
@pytest.mark.parametrize("vehicle", ["tello", "px4"])
def test_every_controller_settles_in_no_wind(name, vehicle):
    trace = run_trial(make_controller(name, vehicle=vehicle), load_plant_preset(vehicle), "none",
                      TARGETS, seed=3, segment_s=12.0)
    for seg in range(len(TARGETS)):
        e_p, speed, e_yaw = final_errors(trace, seg)
        assert e_p < 0.02, (name, vehicle, seg, e_p)
        assert speed < 0.05, (name, vehicle, seg, speed)
        assert e_yaw < 0.05, (name, vehicle, seg, e_yaw)


def test_bias_state_rejects_a_constant_disturbance_with_the_right_sign():
    plant = load_plant_preset("tello")
    wind = Scenario("constant", 0, steady=(0.0, 1.2, 0.0))  # pushes +y
    d = plant.wind_coupling * 1.2
    target = [Target((1.0, 0.0, 1.0), 0.0)]
    layered = make_controller("layered")
    trace = run_trial(layered, plant, wind, target, seed=1, segment_s=20.0)
    e_p, _, _ = final_errors(trace, 0)
    assert e_p < 0.01
    bias = layered.state.bias
    assert bias[1] == pytest.approx(d, rel=0.1)  # d_hat estimates the drift, +y
    # without the bias state the same loop keeps a steady offset towards +y
    no_bias = make_controller("layered", gamma_bias_per_s2=0.0)
    trace0 = run_trial(no_bias, plant, wind, target, seed=1, segment_s=20.0)
    e0, _, _ = final_errors(trace0, 0)
    assert e0 > 5 * e_p and trace0.position[-1, 1] > 0.0


def test_compact_integral_does_not_wind_up_during_a_saturated_approach():
    plant = load_plant_preset("tello")
    ctrl = make_controller("compact")
    far = [Target((4.0, 0.0, 1.0), 0.0)]
    trace = run_trial(ctrl, plant, "none", far, seed=2, segment_s=12.0)
    bias = np.linalg.norm(trace.extras["bias"], axis=1)
    saturated = np.hypot(trace.extras["command"][:, 0], trace.extras["command"][:, 1]) >= 0.999
    assert saturated.sum() > 40  # a long stretch at the speed limit ...
    assert bias[saturated].max() < 0.02  # ... during which the integral stays empty
    overshoot = trace.position[:, 0].max() - 4.0
    assert overshoot < 0.05


def late_mean(trace, late_s=5.0):
    errs = []
    for info in trace.segments:
        view = trace.segment_slice(info.index)
        late = view.t >= info.t_end - late_s - 1e-9
        errs.append(np.linalg.norm(view.position[late] - np.asarray(info.target.position), axis=1))
    return float(np.concatenate(errs).mean())


def test_layered_beats_both_baselines_late_stage_under_stochastic_wind():
    """A regression guard on the tuned presets (3 seeds; the full figure comes from `gcs bench`)."""
    plant = load_plant_preset("tello")
    targets = [Target((1.5, 0.0, 1.0), 0.0), Target((1.5, 1.5, 1.5), 1.5708), Target((0.0, 1.0, 1.2), 3.1416)]
    means = {}
    for name in ("layered", "compact", "aggressive"):
        means[name] = np.mean([
            late_mean(run_trial(make_controller(name), plant, "stochastic_wind", targets, seed=s,
                                segment_s=15.0, record_extras=False))
            for s in range(3)
        ])
    assert means["layered"] < 0.7 * means["compact"], means
    assert means["layered"] < 0.7 * means["aggressive"], means
    calm = late_mean(run_trial(make_controller("layered"), plant, "none", targets, seed=0, segment_s=15.0,
                               record_extras=False))
    assert calm <= 0.005


def test_px4_capture_is_entered_promptly_with_a_stale_bias_and_a_crosswind():
    """Phase-II regression: a bias learned under another wind plus a 2 m/s crosswind carried the
    vehicle past the target outside r_in = 0.3 m, where T's low gain crept back for ~3 s."""
    plant = load_plant_preset("px4")
    ctrl = make_controller("layered", vehicle="px4")
    ctrl.bias.set((-0.36, -0.3, 0.0))
    trace = run_trial(ctrl, plant, Scenario("crosswind", 0, steady=(0.0, 2.0, 0.0)), [Target((4.0, 0.0, 2.0))],
                      seed=0, segment_s=12.0, start_position=(0.0, 0.0, 2.0))
    t = trace.t - trace.t[0]
    first_capture = t[np.argmax(trace.extras["mode"] != "T")]
    assert first_capture < 5.0  # the min-jerk leg itself takes ~5 s; r_in = 0.3 m gave ~6.6 s
    e_p, speed, _ = final_errors(trace, 0)
    assert e_p < 0.02 and speed < 0.1
