import math

import pytest

from gcs.config import ConfigError
from gcs.sim import Plant, World, FlightState, load_plant_preset, make_disturbance, SCENARIOS
from gcs.types import BodyVelocityCommand


def test_tello_preset_is_not_easier_than_the_real_drone():
    p = load_plant_preset("tello")
    assert p.tau_xy_s >= 0.3
    assert p.cmd_delay_s >= 0.06
    assert p.obs_delay_s >= 0.01
    assert p.pos_noise_std_m >= 0.001
    assert p.v_max_xy_mps == 1.0


def test_unknown_preset_is_a_config_error():
    with pytest.raises(ConfigError, match="unknown plant preset 'nope'"):
        load_plant_preset("nope")


def test_first_order_response_reaches_63_percent_after_tau_plus_delay():
    p = load_plant_preset("tello").model_copy(update={"pos_noise_std_m": 0.0})
    plant = Plant(p, make_disturbance("none", 0), position=(0, 0, 1))
    plant.set_command(BodyVelocityCommand(0.5, 0.0, 0.0, 0.0))
    plant.advance_to(p.cmd_delay_s + p.tau_xy_s)
    assert plant.truth().velocity[0] == pytest.approx(0.5 * (1 - math.exp(-1)), rel=0.03)


def test_command_delay_holds_the_old_command():
    p = load_plant_preset("tello")
    plant = Plant(p, make_disturbance("none", 0), position=(0, 0, 1))
    plant.set_command(BodyVelocityCommand(1.0, 0.0, 0.0, 0.0))
    plant.advance_to(p.cmd_delay_s * 0.9)
    assert plant.truth().velocity[0] == 0.0


def test_body_command_is_rotated_by_heading_and_saturated():
    p = load_plant_preset("tello").model_copy(update={"cmd_delay_s": 0.0})
    plant = Plant(p, make_disturbance("none", 0), position=(0, 0, 1), yaw=math.pi / 2)
    plant.set_command(BodyVelocityCommand(3.0, 0.0, 0.0, 0.0))  # forward, above the 1 m/s limit
    plant.advance_to(5.0)
    vx, vy, _ = plant.truth().velocity
    assert abs(vx) < 1e-6 and vy == pytest.approx(1.0, rel=1e-3)  # facing +y: forward is +y


def test_observation_is_delayed_by_the_fixed_offset():
    p = load_plant_preset("tello").model_copy(update={"pos_noise_std_m": 0.0, "cmd_delay_s": 0.0})
    plant = Plant(p, make_disturbance("none", 0), position=(0, 0, 1))
    plant.set_command(BodyVelocityCommand(1.0, 0.0, 0.0, 0.0))
    plant.advance_to(3.0)
    x_now = plant.truth().position[0]
    v = plant.truth().velocity[0]
    x_obs = plant.observe().position[0]
    assert x_now - x_obs == pytest.approx(v * p.obs_delay_s, rel=0.35)


@pytest.mark.parametrize("name", SCENARIOS)
def test_scenarios_are_reproducible_from_the_seed(name):
    a, b, c = make_disturbance(name, 7), make_disturbance(name, 7), make_disturbance(name, 8)
    ts = [0.5 * k for k in range(100)]
    assert [a.wind(t) for t in ts] == [b.wind(t) for t in ts]
    if name != "none":
        assert [a.wind(t) for t in ts] != [c.wind(t) for t in ts]


def test_steady_wind_2ms_has_that_speed():
    s = make_disturbance("steady_wind_2ms", 3)
    speeds = [math.hypot(*s.wind(t)[:2]) for t in range(60)]
    assert 1.7 < min(speeds) and max(speeds) < 2.3


def test_world_takeoff_fly_land_cycle():
    w = World(load_plant_preset("tello"), "none", seed=1)
    assert w.takeoff(1.0) and w.state is FlightState.TAKING_OFF
    w.advance_to(8.0)
    assert w.state is FlightState.FLYING
    assert w.truth().position[2] == pytest.approx(1.0, abs=0.06)
    w.set_command(BodyVelocityCommand(0.5, 0, 0, 0))
    w.advance_to(12.0)
    assert w.truth().position[0] > 1.5
    assert w.land()
    w.advance_to(20.0)
    assert w.state is FlightState.LANDED and w.truth().position[2] == 0.0


def test_restarting_the_disturbance_replays_the_scenario_from_its_start():
    p = load_plant_preset("px4")
    w = World(p, "gust_step_y", seed=2)
    w.takeoff(1.0)
    w.advance_to(30.0)
    before = w.plant.wind_now()
    w.restart_disturbance()
    assert w.plant.wind_now() == make_disturbance("gust_step_y", 2).wind(0.0)
    assert before != w.plant.wind_now()
