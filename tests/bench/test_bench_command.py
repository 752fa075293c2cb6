"""`gcs bench` end to end on a tiny grid, its error path, and determinism across workers."""

import json

import pytest
import typer
from typer.testing import CliRunner

from gcs.commands.bench import bench
from gcs.eval.benchmark import load_targets, make_specs, run_benchmark
from gcs.eval.protocol import load_protocol

PROTOCOL = """
name = "tiny"
reach_tolerance_m = 0.1
segment_s = 6.0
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
r_p_m = 0.2
r_yaw_rad = 0.2
dwell_s = 1.0
"""

TARGETS = """
[[waypoints]]
position = [1.0, 0.0, 1.0]
[[waypoints]]
position = [1.0, 1.0, 1.2]
yaw = 1.0
"""


@pytest.fixture
def files(tmp_path):
    proto = tmp_path / "tiny.toml"
    proto.write_text(PROTOCOL)
    targets = tmp_path / "targets.toml"
    targets.write_text(TARGETS)
    return proto, targets


def app() -> typer.Typer:
    a = typer.Typer()
    a.command("bench")(bench)

    @a.command("other")
    def other() -> None:  # a second command so "bench" stays a subcommand
        pass

    return a


def invoke(*args):
    return CliRunner().invoke(app(), ["bench", *args])


def test_bench_runs_and_writes_results(tmp_path, files):
    proto, targets = files
    out = tmp_path / "out"
    r = invoke("--controllers", "layered,compact", "--scenarios", "none,stochastic_wind", "--seeds", "2",
               "--protocol", str(proto), "--targets", str(targets), "--out", str(out))
    assert r.exit_code == 0, r.output
    assert "Phase I" in r.output and "layered" in r.output and "compact" in r.output
    data = json.loads((out / "trials.json").read_text())
    assert len(data["trials"]) == 2 * 2 * 2
    assert data["settings"]["seeds"] == [0, 1] and data["settings"]["protocol"]["name"] == "tiny"
    assert {t["controller"] for t in data["trials"]} == {"layered", "compact"}
    assert all(len(t["segments"]) == 2 for t in data["trials"])
    rows = (out / "segments.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 8 * 2
    rows = (out / "trials.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 8 and rows[1].startswith("layered,none,False,0,0,")
    table = json.loads((out / "phase1_table.json").read_text())
    assert [row[0] for row in table["rows"]] == ["layered", "compact"]
    assert (out / "phase1_table.md").read_text().startswith("**Phase I")


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--controllers", "layered,foo"], "'foo'"),
        (["--scenarios", "hurricane"], "'hurricane'"),
        (["--seeds", "0"], "--seeds"),
        (["--workers", "0"], "--workers"),
        (["--plant", "blimp"], "'blimp'"),
        (["--protocol", "stage_b"], "no segment_s"),
        (["--protocol", "/nonexistent/p.toml"], "/nonexistent/p.toml: file not found"),
        (["--targets", "/nonexistent/t.toml"], "/nonexistent/t.toml: file not found"),
        (["--controllers", "layered+map"], "needs bias_map"),
        (["--bias-map", "/nonexistent/m.npz"], "only used by the 'layered+map' controller"),
        (["--controllers", "layered+map", "--bias-map", "/nonexistent/m.npz"], "/nonexistent/m.npz"),
    ],
)
def test_bad_arguments_end_with_one_line_error(tmp_path, args, needle):
    r = invoke("--out", str(tmp_path / "o"), *args)
    assert r.exit_code == 2
    lines = [ln for ln in r.output.splitlines() if ln.strip()]
    assert len(lines) == 1, r.output
    assert lines[0].startswith("gcs bench: error:") and needle in lines[0]
    assert "Traceback" not in r.output
    assert not (tmp_path / "o").exists()


def test_malformed_targets_file_names_file_and_field(tmp_path, files):
    proto, _ = files
    bad = tmp_path / "bad_targets.toml"
    bad.write_text("[[waypoints]]\nposition = [1.0, 2.0]\n")
    r = invoke("--protocol", str(proto), "--targets", str(bad), "--out", str(tmp_path / "o"))
    assert r.exit_code == 2
    assert str(bad) in r.output and "waypoints.0.position" in r.output
    empty = tmp_path / "empty.toml"
    empty.write_text("waypoints = []\n")
    r = invoke("--protocol", str(proto), "--targets", str(empty), "--out", str(tmp_path / "o"))
    assert r.exit_code == 2 and "waypoints" in r.output


def test_same_seed_same_numbers_regardless_of_workers(files):
    proto, targets = files
    specs = make_specs(["layered", "aggressive"], ["stochastic_wind"], [3, 4], load_targets(targets),
                       load_protocol(proto))
    one = [r.to_dict() for r in run_benchmark(specs, workers=1)]
    two = [r.to_dict() for r in run_benchmark(specs, workers=2)]
    assert one == two
    # and the seeds matter: different wind, different numbers
    assert one[0]["segments"][0]["late_mean_m"] != one[1]["segments"][0]["late_mean_m"]


def test_a_failing_trial_in_a_worker_raises_in_the_caller(files):
    from gcs.config import ConfigError

    proto, targets = files
    good = make_specs(["layered"], ["none"], [0, 1, 2], load_targets(targets), load_protocol(proto))
    bad = make_specs(["layered"], ["none"], [9], load_targets(targets), load_protocol(proto), plant="blimp")
    with pytest.raises(ConfigError, match="blimp"):
        run_benchmark(good + bad, workers=2)
    # more workers than trials is fine
    assert len(run_benchmark(good[:1], workers=4)) == 1


def test_a_named_preset_runs_as_its_own_row(files):
    proto_path, targets_path = files
    targets = load_targets(targets_path)
    proto = load_protocol(proto_path)
    specs = make_specs(["compact", "compact:compact_tight_tello"], ["none"], [0], targets, proto)
    assert [s.controller_preset for s in specs] == [None, "compact_tight_tello"]
    default, tight = run_benchmark(specs)
    assert (default.controller, tight.controller) == ("compact", "compact:compact_tight_tello")
    # a different preset really flies differently
    assert default.segments[0].time_to_reach_s != tight.segments[0].time_to_reach_s
