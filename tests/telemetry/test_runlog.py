"""Run log: what is written, what is read back, and what survives a kill."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from gcs.telemetry._queue import BoundedHandoff
from gcs.telemetry.base import Event, TickRecord
from gcs.telemetry.runlog import (
    TICKS_JSONL,
    TICKS_PARQUET,
    RunLogError,
    RunLogSink,
    read_run,
)
from gcs.telemetry.synthetic import SyntheticMission, synthetic_flight


def _write_run(run_dir: Path, stream, copies=None, **kw) -> RunLogSink:
    async def main() -> RunLogSink:
        sink = RunLogSink(run_dir, {"run_id": "r1", "seed": 7, "operator": "test"}, copies or {}, **kw)
        async with sink:
            for item in stream:
                if isinstance(item, TickRecord):
                    sink.on_tick(item)
                else:
                    sink.on_event(item)
        return sink

    return asyncio.run(main())


def test_directory_layout_meta_and_copies(tmp_path: Path) -> None:
    mission = tmp_path / "m.toml"
    mission.write_text('name = "m"\n')
    run_dir = tmp_path / "run"
    stream = list(synthetic_flight("r1", SyntheticMission(segment_s=2.0), seed=7))
    sink = _write_run(run_dir, stream, copies={"mission": mission}, lossless=True)

    meta = json.loads((run_dir / "meta.json").read_text())
    assert meta["run_id"] == "r1" and meta["seed"] == 7 and meta["operator"] == "test"
    assert len(meta["git_revision"]) == 40 or meta["git_revision"] == "unknown"
    assert meta["started_utc"].endswith("Z") and meta["ended_utc"] >= meta["started_utc"]
    assert meta["status"] == "completed"
    assert (run_dir / "mission.toml").read_text() == 'name = "m"\n'
    assert meta["copies"] == {"mission": "mission.toml"}
    n_ticks = sum(isinstance(x, TickRecord) for x in stream)
    assert meta["n_ticks"] == n_ticks == 80 and sink.dropped == 0
    assert len((run_dir / TICKS_JSONL).read_text().splitlines()) == n_ticks
    assert (run_dir / TICKS_PARQUET).is_file()


def test_parquet_and_jsonl_read_back_identical(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    stream = list(synthetic_flight("r1", SyntheticMission(segment_s=1.0), controllers=("layered", "compact"), seed=3))
    _write_run(run_dir, stream, lossless=True)
    from_pq = read_run(run_dir)
    assert from_pq.source == "parquet"
    (run_dir / TICKS_PARQUET).unlink()
    from_jsonl = read_run(run_dir)
    assert from_jsonl.source == "jsonl"
    assert set(from_pq.ticks) == set(from_jsonl.ticks)
    for k, v in from_pq.ticks.items():
        if v.dtype == object:
            assert list(v) == list(from_jsonl.ticks[k]), k
        else:
            np.testing.assert_array_equal(v, from_jsonl.ticks[k], err_msg=k)
    ticks = [x for x in stream if isinstance(x, TickRecord)]
    np.testing.assert_allclose(from_pq.ticks["position_y"], [r.position[1] for r in ticks])
    np.testing.assert_allclose(from_pq.ticks["command_vx"], [r.command[0] for r in ticks])
    assert list(from_pq.ticks["controller"][:1]) == ["layered"]
    assert [e["kind"] for e in from_pq.events][:3] == ["run_start", "trial_start", "takeoff"]


def test_traces_group_by_controller_and_trial(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    mission = SyntheticMission(segment_s=1.0, scenario="gust_step_y")
    stream = list(synthetic_flight("r1", mission, controllers=("layered", "compact"), trials=2, seed=1))
    _write_run(run_dir, stream, lossless=True)
    traces = read_run(run_dir).traces()
    assert list(traces) == [  # in flight order
        ("layered", 0, "gust_step_y"), ("layered", 1, "gust_step_y"),
        ("compact", 0, "gust_step_y"), ("compact", 1, "gust_step_y"),
    ]
    tr = traces[("compact", 1, "gust_step_y")]
    assert len(tr) == 40 and [s.index for s in tr.segments] == [0, 1]
    assert tr.segments[1].target.position == (1.0, 1.0, 1.0)
    assert set(tr.segment.tolist()) == {0, 1}
    # evaluation judges the logged truth; the controller's view is kept as ``measured``
    assert tr.measured is not None and not np.array_equal(tr.position, tr.measured)
    assert tr.extras["mode"].shape == (40,)


def test_incomplete_segment_left_out(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    stream = list(synthetic_flight("r1", SyntheticMission(segment_s=1.0), seed=2))
    # cut the stream halfway through the second segment, as a kill would
    second_start = [i for i, x in enumerate(stream) if isinstance(x, Event) and x.kind == "segment_start"][1]
    _write_run(run_dir, stream[: second_start + 10], lossless=True)
    run = read_run(run_dir)
    assert run.status == "incomplete"
    segs = run.segments()
    assert [s.complete for s in segs] == [True, False]
    (tr,) = run.traces().values()
    assert len(tr.segments) == 1 and np.count_nonzero(tr.segment == -1) == 9
    (tr_all,) = run.traces(include_incomplete=True).values()
    assert [s.complete for s in tr_all.segments] == [True, False]


def test_truncated_and_garbled_lines_tolerated(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    stream = list(synthetic_flight("r1", SyntheticMission(segment_s=1.0), seed=2))
    _write_run(run_dir, stream, lossless=True)
    (run_dir / TICKS_PARQUET).unlink()
    lines = (run_dir / TICKS_JSONL).read_text().splitlines(keepends=True)
    lines[5] = "{not json\n"
    torn = "".join(lines) + lines[-1][: len(lines[-1]) // 2]
    (run_dir / TICKS_JSONL).write_text(torn)
    run = read_run(run_dir)
    assert run.n_ticks == 39
    assert any(":6: unreadable line skipped" in w for w in run.warnings)
    assert any(":41: torn last line ignored" in w for w in run.warnings)


def test_not_a_run_dir_and_reuse_refused(tmp_path: Path) -> None:
    with pytest.raises(RunLogError, match="meta.json: missing"):
        read_run(tmp_path)
    run_dir = tmp_path / "run"
    _write_run(run_dir, [], lossless=True)
    with pytest.raises(RunLogError, match="already holds a run log"):
        _write_run(run_dir, [])
    with pytest.raises(RunLogError, match="not a file"):
        _write_run(tmp_path / "run2", [], copies={"mission": tmp_path / "nope.toml"})


def test_handoff_drops_and_counts_when_full() -> None:
    q = BoundedHandoff(3)
    assert [q.offer(i) for i in range(5)] == [True, True, True, False, False]
    assert q.dropped == 2
    items, stopped = q.take(timeout=0.0)
    assert items == [0, 1, 2] and not stopped
    q.close()
    assert not q.offer(9) and q.dropped == 3
    assert q.take(timeout=0.0) == ([], True)


def test_sink_accounts_for_every_tick(tmp_path: Path) -> None:
    rec = next(x for x in synthetic_flight("r1") if isinstance(x, TickRecord))

    async def main() -> RunLogSink:
        sink = RunLogSink(tmp_path / "run", {"run_id": "r1"}, queue_size=4)
        async with sink:
            for _ in range(5000):  # no await: whatever the writer cannot take is dropped, never waited for
                sink.on_tick(rec)
        return sink

    sink = asyncio.run(main())
    meta = json.loads((tmp_path / "run" / "meta.json").read_text())
    assert meta["n_ticks"] + meta["dropped"] == 5000 and meta["dropped"] == sink.dropped
    assert read_run(tmp_path / "run").n_ticks == meta["n_ticks"]


_KILLED_WRITER = textwrap.dedent(
    """
    import asyncio, sys, time
    from pathlib import Path
    from gcs.telemetry.runlog import RunLogSink
    from gcs.telemetry.base import TickRecord
    from gcs.telemetry.synthetic import SyntheticMission, synthetic_flight

    async def main():
        stream = list(synthetic_flight("k1", SyntheticMission(segment_s=4.0), seed=5))
        async with RunLogSink(Path(sys.argv[1]), {"run_id": "k1"}, flush_interval_s=0.2) as sink:
            for i, item in enumerate(stream):
                (sink.on_tick if isinstance(item, TickRecord) else sink.on_event)(item)
                if i == 100:
                    print("HALFWAY", flush=True)
                await asyncio.sleep(0.002)
            print("FINISHED", flush=True)

    asyncio.run(main())
    """
)


def test_sigkill_mid_run_leaves_readable_log(tmp_path: Path) -> None:
    run_dir = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, "-c", _KILLED_WRITER, str(run_dir)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "HALFWAY"
        # wait (on the condition, not a fixed time) until the first segment's end is on disk
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            ev = run_dir / "events.jsonl"
            if ev.exists() and '"segment_end"' in ev.read_text():
                break
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not (run_dir / TICKS_PARQUET).exists()
    run = read_run(run_dir)
    assert run.source == "jsonl" and run.status == "incomplete"
    assert run.n_ticks >= 80
    (tr,) = run.traces().values()
    assert len(tr.segments) == 1 and tr.segments[0].complete


def test_wrongly_typed_ticks_and_events_are_skipped_with_a_warning(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    stream = list(synthetic_flight("r1", SyntheticMission(segment_s=1.0, waypoints=((1.0, 0.0, 1.0), (0.0, 1.0, 1.0))), seed=2))
    _write_run(run_dir, stream, lossless=True)
    (run_dir / TICKS_PARQUET).unlink()
    lines = (run_dir / TICKS_JSONL).read_text().splitlines(keepends=True)
    bad = json.loads(lines[2])
    bad["position"] = "here"
    lines[2] = json.dumps(bad) + "\n"
    (run_dir / TICKS_JSONL).write_text("".join(lines))
    events = (run_dir / "events.jsonl").read_text().splitlines(keepends=True)
    starts = [i for i, line in enumerate(events) if '"segment_start"' in line]
    ev = json.loads(events[starts[1]])
    ev["data"]["target"] = [1.0, "x"]
    events[starts[1]] = json.dumps(ev) + "\n"
    events.insert(1, json.dumps({"t": 0.0, "run_id": "r1", "kind": "takeoff", "data": [1, 2]}) + "\n")
    (run_dir / "events.jsonl").write_text("".join(events))

    run = read_run(run_dir)
    assert run.n_ticks == 39
    assert any("ticks.jsonl:3: bad tick skipped: field 'position'" in w for w in run.warnings)
    assert any("event 1 ignored" in w for w in run.warnings)
    (tr,) = run.traces().values()
    assert len(tr.segments) == 1
    assert any("has bad target [1.0, 'x']; segment left out" in w for w in run.warnings)
