"""Bad arguments and bad files end with one line naming what was wrong, exit code 2, no traceback."""

import pytest

from gcs.cli import app, main

SUBCOMMANDS = {"fly", "dry-run", "bench", "report", "watch", "emulate", "eval"}


def run(capsys, *argv):
    with pytest.raises(SystemExit) as e:
        main(list(argv))
    cap = capsys.readouterr()
    return e.value.code, cap.out, cap.err


def test_every_command_is_registered():
    names = {c.name or c.callback.__name__.replace("_", "-") for c in app.registered_commands}
    names |= {g.name for g in app.registered_groups}
    assert SUBCOMMANDS <= names
    groups = {g.name: {c.name for c in g.typer_instance.registered_commands} for g in app.registered_groups}
    assert groups["emulate"] == {"tello", "vicon", "px4"} and groups["eval"] == {"phase2"}


@pytest.mark.parametrize("argv, expected", [
    (("dry-run", "no_such_mission"), "no_such_mission: no such mission file"),
    (("dry-run", "--vehicle", "boat"), "--vehicle 'boat': expected tello, px4 or sim"),
    (("dry-run", "--repeats", "0"), "--repeats 0: must be at least 1"),
    (("dry-run", "--rerun", "film"), "'film': expected off, spawn, serve, save or save:PATH"),
    (("fly", "stage_b", "--vehicle", "tello"), "a Tello needs an external pose source"),
    (("fly", "stage_b", "--vehicle", "tello://10.0.0.1:99999", "--pose", "vicon-udp://0.0.0.0:51001/T"), "port 99999 out of range"),
    (("fly", "stage_b", "--vehicle", "sim", "--pose", "vicon-udp://x/T"), "a simulated vehicle has its own"),
    (("fly", "stage_b", "--vehicle", "sim", "--scenario", "hurricane"), "scenario = 'hurricane'"),
    (("bench", "--seeds", "x"), "Invalid value for '--seeds'"),
    (("eval", "phase2", "--scenarios", "typhoon"), "unknown scenario 'typhoon'"),
    (("eval", "phase2", "--mission", "stage_b"), "phase2 needs a mission of kind 'phase2'"),
    (("frobnicate",), "No such command 'frobnicate'"),
])
def test_bad_arguments_are_one_line_errors(capsys, argv, expected):
    code, out, err = run(capsys, *argv)
    assert code == 2
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert expected in lines[0] and "Traceback" not in err


def test_a_malformed_mission_file_fails_before_takeoff_naming_file_field_value(capsys, tmp_path):
    bad = tmp_path / "m.toml"
    bad.write_text('[mission]\nname = "m"\n[mission.limits]\nmax_xy_speed_mps = -1\n'
                   '[[mission.blocks]]\ncontroller = "layered"\nwaypoints = [{ position = [1.0, 0.0, 1.0] }]\n')
    runs = tmp_path / "runs"
    code, out, err = run(capsys, "dry-run", str(bad), "--vehicle", "sim", "--runs-dir", str(runs))
    assert code == 2
    assert f"{bad} [mission]: limits.max_xy_speed_mps = -1" in err
    assert not runs.exists()  # nothing flew, no run was started
