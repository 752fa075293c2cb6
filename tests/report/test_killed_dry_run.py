"""A real dry-run killed with SIGKILL halfway still yields a report of its completed waypoints."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gcs.report.build import build_report
from gcs.telemetry.runlog import read_run

WAIT_S = 180.0


def _segment_ends(run_dir: Path) -> int:
    try:
        return (run_dir / "events.jsonl").read_text().count('"segment_end"')
    except FileNotFoundError:
        return 0


@pytest.mark.sockets
@pytest.mark.slow
def test_sigkill_dry_run_then_report(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    cmd = [sys.executable, "-m", "gcs.cli", "dry-run", "stage_b", "--vehicle", "tello", "--repeats", "1",
           "--runs-dir", str(runs), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    try:
        deadline = time.monotonic() + WAIT_S
        run_dir = None
        while time.monotonic() < deadline and proc.poll() is None:
            dirs = list(runs.glob("*")) if runs.exists() else []
            if dirs and _segment_ends(dirs[0]) >= 2:
                run_dir = dirs[0]
                break
            time.sleep(0.1)
        assert run_dir is not None, f"dry-run never logged two segment ends: {proc.stderr.read().decode() if proc.poll() is not None else 'timeout'}"
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    assert not (run_dir / "ticks.parquet").exists()

    run = read_run(run_dir)
    assert run.source == "jsonl" and run.status == "incomplete"
    done = [s for s in run.segments() if s.complete]
    assert len(done) >= 2

    rep = build_report([run_dir], tmp_path / "report")
    md = rep.markdown.read_text()
    assert "## Stage B: mission validation (Table V, part B)" in md
    seg_csv = (tmp_path / "report" / "stage_b_segments.csv").read_text().splitlines()
    assert len(seg_csv) - 1 == len(done)  # every completed waypoint, nothing else
    table = json.loads((tmp_path / "report" / "stage_b_table.json").read_text())
    assert table["rows"][0][2].endswith(f"/{len(done)}")
    assert len(rep.figures) == 4 and all(p.stat().st_size > 10_000 for p in rep.figures)
