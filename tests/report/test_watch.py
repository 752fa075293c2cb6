"""`gcs watch`: finding the recording, refusing without a display, starting the viewer."""

from __future__ import annotations

import stat
import sys
import time
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from gcs.commands.watch import WatchError, find_recording, watch


def _app() -> typer.Typer:
    app = typer.Typer()
    app.command()(watch)
    return app


def test_find_recording(tmp_path: Path) -> None:
    with pytest.raises(WatchError, match="no such file"):
        find_recording(tmp_path / "nope")
    with pytest.raises(WatchError, match="no .rrd recording"):
        find_recording(tmp_path)
    (tmp_path / "other.rrd").write_bytes(b"")
    assert find_recording(tmp_path) == tmp_path / "other.rrd"
    (tmp_path / "more.rrd").write_bytes(b"")
    with pytest.raises(WatchError, match="several recordings"):
        find_recording(tmp_path)
    (tmp_path / "recording.rrd").write_bytes(b"")
    assert find_recording(tmp_path) == tmp_path / "recording.rrd"
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(WatchError, match="not a rerun recording"):
        find_recording(tmp_path / "notes.txt")


def test_no_display_is_a_clear_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "recording.rrd").write_bytes(b"")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    res = CliRunner().invoke(_app(), [str(tmp_path)])
    assert res.exit_code == 2 and "no graphical display" in res.output


def test_viewer_started_on_the_recording(tmp_path: Path) -> None:
    rrd = tmp_path / "recording.rrd"
    rrd.write_bytes(b"")
    seen = tmp_path / "argv.txt"
    fake = tmp_path / "fake-viewer"
    fake.write_text(f"#!/bin/sh\necho \"$@\" > {seen}\n")
    fake.chmod(fake.stat().st_mode | stat.S_IEXEC)
    res = CliRunner().invoke(_app(), [str(tmp_path), "--viewer", str(fake)])
    assert res.exit_code == 0, res.output
    deadline = time.monotonic() + 10
    while not seen.exists() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert seen.read_text().strip() == str(rrd)
