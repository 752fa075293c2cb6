"""``gcs emulate tello``: a Tello SDK 2.0 drone on UDP, optionally with a Vicon stream of the same world.

Examples::

    gcs emulate tello                                  # 127.0.0.1:8889, state to <client IP>:8890
    gcs emulate tello --vicon-port 51001               # plus the Vicon Tracker stream of the same drone
    gcs emulate tello --scenario steady_wind_2ms --seed 3 --command-loss 0.1 --reply-loss 0.1

Two processes cannot share a simulated world, so the Vicon stream of the
emulated drone comes from this command (``--vicon-port``), not from a
separate ``gcs emulate vicon``.
"""

from __future__ import annotations

import asyncio

import typer
from rich.console import Console

from gcs.adapters.tello_udp.emulator import TelloEmulatorConfig, TelloFaults, start_tello_world
from gcs.config import ConfigError, validate_model


def emulate_tello(
    host: str = typer.Option("127.0.0.1", help="address the drone's command socket binds"),
    port: int = typer.Option(8889, help="command port (the real drone's is 8889; 0 = any free port)"),
    state_port: int = typer.Option(8890, help="port on the client's IP that receives state (real drone: 8890)"),
    scenario: str = typer.Option("none", help="disturbance: none, stochastic_wind, steady_wind_2ms, gust_step_y, combo_hard"),
    seed: int = typer.Option(0, help="seed for wind, noise and fault knobs"),
    plant: str = typer.Option("tello", help="plant preset (gcs/sim/presets)"),
    takeoff_height: float = typer.Option(0.8, help="hover height after takeoff, m"),
    autoland_after: float = typer.Option(15.0, help="auto-land after this many seconds without a command"),
    command_loss: float = typer.Option(0.0, help="probability a command datagram is lost"),
    reply_loss: float = typer.Option(0.0, help="probability a reply is lost"),
    reply_delay: float = typer.Option(0.0, help="extra delay on every reply, s"),
    duplicate_reply: float = typer.Option(0.0, help="probability a reply is sent twice"),
    garbage_reply: float = typer.Option(0.0, help="probability a reply is replaced by garbage"),
    state_loss: float = typer.Option(0.0, help="probability a state datagram is lost"),
    garbage_first_reply: bool = typer.Option(False, help="answer the first `command` with garbage, like some drones"),
    vicon_port: int = typer.Option(0, help="also stream the drone's Vicon pose to this UDP port (0 = no Vicon)"),
    vicon_host: str = typer.Option("127.0.0.1", help="destination host of the Vicon stream"),
    vicon_object: str = typer.Option("tello", help="Vicon object name of the drone"),
    vicon_rate: float = typer.Option(100.0, help="Vicon frame rate, Hz"),
    duration: float = typer.Option(0.0, help="stop after this many seconds (0 = until Ctrl-C)"),
    quiet: bool = typer.Option(False, help="do not print executed commands"),
) -> None:
    """Run an emulated Tello (SDK 2.0 over UDP) with physics from the simulated world."""
    out = Console()
    try:
        faults = validate_model(TelloFaults, dict(
            seed=seed, command_loss=command_loss, reply_loss=reply_loss, reply_delay_s=reply_delay,
            duplicate_reply=duplicate_reply, garbage_reply=garbage_reply, state_loss=state_loss,
            garbage_first_command_reply=garbage_first_reply), "gcs emulate tello options")
        cfg = validate_model(TelloEmulatorConfig, dict(
            host=host, command_port=port, state_port=state_port, takeoff_height_m=takeoff_height,
            autoland_after_s=autoland_after), "gcs emulate tello options").model_copy(update={"faults": faults})
        vicon_cfg = None
        if vicon_port:
            from gcs.adapters.vicon_stream.emulator import ViconEmulatorConfig
            vicon_cfg = validate_model(ViconEmulatorConfig, dict(
                target_host=vicon_host, target_port=vicon_port, object_name=vicon_object, rate_hz=vicon_rate,
                faults={"seed": seed}), "gcs emulate tello --vicon-* options")
    except ConfigError as exc:
        raise typer.BadParameter(str(exc)) from None

    async def run() -> dict[str, int]:
        try:
            stack = start_tello_world(scenario, seed, cfg, vicon_cfg, preset=plant)
            w = await stack.__aenter__()
        except (KeyError, ValueError, ConfigError) as exc:  # unknown scenario or preset
            raise typer.BadParameter(str(exc)) from None
        except OSError as exc:
            raise typer.BadParameter(f"cannot bind {host}:{port}: {exc}") from None
        try:
            emu = w.tello
            extra = f"; Vicon '{vicon_object}' -> {vicon_host}:{vicon_port} at {vicon_rate:g} Hz" if vicon_cfg else ""
            out.print(f"Tello emulator on udp {host}:{emu.command_port}, state -> <client>:{state_port} "
                      f"(scenario {scenario}, seed {seed}){extra}; Ctrl-C stops", highlight=False)
            shown = 0
            loop = asyncio.get_running_loop()
            end = loop.time() + duration if duration > 0 else None
            while end is None or loop.time() < end:
                await asyncio.sleep(0.2)
                if not quiet:
                    for e in emu.executed[shown:]:
                        p = w.world.truth().position
                        out.print(f"[dim]{e.t:9.3f}[/] {e.command:<14} bat {emu.battery_pct:5.1f}%  "
                                  f"pos ({p[0]:+.2f}, {p[1]:+.2f}, {p[2]:+.2f}) m", highlight=False)
                shown = len(emu.executed)
            return dict(emu.counters)
        finally:
            await stack.__aexit__(None, None, None)

    try:
        counters = asyncio.run(run())
    except KeyboardInterrupt:
        out.print("stopped")
        return
    out.print(f"counters: {counters}", highlight=False)
