"""``gcs``: the command-line ground station (typer). The composition root.

    gcs dry-run                      # Stage-B mission against the emulators on 127.0.0.1
    gcs dry-run stage_a --vehicle sim
    gcs fly stage_b --vehicle tello://192.168.10.1 --pose vicon-udp://0.0.0.0:51001/Tello1
    gcs bench --seeds 10 --workers 2
    gcs report runs/<run-dir> --out reports/
    gcs emulate tello | vicon | px4
    gcs eval phase2 --trials 8
    gcs watch runs/<run-dir>/recording.rrd
"""

from __future__ import annotations

import asyncio
import importlib
import sys
from pathlib import Path
from typing import Optional

import typer
from rich.console import Console
from rich.markup import escape

from gcs.config import ConfigError

app = typer.Typer(
    name="gcs",
    help="Ground-control station for disturbance-robust, terminal-precise multi-waypoint UAV flight.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
emulate_app = typer.Typer(help="Run a protocol-faithful emulator standalone (Ctrl-C stops it).", no_args_is_help=True)
eval_app = typer.Typer(help="Evaluation campaigns (Phase II over MAVLink).", no_args_is_help=True)
app.add_typer(emulate_app, name="emulate")
app.add_typer(eval_app, name="eval")

err = Console(stderr=True)
out = Console()


def fail(message: str, code: int = 2) -> None:
    """One line, no traceback."""
    err.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


RERUN_HELP = "rerun viewer: off | spawn | serve | save (into the run dir) | save:PATH"
MQTT_HELP = "MQTT bridge, e.g. mqtt://user:pass@127.0.0.1:1883 (mqtts:// for TLS); off by default"


def _parse_rerun(value: str) -> str:
    mode = value.split(":", 1)[0]
    if mode not in ("off", "spawn", "serve", "save"):
        raise typer.BadParameter(f"{value!r}: expected off, spawn, serve, save or save:PATH")
    return value


def _mission(name: str, repeats: Optional[int], scenario: Optional[str]):
    """Load a mission and apply command-line overrides, re-validated like the file."""
    from gcs.config import validate_model
    from gcs.mission.model import Mission, load_mission
    m = load_mission(name)
    if repeats is None and scenario is None:
        return m
    if repeats is not None and repeats < 1:
        raise typer.BadParameter(f"--repeats {repeats}: must be at least 1")
    data = m.model_dump()
    if scenario is not None:
        data["scenario"] = scenario
    if repeats is not None:
        for b in data["blocks"]:
            b["repeats"] = repeats
    m2 = validate_model(Mission, data, f"{m.source} (with command-line overrides)")
    m2.source = m.source
    return m2


def _run_flight(setup_builder, *, rerun: str, mqtt: Optional[str], seed: int, runs_dir: Path, quiet: bool) -> None:
    from gcs.commands.flight import FlightOptions, evaluate, execute, write_results
    opts = FlightOptions(runs_dir=runs_dir, rerun=rerun, mqtt=_mqtt_settings(mqtt), seed=seed, quiet=quiet)

    async def main():
        setup = await setup_builder()
        return setup, await execute(setup, opts, console=err)

    try:
        setup, (result, run_dir, recorder) = asyncio.run(main())
    except ConfigError as exc:
        fail(str(exc))
    except KeyboardInterrupt:
        fail("interrupted", code=130)
    summary = evaluate(recorder, setup.mission)
    write_results(run_dir, summary, result)
    for table in summary["tables"]:
        out.print(table.to_rich())
    colour = "green" if result.status == "completed" else "yellow"
    out.print(f"[{colour}]{result.status}[/]: " + escape(f"{result.reason}; {result.reached}/{len(result.segments)} "
              f"segments reached; landed={result.landed}; log: {run_dir}"), highlight=False)
    if result.status != "completed":
        raise typer.Exit(1)


def _mqtt_settings(url: Optional[str]):
    if not url:
        return None
    from gcs.commands.urls import parse_mqtt_url
    return parse_mqtt_url(url)


@app.command()
def fly(
    mission: str = typer.Argument(..., help="mission file or shipped mission name (stage_a, stage_b, phase2)"),
    vehicle: str = typer.Option(..., "--vehicle", help="tello[://HOST[:PORT]] | mavlink[://MAVSDK-URL] | sim[:tello|px4]"),
    pose: str = typer.Option("auto", "--pose", help="vicon-udp://HOST:PORT/OBJECT | vicon://HOST/OBJECT (DataStream SDK) | vehicle | sim | auto"),
    repeats: Optional[int] = typer.Option(None, help="override every block's repeat count"),
    scenario: Optional[str] = typer.Option(None, help="override the disturbance scenario (simulated vehicles only)"),
    rerun: str = typer.Option("off", help=RERUN_HELP, callback=_parse_rerun),
    mqtt: Optional[str] = typer.Option(None, help=MQTT_HELP),
    seed: int = typer.Option(0, help="seed for simulated vehicles and logs"),
    runs_dir: Path = typer.Option(Path("runs"), help="where run directories are written"),
    quiet: bool = typer.Option(False, help="no live status line"),
) -> None:
    """Fly a mission on a real vehicle (or the in-process simulator with --vehicle sim)."""
    from gcs.commands.urls import build_fly_setup
    try:
        m = _mission(mission, repeats, scenario)
    except ConfigError as exc:
        fail(str(exc))

    async def builder():
        return build_fly_setup(m, vehicle, pose, seed)
    _run_flight(builder, rerun=rerun, mqtt=mqtt, seed=seed, runs_dir=runs_dir, quiet=quiet)


@app.command("dry-run")
def dry_run(
    mission: str = typer.Argument("stage_b", help="mission file or shipped mission name"),
    vehicle: str = typer.Option("tello", "--vehicle", help="tello (Tello + Vicon emulators) | px4 (PX4 emulator via MAVSDK) | sim (virtual clock)"),
    repeats: Optional[int] = typer.Option(None, help="override every block's repeat count"),
    scenario: Optional[str] = typer.Option(None, help="override the mission's disturbance scenario"),
    rerun: str = typer.Option("off", help=RERUN_HELP, callback=_parse_rerun),
    mqtt: Optional[str] = typer.Option(None, help=MQTT_HELP),
    seed: int = typer.Option(0, help="seed for the emulated world (wind, noise)"),
    runs_dir: Path = typer.Option(Path("runs"), help="where run directories are written"),
    quiet: bool = typer.Option(False, help="no live status line"),
) -> None:
    """Fly a mission against emulators on 127.0.0.1 through the real sockets and protocols."""
    from gcs.commands.urls import build_dry_run_setup
    if vehicle not in ("tello", "px4", "sim"):
        fail(f"--vehicle {vehicle!r}: expected tello, px4 or sim")
    try:
        m = _mission(mission, repeats, scenario)
    except ConfigError as exc:
        fail(str(exc))

    async def builder():
        return await build_dry_run_setup(m, vehicle, seed)
    _run_flight(builder, rerun=rerun, mqtt=mqtt, seed=seed, runs_dir=runs_dir, quiet=quiet)


def _register(target: typer.Typer, name: str, module: str, attr: str) -> None:
    try:  # TODO(lead): drop the guard once every command module has landed
        fn = getattr(importlib.import_module(module), attr)
    except ModuleNotFoundError:
        return
    target.command(name)(fn)


_register(app, "bench", "gcs.commands.bench", "bench")
_register(app, "report", "gcs.commands.report", "report")
_register(app, "watch", "gcs.commands.watch", "watch")
_register(emulate_app, "tello", "gcs.commands.emulate_tello", "emulate_tello")
_register(emulate_app, "vicon", "gcs.commands.emulate_vicon", "emulate_vicon")
_register(emulate_app, "px4", "gcs.commands.emulate_px4", "emulate_px4")
_register(eval_app, "phase2", "gcs.commands.phase2", "phase2")


def main(argv: list[str] | None = None) -> None:
    """Console entry: every usage or config error is one line on stderr and exit code 2."""
    # typer ships its own copy of click; find its UsageError through the public BadParameter
    usage_error = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "UsageError")
    try:
        rc = app(args=argv, standalone_mode=False)
    except usage_error as exc:  # bad option/argument (BadParameter, NoSuchOption, missing, ...)
        message = exc.format_message()
        if message:  # (empty when the help text was shown instead, e.g. a bare `gcs`)
            where = f"gcs {exc.ctx.info_name}: " if exc.ctx is not None and exc.ctx.info_name != "gcs" else "gcs: "
            err.print(f"[bold red]error:[/] {escape(where + message)}", highlight=False, soft_wrap=True)
        sys.exit(2)
    except (typer.Abort, KeyboardInterrupt):
        err.print("[yellow]aborted[/]")
        sys.exit(130)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except ConfigError as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
        sys.exit(2)
    sys.exit(rc if isinstance(rc, int) else 0)


if __name__ == "__main__":  # pragma: no cover
    main()
