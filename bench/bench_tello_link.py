"""Tello link figures on loopback: rc stream timing and command round trip, against same-run baselines.

    .venv/bin/python bench/bench_tello_link.py [--seconds 5]

Prints:
* rc period error at the emulator (p50/p99, ms) vs a bare asyncio sleep loop
  at the same rate in the same process (the floor the event loop allows);
* ``battery?`` round trip through TelloVehicle.query (p50/p99, ms) vs a bare
  datagram request/response to the same emulator (the floor of the socket path);
  the ratio is what reply matching costs.
No pass/fail: figures only.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics

from gcs.adapters.tello_udp.client import TelloClientConfig, TelloVehicle
from gcs.adapters.tello_udp.emulator import TelloEmulator, TelloEmulatorConfig
from gcs.types import BodyVelocityCommand


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


async def sleep_loop_baseline(rate_hz: float, seconds: float) -> list[float]:
    loop = asyncio.get_running_loop()
    period = 1.0 / rate_hz
    stamps = []
    next_t = loop.time()
    end = next_t + seconds
    while loop.time() < end:
        next_t += period
        await asyncio.sleep(max(0.0, next_t - loop.time()))
        stamps.append(loop.time())
    return [abs((b - a) - period) for a, b in zip(stamps, stamps[1:])]


class _Echo(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.waiter: asyncio.Future[bytes] | None = None

    def datagram_received(self, data: bytes, addr) -> None:  # type: ignore[no-untyped-def]
        if self.waiter is not None and not self.waiter.done():
            self.waiter.set_result(data)


async def main(seconds: float) -> None:
    loop = asyncio.get_running_loop()
    emu = TelloEmulator(config=TelloEmulatorConfig(command_port=0, takeoff_height_m=0.5, takeoff_settle_s=0.1))
    # tap the emulator's receive path before its socket is bound (the endpoint keeps the callable)
    arrivals: list[float] = []
    tapping = False
    orig = emu._on_datagram

    def tap(data: bytes, addr) -> None:  # type: ignore[no-untyped-def]
        if tapping and data.startswith(b"rc "):
            arrivals.append(loop.time())
        orig(data, addr)

    emu._on_datagram = tap  # type: ignore[method-assign]
    async with emu:
        cl = TelloVehicle(TelloClientConfig(host="127.0.0.1", command_port=emu.command_port, local_host="127.0.0.1",
                                            state_host="127.0.0.1", state_port=0))
        await cl.open()
        emu.state_port = cl.state_port
        async with cl:
            # command round trip: bare socket baseline, then the client
            tr, echo = await loop.create_datagram_endpoint(_Echo, local_addr=("127.0.0.1", 0))
            base_rtt, client_rtt = [], []
            for _ in range(200):
                echo.waiter = loop.create_future()
                t0 = loop.time()
                tr.sendto(b"battery?", emu.address)
                await asyncio.wait_for(echo.waiter, 2.0)
                base_rtt.append(loop.time() - t0)
                t0 = loop.time()
                await cl.query("battery?")
                client_rtt.append(loop.time() - t0)
            tr.close()

            # rc stream timing at the receiver, while flying
            await cl.takeoff()
            tapping = True
            cl.send_velocity(BodyVelocityCommand(0.0, 0.0, 0.0, 0.0))
            baseline_task = asyncio.create_task(sleep_loop_baseline(cl.config.rc_rate_hz, seconds))
            end = loop.time() + seconds
            while loop.time() < end:
                cl.send_velocity(BodyVelocityCommand(0.0, 0.0, 0.0, 0.0))
                await asyncio.sleep(0.02)
            base_err = await baseline_task
            period = 1.0 / cl.config.rc_rate_hz
            rc_err = [abs((b - a) - period) for a, b in zip(arrivals, arrivals[1:])]
            await cl.land()

    ms = 1000.0
    print(f"rc stream at {1 / period:.0f} Hz over {seconds:.0f} s: {len(arrivals)} datagrams "
          f"(expected {seconds / period:.0f})")
    print(f"  rc period error   p50 {pct(rc_err, 0.5) * ms:6.3f} ms  p99 {pct(rc_err, 0.99) * ms:6.3f} ms")
    print(f"  sleep-loop floor  p50 {pct(base_err, 0.5) * ms:6.3f} ms  p99 {pct(base_err, 0.99) * ms:6.3f} ms")
    print(f"  ratio p99 rc/floor {pct(rc_err, 0.99) / max(1e-9, pct(base_err, 0.99)):.2f}")
    print(f"battery? round trip over {len(client_rtt)} queries:")
    print(f"  TelloVehicle.query p50 {pct(client_rtt, 0.5) * ms:6.3f} ms  p99 {pct(client_rtt, 0.99) * ms:6.3f} ms")
    print(f"  bare datagram      p50 {pct(base_rtt, 0.5) * ms:6.3f} ms  p99 {pct(base_rtt, 0.99) * ms:6.3f} ms")
    print(f"  ratio p50 client/bare {statistics.median(client_rtt) / statistics.median(base_rtt):.2f}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0)
    asyncio.run(main(ap.parse_args().seconds))
