"""``gcs eval phase2``: controllers × scenarios × N trials through the MAVLink stack (Table IV)."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.markup import escape

from gcs.config import ConfigError, validate_model
from gcs.telemetry.base import SinkBase

err = Console(stderr=True)
out = Console()


class TrialWind(SinkBase):
    """Restarts the emulated wind at every scored segment start, seeded per trial.

    Each Phase-II trial then meets its scenario (e.g. the lateral step of
    ``gust_step_y``) from its own start, reproducibly, as a fresh simulator
    launch per trial would; between trials the wind simply carries on.
    """

    name = "trial-wind"

    def __init__(self, world, scenario: str, seed: int) -> None:
        self.world, self.scenario, self.seed = world, scenario, seed

    def on_event(self, ev) -> None:
        if ev.kind == "segment_start":
            self.world.restart_disturbance(self.scenario, seed=self.seed * 1000 + int(ev.data["trial"]))


def _campaign_mission(base, scenario: str, controller: str, trials: int):
    """One flight: ``trials`` repetitions of the file's waypoint block with one controller.

    Each (scenario, controller) pair is its own flight, as on a real vehicle
    where the battery is changed between series.
    """
    data = base.model_dump()
    data["scenario"] = scenario
    block = next((b for b in data["blocks"] if b["controller"] == controller), None)
    if block is None:  # a controller the file doesn't list flies the file's first block
        block = {**data["blocks"][0], "controller": controller, "preset": None}
    data["blocks"] = [{**block, "repeats": trials}]
    m = validate_model(type(base), data, f"{base.source} (phase2 campaign)")
    m.source = base.source
    return m


def phase2(
    scenarios: str = typer.Option("combo_hard,gust_step_y", help="comma-separated disturbance scenarios"),
    controllers: str = typer.Option("compact,layered", help="comma-separated controllers"),
    trials: int = typer.Option(8, min=1, max=200, help="trials per controller and scenario"),
    mission: str = typer.Option("phase2", help="mission file or name (kind phase2, fixed segments)"),
    vehicle: str = typer.Option("px4", help="px4 (PX4 emulator through MAVSDK, real sockets) | sim (virtual clock)"),
    seed: int = typer.Option(0, help="base seed; trial k of a scenario uses seed*1000+k"),
    runs_dir: Path = typer.Option(Path("runs"), help="where run directories are written"),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="write phase2.md and phase2.json here"),
    quiet: bool = typer.Option(False, help="no live status line"),
) -> None:
    """Phase II: fly each controller N times per scenario and print the Strict/Grace table (paper Table IV)."""
    from gcs.commands.flight import FlightOptions, evaluate, execute, write_results
    from gcs.commands.urls import build_dry_run_setup
    from gcs.control import available_controllers
    from gcs.eval import tables
    from gcs.mission.model import load_mission
    from gcs.sim.disturbance import SCENARIOS

    scen = [s.strip() for s in scenarios.split(",") if s.strip()]
    ctrls = [c.strip() for c in controllers.split(",") if c.strip()]
    for s in scen:
        if s not in SCENARIOS:
            _fail(f"--scenarios: unknown scenario {s!r} (known: {', '.join(SCENARIOS)})")
    for c in ctrls:
        if c not in available_controllers():
            _fail(f"--controllers: unknown controller {c!r} (known: {', '.join(available_controllers())})")
    if vehicle not in ("px4", "sim"):
        _fail(f"--vehicle {vehicle!r}: expected px4 or sim")
    try:
        base = load_mission(mission)
        if base.kind != "phase2":
            _fail(f"{base.source}: mission.kind = {base.kind!r}: phase2 needs a mission of kind 'phase2'")
        campaigns = [_campaign_mission(base, s, c, trials) for s in scen for c in ctrls]
    except ConfigError as exc:
        _fail(str(exc))

    all_results, run_dirs, protocol = [], [], None
    for m in campaigns:
        err.print(f"[bold]Phase II[/]: {m.scenario}: {m.blocks[0].controller} × {trials} trials via {vehicle}")
        opts = FlightOptions(runs_dir=runs_dir, seed=seed, quiet=quiet)

        async def main(m=m):
            setup = await build_dry_run_setup(m, "sim-px4" if vehicle == "sim" else "px4", seed)
            setup.extra_sinks.append(TrialWind(setup.world, m.scenario, seed))
            return setup, await execute(setup, opts, console=err)

        try:
            setup, (result, run_dir, recorder) = asyncio.run(main())
        except ConfigError as exc:
            _fail(str(exc))
        summary = evaluate(recorder, m)
        write_results(run_dir, summary, result)
        run_dirs.append(run_dir)
        all_results += summary["results"]
        protocol = summary.get("protocol")
        if result.status != "completed":
            err.print(f"[yellow]{m.scenario}: {result.status}: {result.reason}[/]")
    table = tables.phase2_table(all_results, protocol)
    out.print(table.to_rich())
    out.print("runs: " + " ".join(str(d) for d in run_dirs), highlight=False)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "phase2.md").write_text(table.to_markdown() + "\n")
        (out_dir / "phase2.json").write_text(json.dumps([r.to_dict() for r in all_results], indent=1))


def _fail(message: str) -> None:
    err.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(2)
