"""``gcs watch``: open a saved rerun recording in the viewer.

Examples::

    gcs watch runs/<run-dir>                 # the run's recording.rrd
    gcs watch runs/<run-dir>/recording.rrd

The viewer is the ``rerun`` executable shipped with rerun-sdk, started with
its server bound to 127.0.0.1; it needs a graphical display. Without one, copy the .rrd to a machine that has one and
run ``rerun recording.rrd`` there.
"""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console

from gcs.telemetry.rerun_sink import RerunSinkError, has_display, viewer_executable

RECORDING_NAME = "recording.rrd"


class WatchError(RuntimeError):
    pass


def find_recording(run: Path) -> Path:
    """``run`` is an .rrd file or a run directory holding recording.rrd (or exactly one .rrd)."""
    if run.is_file():
        if run.suffix != ".rrd":
            raise WatchError(f"{run}: not a rerun recording (expected a .rrd file)")
        return run
    if run.is_dir():
        default = run / RECORDING_NAME
        if default.is_file():
            return default
        found = sorted(run.glob("*.rrd"))
        if len(found) == 1:
            return found[0]
        if not found:
            raise WatchError(f"{run}: no .rrd recording in this directory (fly or dry-run with --rerun save)")
        raise WatchError(f"{run}: several recordings ({', '.join(p.name for p in found)}); name one")
    raise WatchError(f"{run}: no such file or directory")


def watch(
    run: Path = typer.Argument(..., help="a run directory (opens its recording.rrd) or an .rrd file"),
    viewer: Optional[str] = typer.Option(None, "--viewer", help="viewer command (default: rerun from rerun-sdk)"),
) -> None:
    """Open a saved rerun recording in the rerun viewer."""
    err = Console(stderr=True)
    try:
        rrd = find_recording(run)
        cmd = [viewer] if viewer else [viewer_executable()]
        if viewer is None and not has_display():
            raise WatchError(
                f"no graphical display (DISPLAY/WAYLAND_DISPLAY unset) to show {rrd}; "
                f"copy it to a machine with a display and run `rerun {rrd.name}` there"
            )
        if viewer is None:
            # the viewer also hosts a gRPC server (default: every interface); keep it on this machine
            cmd += ["--bind", "127.0.0.1"]
        proc = subprocess.Popen([*cmd, str(rrd)], start_new_session=True)
    except (WatchError, RerunSinkError) as exc:
        err.print(f"gcs watch: error: {exc}", markup=False, highlight=False, soft_wrap=True)
        raise typer.Exit(2) from None
    except OSError as exc:
        err.print(f"gcs watch: error: cannot start the viewer {cmd[0]!r}: {exc}", markup=False, soft_wrap=True)
        raise typer.Exit(2) from None
    err.print(f"viewer started (pid {proc.pid}) on {rrd}", markup=False, highlight=False)
