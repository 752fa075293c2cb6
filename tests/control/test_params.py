"""Presets load through gcs.config; inconsistent settings fail naming the field and the value."""

import pytest

from gcs.config import ConfigError
from gcs.control import available_controllers, make_controller
from gcs.control.params import PRESET_DIR, LayeredParams, load_params


@pytest.mark.parametrize("kind", ["layered", "compact", "aggressive"])
@pytest.mark.parametrize("vehicle", ["tello", "px4"])
def test_every_shipped_preset_loads(kind, vehicle):
    params = load_params(kind, vehicle=vehicle)
    assert params.v_max_xy_mps > 0
    ctrl = make_controller(kind, vehicle=vehicle)
    assert ctrl.name == kind


def test_available_controllers():
    assert set(available_controllers()) == {"layered", "compact", "aggressive", "layered+map"}


def test_r_out_not_above_r_settle_is_rejected_naming_field_and_value():
    with pytest.raises(ConfigError) as exc:
        make_controller("layered", r_out_m=0.05)
    msg = str(exc.value)
    assert "r_out_m = 0.05" in msg and "r_settle_m" in msg and "layered_tello.toml" in msg
    assert "\n" not in msg


@pytest.mark.parametrize(
    "override, field",
    [
        ({"s_out_mps": 0.05}, "s_out_mps = 0.05"),
        ({"r_far_m": 0.2}, "r_far_m = 0.2"),
        ({"r_fade_m": 0.01}, "r_fade_m = 0.01"),
        ({"r_settle_m": 0.35, "r_out_m": 0.5}, "r_settle_m = 0.35"),
        ({"v_approach_xy_mps": 3.0}, "v_approach_xy_mps = 3.0"),
        ({"kp_settle_per_s": -1.0}, "kp_settle_per_s = -1.0"),
        ({"gamma_bias_per_s2": -0.1}, "gamma_bias_per_s2 = -0.1"),
    ],
)
def test_inconsistent_or_negative_settings_are_rejected(override, field):
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        make_controller("layered", **override)


def test_unknown_field_is_rejected():
    with pytest.raises(ConfigError, match="kp_typo"):
        make_controller("compact", kp_typo=1.0)


def test_bad_preset_file_gives_a_one_line_error_with_file_field_value(tmp_path):
    text = (PRESET_DIR / "layered_tello.toml").read_text().replace("r_out_m = 0.15", "r_out_m = 0.01")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(ConfigError) as exc:
        make_controller("layered", preset=bad)
    msg = str(exc.value)
    assert str(bad) in msg and "r_out_m = 0.01" in msg and "\n" not in msg

    wrong_type = tmp_path / "type.toml"
    wrong_type.write_text("[compact]\nkp_per_s = 'fast'\n")
    with pytest.raises(ConfigError, match=r"kp_per_s = 'fast'"):
        make_controller("compact", preset=wrong_type)

    no_table = tmp_path / "none.toml"
    no_table.write_text("[other]\nx = 1\n")
    with pytest.raises(ConfigError, match=r"missing table \[aggressive\]"):
        make_controller("aggressive", preset=no_table)

    garbage = tmp_path / "garbage.toml"
    garbage.write_text("[layered\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        make_controller("layered", preset=garbage)


def test_unknown_names_are_config_errors():
    with pytest.raises(ConfigError, match="unknown controller 'pid'"):
        make_controller("pid")
    with pytest.raises(ConfigError, match="unknown controller preset 'layered_crazyflie'"):
        make_controller("layered", vehicle="crazyflie")
    with pytest.raises(ConfigError, match="needs bias_map"):
        make_controller("layered+map")


def test_overrides_are_applied_and_validated():
    ctrl = make_controller("layered", kp_settle_per_s=2.5)
    assert ctrl.params.kp_settle_per_s == 2.5
    assert isinstance(ctrl.params, LayeredParams)
