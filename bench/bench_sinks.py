"""Per-tick cost of the telemetry sinks' ``on_tick`` against a no-sink baseline, same run.

    .venv/bin/python bench/bench_sinks.py [--ticks 400] [--rate-hz 50] [--burst 5000]

For each configuration (no sink, run log, rerun save, MQTT, all three) an
asyncio loop ticks at ``--rate-hz`` like the control loop and times every
``on_tick`` fan-out with perf_counter_ns while the sinks' worker threads and
tasks run; then ``--burst`` ticks are offered back to back (a virtual-clock
run). Configurations alternate in ``--rounds`` so changing machine load hits
all of them alike. Prints median and p99 in µs, the ratio to the baseline,
drops, and the loop's wake-up lateness (median, p99) as a first look at jitter. MQTT needs the
mosquitto binary (started on 127.0.0.1, free port) and is skipped without it.
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "telemetry"))

from gcs.telemetry.base import Event, TickRecord  # noqa: E402
from gcs.telemetry.synthetic import SyntheticMission, synthetic_flight  # noqa: E402


class NullSink:
    name = "none"
    dropped = 0

    async def __aenter__(self) -> "NullSink":
        return self

    async def __aexit__(self, *exc: object) -> None:
        return None

    def on_tick(self, rec: TickRecord) -> None:
        return None

    def on_event(self, ev: Event) -> None:
        return None


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q * (len(s) - 1))))]


async def run_config(make_sinks, ticks: list[TickRecord], events: list[Event], rate_hz: float, burst: int) -> dict:
    sinks = make_sinks()
    period = 1.0 / rate_hz
    loop = asyncio.get_running_loop()
    paced: list[float] = []
    late: list[float] = []
    burst_ns: list[float] = []
    for s in sinks:
        await s.__aenter__()
    try:
        for ev in events[:3]:
            for s in sinks:
                s.on_event(ev)
        t_next = loop.time()
        for i, rec in enumerate(ticks):
            t_next += period
            delay = t_next - loop.time()
            if delay > 0:
                await asyncio.sleep(delay)
            late.append((loop.time() - t_next) * 1e6)
            t0 = time.perf_counter_ns()
            for s in sinks:
                s.on_tick(rec)
            paced.append((time.perf_counter_ns() - t0) / 1e3)
        for i in range(burst):
            rec = ticks[i % len(ticks)]
            t0 = time.perf_counter_ns()
            for s in sinks:
                s.on_tick(rec)
            burst_ns.append((time.perf_counter_ns() - t0) / 1e3)
            if i % 50 == 0:
                await asyncio.sleep(0)  # let the loop breathe as a fast loop would
        dropped = sum(s.dropped for s in sinks)
    finally:
        for s in reversed(sinks):
            await s.__aexit__(None, None, None)
    return {"paced": paced, "burst": burst_ns, "late": late, "dropped": dropped}


def merge(rounds: list[dict]) -> dict:
    paced = [x for r in rounds for x in r["paced"]]
    burst = [x for r in rounds for x in r["burst"]]
    late = [x for r in rounds for x in r["late"]]
    return {
        "median": statistics.median(paced), "p99": pct(paced, 0.99),
        "burst_median": statistics.median(burst), "burst_p99": pct(burst, 0.99),
        "late_median": statistics.median(late), "late_p99": pct(late, 0.99),
        "dropped": sum(r["dropped"] for r in rounds),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ticks", type=int, default=400, help="paced ticks per configuration")
    ap.add_argument("--rate-hz", type=float, default=50.0)
    ap.add_argument("--burst", type=int, default=5000, help="back-to-back ticks per configuration")
    ap.add_argument("--rounds", type=int, default=4, help="interleaved rounds (configurations alternate)")
    args = ap.parse_args()

    stream = list(synthetic_flight("bench", SyntheticMission(segment_s=max(1.0, args.ticks / 20.0 / 2)), seed=0))
    ticks = [x for x in stream if isinstance(x, TickRecord)]
    while len(ticks) < args.ticks:
        ticks += ticks
    ticks = ticks[: args.ticks]
    events = [x for x in stream if isinstance(x, Event)]

    from gcs.telemetry.mqtt_bridge import MqttBridge, MqttSettings
    from gcs.telemetry.rerun_sink import RerunSink
    from gcs.telemetry.runlog import RunLogSink

    tmp = Path(tempfile.mkdtemp(prefix="bench_sinks_"))
    broker = None
    try:
        from mqtt_broker import find_mosquitto, password, start_broker

        try:
            find_mosquitto()
            broker = start_broker(tmp / "broker")
        except BaseException as exc:  # pytest.skip raises a BaseException subclass
            print(f"MQTT skipped: {exc}")
        counter = iter(range(1000))

        def runlog():
            return RunLogSink(tmp / f"run{next(counter)}", {"run_id": "bench"})

        def rerun():
            return RerunSink("save", tmp / f"rec{next(counter)}.rrd", run_id="bench")

        def mqtt():
            assert broker is not None
            return MqttBridge("bench", MqttSettings(host=broker.host, port=broker.port, username="gcs",
                                                    password=password("gcs")), run_id="bench")

        configs = {"none (baseline)": lambda: [NullSink()], "runlog": lambda: [runlog()], "rerun": lambda: [rerun()]}
        if broker is not None:
            configs["mqtt"] = lambda: [mqtt()]
            configs["all three"] = lambda: [runlog(), rerun(), mqtt()]
        else:
            configs["runlog + rerun"] = lambda: [runlog(), rerun()]

        # interleave the configurations in rounds so a change in machine load hits them all alike
        per_round = max(1, len(ticks) // args.rounds)
        samples: dict[str, list[dict]] = {name: [] for name in configs}
        for r in range(args.rounds):
            block = ticks[r * per_round:(r + 1) * per_round]
            for name, make in configs.items():
                samples[name].append(asyncio.run(run_config(make, block, events, args.rate_hz,
                                                            args.burst // args.rounds)))
        results = {name: merge(rounds) for name, rounds in samples.items()}
    finally:
        if broker is not None:
            broker.stop()
    base = results["none (baseline)"]
    print(f"on_tick fan-out cost, {args.ticks} ticks at {args.rate_hz:g} Hz + {args.burst} back-to-back "
          f"(µs; ratio = p99 / baseline p99, same run)")
    print(f"{'config':18s} {'median':>8s} {'p99':>8s} {'ratio':>7s} {'burst med':>10s} {'burst p99':>10s} "
          f"{'late med':>9s} {'late p99':>9s} {'ratio':>6s} {'dropped':>8s}")
    for name, r in results.items():
        print(f"{name:18s} {r['median']:8.2f} {r['p99']:8.2f} {r['p99'] / base['p99']:7.1f} "
              f"{r['burst_median']:10.2f} {r['burst_p99']:10.2f} {r['late_median']:9.0f} {r['late_p99']:9.0f} "
              f"{r['late_p99'] / base['late_p99']:6.2f} {r['dropped']:8d}")
    print("late = how long after its due time the loop woke for a tick (µs): a first look at jitter; "
          "the runtime's own bench measures the real control loop")


if __name__ == "__main__":
    main()
