"""MAVSDK adapter vs the PX4-like emulator on 127.0.0.1: connect-to-armed time and setpoint rate.

    .venv/bin/python bench/bench_mavlink.py [--runs 3] [--seconds 10] [--rate 20]

Figures (all measured in this run):
  * connect-to-armed: MavsdkVehicle entry (connect + first local position) and
    then arm accepted / armed seen in telemetry; baseline: a bare pymavlink GCS
    doing heartbeat -> ARM ACK against the same emulator.
  * setpoint stream: interval between our sender's set_velocity_body calls
    (median, p99) and between setpoints the vehicle received (MAVSDK adds its
    own 20 Hz re-sends); baseline: a bare asyncio timer loop at the same rate.
  * command latency: send_velocity() call -> first arrival of that value at
    the vehicle (latest-value-wins slot + MAVSDK + UDP).
  * send_velocity() cost in the control loop, vs a bare attribute store.
  * the emulator's CPU share alone, vs an idle event loop.
"""

from __future__ import annotations

import argparse
import asyncio
import socket
import statistics
import sys
import time
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from gcs.adapters.mavlink_sitl.client import MavsdkVehicle, MavsdkVehicleConfig
from gcs.adapters.mavlink_sitl.emulator import Px4Emulator, Px4EmulatorConfig
from gcs.types import BodyVelocityCommand


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pct(values: list[float], q: float) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, int(round(q * (len(v) - 1))))]


def stats_ms(values: list[float]) -> str:
    if not values:
        return "n/a"
    return f"median {statistics.median(values) * 1e3:7.2f} ms  p99 {pct(values, 0.99) * 1e3:7.2f} ms  (n={len(values)})"


def intervals(ts: list[float]) -> list[float]:
    return [b - a for a, b in zip(ts, ts[1:])]


async def raw_connect_to_armed() -> float:
    """Baseline: the least a GCS must do, without MAVSDK."""
    port = free_udp_port()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.setblocking(False)
    loop = asyncio.get_running_loop()
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    parser = mavlink.MAVLink(None)
    try:
        t0 = time.perf_counter()
        async with Px4Emulator(Px4EmulatorConfig(gcs_port=port)):
            addr = None
            sent = False
            while True:
                data, addr = await loop.sock_recvfrom(sock, 65535)
                for msg in parser.parse_buffer(data) or []:
                    if msg.get_type() == "HEARTBEAT" and not sent:
                        sock.sendto(mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav), addr)
                        sent = True
                    if msg.get_type() == "COMMAND_ACK" and msg.command == 400:
                        return time.perf_counter() - t0
    finally:
        sock.close()


async def mavsdk_connect_to_armed() -> tuple[float, float, float]:
    port = free_udp_port()
    async with Px4Emulator(Px4EmulatorConfig(gcs_port=port)):
        t0 = time.perf_counter()
        async with MavsdkVehicle(MavsdkVehicleConfig(url=f"udpin://127.0.0.1:{port}")) as v:
            t_connected = time.perf_counter() - t0
            await v._action.arm()  # the first step of takeoff(), timed on its own
            t_arm_ack = time.perf_counter() - t0
            while not (await v.status()).armed:
                await asyncio.sleep(0.005)
            t_armed_seen = time.perf_counter() - t0
            await v._action.disarm()
    return t_connected, t_arm_ack, t_armed_seen


async def timer_baseline(rate_hz: float, seconds: float) -> list[float]:
    loop = asyncio.get_running_loop()
    period, ts = 1.0 / rate_hz, []
    next_t = loop.time()
    end = next_t + seconds
    while loop.time() < end:
        ts.append(loop.time())
        next_t += period
        await asyncio.sleep(max(0.0, next_t - loop.time()))
    return intervals(ts)


async def setpoint_stream(rate_hz: float, seconds: float) -> dict[str, list[float]]:
    port = free_udp_port()
    async with Px4Emulator(Px4EmulatorConfig(gcs_port=port)) as emu:
        cfg = MavsdkVehicleConfig(url=f"udpin://127.0.0.1:{port}", takeoff_alt_m=1.0, setpoint_rate_hz=rate_hz)
        async with MavsdkVehicle(cfg) as v:
            await v.takeoff()
            loop = asyncio.get_running_loop()
            n_sent0 = len(v.setpoint_times)
            t_start = emu.now()
            sent_at: dict[float, float] = {}  # unique vx value -> loop time of send_velocity
            period = 1.0 / rate_hz
            k = 0
            next_t = loop.time()
            end = next_t + seconds
            while loop.time() < end:
                k += 1
                vx = (1 if k % 2 else -1) * (0.01 + (k % 997) * 1e-4)  # unique, tiny, zero-mean
                sent_at[round(vx, 6)] = loop.time()
                v.send_velocity(BodyVelocityCommand(vx, 0.0, 0.0, 0.0))
                next_t += period
                await asyncio.sleep(max(0.0, next_t - loop.time()))
            ours = list(v.setpoint_times)[n_sent0:]
            received = [t for t, _ in emu.setpoint_history if t >= t_start]
            latency = []
            seen: set[float] = set()
            for t, c in emu.setpoint_history:
                key = round(c.vx, 6)
                if t >= t_start and key in sent_at and key not in seen:
                    seen.add(key)
                    latency.append((t + emu._t0) - sent_at[key])  # emulator time -> loop time
            # send_velocity cost vs a bare attribute store
            n = 20_000
            cmd = BodyVelocityCommand(0.01, 0.0, 0.0, 0.0)
            t0 = time.perf_counter()
            for _ in range(n):
                v.send_velocity(cmd)
            call_s = (time.perf_counter() - t0) / n
            holder = type("H", (), {})()
            t0 = time.perf_counter()
            for _ in range(n):
                holder.slot = (cmd, 0.0)
            store_s = (time.perf_counter() - t0) / n
            await v.land()
    return {"ours": intervals(ours), "received": intervals(received), "latency": latency,
            "matched": [len(seen) / max(1, len(sent_at))], "call": [call_s], "store": [store_s]}


async def emulator_cpu(seconds: float) -> tuple[float, float, float]:
    """Process CPU share (of one core) of the emulator alone, and of an idle loop (baseline)."""
    c0, w0 = time.process_time(), time.perf_counter()
    await asyncio.sleep(seconds)
    idle = (time.process_time() - c0) / (time.perf_counter() - w0)
    async with Px4Emulator(Px4EmulatorConfig(gcs_port=free_udp_port())) as emu:
        c0, w0 = time.process_time(), time.perf_counter()
        await asyncio.sleep(seconds)
        busy = (time.process_time() - c0) / (time.perf_counter() - w0)
        rate = emu.counters["tx_messages"] / emu.now()
    return busy, idle, rate


async def main(runs: int, seconds: float, rate_hz: float) -> None:
    print(f"bench_mavlink: {runs} connect runs, {seconds:g} s setpoint stream at {rate_hz:g} Hz, python {sys.version.split()[0]}")
    raw = [await raw_connect_to_armed() for _ in range(runs)]
    sdk = [await mavsdk_connect_to_armed() for _ in range(runs)]
    raw_med = statistics.median(raw)
    connected = [s[0] for s in sdk]
    ack = [s[1] for s in sdk]
    seen = [s[2] for s in sdk]
    busy, idle, msg_rate = await emulator_cpu(min(seconds, 5.0))
    print(f"\nemulator alone: {busy * 100:5.1f}% of one core ({msg_rate:.0f} MAVLink msgs/s out); "
          f"idle-loop baseline {idle * 100:4.1f}%")
    print("\nconnect-to-armed (s, median of runs; min..max)")
    print(f"  baseline raw pymavlink heartbeat->ARM ACK : {raw_med:7.3f}  ({min(raw):.3f}..{max(raw):.3f})")
    print(f"  MavsdkVehicle connected + local position  : {statistics.median(connected):7.3f}  "
          f"({min(connected):.3f}..{max(connected):.3f})")
    print(f"  MavsdkVehicle arm ACKed                   : {statistics.median(ack):7.3f}  ({min(ack):.3f}..{max(ack):.3f})"
          f"  ratio vs baseline {statistics.median(ack) / raw_med:6.1f}x")
    print(f"  MavsdkVehicle armed seen in telemetry     : {statistics.median(seen):7.3f}  ({min(seen):.3f}..{max(seen):.3f})")

    base = await timer_baseline(rate_hz, min(seconds, 5.0))
    s = await setpoint_stream(rate_hz, seconds)
    print(f"\nsetpoint stream (target period {1e3 / rate_hz:.1f} ms)")
    print(f"  baseline bare asyncio timer   : {stats_ms(base)}")
    print(f"  our sender (set_velocity_body): {stats_ms(s['ours'])}  "
          f"p99 ratio vs baseline {pct(s['ours'], 0.99) / pct(base, 0.99):5.2f}x")
    print(f"  achieved rate, our sender     : {1.0 / statistics.median(s['ours']):6.1f} Hz median, "
          f"{len(s['ours']) / sum(s['ours']):6.1f} Hz mean")
    print(f"  received at the vehicle       : {stats_ms(s['received'])}  "
          f"({len(s['received']) / sum(s['received']):.1f} Hz mean: ours + MAVSDK's own 20 Hz re-sends)")
    print(f"  send_velocity -> vehicle      : {stats_ms(s['latency'])}  ({s['matched'][0] * 100:.0f}% of commands reached it;"
          f" the rest were superseded in the latest-value slot)")
    print(f"  send_velocity() call          : {s['call'][0] * 1e6:6.2f} us vs bare store {s['store'][0] * 1e6:5.2f} us "
          f"({s['call'][0] / s['store'][0]:.1f}x)")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=20.0)
    a = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    asyncio.run(main(a.runs, a.seconds, a.rate))
