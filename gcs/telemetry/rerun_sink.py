"""Live rerun traces of a flight: 3D scene plus time series on one timeline.

Entity layout (all on the ``flight_time`` timeline, seconds since run start):

    world                      static: Z-up view coordinates
    world/vehicle              Points3D, one sample per tick (measured position)
    world/vehicle/heading      Arrows3D from the vehicle along its yaw, one per tick
    world/truth                Points3D ground truth, one per tick when the tick has it
    world/reference            Points3D approach reference p_r, one per tick
    world/trail                LineStrips3D of the last ``trail_len`` positions, every ``trail_period_s`` of flight time
    world/waypoints            Points3D of every waypoint seen so far (labelled), on segment_start
    world/target               Points3D active target, on segment_start
    world/target/radii         Ellipsoids3D spheres of the terminal radii (``radii`` argument), on segment_start
    series/e_pos, series/e_yaw, series/speed, series/fade, series/pose_age   Scalars, one per tick
    series/mode                Scalars: 0 = T, 1 = C, 2 = S, 3 = HOLD, -1 = other ("-"), one per tick
    series/command             Scalars [vx, vy, vz, yaw_rate] (body FLU), one per tick
    series/bias                Scalars [x, y, z] persistent-bias estimate, one per tick
    events                     TextLog: every mission event and every mode change

The control loop only offers records to a bounded queue; a worker thread
collects them for ``batch_s`` and sends each entity as one column
(``send_columns``), so the per-tick cost in the loop is a queue put.
"""

from __future__ import annotations

import asyncio
import os
import shutil
import socket
import subprocess
import sys
import threading
import time
import uuid
from collections import deque
from pathlib import Path
from typing import Any, Literal

import numpy as np

from gcs.telemetry._queue import BoundedHandoff
from gcs.telemetry.base import Event, TickRecord

TIMELINE = "flight_time"
DEFAULT_PORT = 9876  # rerun's usual viewer port, so a second run streams into the viewer already open
SERVER_START_S = 15.0
MODE_CODES = {"T": 0.0, "C": 1.0, "S": 2.0, "HOLD": 3.0}
PER_TICK_ENTITIES = (
    "world/vehicle",
    "world/vehicle/heading",
    "world/reference",
    "series/e_pos",
    "series/e_yaw",
    "series/speed",
    "series/fade",
    "series/pose_age",
    "series/mode",
    "series/command",
    "series/bias",
)
RerunMode = Literal["spawn", "serve", "save"]


def has_display() -> bool:
    """Whether a viewer window can open here (on Linux: an X11 or Wayland display is set)."""
    if sys.platform != "linux":
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def viewer_executable() -> str:
    """The rerun binary shipped with rerun-sdk (the binary itself, not the Python wrapper, so a
    process we start is the process we stop)."""
    try:
        import rerun_cli

        exe = Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform.startswith("win") else "rerun")
        if exe.is_file():
            return str(exe)
    except ImportError:
        pass
    found = shutil.which("rerun")
    if found is None:
        raise RerunSinkError("the rerun viewer is not installed (pip install rerun-sdk)")
    return found


def _port_open(port: int) -> bool:
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=0.3):
            return True
    except OSError:
        return False


def terminal_radii(meta: dict[str, Any]) -> dict[str, float]:
    """Spheres to draw around the target: ``meta["terminal_radii"]`` ({name: m}), else every
    numeric ``r_<name>_m`` entry of ``meta`` (e.g. ``r_settle_m``, ``r_in_m``)."""
    given = meta.get("terminal_radii")
    if isinstance(given, dict):
        return {str(k): float(v) for k, v in given.items() if isinstance(v, (int, float)) and v > 0}
    return {
        k[2:-2]: float(v) for k, v in meta.items()
        if k.startswith("r_") and k.endswith("_m") and isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0
    }


class RerunSinkError(RuntimeError):
    """The rerun sink could not start (no viewer to spawn, unwritable path, ...)."""


def default_blueprint() -> Any:
    """3D scene on the left; error, speed, command, mode/fade and bias plots on the right; events below."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(name="scene", origin="/world"),
                rrb.TextLogView(name="events", origin="/events"),
                row_shares=[4, 1],
            ),
            rrb.Vertical(
                rrb.TimeSeriesView(name="position / yaw error", contents=["/series/e_pos", "/series/e_yaw"]),
                rrb.TimeSeriesView(name="speed [m/s]", origin="/series/speed"),
                rrb.TimeSeriesView(name="command (body FLU)", origin="/series/command"),
                rrb.TimeSeriesView(name="mode (T0 C1 S2 HOLD3) / fade", contents=["/series/mode", "/series/fade"]),
                rrb.TimeSeriesView(name="bias estimate [m/s]", origin="/series/bias"),
            ),
            column_shares=[3, 2],
        ),
        rrb.TimePanel(timeline=TIMELINE),
        collapse_panels=False,
    )


class RerunSink:
    """Telemetry sink streaming to a rerun viewer (``spawn``), a gRPC server (``serve``) or an .rrd file (``save``).

    ``radii`` maps a name to a radius (m) drawn as a sphere around every active
    target, e.g. ``{"r_settle": 0.15, "r_in": 0.5}`` from the controller preset;
    when not given they come from ``meta`` (see ``terminal_radii``). ``lossless``
    defaults to ``meta["virtual_clock"]``.
    """

    name = "rerun"

    def __init__(
        self,
        mode: RerunMode,
        path: Path | None = None,
        *,
        run_id: str = "",
        meta: dict[str, Any] | None = None,
        radii: dict[str, float] | None = None,
        waypoints: list[tuple[float, float, float]] | None = None,
        grpc_port: int | None = None,
        trail_len: int = 400,
        trail_period_s: float = 0.5,
        batch_s: float = 0.1,
        queue_size: int = 8192,
        lossless: bool | None = None,
        application_id: str = "gcs",
    ) -> None:
        if mode not in ("spawn", "serve", "save"):
            raise ValueError(f"rerun mode must be spawn, serve or save, got {mode!r}")
        if mode == "save" and path is None:
            raise ValueError("rerun mode 'save' needs a path for the .rrd file")
        self.mode = mode
        self.path = Path(path) if path is not None else None
        self.run_id = run_id
        meta = dict(meta or {})
        self.radii = dict(radii if radii is not None else terminal_radii(meta))
        if not self.run_id:
            self.run_id = str(meta.get("run_id", ""))
        self._initial_waypoints = list(waypoints or [])
        self.grpc_port = grpc_port
        self.trail_len = trail_len
        self.trail_period_s = trail_period_s  # a 400-point strip per batch would dominate the file
        self.batch_s = batch_s
        self._queue_size = queue_size
        # a virtual clock outruns any viewer: wait rather than drop (the recording must hold every tick)
        self._lossless = bool(meta.get("virtual_clock", False)) if lossless is None else lossless
        self.application_id = application_id
        self._q: BoundedHandoff | None = None
        self._thread: threading.Thread | None = None
        self._rec: Any = None
        self.server_uri: str | None = None
        self._server: subprocess.Popen | None = None
        self.worker_error: str | None = None
        self.ticks_logged = 0

    # --- TelemetrySink -------------------------------------------------------
    @property
    def dropped(self) -> int:
        return self._q.dropped if self._q is not None else 0

    def on_tick(self, rec: TickRecord) -> None:
        if self._q is not None:
            self._q.offer(rec)

    def on_event(self, ev: Event) -> None:
        if self._q is not None:
            self._q.offer(ev)

    async def __aenter__(self) -> "RerunSink":
        await asyncio.to_thread(self._open)
        return self

    async def __aexit__(self, *exc: object) -> None:
        await asyncio.to_thread(self._close)

    # --- worker --------------------------------------------------------------
    def _open(self) -> None:
        import rerun as rr

        if self.mode == "spawn" and not has_display():
            raise RerunSinkError(
                "rerun spawn: no graphical display (DISPLAY/WAYLAND_DISPLAY unset) for the viewer; "
                "use --rerun save (then `gcs watch RUN` where there is a display) or --rerun serve"
            )
        rec = rr.RecordingStream(self.application_id, recording_id=uuid.uuid4())
        blueprint = default_blueprint()
        try:
            if self.mode == "save":
                assert self.path is not None
                self.path.parent.mkdir(parents=True, exist_ok=True)
                rec.save(self.path, default_blueprint=blueprint)
            else:
                # rerun's own spawn()/serve_grpc() listen on every interface; run the binary
                # ourselves bound to loopback and stream to it
                port = self.grpc_port or DEFAULT_PORT
                self._start_server(port)
                self.server_uri = f"rerun+http://127.0.0.1:{port}/proxy"
                rec.connect_grpc(self.server_uri, default_blueprint=blueprint)
        except RerunSinkError:
            raise
        except Exception as exc:
            raise RerunSinkError(f"rerun {self.mode}: {type(exc).__name__}: {exc}") from None
        if self.run_id:
            rec.send_recording_name(self.run_id)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log("series/command", rr.SeriesLines(names=["vx", "vy", "vz", "yaw_rate"]), static=True)
        rec.log("series/bias", rr.SeriesLines(names=["x", "y", "z"]), static=True)
        rec.log("series/mode", rr.SeriesLines(names=["mode"]), static=True)
        self._rec = rec
        self._q = BoundedHandoff(self._queue_size, lossless=self._lossless)
        self._waypoints: list[tuple[float, float, float]] = []
        self._waypoint_labels: list[str] = []
        for wp in self._initial_waypoints:
            self._add_waypoint(tuple(wp), f"wp{len(self._waypoints)}")  # type: ignore[arg-type]
        if self._waypoints:  # the mission's waypoints are known up front: show them from the start
            rec.log("world/waypoints", rr.Points3D(self._waypoints, labels=self._waypoint_labels, radii=0.03,
                                                   colors=[200, 200, 200]), static=True)
        self._trail: deque[tuple[float, float, float]] = deque(maxlen=self.trail_len)
        self._trail_logged_t = -float("inf")
        self._last_mode: str | None = None
        self._thread = threading.Thread(target=self._worker, name="rerun-sink", daemon=True)
        self._thread.start()

    def _start_server(self, port: int) -> None:
        """A viewer (spawn) or a headless proxy (serve) on 127.0.0.1:port; reuse one already there."""
        if _port_open(port):
            return  # e.g. the viewer spawned by the previous run: stream into it
        args = ["--bind", "127.0.0.1", "--port", str(port)]
        if self.mode == "serve":
            args = ["--serve-grpc", *args]
        self._server = subprocess.Popen(
            [viewer_executable(), *args], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, start_new_session=True,
        )
        deadline = time.monotonic() + SERVER_START_S
        while time.monotonic() < deadline:
            if self._server.poll() is not None:
                raise RerunSinkError(f"rerun {self.mode}: the rerun process exited with {self._server.returncode}")
            if _port_open(port):
                return
            time.sleep(0.05)
        raise RerunSinkError(f"rerun {self.mode}: nothing listens on 127.0.0.1:{port} after {SERVER_START_S} s")

    def _close(self) -> None:
        if self._thread is None or self._q is None:
            return
        self._q.close()
        self._thread.join()
        self._thread = None
        try:
            self._rec.flush()
        finally:
            self._rec.disconnect()
            # a spawned viewer stays open for the operator; a serve-mode proxy ends with the run
            if self.mode == "serve" and self._server is not None and self._server.poll() is None:
                self._server.terminate()
                try:
                    self._server.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    self._server.kill()
                    self._server.wait(timeout=5)

    def _worker(self) -> None:
        assert self._q is not None
        while True:
            self._q.pause(self.batch_s)
            items, stopped = self._q.take(timeout=0.0)
            try:
                self._send(items)
            except Exception as exc:  # never let a rerun hiccup stop the worker
                self.worker_error = f"{type(exc).__name__}: {exc}"
            if stopped:
                return

    def _send(self, items: list[TickRecord | Event]) -> None:
        ticks: list[TickRecord] = []
        for item in items:
            if isinstance(item, TickRecord):
                ticks.append(item)
            else:
                self._send_ticks(ticks)  # keep ticks before an event ahead of it
                ticks = []
                self._send_event(item)
        self._send_ticks(ticks)

    def _send_ticks(self, ticks: list[TickRecord]) -> None:
        if not ticks:
            return
        import rerun as rr

        rec = self._rec
        n = len(ticks)
        t = np.fromiter((r.t for r in ticks), float, n)
        pos = np.array([r.position for r in ticks], dtype=float)
        yaw = np.fromiter((r.yaw for r in ticks), float, n)
        vel = np.array([r.velocity for r in ticks], dtype=float)
        idx = [rr.TimeColumn(TIMELINE, duration=t)]
        heading = np.column_stack([np.cos(yaw), np.sin(yaw), np.zeros(n)]) * 0.3
        rec.send_columns("world/vehicle", idx, rr.Points3D.columns(positions=pos, radii=np.full(n, 0.04)))
        rec.send_columns("world/vehicle/heading", idx, rr.Arrows3D.columns(vectors=heading, origins=pos))
        rec.send_columns(
            "world/reference", idx, rr.Points3D.columns(positions=np.array([r.reference for r in ticks], dtype=float))
        )
        with_truth = [i for i, r in enumerate(ticks) if r.true_position is not None]
        if with_truth:
            truth = np.array([ticks[i].true_position for i in with_truth], dtype=float)
            rec.send_columns(
                "world/truth", [rr.TimeColumn(TIMELINE, duration=t[with_truth])], rr.Points3D.columns(positions=truth)
            )
        scalars = {
            "series/e_pos": np.fromiter((r.e_pos for r in ticks), float, n),
            "series/e_yaw": np.fromiter((r.e_yaw for r in ticks), float, n),
            "series/speed": np.linalg.norm(vel, axis=1),
            "series/fade": np.fromiter((r.fade for r in ticks), float, n),
            "series/pose_age": np.fromiter((r.pose_age for r in ticks), float, n),
            "series/mode": np.fromiter((MODE_CODES.get(r.mode, -1.0) for r in ticks), float, n),
        }
        for entity, values in scalars.items():
            time.sleep(0)  # hand the GIL back to the control loop between entities
            rec.send_columns(entity, idx, rr.Scalars.columns(scalars=values))
        rec.send_columns("series/command", idx, rr.Scalars.columns(scalars=np.array([r.command for r in ticks], dtype=float)))
        rec.send_columns("series/bias", idx, rr.Scalars.columns(scalars=np.array([r.bias for r in ticks], dtype=float)))

        for r in ticks:  # mode switches go to the event log, at the tick they happened
            if r.mode != self._last_mode:
                if self._last_mode is not None:
                    rec.set_time(TIMELINE, duration=r.t)
                    rec.log("events", rr.TextLog(f"mode {self._last_mode} -> {r.mode} (e_pos {r.e_pos:.3f} m)", level="DEBUG"))
                self._last_mode = r.mode
        self._trail.extend(map(tuple, pos))  # type: ignore[arg-type]
        if t[-1] - self._trail_logged_t >= self.trail_period_s:
            self._trail_logged_t = float(t[-1])
            rec.set_time(TIMELINE, duration=float(t[-1]))
            rec.log("world/trail", rr.LineStrips3D([list(self._trail)], radii=0.01))
        self.ticks_logged += n

    def _add_waypoint(self, p: tuple[float, float, float], label: str) -> bool:
        if any(np.allclose(p, q, atol=1e-6) for q in self._waypoints):
            return False
        self._waypoints.append(p)
        self._waypoint_labels.append(label)
        return True

    def _send_event(self, ev: Event) -> None:
        import rerun as rr

        rec = self._rec
        rec.set_time(TIMELINE, duration=ev.t)
        level = "WARN" if ev.kind in ("stale_pose", "hold") else ("ERROR" if ev.kind == "abort" else "INFO")
        details = ", ".join(f"{k}={v}" for k, v in ev.data.items())
        rec.log("events", rr.TextLog(f"{ev.kind} {details}".strip(), level=level))
        if ev.kind != "segment_start":
            return
        try:
            target = tuple(float(c) for c in ev.data["target"])
            assert len(target) == 3
        except (KeyError, TypeError, ValueError, AssertionError):
            rec.log("events", rr.TextLog(f"segment_start without a usable target: {ev.data!r}", level="WARN"))
            return
        label = str(ev.data.get("label") or f"wp{ev.data.get('waypoint', len(self._waypoints))}")
        if self._add_waypoint(target, label) or len(self._waypoints) == 1:  # type: ignore[arg-type]
            rec.log(
                "world/waypoints",
                rr.Points3D(self._waypoints, labels=self._waypoint_labels, radii=0.03, colors=[200, 200, 200]),
            )
        rec.log("world/target", rr.Points3D([target], radii=0.06, colors=[255, 80, 80], labels=[label]))
        if self.radii:
            rec.log(
                "world/target/radii",
                rr.Ellipsoids3D(
                    centers=[target] * len(self.radii),
                    radii=list(self.radii.values()),
                    labels=list(self.radii.keys()),
                    fill_mode="MajorWireframe",
                ),
            )
