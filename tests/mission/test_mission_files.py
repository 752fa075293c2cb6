from pathlib import Path

import pytest

from gcs.config import ConfigError
from gcs.mission.model import MISSION_DIR, load_mission


@pytest.mark.parametrize("path", sorted(MISSION_DIR.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_missions_load(path):
    m = load_mission(path)
    assert m.segment_count() > 0
    assert m.protocol_path is None or m.protocol_path.exists()


def test_stage_b_is_six_waypoints_five_times():
    m = load_mission("stage_b")
    assert len(m.blocks) == 1 and m.blocks[0].repeats == 5 and len(m.blocks[0].waypoints) == 6
    assert m.completion.tolerance_m == 0.5


def test_stage_a_flies_three_controllers_ten_sw_and_three_mw():
    m = load_mission("stage_a")
    per = {}
    for b in m.blocks:
        per.setdefault(b.controller, {})[b.label] = b.repeats
    assert per == {c: {"SW": 10, "MW": 3} for c in ("compact", "aggressive", "layered")}


def write(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "bad.toml"
    p.write_text(body)
    return p


BASE = '''
[mission]
name = "t"
{extra}
[[mission.blocks]]
controller = "layered"
waypoints = [{{ position = {wp} }}]
'''


def test_a_waypoint_outside_the_geofence_names_file_field_and_value(tmp_path):
    p = write(tmp_path, BASE.format(extra="", wp="[9.0, 0.0, 1.0]"))
    with pytest.raises(ConfigError) as e:
        load_mission(p)
    msg = str(e.value)
    assert str(p) in msg and "blocks.0.waypoints.0.position = [9.0, 0.0, 1.0]" in msg and "geofence" in msg


def test_a_wrong_type_names_the_field_and_value(tmp_path):
    p = write(tmp_path, BASE.format(extra='rate_hz = "fast"', wp="[1.0, 0.0, 1.0]"))
    with pytest.raises(ConfigError, match=r"bad.toml \[mission\]: rate_hz = 'fast'"):
        load_mission(p)


def test_an_unknown_field_is_rejected(tmp_path):
    p = write(tmp_path, BASE.format(extra="speeed = 3", wp="[1.0, 0.0, 1.0]"))
    with pytest.raises(ConfigError, match="speeed = 3: Extra inputs are not permitted"):
        load_mission(p)


def test_inconsistent_safety_times_are_rejected(tmp_path):
    p = write(tmp_path, BASE.format(extra="[mission.safety]\nstale_pose_s = 2.0\nstale_land_s = 1.0",
                                    wp="[1.0, 0.0, 1.0]"))
    with pytest.raises(ConfigError, match="stale_land_s=1.0 must exceed stale_pose_s=2.0"):
        load_mission(p)


def test_broken_toml_is_reported_with_the_file(tmp_path):
    p = write(tmp_path, "[mission\nname=")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        load_mission(p)


def test_unknown_mission_name_lists_the_shipped_ones():
    with pytest.raises(ConfigError, match="no such mission file .*stage_a.*stage_b"):
        load_mission("stage_z")
