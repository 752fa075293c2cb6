from pathlib import Path

import pytest

from gcs.config import ConfigError
from gcs.eval.protocol import PROTOCOLS_DIR, Protocol, load_protocol

SHIPPED = ["phase1", "phase2", "stage_a", "stage_b"]


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_protocols_load(name):
    p = load_protocol(PROTOCOLS_DIR / f"{name}.toml")
    assert isinstance(p, Protocol)
    assert p.name == name
    assert p.strict.t2_s > p.strict.t1_s


def test_bare_name_resolves_to_shipped_file():
    assert load_protocol("stage_b").reach_tolerance_m == load_protocol(PROTOCOLS_DIR / "stage_b.toml").reach_tolerance_m


def test_hardware_stages_use_the_papers_half_metre():
    assert load_protocol("stage_a").reach_tolerance_m == 0.5
    assert load_protocol("stage_b").reach_tolerance_m == 0.5


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


GOOD = """
name = "x"
reach_tolerance_m = 0.5
late_window_s = 2.0
terminal_window_s = 1.0
hold_window_s = 1.0
max_sample_gap_s = 0.25
[strict]
eps_p_m = 0.1
eps_yaw_rad = 0.1
eps_v_mps = 0.1
t1_s = 4.0
t2_s = 6.0
[grace]
r_p_m = 0.3
r_yaw_rad = 0.3
dwell_s = 1.0
"""


def test_good_text_loads(tmp_path):
    assert load_protocol(_write(tmp_path, GOOD)).grace.dwell_s == 1.0


def test_reversed_strict_window_names_file_field_and_values(tmp_path):
    p = _write(tmp_path, GOOD.replace("t2_s = 6.0", "t2_s = 3.0"))
    with pytest.raises(ConfigError) as exc:
        load_protocol(p)
    msg = str(exc.value)
    assert str(p) in msg and "strict" in msg and "t2_s = 3.0" in msg and "t1_s = 4.0" in msg
    assert "\n" not in msg


def test_negative_threshold_rejected_with_value(tmp_path):
    p = _write(tmp_path, GOOD.replace("eps_v_mps = 0.1", "eps_v_mps = -0.2"))
    with pytest.raises(ConfigError, match=r"strict\.eps_v_mps = -0\.2"):
        load_protocol(p)


def test_unknown_field_rejected(tmp_path):
    p = _write(tmp_path, GOOD.replace("dwell_s = 1.0", "dwell_s = 1.0\ndwell = 2"))
    with pytest.raises(ConfigError, match=r"grace\.dwell"):
        load_protocol(p)


def test_window_longer_than_segment_rejected(tmp_path):
    p = _write(tmp_path, GOOD.replace('name = "x"', 'name = "x"\nsegment_s = 5.0'))
    with pytest.raises(ConfigError, match=r"t2_s = 6.0 lies beyond segment_s = 5.0"):
        load_protocol(p)


def test_missing_file_and_bad_toml(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_protocol(tmp_path / "nope.toml")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_protocol(_write(tmp_path, "name = "))
