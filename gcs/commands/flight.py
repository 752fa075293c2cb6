"""Composition of one flight: vehicle + pose source + clock + sinks → sequencer → results.

Used by ``gcs fly``, ``gcs dry-run`` and ``gcs eval phase2``. This is the only
place (with ``gcs/cli.py``) that knows which adapters exist.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import signal
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console

from gcs.config import ConfigError
from gcs.mission.model import Block, Mission
from gcs.mission.sequencer import MissionResult, run_mission
from gcs.runtime.clock import Clock, VirtualClock
from gcs.runtime.interfaces import PoseSource, Vehicle
from gcs.runtime.operator import OperatorChannel
from gcs.runtime.recorder import TraceRecorder
from gcs.telemetry.base import Event, SinkBase, TelemetrySink, TickRecord
from gcs.types import Vec3


class AdapterEvents:
    """Adapters report what the vehicle did (link lost, mode changes, ...) here; the run log gets it.

    Built before the sinks exist; ``execute`` points it at them. Events carry
    the adapter's own clock time, which is the runtime clock.
    """

    def __init__(self) -> None:
        self._sinks: list[TelemetrySink] = []
        self._run_id = ""
        self._t0 = 0.0
        self.pending: list[Any] = []

    def attach(self, sinks: list[TelemetrySink], run_id: str, t0: float) -> None:
        self._sinks, self._run_id, self._t0 = sinks, run_id, t0
        for ev in self.pending:
            self(ev)
        self.pending.clear()

    def __call__(self, ev: Any) -> None:
        """``ev`` has ``to_event(run_id, t0) -> Event`` (e.g. the MAVSDK adapter's VehicleEvent)."""
        if not self._sinks:
            self.pending.append(ev)
            return
        record = ev.to_event(self._run_id, self._t0)
        for s in self._sinks:
            try:
                s.on_event(record)
            except Exception:  # noqa: BLE001 - logging must never take the flight down
                pass


@dataclass
class FlightSetup:
    """Everything a flight needs, built by the CLI from the user's URLs."""

    mission: Mission
    vehicle: Vehicle
    pose: PoseSource
    clock: Clock
    vehicle_name: str
    vehicle_kind: str  # "tello" | "px4": picks controller presets
    truth: Callable[[], Vec3] | None = None
    # async context managers entered before the vehicle (emulators for dry runs)
    services: list[Any] = field(default_factory=list)
    pose_is_vehicle: bool = False  # the vehicle object is also the pose source (entered once)
    meta: dict[str, Any] = field(default_factory=dict)
    world: Any = None  # the simulated world behind a sim/emulated vehicle (gcs.sim.World), if any
    adapter_events: AdapterEvents = field(default_factory=AdapterEvents)
    extra_sinks: list[Any] = field(default_factory=list)


@dataclass
class FlightOptions:
    runs_dir: Path = Path("runs")
    rerun: str = "off"  # off | spawn | serve | save:PATH
    mqtt: Any = None  # MqttSettings or None
    seed: int = 0
    quiet: bool = False


class LiveStatus(SinkBase):
    """Keeps the newest tick and the mission progress for the terminal display."""

    name = "console"

    def __init__(self) -> None:
        self.tick: TickRecord | None = None
        self.done = 0
        self.reached = 0
        self.last_event = ""

    def on_tick(self, rec: TickRecord) -> None:
        self.tick = rec

    def on_event(self, ev: Event) -> None:
        if ev.kind == "segment_end":
            self.done += 1
            self.reached += bool(ev.data.get("reached"))
        if ev.kind in ("stale_pose", "pose_recovered", "abort", "land", "landed", "land_failed"):
            self.last_event = ev.kind + (f": {ev.data['reason']}" if "reason" in ev.data else "")

    def line(self) -> str:
        r = self.tick
        if r is None:
            return "waiting for the first control tick"
        where = "repositioning" if r.segment < 0 else f"segment {r.segment} (wp {r.waypoint})"
        return (f"{r.controller:10s} trial {r.trial:2d} {where:22s} mode {r.mode:4s} "
                f"err {r.e_pos:6.3f} m  yaw {math.degrees(r.e_yaw):5.1f}°  pose age {r.pose_age * 1e3:5.0f} ms"
                + (f"  [{self.last_event}]" if self.last_event else ""))


def _scene_meta(m: Mission, vehicle_kind: str) -> dict[str, Any]:
    """What viewers draw around the flight: waypoints and the layered supervisor's radii."""
    waypoints: list[tuple[float, float, float]] = []
    for b in m.blocks:
        for w in b.waypoints:
            if w.position not in waypoints:
                waypoints.append(w.position)
    radii: dict[str, float] = {}
    layered = next((b for b in m.blocks if b.controller.startswith("layered")), None)
    if layered is not None:
        from gcs.control import make_controller
        p = make_controller("layered", preset=layered.preset, vehicle=vehicle_kind).params
        radii = {"settle": p.r_settle_m, "in": p.r_in_m}
    return {"waypoints": waypoints, "terminal_radii": radii}


def controller_factory(vehicle_kind: str) -> Callable[[Block], Any]:
    from gcs.control import make_controller

    def build(block: Block):
        return make_controller(block.controller, preset=block.preset, vehicle=vehicle_kind)
    return build


def new_run_dir(runs_dir: Path, mission: Mission, vehicle_name: str) -> tuple[str, Path]:
    from gcs.telemetry.runlog import new_run_id
    run_id = new_run_id()
    d = runs_dir / f"{run_id}_{mission.name}_{vehicle_name}"
    return run_id, d


def _sinks(setup: FlightSetup, opts: FlightOptions, run_id: str, run_dir: Path,
           operator: OperatorChannel) -> tuple[list[TelemetrySink], TraceRecorder, LiveStatus]:
    from gcs.telemetry.runlog import RunLogSink
    m = setup.mission
    meta = {"run_id": run_id, "seed": opts.seed, "mission": m.name, "mission_kind": m.kind,
            "vehicle": setup.vehicle_name, "vehicle_kind": setup.vehicle_kind, "scenario": m.scenario,
            "rate_hz": m.rate_hz, "virtual_clock": isinstance(setup.clock, VirtualClock), **setup.meta}
    meta.update(_scene_meta(m, setup.vehicle_kind))
    copies = {"mission": m.source} if m.source else {}
    if m.protocol_path is not None:
        copies["protocol"] = m.protocol_path
    sinks: list[TelemetrySink] = [RunLogSink(run_dir, meta, copies, lossless=isinstance(setup.clock, VirtualClock))]
    recorder = TraceRecorder(m.scenario, opts.seed)
    live = LiveStatus()
    sinks += [recorder, live, *setup.extra_sinks]
    if opts.rerun != "off":
        from gcs.telemetry.rerun_sink import RerunSink
        mode, _, path = opts.rerun.partition(":")
        if mode == "save" and not path:
            path = str(run_dir / "recording.rrd")
        sinks.append(RerunSink(mode, Path(path) if path else None, run_id=run_id, meta=meta,
                               waypoints=meta["waypoints"]))
    if opts.mqtt is not None:
        from gcs.telemetry.mqtt_bridge import MqttBridge
        sinks.append(MqttBridge(setup.vehicle_name, opts.mqtt, on_command=operator, run_id=run_id))
    return sinks, recorder, live


async def execute(setup: FlightSetup, opts: FlightOptions, console: Console | None = None,
                  operator: OperatorChannel | None = None) -> tuple[MissionResult, Path, TraceRecorder]:
    """Fly the mission; always lands and closes the log. Returns (result, run_dir, recorder)."""
    console = console or Console(stderr=True)
    operator = operator or OperatorChannel()
    run_id, run_dir = new_run_dir(opts.runs_dir, setup.mission, setup.vehicle_name)
    sinks, recorder, live = _sinks(setup, opts, run_id, run_dir, operator)
    loop = asyncio.get_running_loop()
    _install_interrupt(loop, operator, console)
    async with contextlib.AsyncExitStack() as stack:
        for svc in setup.services:
            await stack.enter_async_context(svc)
        for s in sinks:
            await stack.enter_async_context(s)
        setup.adapter_events.attach(sinks, run_id, setup.clock.now())
        await stack.enter_async_context(setup.vehicle)
        if not setup.pose_is_vehicle:
            await stack.enter_async_context(setup.pose)
        display = None
        if not opts.quiet:
            display = asyncio.create_task(_display(live, setup, console))
        try:
            result = await run_mission(
                setup.mission, setup.vehicle, setup.pose, setup.clock,
                controller_factory=controller_factory(setup.vehicle_kind), sinks=sinks,
                operator=operator, run_id=run_id, vehicle_name=setup.vehicle_name, seed=opts.seed,
                truth=setup.truth,
            )
        finally:
            if display is not None:
                display.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await display
    with contextlib.suppress(Exception):
        loop.remove_signal_handler(signal.SIGINT)
    return result, run_dir, recorder


def _install_interrupt(loop: asyncio.AbstractEventLoop, operator: OperatorChannel, console: Console) -> None:
    """First Ctrl-C: land (the sequencer ends the mission and lands). Second: cancel."""
    main = asyncio.current_task()

    def on_sigint() -> None:
        if operator.stop_reason is None:
            console.print("[yellow]Ctrl-C: landing (press again to abandon the landing)[/]")
            operator.request("land", {"source": "keyboard"})
        elif main is not None:
            main.cancel()

    with contextlib.suppress(NotImplementedError, RuntimeError):
        loop.add_signal_handler(signal.SIGINT, on_sigint)


async def _display(live: LiveStatus, setup: FlightSetup, console: Console) -> None:
    """A status line twice a second on a terminal; a line per finished segment otherwise."""
    total = setup.mission.segment_count()
    shown = -1
    while True:
        await asyncio.sleep(0.5)
        text = f"[{live.done}/{total} segments, {live.reached} reached] {live.line()}"
        if console.is_terminal:
            console.print(text, end="\r", markup=False, highlight=False, soft_wrap=True)
        elif live.done != shown:
            shown = live.done
            console.print(text, markup=False, highlight=False)


def evaluate(recorder: TraceRecorder, mission: Mission) -> dict[str, Any]:
    """Per-trial results and the tables for this mission kind (Table V for Stage A/B, IV for Phase II)."""
    from gcs.eval import tables
    from gcs.eval.metrics import evaluate_trace
    from gcs.eval.protocol import load_protocol

    if mission.protocol_path is None:
        return {"results": [], "tables": []}
    protocol = load_protocol(mission.protocol_path)
    per_trial = []
    for info, trace in recorder.traces():
        res = evaluate_trace(trace, protocol)
        per_trial.append((info, res))
    out_tables = []
    if mission.kind == "stage_a":
        sw = [r for i, r in per_trial if i["label"] == "SW"] or [r for _, r in per_trial]
        out_tables.append(tables.stage_a_table(sw, protocol))
        mw = [r for i, r in per_trial if i["label"] == "MW"]
        if mw:
            t = tables.stage_a_table(mw, protocol)
            t.title = t.title + " — multi-waypoint consistency checks"
            out_tables.append(t)
    elif mission.kind == "stage_b":
        out_tables.append(tables.stage_b_table([r for _, r in per_trial], protocol))
    elif mission.kind == "phase2":
        out_tables.append(tables.phase2_table([r for _, r in per_trial], protocol))
    return {"results": [r for _, r in per_trial], "tables": out_tables, "info": [i for i, _ in per_trial],
            "protocol": protocol}


def write_results(run_dir: Path, summary: dict[str, Any], result: MissionResult) -> None:
    run_dir.mkdir(parents=True, exist_ok=True)
    data = {
        "status": result.status, "reason": result.reason, "landed": result.landed,
        "segments_flown": len(result.segments), "segments_reached": result.reached,
        "trials": [dict(info, **r.to_dict()) for info, r in zip(summary.get("info", []), summary["results"])],
    }
    (run_dir / "results.json").write_text(json.dumps(data, indent=1, default=str))
    md = "\n\n".join(t.to_markdown() for t in summary["tables"])
    if md:
        (run_dir / "results.md").write_text(md + "\n")


def describe_failure(exc: BaseException) -> str:
    if isinstance(exc, ConfigError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"
