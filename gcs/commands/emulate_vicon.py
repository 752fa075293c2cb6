"""``gcs emulate vicon``: a Vicon Tracker UDP object stream of a simulated drone sitting in its world.

Examples::

    gcs emulate vicon                                   # object 'tello' to 127.0.0.1:51001 at 100 Hz
    gcs emulate vicon --object Tello1 --pad 512 --decoy wand:1,2,0.5 --loss 0.05 --occlude 5:6

The drone here never flies (nothing commands it). To stream a drone that a
client flies, use ``gcs emulate tello --vicon-port 51001``: both emulators
must share one simulated world, which needs one process.
"""

from __future__ import annotations

import asyncio

import typer
from rich.console import Console

from gcs.adapters.tello_udp.emulator import make_tello_world
from gcs.adapters.vicon_stream.emulator import ViconEmulator, ViconEmulatorConfig
from gcs.config import ConfigError, validate_model


def _windows(specs: list[str]) -> list[tuple[float, float]]:
    out = []
    for spec in specs:
        try:
            a, b = (float(x) for x in spec.split(":"))
        except ValueError:
            raise typer.BadParameter(f"--occlude {spec!r}: expected START:END in seconds, e.g. 5:6.5") from None
        out.append((a, b))
    return out


def _decoys(specs: list[str]) -> list[dict[str, object]]:
    out = []
    for spec in specs:
        name, _, xyz = spec.partition(":")
        try:
            x, y, z = (float(v) for v in xyz.split(","))
        except ValueError:
            raise typer.BadParameter(f"--decoy {spec!r}: expected NAME:X,Y,Z in metres, e.g. wand:1,2,0.5") from None
        out.append({"name": name, "position_m": (x, y, z)})
    return out


def emulate_vicon(
    host: str = typer.Option("127.0.0.1", help="destination host of the stream"),
    port: int = typer.Option(51001, help="destination UDP port (Tracker's default is 51001)"),
    object_name: str = typer.Option("tello", "--object", help="name of the tracked drone (at most 24 characters)"),
    rate: float = typer.Option(100.0, help="frame rate, Hz"),
    pad: int = typer.Option(0, help="pad datagrams to 256, 512 or 1024 bytes (0 = no padding)"),
    decoy: list[str] = typer.Option([], help="another object NAME:X,Y,Z (m); repeatable"),
    noise_mm: float = typer.Option(0.5, help="position noise, mm (1 sigma)"),
    latency: float = typer.Option(0.01, help="capture-to-send latency, s"),
    loss: float = typer.Option(0.0, help="probability a frame is lost"),
    garbage: float = typer.Option(0.0, help="probability a frame is replaced by a malformed datagram"),
    occlude: list[str] = typer.Option([], help="START:END window (s) with the drone missing; repeatable"),
    scenario: str = typer.Option("none", help="disturbance of the (idle) world"),
    seed: int = typer.Option(0, help="seed for noise and faults"),
    duration: float = typer.Option(0.0, help="stop after this many seconds (0 = until Ctrl-C)"),
) -> None:
    """Stream Vicon Tracker UDP object-stream packets of a simulated drone."""
    out = Console()
    try:
        cfg = validate_model(ViconEmulatorConfig, dict(
            target_host=host, target_port=port, object_name=object_name, rate_hz=rate, pad_to=pad or None,
            decoys=_decoys(decoy), pos_noise_std_mm=noise_mm, latency_s=latency, drive_world=True,
            faults={"seed": seed, "loss": loss, "garbage": garbage, "occlusions": _windows(occlude)},
        ), "gcs emulate vicon options")
        world = make_tello_world(scenario, seed)
        emu = ViconEmulator(world, cfg)
    except ConfigError as exc:
        raise typer.BadParameter(str(exc)) from None
    except (KeyError, ValueError) as exc:
        raise typer.BadParameter(str(exc)) from None

    async def run() -> dict[str, int]:
        async with emu:
            out.print(f"Vicon emulator: '{object_name}' -> udp {host}:{port} at {rate:g} Hz; Ctrl-C stops", highlight=False)
            loop = asyncio.get_running_loop()
            end = loop.time() + duration if duration > 0 else None
            while end is None or loop.time() < end:
                await asyncio.sleep(0.5)
        return dict(emu.counters)

    try:
        counters = asyncio.run(run())
    except KeyboardInterrupt:
        out.print("stopped")
        return
    out.print(f"frames: {counters}", highlight=False)
