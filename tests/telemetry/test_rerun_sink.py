"""A saved recording read back with rerun's own reader: entity paths, one sample per tick."""

from __future__ import annotations

import asyncio
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from gcs.telemetry.base import Event, TickRecord
from gcs.telemetry.rerun_sink import PER_TICK_ENTITIES, TIMELINE, RerunSink
from gcs.telemetry.synthetic import SyntheticMission, synthetic_flight


def _record(path: Path, stream, **kw) -> RerunSink:
    async def main() -> RerunSink:
        sink = RerunSink("save", path, run_id="r1", radii={"r_settle": 0.15, "r_in": 0.5}, lossless=True, **kw)
        async with sink:
            for item in stream:
                (sink.on_tick if isinstance(item, TickRecord) else sink.on_event)(item)
                await asyncio.sleep(0)
        return sink

    return asyncio.run(main())


def _read(path: Path) -> tuple[dict[str, list[float]], dict[str, int], list[str]]:
    """Per entity: flight_time values of its temporal rows, and its static row count."""
    times: dict[str, list[float]] = defaultdict(list)
    static: dict[str, int] = defaultdict(int)
    reader = RrdReader(path)
    texts: list[str] = []
    for chunk in reader.stream():
        batch = chunk.to_record_batch()
        if chunk.is_static:
            static[chunk.entity_path] += chunk.num_rows
            continue
        if TIMELINE not in batch.schema.names:
            continue
        col = batch.column(TIMELINE).cast("int64").to_numpy()
        times[chunk.entity_path].extend((col / 1e9).tolist())
        if chunk.entity_path == "/events":
            texts.extend(str(s) for row in batch.column("TextLog:text").to_pylist() for s in row)
    return times, static, texts


def test_saved_recording_has_entities_and_one_sample_per_tick(tmp_path: Path) -> None:
    mission = SyntheticMission(segment_s=2.0, waypoints=((1.0, 0.0, 1.0), (1.0, 1.0, 1.0), (0.0, 1.0, 1.5)))
    stream = list(synthetic_flight("r1", mission, seed=4))
    ticks = [x for x in stream if isinstance(x, TickRecord)]
    path = tmp_path / "run.rrd"
    sink = _record(path, stream, batch_s=0.05)
    assert sink.worker_error is None and sink.dropped == 0 and sink.ticks_logged == len(ticks) == 120

    reader = RrdReader(path)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1  # the default layout travels with it
    times, static, texts = _read(path)
    tick_t = np.array([r.t for r in ticks])
    for entity in (*PER_TICK_ENTITIES, "world/truth"):
        got = np.sort(np.array(times["/" + entity]))
        assert len(got) == len(ticks), entity
        np.testing.assert_allclose(got, tick_t, atol=1e-6, err_msg=entity)
    assert static["/world"] == 1
    # scene furniture logged on segment changes, not per tick
    assert len(times["/world/target"]) == 3 and len(times["/world/target/radii"]) == 3
    assert len(times["/world/waypoints"]) == 3
    assert 1 <= len(times["/world/trail"]) < len(ticks)
    kinds = [e.kind for e in stream if isinstance(e, Event)]
    assert sum(any(tx.startswith(k) for k in kinds) for tx in texts) >= len(kinds)
    assert any(tx.startswith("mode T -> C") for tx in texts)


def test_bad_event_payload_is_logged_not_fatal(tmp_path: Path) -> None:
    stream = list(synthetic_flight("r1", SyntheticMission(segment_s=0.5, waypoints=((1.0, 0.0, 1.0),))))
    stream.insert(3, Event(0.0, "r1", "segment_start", {"segment": 9, "target": "nowhere"}))
    path = tmp_path / "bad.rrd"
    sink = _record(path, stream)
    assert sink.worker_error is None
    times, _, texts = _read(path)
    assert any("without a usable target" in tx for tx in texts)
    assert len(times["/world/vehicle"]) == 10


def test_save_needs_a_path() -> None:
    with pytest.raises(ValueError, match="needs a path"):
        RerunSink("save")
    with pytest.raises(ValueError, match="spawn, serve or save"):
        RerunSink("print")  # type: ignore[arg-type]


def test_radii_and_lossless_from_runtime_meta() -> None:
    from gcs.telemetry.rerun_sink import terminal_radii

    assert terminal_radii({"terminal_radii": {"r_settle": 0.15, "bad": "x"}}) == {"r_settle": 0.15}
    assert terminal_radii({"r_settle_m": 0.15, "r_in_m": 0.5, "rate_hz": 20.0, "r_flag_m": True}) == {
        "settle": 0.15, "in": 0.5,
    }
    sink = RerunSink("save", Path("x.rrd"), meta={"run_id": "r7", "virtual_clock": True, "r_in_m": 0.5})
    assert sink.run_id == "r7" and sink.radii == {"in": 0.5} and sink._lossless


@pytest.mark.slow
def test_dry_run_recording_has_one_sample_per_logged_tick(tmp_path: Path) -> None:
    """The runtime's own `--rerun save` recording against its own run log."""
    import subprocess
    import sys

    from gcs.telemetry.runlog import read_run

    runs = tmp_path / "runs"
    proc = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "dry-run", "stage_b", "--vehicle", "sim", "--repeats", "1",
         "--rerun", "save", "--runs-dir", str(runs), "--quiet"],
        capture_output=True, text=True, timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    (run_dir,) = list(runs.iterdir())
    run = read_run(run_dir)
    times, static, _ = _read(run_dir / "recording.rrd")
    tick_t = np.asarray(run.ticks["t"])
    assert run.n_ticks > 100
    for entity in PER_TICK_ENTITIES:
        got = np.sort(np.array(times["/" + entity]))
        assert len(got) == run.n_ticks, entity
        np.testing.assert_allclose(got, np.sort(tick_t), atol=1e-6, err_msg=entity)
    assert len(times["/world/target"]) == len(run.segments())


def test_spawn_without_display_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    from gcs.telemetry.rerun_sink import RerunSinkError

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")

    async def main() -> None:
        async with RerunSink("spawn"):
            pass

    with pytest.raises(RerunSinkError, match="no graphical display"):
        asyncio.run(main())


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _rows_saved(path: Path, entity: str) -> int:
    """Temporal rows of ``entity`` in an .rrd still being written (0 while unreadable)."""
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a file still being streamed has no footer yet
            return len(_read(path)[0][entity])
    except (OSError, ValueError, RuntimeError):  # RuntimeError: rerun read a frame still being written
        return 0


@pytest.mark.sockets
def test_serve_mode_streams_to_a_loopback_proxy(tmp_path: Path) -> None:
    """serve: our own rerun proxy on 127.0.0.1; a second rerun process saves what it forwards."""
    import subprocess

    from gcs.telemetry.rerun_sink import viewer_executable

    stream = list(synthetic_flight("srv", SyntheticMission(segment_s=1.0)))
    n_ticks = sum(isinstance(x, TickRecord) for x in stream)
    saved = tmp_path / "served.rrd"
    port = _free_port()

    async def main() -> int:
        sink = RerunSink("serve", grpc_port=port, run_id="srv")
        async with sink:
            assert sink.server_uri == f"rerun+http://127.0.0.1:{port}/proxy"
            server = sink._server
            assert server is not None
            cmdline = Path(f"/proc/{server.pid}/cmdline").read_bytes().split(b"\0")
            assert [b"--bind", b"127.0.0.1"] == cmdline[cmdline.index(b"--bind"):cmdline.index(b"--bind") + 2]
            saver = subprocess.Popen(
                [viewer_executable(), "--bind", "127.0.0.1", "--port", str(_free_port()), "--save", str(saved),
                 sink.server_uri], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            )
            for item in stream:
                (sink.on_tick if isinstance(item, TickRecord) else sink.on_event)(item)
                await asyncio.sleep(0)
            # wait (on the condition) until the saver has written every tick it was forwarded
            deadline = asyncio.get_running_loop().time() + 60
            while _rows_saved(saved, "/series/e_pos") < n_ticks and asyncio.get_running_loop().time() < deadline:
                await asyncio.sleep(0.1)
        try:
            saver.wait(timeout=30)  # it stops by itself when the proxy goes away
        finally:
            if saver.poll() is None:
                saver.kill()
                saver.wait(timeout=10)
        assert server.poll() is not None  # the proxy ended with the run
        return sink.ticks_logged

    assert asyncio.run(main()) == n_ticks == 40
    times, _, _ = _read(saved)
    for entity in PER_TICK_ENTITIES:
        assert len(times["/" + entity]) == n_ticks, entity
