"""Control-loop timing over real loopback sockets, and the cost of the telemetry sinks.

    .venv/bin/python bench/bench_loop.py [--rates 50,200] [--hold-s 15] [--repeats 2]

The Tello and Vicon emulators (one shared world) run in a separate process, as
a real drone and a Vicon PC would; this process runs the real Tello client,
the Vicon UDP pose source, the sequencer and the control loop on the wall
clock, hovering one fixed segment of --hold-s seconds per run.

Per run it prints, from the loop's own counters:
  jitter     tick start minus its scheduled time (p50 / p99)
  compute    pose read from the buffer → command handed to the adapter (p50 / p99)
  pose→send  pose datagram arrival → command handed to the adapter (p50 / p99):
             the pose's age at the tick plus compute. In a fixed-rate loop the age
             part is bounded by the pose and tick periods, by design.
For each rate the runs alternate sinks off / all sinks on (run log + rerun save +
MQTT to a mosquitto on 127.0.0.1), and the ratio on / off at p99 is printed.
"""

from __future__ import annotations

import argparse
import asyncio
import multiprocessing as mp
import os
import shutil
import socket
import subprocess
import tempfile
import time
from pathlib import Path


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def emulators(cmd_port: int, state_port: int, vicon_port: int, vicon_hz: float, ready, stop) -> None:
    """Child process: Tello + Vicon emulators over one world until ``stop`` is set."""
    from gcs.adapters.tello_udp.emulator import TelloEmulator, TelloEmulatorConfig, make_tello_world
    from gcs.adapters.vicon_stream.emulator import ViconEmulator, ViconEmulatorConfig

    async def main():
        world = make_tello_world("none", 0)
        async with TelloEmulator(world, TelloEmulatorConfig(host="127.0.0.1", command_port=cmd_port,
                                                            state_port=state_port, takeoff_settle_s=0.2)), \
                ViconEmulator(world, ViconEmulatorConfig(target_host="127.0.0.1", target_port=vicon_port,
                                                         rate_hz=vicon_hz, object_name="tello")):
            ready.set()
            while not stop.is_set():
                await asyncio.sleep(0.1)
    asyncio.run(main())


def start_mosquitto(workdir: Path) -> tuple[subprocess.Popen, int] | None:
    binary = shutil.which("mosquitto") or ("/usr/sbin/mosquitto" if os.access("/usr/sbin/mosquitto", os.X_OK) else None)
    if binary is None:
        return None
    port = free_port()
    conf = workdir / "mosquitto.conf"
    conf.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\npersistence false\n")
    proc = subprocess.Popen([binary, "-c", str(conf)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    for _ in range(100):
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return proc, port
        except OSError:
            time.sleep(0.05)
    proc.kill()
    return None


def pct(values, q: float) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, int(round(q * (len(v) - 1))))] if v else float("nan")


def one_run(rate_hz: float, hold_s: float, sinks_on: bool, mqtt_port: int | None, workdir: Path) -> dict:
    from gcs.adapters.tello_udp.client import TelloClientConfig, TelloVehicle
    from gcs.adapters.vicon_stream.client import ViconUdpConfig, ViconUdpPoseSource
    from gcs.commands.flight import FlightOptions, FlightSetup, execute
    from gcs.config import validate_model
    from gcs.mission.model import Mission
    from gcs.runtime.clock import WallClock
    from gcs.telemetry.mqtt_bridge import MqttSettings

    vicon_hz = max(100.0, rate_hz)
    ports = free_port(), free_port(), free_port()
    ctx = mp.get_context("spawn")
    ready, stop = ctx.Event(), ctx.Event()
    child = ctx.Process(target=emulators, args=(*ports, vicon_hz, ready, stop), daemon=True)
    child.start()
    if not ready.wait(30):
        raise RuntimeError("emulators did not start")
    mission = validate_model(Mission, {
        "name": f"bench-{int(rate_hz)}hz", "kind": "custom", "scenario": "none", "rate_hz": rate_hz,
        "completion": {"advance": "fixed", "segment_s": hold_s, "timeout_s": hold_s + 5},
        "start": {"position": [0.0, 0.0, 0.8], "completion": {"tolerance_m": 0.5, "hold_s": 0.0, "timeout_s": 10}},
        "blocks": [{"controller": "layered", "waypoints": [{"position": [0.0, 0.0, 0.8]}]}],
    }, "bench mission")
    veh = TelloVehicle(TelloClientConfig(host="127.0.0.1", command_port=ports[0], local_host="127.0.0.1",
                                         state_host="127.0.0.1", state_port=ports[1]))
    pose = ViconUdpPoseSource(ViconUdpConfig(host="127.0.0.1", port=ports[2], object_name="tello"))
    opts = FlightOptions(runs_dir=workdir / "runs", quiet=True,
                         rerun=f"save:{workdir / 'bench.rrd'}" if sinks_on else "off",
                         mqtt=MqttSettings(host="127.0.0.1", port=mqtt_port) if (sinks_on and mqtt_port) else None)

    async def main():
        setup = FlightSetup(mission, veh, pose, WallClock(), vehicle_name="tello-bench", vehicle_kind="tello")
        if not sinks_on:
            setup.meta["bench"] = "sinks off"
        result, run_dir, _ = await execute(setup, opts)
        return result
    try:
        if sinks_on:
            result = asyncio.run(main())
        else:
            result = asyncio.run(_without_sinks(main))
    finally:
        stop.set()
        child.join(10)
    st = result.loop_stats
    if result.status != "completed":
        raise RuntimeError(f"bench flight {result.status}: {result.reason}")
    skip = int(rate_hz * 1.0)  # drop the first second of the hold (segment start transients)
    lat = list(st.lateness_s)[skip:]
    comp = list(st.compute_s)[skip:]
    p2s = list(st.pose_to_send_s)[skip:]
    return {"jitter": lat, "compute": comp, "pose_to_send": p2s, "overruns": st.overruns, "ticks": st.ticks}


def bare_loop(rate_hz: float, seconds: float) -> list[float]:
    """The machine's own floor: the same WallClock tick with no I/O, no controller, no sockets."""
    from gcs.runtime.clock import WallClock

    async def main():
        clock, lat = WallClock(), []
        t = clock.now()
        for _ in range(int(rate_hz * seconds)):
            t += 1.0 / rate_hz
            await clock.sleep_until(t)
            now = clock.now()
            lat.append(now - t)
            if now > t + 1.0 / rate_hz:
                t = now
        return lat
    return asyncio.run(main())


async def _without_sinks(main):
    """All sinks off: patch the flight composition to use none but the results recorder."""
    import gcs.commands.flight as flight
    real = flight._sinks

    def minimal(setup, opts, run_id, run_dir, operator):
        sinks, recorder, live = real(setup, opts, run_id, run_dir, operator)
        return [recorder], recorder, live
    flight._sinks = minimal
    try:
        return await main()
    finally:
        flight._sinks = real


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rates", default="50,200")
    ap.add_argument("--hold-s", type=float, default=15.0)
    ap.add_argument("--repeats", type=int, default=2, help="off/on pairs per rate")
    args = ap.parse_args()
    rates = [float(r) for r in args.rates.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        broker = start_mosquitto(workdir)
        mqtt_port = broker[1] if broker else None
        if broker is None:
            print("mosquitto not found: sinks-on runs use run log + rerun only")
        try:
            print(f"{'rate':>5} {'sinks':>5} {'ticks':>6} {'jitter p50/p99 [ms]':>20} {'compute p50/p99 [ms]':>21} "
                  f"{'pose->send p50/p99 [ms]':>24} overruns")
            for rate in rates:
                agg = {False: {"jitter": [], "compute": [], "pose_to_send": []},
                       True: {"jitter": [], "compute": [], "pose_to_send": []}}
                for _ in range(args.repeats):
                    for on in (False, True):
                        r = one_run(rate, args.hold_s, on, mqtt_port, workdir)
                        for k in agg[on]:
                            agg[on][k] += r[k]
                        print(f"{rate:5.0f} {'on' if on else 'off':>5} {r['ticks']:6d} "
                              f"{pct(r['jitter'], .5)*1e3:9.3f} /{pct(r['jitter'], .99)*1e3:7.3f} "
                              f"{pct(r['compute'], .5)*1e3:10.3f} /{pct(r['compute'], .99)*1e3:7.3f} "
                              f"{pct(r['pose_to_send'], .5)*1e3:12.3f} /{pct(r['pose_to_send'], .99)*1e3:7.3f} "
                              f"{r['overruns']:5d}", flush=True)
                off, on = agg[False], agg[True]
                bare = bare_loop(rate, args.hold_s)
                print(f"{rate:5.0f}  bare {len(bare):6d} {pct(bare, .5)*1e3:9.3f} /{pct(bare, .99)*1e3:7.3f}"
                      "   (same tick, no I/O: this machine's floor)", flush=True)
                print(f"{rate:5.0f} Hz jitter p99 vs the bare loop: sinks off {pct(off['jitter'], .99)/pct(bare, .99):.2f}x, "
                      f"sinks on {pct(on['jitter'], .99)/pct(bare, .99):.2f}x", flush=True)
                print(f"{rate:5.0f} Hz pooled: jitter p99 off {pct(off['jitter'], .99)*1e3:.3f} ms, "
                      f"on {pct(on['jitter'], .99)*1e3:.3f} ms (on/off {pct(on['jitter'], .99)/pct(off['jitter'], .99):.2f}); "
                      f"pose->send p99 off {pct(off['pose_to_send'], .99)*1e3:.3f} ms, on {pct(on['pose_to_send'], .99)*1e3:.3f} ms "
                      f"(on/off {pct(on['pose_to_send'], .99)/pct(off['pose_to_send'], .99):.2f}); "
                      f"compute p99 off {pct(off['compute'], .99)*1e3:.3f} ms, on {pct(on['compute'], .99)*1e3:.3f} ms "
                      f"(on/off {pct(on['compute'], .99)/pct(off['compute'], .99):.2f})", flush=True)
        finally:
            if broker:
                broker[0].terminate()
                broker[0].wait(5)


if __name__ == "__main__":
    main()
