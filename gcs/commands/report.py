"""``gcs report``: tables and figures from run logs alone.

Examples::

    gcs report runs/20261212T080000Z-ab12cd_stage_a_tello
    gcs report runs/*stage_a* runs/*stage_b* --out reports/hardware
    gcs report runs/<dir> --protocol protocols/stage_a.toml --no-figures

Reads each run directory (even one whose process was killed: the JSONL logs are
read up to the last whole line, and only segments with a logged end are
evaluated), groups runs by mission kind and protocol, prints the tables and
writes ``report.md`` with PNG figures and CSV/JSON tables into ``--out``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer
from rich.console import Console

from gcs.config import ConfigError
from gcs.telemetry.runlog import RunLogError


def report(
    run_dirs: list[Path] = typer.Argument(..., help="one or more run directories written by fly / dry-run"),
    out: Optional[Path] = typer.Option(
        None, "--out", help="output directory (default: RUN_DIR/report for one run, ./report for several)"
    ),
    protocol: Optional[str] = typer.Option(
        None, "--protocol", help="protocol name or TOML file for every run (default: the run's own copy, else by mission kind)"
    ),
    figures: bool = typer.Option(True, "--figures/--no-figures", help="write the PNG figures"),
) -> None:
    """Regenerate the paper's tables (Stage A/B, Phase I, Phase II) and figures from run logs."""
    from gcs.report.build import build_report

    err = Console(stderr=True)
    target = out if out is not None else (run_dirs[0] / "report" if len(run_dirs) == 1 else Path("report"))
    try:
        rep = build_report(run_dirs, target, protocol=protocol, figures=figures)
    except (RunLogError, ConfigError) as exc:
        err.print(f"gcs report: error: {exc}", markup=False, highlight=False, soft_wrap=True)
        raise typer.Exit(2) from None
    except OSError as exc:
        err.print(f"gcs report: error: cannot write {target}: {exc}", markup=False, highlight=False, soft_wrap=True)
        raise typer.Exit(2) from None
    console = Console()
    for table in rep.tables:
        if not table.title.startswith("Per waypoint"):
            console.print(table.to_rich())
    for w in rep.warnings:
        err.print(f"warning: {w}", markup=False, highlight=False, soft_wrap=True)
    err.print(f"report: {rep.markdown} ({len(rep.figures)} figures)", markup=False, highlight=False, soft_wrap=True)
