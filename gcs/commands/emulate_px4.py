"""``gcs emulate px4``: the PX4-like MAVLink vehicle emulator, standalone.

Examples::

    gcs emulate px4                                   # telemetry to 127.0.0.1:14540 (MAVSDK's default)
    gcs emulate px4 --scenario combo_hard --seed 3
    gcs emulate px4 --failsafe hold --loss-down 0.05 --link-down 20:25
"""

from __future__ import annotations

import asyncio

import typer
from rich.console import Console

from gcs.adapters.mavlink_sitl.emulator import FailsafeAction, Px4Emulator, Px4EmulatorConfig
from gcs.config import ConfigError, validate_model

_QUIET_KINDS = {"message_interval", "gcs_address"}


def _parse_windows(specs: list[str]) -> list[tuple[float, float]]:
    windows = []
    for spec in specs:
        try:
            start, end = (float(x) for x in spec.split(":"))
        except ValueError:
            raise typer.BadParameter(f"--link-down {spec!r}: expected START:END in seconds, e.g. 20:25") from None
        windows.append((start, end))
    return windows


def emulate_px4(
    gcs_host: str = typer.Option("127.0.0.1", help="where telemetry goes until the GCS is heard"),
    gcs_port: int = typer.Option(14540, help="GCS UDP port (MAVSDK listens with udpin://0.0.0.0:14540)"),
    bind_host: str = typer.Option("127.0.0.1", help="local address of the vehicle's socket"),
    bind_port: int = typer.Option(0, help="local UDP port (0 = any free port)"),
    scenario: str = typer.Option("none", help="disturbance: none, stochastic_wind, steady_wind_2ms, gust_step_y, combo_hard"),
    seed: int = typer.Option(0, help="seed for wind, sensor noise and link faults"),
    plant: str = typer.Option("px4", help="plant preset (gcs/sim/presets)"),
    takeoff_alt: float = typer.Option(2.5, help="MIS_TAKEOFF_ALT, m"),
    failsafe: FailsafeAction = typer.Option(FailsafeAction.LAND, help="what the vehicle does when offboard setpoints stop"),
    offboard_loss_timeout: float = typer.Option(1.0, help="COM_OF_LOSS_T, s"),
    loss_up: float = typer.Option(0.0, help="drop probability GCS -> vehicle"),
    loss_down: float = typer.Option(0.0, help="drop probability vehicle -> GCS"),
    delay: float = typer.Option(0.0, help="extra one-way link delay, s"),
    link_down: list[str] = typer.Option([], help="START:END window (s of emulator time) with the link cut; repeatable"),
    duration: float = typer.Option(0.0, help="stop after this many seconds (0 = until Ctrl-C)"),
    quiet: bool = typer.Option(False, help="do not print vehicle events"),
) -> None:
    """Run a PX4-like quadrotor on MAVLink 2 over UDP: arm, takeoff, offboard, land, failsafes."""
    out = Console()
    try:
        cfg = validate_model(Px4EmulatorConfig, dict(
            gcs_host=gcs_host, gcs_port=gcs_port, bind_host=bind_host, bind_port=bind_port, plant_preset=plant,
            scenario=scenario, seed=seed, takeoff_alt_m=takeoff_alt, offboard_loss_action=failsafe,
            offboard_loss_timeout_s=offboard_loss_timeout, loss_up=loss_up, loss_down=loss_down, delay_s=delay,
            link_down=_parse_windows(link_down),
        ), "gcs emulate px4 options")
    except ConfigError as exc:
        raise typer.BadParameter(str(exc)) from None

    async def run() -> Px4Emulator:
        try:
            emu = Px4Emulator(cfg)
        except (KeyError, ValueError, ConfigError) as exc:  # unknown scenario or preset
            raise typer.BadParameter(str(exc)) from None
        async with emu:
            out.print(f"PX4 emulator on udp {cfg.bind_host}:{emu.port} -> GCS {cfg.gcs_host}:{cfg.gcs_port} "
                      f"(scenario {cfg.scenario}, seed {cfg.seed}, failsafe {cfg.offboard_loss_action.value}); Ctrl-C stops")
            shown = 0
            loop = asyncio.get_running_loop()
            end = loop.time() + duration if duration > 0 else None
            while end is None or loop.time() < end:
                await asyncio.sleep(0.2)
                if not quiet:
                    for ev in emu.events[shown:]:
                        if ev.kind not in _QUIET_KINDS:
                            out.print(f"[dim]{ev.t:9.3f}[/] {ev.kind} {ev.data if ev.data else ''}", highlight=False)
                shown = len(emu.events)
        return emu

    try:
        emu = asyncio.run(run())
    except KeyboardInterrupt:
        out.print("stopped")
        return
    out.print(f"counters: {emu.counters}", highlight=False)
