"""`gcs report` on synthetic run directories written by RunLogSink."""

from __future__ import annotations

import asyncio
import csv
from pathlib import Path

import matplotlib.image as mpimg
import pytest
from typer.testing import CliRunner

from gcs.commands.report import report as report_command
from gcs.report.build import build_report
from gcs.telemetry.base import Event, TickRecord
from gcs.telemetry.runlog import TICKS_JSONL, RunLogSink
from gcs.telemetry.synthetic import SyntheticMission, synthetic_flight

STAGE_A = SyntheticMission(segment_s=15.0, wind_mps=0.3, waypoints=((1.5, 0.0, 1.0),), mission_kind="stage_a")
STAGE_B = SyntheticMission(
    segment_s=15.0, mission_kind="stage_b", waypoints=((1.0, 0.0, 1.0), (1.0, 1.0, 1.0), (0.0, 1.0, 1.5))
)


def write_run(run_dir: Path, stream) -> Path:
    async def main() -> None:
        async with RunLogSink(run_dir, {"run_id": run_dir.name, "seed": 1}, lossless=True) as sink:
            for item in stream:
                (sink.on_tick if isinstance(item, TickRecord) else sink.on_event)(item)

    asyncio.run(main())
    return run_dir


def _table_rows(md: str, title: str) -> list[list[str]]:
    lines = md.splitlines()
    start = lines.index(f"**{title}**")
    rows = []
    for line in lines[start + 4:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


@pytest.fixture(scope="module")
def stage_runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, list]:
    root = tmp_path_factory.mktemp("runs")
    a_stream = list(synthetic_flight("a", STAGE_A, controllers=("compact", "aggressive", "layered"), trials=2, seed=1))
    b_stream = list(synthetic_flight("b", STAGE_B, controllers=("layered",), trials=2, seed=2))
    return write_run(root / "a", a_stream), write_run(root / "b", b_stream), a_stream


def test_stage_a_and_b_report_with_figures(stage_runs, tmp_path: Path) -> None:
    run_a, run_b, a_stream = stage_runs
    rep = build_report([run_a, run_b], tmp_path / "out")
    md = rep.markdown.read_text()
    assert "## Stage A: method comparison (Table V, part A)" in md
    assert "## Stage B: mission validation (Table V, part B)" in md

    rows_a = _table_rows(md, "Stage A: method comparison")
    assert [r[0] for r in rows_a] == ["compact", "aggressive", "layered"]
    # the eval layer's reach count must agree with the synthetic flight's own bookkeeping
    # (its segment_end.reached uses the same 0.5 m tolerance as protocols/stage_a.toml)
    for ctrl, row in zip(("compact", "aggressive", "layered"), rows_a):
        seg_ctrl = {e.data["segment"]: e.data["controller"] for e in a_stream
                    if isinstance(e, Event) and e.kind == "segment_start"}
        reached = sum(1 for e in a_stream if isinstance(e, Event) and e.kind == "segment_end"
                      and seg_ctrl[e.data["segment"]] == ctrl and e.data["reached"])
        assert row[1] == "2" and row[2] == f"{reached}/2"
    rows_b = _table_rows(md, "Stage B: mission validation")
    assert rows_b[0][:3] == ["layered", "2", "6/6"]

    assert len(rep.figures) == 8
    for png in rep.figures:
        assert png.parent == tmp_path / "out" and f"]({png.name})" in md
        img = mpimg.imread(png)
        assert img.shape[0] > 200 and img.shape[1] > 300
    with open(tmp_path / "out" / "stage_b_segments.csv") as fh:
        assert len(list(csv.reader(fh))) == 1 + 6


def test_killed_run_reports_completed_waypoints_only(tmp_path: Path) -> None:
    stream = list(synthetic_flight("k", STAGE_B, trials=1, seed=3))
    starts = [i for i, x in enumerate(stream) if isinstance(x, Event) and x.kind == "segment_start"]
    run = write_run(tmp_path / "k", stream[: starts[2] + 40])  # dies 2 s into the third waypoint
    (run / "ticks.parquet").unlink()  # as after SIGKILL: no parquet, torn last line
    ticks = (run / TICKS_JSONL).read_bytes()
    (run / TICKS_JSONL).write_bytes(ticks[:-25])

    rep = build_report([run], tmp_path / "out", figures=False)
    md = rep.markdown.read_text()
    assert _table_rows(md, "Stage B: mission validation")[0][:3] == ["layered", "1", "2/2"]
    seg_rows = _table_rows(md, "Per waypoint (stage_b, protocol stage_b)")
    assert [r[4] for r in seg_rows] == ["wp0", "wp1"]
    assert any("1 segment(s) without segment_end (run incomplete)" in w for w in rep.warnings)
    assert any("torn last line" in w for w in rep.warnings)
    assert "| k |" in md and "incomplete" in md


def test_phase2_table_with_failure_labels(tmp_path: Path) -> None:
    mission = SyntheticMission(segment_s=15.0, mission_kind="phase2", scenario="gust_step_y", wind_mps=0.5,
                               waypoints=((1.0, 0.0, 1.0),))
    run = write_run(tmp_path / "p2", synthetic_flight("p2", mission, controllers=("layered", "compact"), trials=2, seed=4))
    rep = build_report([run], tmp_path / "out", figures=False)
    rows = _table_rows(rep.markdown.read_text(), "Phase II: Strict (primary) and Grace (supplementary)")
    assert [(r[0], r[1], r[2]) for r in rows] == [("layered", "gust_step_y", "2"), ("compact", "gust_step_y", "2")]
    # the steady 0.5 m/s push keeps the slow baseline outside the Strict tube: the label says why
    assert rows[1][3] == "0.00" and rows[1][6] != "–"


def test_custom_mission_gets_the_phase1_table(tmp_path: Path) -> None:
    mission = SyntheticMission(segment_s=15.0, mission_kind="custom", waypoints=((1.0, 0.0, 1.0),))
    run = write_run(tmp_path / "c", synthetic_flight("c", mission, seed=5))
    rep = build_report([run], tmp_path / "out", figures=False)
    md = rep.markdown.read_text()
    assert "## Custom mission (Table III form)" in md
    assert _table_rows(md, "Phase I: late-stage position error")[0][0] == "layered"


def test_cli_report_and_errors(stage_runs, tmp_path: Path) -> None:
    import typer

    app = typer.Typer()
    app.command()(report_command)
    runner = CliRunner()
    run_a, _, _ = stage_runs
    ok = runner.invoke(app, [str(run_a), "--out", str(tmp_path / "cli"), "--no-figures"])
    assert ok.exit_code == 0, ok.output
    assert (tmp_path / "cli" / "report.md").is_file() and "Stage A" in ok.output

    bad = runner.invoke(app, [str(tmp_path / "nope")])
    assert bad.exit_code == 2 and "nope: not a directory" in bad.output
    (tmp_path / "empty").mkdir()
    bad = runner.invoke(app, [str(tmp_path / "empty")])
    assert bad.exit_code == 2 and "meta.json: missing" in bad.output
    bad = runner.invoke(app, [str(run_a), "--protocol", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "missing.toml: file not found" in bad.output
