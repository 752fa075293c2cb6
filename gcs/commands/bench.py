"""``gcs bench``: the Phase-I benchmark in one command (Table III form).

Example::

    gcs bench --plant tello --scenarios stochastic_wind,none --seeds 10 --workers 2 --out runs/bench

Controllers x scenarios x seeds, headless and in-process (``gcs.sim.run_trial``);
prints the Phase-I table and writes, into ``--out``: ``trials.json`` (every
trial, every segment metric, plus the run's settings), ``segments.csv`` (one
row per trial segment), ``trials.csv`` (one row per trial), ``phase1_table.{csv,json,md}``.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from gcs.config import ConfigError
from gcs.eval.benchmark import (
    DEFAULT_TARGETS,
    TrialSpec,
    controller_factory,
    load_targets,
    make_specs,
    run_benchmark,
    segment_length_s,
)
from gcs.eval.metrics import TrialResult, late_stage_stats, nanmean
from gcs.eval.protocol import load_protocol
from gcs.eval.tables import phase1_table

DEFAULT_CONTROLLERS = "layered,compact,aggressive"
DEFAULT_SCENARIOS = "stochastic_wind,none"


def _names(text: str, what: str, known: tuple[str, ...]) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise typer.BadParameter(f"--{what}: give at least one name (known: {', '.join(known)})")
    unknown = [n for n in names if n.partition(":")[0] not in known]
    if unknown:
        raise typer.BadParameter(f"--{what}: unknown {', '.join(map(repr, unknown))} (known: {', '.join(known)})")
    if len(set(names)) != len(names):
        raise typer.BadParameter(f"--{what}: {text!r} names one more than once")
    return names


def bench(
    controllers: str = typer.Option(DEFAULT_CONTROLLERS, "--controllers",
                                    help="comma-separated controller names, each optionally NAME:PRESET "
                                         "(e.g. compact:compact_tight_tello)"),
    scenarios: str = typer.Option(DEFAULT_SCENARIOS, "--scenarios", help="comma-separated disturbance scenarios"),
    seeds: int = typer.Option(10, "--seeds", help="trials per controller and scenario (seeds first-seed, +1, ...)"),
    first_seed: int = typer.Option(0, "--first-seed", help="seed of the first trial"),
    plant: str = typer.Option("tello", "--plant", help="plant preset (tello | px4); also picks controller presets"),
    targets: Path = typer.Option(
        DEFAULT_TARGETS, "--targets", help="TOML file of waypoints flown in order (like protocols/phase1_targets.toml)"
    ),
    protocol: str = typer.Option("phase1", "--protocol", help="protocol name or TOML file (windows, tolerances)"),
    out: Path = typer.Option(Path("runs/bench"), "--out", help="directory for JSON and CSV results"),
    workers: int = typer.Option(1, "--workers", help="parallel worker processes"),
    bias_map: Optional[Path] = typer.Option(
        None, "--bias-map", help="target bias map (.npz) for the benchmark-only 'layered+map' controller"
    ),
) -> None:
    """Run the Phase-I benchmark: controllers x scenarios x seeds, headless, and print Table III.

    Same seeds, same numbers, whatever --workers is. Every controller faces the
    same wind for a given seed. Example:

        gcs bench --plant tello --scenarios stochastic_wind,none --seeds 10 --workers 2 --out runs/bench
    """
    err = Console(stderr=True)
    try:
        specs = _plan(controllers, scenarios, seeds, first_seed, plant, targets, protocol, workers, bias_map)
        results = _run(specs, workers, err)
    except (ConfigError, typer.BadParameter) as exc:
        msg = exc.format_message() if isinstance(exc, typer.BadParameter) else str(exc)
        err.print(f"gcs bench: error: {msg}", markup=False, highlight=False, soft_wrap=True)
        raise typer.Exit(2) from None
    proto = specs[0].protocol
    table = phase1_table(results, proto)
    Console().print(table.to_rich())
    try:
        written = write_outputs(out, results, table, _settings(specs, workers, targets))
    except OSError as exc:
        err.print(f"gcs bench: error: cannot write results to {out}: {exc}", markup=False, soft_wrap=True)
        raise typer.Exit(2) from None
    err.print(f"results: {', '.join(str(p) for p in written)}", markup=False, highlight=False, soft_wrap=True)


def _plan(
    controllers: str, scenarios: str, seeds: int, first_seed: int, plant: str, targets: Path, protocol: str,
    workers: int, bias_map: Path | None,
) -> list[TrialSpec]:
    from gcs.control import available_controllers
    from gcs.sim import SCENARIOS, load_plant_preset

    ctrl = _names(controllers, "controllers", available_controllers())
    scen = _names(scenarios, "scenarios", SCENARIOS)
    if seeds < 1:
        raise typer.BadParameter(f"--seeds must be at least 1, got {seeds}")
    if workers < 1:
        raise typer.BadParameter(f"--workers must be at least 1, got {workers}")
    load_plant_preset(plant)  # fail here, not in a worker
    proto = load_protocol(protocol)
    segment_length_s(proto)
    targets_list = load_targets(targets)
    if bias_map is not None and not any(c.partition(":")[0].endswith("+map") for c in ctrl):
        raise typer.BadParameter("--bias-map is only used by the 'layered+map' controller; add it to --controllers")
    specs = make_specs(ctrl, scen, range(first_seed, first_seed + seeds), targets_list, proto, plant=plant,
                       bias_map=bias_map)
    factory = controller_factory(specs[0].factory)
    # a missing preset or bias map fails here, before any trial runs
    for spec in {s.controller: s for s in specs}.values():
        factory(spec.controller.partition(":")[0], spec.controller_preset, plant,
                **({"bias_map": spec.bias_map} if spec.bias_map else {}))
    return specs


def _run(specs: list[TrialSpec], workers: int, err: Console) -> list[TrialResult]:
    columns = (TextColumn("[bold]bench"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("{task.description}"))
    with Progress(*columns, console=err) as bar:
        task = bar.add_task("", total=len(specs))

        def done(spec: TrialSpec, result: TrialResult) -> None:
            bar.update(task, advance=1, description=f"{spec.controller} / {spec.scenario} / seed {spec.seed}")

        return run_benchmark(specs, workers=workers, on_result=done)


def _settings(specs: list[TrialSpec], workers: int, targets: Path) -> dict:
    s = specs[0]
    return {
        "controllers": list(dict.fromkeys(x.controller for x in specs)),
        "scenarios": list(dict.fromkeys(x.scenario for x in specs)),
        "seeds": sorted({x.seed for x in specs}),
        "plant": s.plant,
        "dt_s": s.dt_s,
        "targets_file": str(targets),
        "targets": [{"position": list(t.position), "yaw": t.yaw} for t in s.targets],
        "protocol": s.protocol.model_dump(),
        "workers": workers,
        "bias_map": next((x.bias_map for x in specs if x.bias_map), None),
    }


SEGMENT_COLUMNS = (
    "controller", "scenario", "wind", "trial", "seed", "segment", "reached", "time_to_reach_s", "overshoot_m",
    "terminal_position_error_m", "terminal_yaw_error_rad", "final_position_error_m", "late_mean_m", "late_std_m",
    "late_yaw_mean_rad", "hold_rms_speed_mps", "strict", "grace", "grace_t_g_s", "failure",
)


TRIAL_COLUMNS = (
    "controller", "scenario", "wind", "trial", "seed", "segments_reached", "segments_total", "late_mean_m",
    "late_std_m", "mean_time_to_reach_s", "mission_time_s", "strict_passed", "grace_passed", "final_position_error_m",
)


def trial_row(r: TrialResult) -> list:
    mean, std = late_stage_stats(r.segments)
    values = (
        r.controller, r.scenario, r.wind, r.trial, r.seed, r.segments_reached, r.segments_total, mean, std,
        nanmean(s.time_to_reach_s for s in r.segments if s.reached), r.mission_time_s, r.strict_passed,
        r.grace_passed, r.final_position_error_m,
    )
    return ["" if isinstance(v, float) and math.isnan(v) else v for v in values]


def write_outputs(out: Path, results: list[TrialResult], table, settings: dict) -> list[Path]:
    """trials.json, trials.csv, segments.csv and the table as CSV, JSON and Markdown."""
    out.mkdir(parents=True, exist_ok=True)
    trials = out / "trials.json"
    trials.write_text(
        json.dumps({"settings": settings, "trials": [r.to_dict() for r in results], "table": table.to_dict()},
                   indent=1, allow_nan=False)
    )
    trials_csv = out / "trials.csv"
    with trials_csv.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(TRIAL_COLUMNS)
        w.writerows(trial_row(r) for r in results)
    seg_csv = out / "segments.csv"
    with seg_csv.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(SEGMENT_COLUMNS)
        for r in results:
            d = r.to_dict()
            for s in d["segments"]:
                row = {**{k: d[k] for k in ("controller", "scenario", "wind", "trial", "seed")}, **s,
                       "segment": s["index"]}
                w.writerow(["" if row[c] is None else row[c] for c in SEGMENT_COLUMNS])
    paths = [trials, trials_csv, seg_csv, table.to_csv(out / "phase1_table.csv")]
    (out / "phase1_table.json").write_text(table.to_json())
    (out / "phase1_table.md").write_text(table.to_markdown())
    return paths + [out / "phase1_table.json", out / "phase1_table.md"]


def register(app: typer.Typer) -> None:
    """Mount as ``gcs bench`` (called by gcs/cli.py)."""
    app.command("bench")(bench)


__all__ = ["bench", "register", "write_outputs"]
