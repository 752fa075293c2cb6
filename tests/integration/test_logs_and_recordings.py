"""Run logs survive SIGKILL; a dry-run's rerun recording has one sample per tick."""

import json
import os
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


@pytest.mark.sockets
def test_sigkill_mid_dry_run_leaves_a_log_that_report_still_reads(tmp_path):
    runs = tmp_path / "runs"
    proc = subprocess.Popen(GCS + ["dry-run", "stage_b", "--vehicle", "tello", "--repeats", "1", "--quiet",
                                   "--runs-dir", str(runs)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        run_dir = None
        while time.monotonic() < deadline:
            dirs = list(runs.glob("*")) if runs.exists() else []
            if dirs:
                run_dir = dirs[0]
                if sum(e["kind"] == "segment_end" for e in _events(run_dir)) >= 2:
                    break
            if proc.poll() is not None:
                pytest.fail(f"dry-run ended early: {proc.stderr.read().decode()[-2000:]}")
            time.sleep(0.2)
        else:
            pytest.fail("two segments were not completed in 120 s")
        time.sleep(1.2)  # at least one flush interval after the second segment
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    assert not (run_dir / "ticks.parquet").exists()  # it never got to close the log

    run = read_run(run_dir)
    assert run.meta["mission"] == "stage_b"
    ended = [e for e in run.events if e["kind"] == "segment_end"]
    assert len(ended) >= 2 and not any(e["kind"] == "run_end" for e in run.events)

    out = tmp_path / "report"
    rep = subprocess.run(GCS + ["report", str(run_dir), "--out", str(out)], capture_output=True, text=True, timeout=120)
    assert rep.returncode == 0, rep.stderr[-2000:]
    md = (out / "report.md").read_text()
    assert "Stage B" in md
    # the table counts exactly the segments that completed before the kill
    assert f"{sum(e['data']['reached'] for e in ended)}/{len(ended)}" in md
    assert list(out.glob("*.png"))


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
