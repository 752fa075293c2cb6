"""Ctrl-C lands and keeps the log; a dry-run's rerun recording has one sample per tick.

(SIGKILL mid-run is covered by tests/report/test_killed_dry_run.py.)"""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gcs.telemetry.runlog import read_run

GCS = [sys.executable, "-m", "gcs.cli"]


def _events(run_dir: Path) -> list[dict]:
    p = run_dir / "events.jsonl"
    if not p.exists():
        return []
    out = []
    for line in p.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass  # a line being written
    return out


def test_dry_run_rerun_recording_has_the_entities_and_one_sample_per_tick(tmp_path):
    from rerun.chunk import RrdReader

    rrd = tmp_path / "flight.rrd"
    runs = tmp_path / "runs"
    res = subprocess.run(GCS + ["dry-run", "stage_b", "--vehicle", "sim", "--repeats", "1", "--quiet",
                                "--runs-dir", str(runs), "--rerun", f"save:{rrd}"],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    run = read_run(next(runs.glob("*")))
    n_ticks = len(run.ticks["t"])
    tick_t = np.sort(np.asarray(run.ticks["t"], float))

    times: dict[str, list[float]] = {}
    for chunk in RrdReader(rrd).stream():
        if chunk.is_static:
            times.setdefault(chunk.entity_path, [])
            continue
        batch = chunk.to_record_batch()
        if "flight_time" in batch.schema.names:
            times.setdefault(chunk.entity_path, []).extend(
                (batch.column("flight_time").cast("int64").to_numpy() / 1e9).tolist())
    for entity in ("/world/vehicle", "/world/reference", "/series/e_pos", "/series/speed", "/world/truth"):
        got = np.sort(np.asarray(times[entity]))
        assert len(got) == n_ticks, entity
        np.testing.assert_allclose(got, tick_t, atol=1e-6, err_msg=entity)
    assert "/world/waypoints" in times and "/world/target" in times


@pytest.mark.sockets
def test_ctrl_c_lands_and_still_writes_the_log(tmp_path):
    runs = tmp_path / "runs"
    proc = subprocess.Popen(GCS + ["dry-run", "stage_b", "--vehicle", "tello", "--repeats", "1", "--quiet",
                                   "--runs-dir", str(runs)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        run_dir = None
        while time.monotonic() < deadline:
            dirs = list(runs.glob("*")) if runs.exists() else []
            if dirs and any(e["kind"] == "segment_end" for e in _events(dirs[0])):
                run_dir = dirs[0]
                break
            if proc.poll() is not None:
                pytest.fail(f"dry-run ended early: {proc.stderr.read()[-2000:]}")
            time.sleep(0.2)
        else:
            pytest.fail("no segment completed in 120 s")
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, err[-2000:]  # the mission did not complete
    assert "Ctrl-C: landing" in err and "landed=True" in out
    run = read_run(run_dir)
    kinds = [e["kind"] for e in run.events]
    assert kinds[-1] == "run_end" and run.events[-1]["data"]["status"] == "aborted"
    assert "land" in kinds and "landed" in kinds
    assert (run_dir / "ticks.parquet").exists() and (run_dir / "results.json").exists()
