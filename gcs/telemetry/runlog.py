"""Durable run logs: one directory per run, readable even after SIGKILL.

Layout of ``run_dir``::

    meta.json       run_id, git revision, seed, start/end time (UTC), caller's meta
    <name><ext>     copies of the config/mission/protocol files given in ``copies``
    ticks.jsonl     one TickRecord.as_dict() per line (append-only, flushed every 0.5 s)
    events.jsonl    one Event.as_dict() per line (same rules)
    ticks.parquet   written at close: the ticks as flat columns (vectors split into _x/_y/_z)

The control loop only puts records in bounded queues (``on_tick`` costs a
``put_nowait``); a writer thread serialises and appends them, so a crash or
Ctrl-C loses at most the last flush interval. ``read_run`` prefers the parquet
file and falls back to the JSONL files, ignoring a torn last line.
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import secrets
import shutil
import subprocess
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from gcs.eval.trace import SegmentInfo, Trace
from gcs.telemetry._queue import BoundedHandoff
from gcs.telemetry.base import Event, TickRecord
from gcs.types import Target

TICKS_JSONL = "ticks.jsonl"
EVENTS_JSONL = "events.jsonl"
TICKS_PARQUET = "ticks.parquet"
META_JSON = "meta.json"
WRITER_POLL_S = 0.05  # the writer drains the queues this often

# TickRecord fields that are vectors, and the column suffixes they split into.
VECTOR_FIELDS: dict[str, tuple[str, ...]] = {
    "position": ("x", "y", "z"),
    "velocity": ("x", "y", "z"),
    "target": ("x", "y", "z"),
    "reference": ("x", "y", "z"),
    "bias": ("x", "y", "z"),
    "true_position": ("x", "y", "z"),
    "command": ("vx", "vy", "vz", "yaw_rate"),
}
STRING_FIELDS = ("run_id", "vehicle", "controller", "mode")
INT_FIELDS = ("trial", "waypoint", "segment")
BOOL_FIELDS = ("link_ok", "pose_ok")


class RunLogError(ValueError):
    """A run directory or one of its files is unusable; the message names which and why."""


def utc_now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def git_revision(cwd: Path | None = None) -> dict[str, Any]:
    """``{"git_revision": sha or "unknown", "git_dirty": bool | None}`` for the code being run."""
    where = cwd or Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        status = subprocess.run(
            ["git", "status", "--porcelain", "-uno"], cwd=where, capture_output=True, text=True, timeout=5
        )
        dirty = bool(status.stdout.strip()) if status.returncode == 0 else None
        return {"git_revision": sha or "unknown", "git_dirty": dirty}
    except (OSError, subprocess.SubprocessError):
        return {"git_revision": "unknown", "git_dirty": None}


def new_run_id() -> str:
    return datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ") + "-" + secrets.token_hex(3)


def _write_json_atomic(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=True, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _json_line(d: dict[str, Any]) -> str:
    # allow_nan keeps NaN/inf readable by Python (not strict JSON; documented in docs/telemetry.md)
    return json.dumps(d, separators=(",", ":"), default=str) + "\n"


class RunLogSink:
    """Telemetry sink writing the run directory described in the module docstring.

    ``meta`` is stored verbatim in meta.json (it should carry ``run_id`` and
    ``seed``; a run id is generated when missing). ``copies`` maps a short name
    (``"mission"``, ``"config"``) to a file copied into the directory at start.
    ``lossless=True`` makes a full queue wait instead of dropping: only for
    runs on a virtual clock, where the loop outruns any disk.
    """

    name = "runlog"

    def __init__(
        self,
        run_dir: Path,
        meta: dict[str, Any],
        copies: dict[str, Path] | None = None,
        *,
        queue_size: int = 65536,
        flush_interval_s: float = 0.5,
        fsync: bool = True,
        lossless: bool = False,
    ) -> None:
        self.run_dir = Path(run_dir)
        self._meta_in = dict(meta)
        self._copies = dict(copies or {})
        self._flush_interval_s = flush_interval_s
        self._fsync = fsync
        self._queue_size = queue_size
        self._lossless = lossless
        self._ticks: BoundedHandoff | None = None
        self._events: BoundedHandoff | None = None
        self._thread: threading.Thread | None = None
        self._writer_error: BaseException | None = None
        self._n_ticks = 0
        self._n_events = 0
        self._last_status: dict[str, Any] | None = None
        self.meta: dict[str, Any] = {}

    # --- TelemetrySink -----------------------------------------------------
    @property
    def run_id(self) -> str:
        return str(self.meta.get("run_id") or self._meta_in.get("run_id") or "")

    @property
    def dropped(self) -> int:
        n = 0
        for q in (self._ticks, self._events):
            if q is not None:
                n += q.dropped
        return n

    def on_tick(self, rec: TickRecord) -> None:
        if self._ticks is not None:
            self._ticks.offer(rec)

    def on_event(self, ev: Event) -> None:
        if self._events is not None:
            self._events.offer(ev)

    async def __aenter__(self) -> "RunLogSink":
        await asyncio.to_thread(self._open)
        return self

    async def __aexit__(self, *exc: object) -> None:
        await asyncio.to_thread(self._close)

    # --- synchronous halves (also usable without asyncio) --------------------
    def _open(self) -> None:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        for fname in (TICKS_JSONL, EVENTS_JSONL):
            if (self.run_dir / fname).exists():
                raise RunLogError(f"{self.run_dir}: already holds a run log ({fname}); pick a new run directory")
        copied: dict[str, str] = {}
        for key, src in self._copies.items():
            src = Path(src)
            if not src.is_file():
                raise RunLogError(f"{src}: cannot copy {key!r} into the run log: not a file")
            dest_name = key if Path(key).suffix else key + src.suffix
            shutil.copyfile(src, self.run_dir / dest_name)
            copied[key] = dest_name
        meta = dict(self._meta_in)
        meta.setdefault("run_id", new_run_id())
        meta.setdefault("seed", None)
        meta.update(git_revision())
        meta["started_utc"] = utc_now_iso()
        meta["copies"] = copied
        meta["sources"] = {k: str(Path(v).resolve()) for k, v in self._copies.items()}
        meta["format"] = {"ticks": TICKS_JSONL, "events": EVENTS_JSONL, "version": 1}
        self.meta = meta
        _write_json_atomic(self.run_dir / META_JSON, meta)

        self._ticks = BoundedHandoff(self._queue_size, lossless=self._lossless)
        self._events = BoundedHandoff(max(1024, self._queue_size // 16), lossless=self._lossless)
        ticks_fh = open(self.run_dir / TICKS_JSONL, "a", encoding="utf-8")
        events_fh = open(self.run_dir / EVENTS_JSONL, "a", encoding="utf-8")
        self._thread = threading.Thread(
            target=self._writer, args=(ticks_fh, events_fh), name=f"runlog-{meta['run_id']}", daemon=True
        )
        self._thread.start()

    def _writer(self, ticks_fh: Any, events_fh: Any) -> None:
        assert self._ticks is not None and self._events is not None
        last_flush = time.monotonic()
        try:
            while True:
                self._ticks.pause(WRITER_POLL_S)
                evs, events_done = self._events.take(timeout=0.0)
                for ev in evs:
                    self._write_event(events_fh, ev.as_dict())
                recs, ticks_done = self._ticks.take(timeout=0.0)
                for i, rec in enumerate(recs):
                    ticks_fh.write(_json_line(rec.as_dict()))
                    if i % 64 == 63:
                        time.sleep(0)  # hand the GIL back to the control loop now and then
                self._n_ticks += len(recs)
                if events_done and ticks_done:
                    break
                if time.monotonic() - last_flush >= self._flush_interval_s:
                    self._flush(ticks_fh, events_fh)
                    last_flush = time.monotonic()
        except BaseException as exc:  # keep the loop alive; report at close
            self._writer_error = exc
        finally:
            self._flush(ticks_fh, events_fh)
            ticks_fh.close()
            events_fh.close()

    def _write_event(self, fh: Any, d: dict[str, Any]) -> None:
        fh.write(_json_line(d))
        self._n_events += 1
        if d.get("kind") == "run_end":
            self._last_status = dict(d.get("data") or {})

    def _flush(self, *fhs: Any) -> None:
        for fh in fhs:
            try:
                fh.flush()
                if self._fsync:
                    os.fsync(fh.fileno())
            except (OSError, ValueError):
                pass

    def _close(self) -> None:
        if self._thread is None:
            return
        assert self._ticks is not None and self._events is not None
        self._events.close()
        self._ticks.close()
        self._thread.join()
        self._thread = None
        meta = dict(self.meta)
        meta["ended_utc"] = utc_now_iso()
        meta["n_ticks"] = self._n_ticks
        meta["n_events"] = self._n_events
        meta["dropped"] = self.dropped
        meta["status"] = (self._last_status or {}).get("status", "unknown")
        parquet_error = None
        try:
            write_ticks_parquet(self.run_dir)
        except Exception as exc:  # the JSONL log stays authoritative
            parquet_error = f"{type(exc).__name__}: {exc}"
        if parquet_error:
            meta["parquet_error"] = parquet_error
        if self._writer_error is not None:
            meta["writer_error"] = f"{type(self._writer_error).__name__}: {self._writer_error}"
        self.meta = meta
        _write_json_atomic(self.run_dir / META_JSON, meta)
        if self._writer_error is not None:
            raise RunLogError(f"{self.run_dir / TICKS_JSONL}: writer failed: {meta['writer_error']}")


# --- flat columns -------------------------------------------------------------------------

TICK_FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in fields(TickRecord))


def column_names() -> list[str]:
    cols: list[str] = []
    for name in TICK_FIELD_NAMES:
        if name in VECTOR_FIELDS:
            cols.extend(f"{name}_{s}" for s in VECTOR_FIELDS[name])
        else:
            cols.append(name)
    return cols


def _as_float(v: Any) -> float:
    if v is None:
        return math.nan
    return float(v)


def _flatten_tick(row: dict[str, Any]) -> list[Any]:
    """One tick dict as a flat list of column values (column_names() order); raises ValueError naming the field."""
    vals: list[Any] = []
    for name in TICK_FIELD_NAMES:
        v = row.get(name)
        try:
            if name in VECTOR_FIELDS:
                n = len(VECTOR_FIELDS[name])
                if v is None:
                    vals.extend([math.nan] * n)
                else:
                    if isinstance(v, (str, bytes)) or len(v) != n:
                        raise ValueError(f"expected {n} numbers")
                    vals.extend(_as_float(c) for c in v)
            elif name in STRING_FIELDS:
                vals.append("" if v is None else str(v))
            elif name in INT_FIELDS:
                vals.append(-1 if v is None else int(v))
            elif name in BOOL_FIELDS:
                vals.append(bool(v))
            else:
                vals.append(_as_float(v))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"field {name!r} = {v!r}: {exc}") from None
    return vals


def tick_columns(
    rows: list[dict[str, Any]],
    warnings: list[str] | None = None,
    where: Callable[[int], str] | None = None,
) -> dict[str, np.ndarray]:
    """Flatten tick dicts into one numpy array per column (vectors split, None → NaN).

    A row with a field of the wrong shape or type is skipped with a warning
    (``where(i)`` names it, e.g. file:line)."""
    names = column_names()
    flat: list[list[Any]] = []
    for i, r in enumerate(rows):
        try:
            flat.append(_flatten_tick(r))
        except ValueError as exc:
            if warnings is not None:
                warnings.append(f"{where(i) if where else f'tick {i}'}: bad tick skipped: {exc}")
    cols = list(zip(*flat)) if flat else [() for _ in names]
    out: dict[str, np.ndarray] = {}
    for name, col in zip(names, cols):
        if name in STRING_FIELDS:
            out[name] = np.array(col, dtype=object)
        elif name in INT_FIELDS:
            out[name] = np.array(col, dtype=np.int64)
        elif name in BOOL_FIELDS:
            out[name] = np.array(col, dtype=bool)
        else:
            out[name] = np.array(col, dtype=np.float64)
    return out


def read_jsonl(
    path: Path, warnings: list[str] | None = None, line_numbers: list[int] | None = None
) -> list[dict[str, Any]]:
    """Read one JSON object per line; a torn last line is dropped with a warning,
    a bad line elsewhere is skipped with a warning naming file and line."""
    rows: list[dict[str, Any]] = []
    warn = warnings if warnings is not None else []
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        warn.append(f"{path}: missing")
        return rows
    lines = raw.split(b"\n")
    torn_tail = not raw.endswith(b"\n") and raw != b""
    for i, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        is_last = i == len(lines)
        try:
            obj = json.loads(line)
            if not isinstance(obj, dict):
                raise ValueError(f"expected a JSON object, got {type(obj).__name__}")
        except (ValueError, UnicodeDecodeError) as exc:
            if is_last and torn_tail:
                warn.append(f"{path}:{i}: torn last line ignored (run killed while writing?)")
            else:
                warn.append(f"{path}:{i}: unreadable line skipped: {exc}")
            continue
        rows.append(obj)
        if line_numbers is not None:
            line_numbers.append(i)
    return rows


def write_ticks_parquet(run_dir: Path) -> Path:
    """(Re)build ticks.parquet from ticks.jsonl; returns its path."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    run_dir = Path(run_dir)
    cols = _ticks_from_jsonl(run_dir / TICKS_JSONL, [])
    arrays = {}
    for k, v in cols.items():
        arrays[k] = pa.array(v.tolist(), type=pa.string()) if v.dtype == object else pa.array(v)
    table = pa.table(arrays)
    dest = run_dir / TICKS_PARQUET
    tmp = dest.with_name(dest.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, dest)
    return dest


def _ticks_from_jsonl(path: Path, warnings: list[str]) -> dict[str, np.ndarray]:
    lines: list[int] = []
    rows = read_jsonl(path, warnings, lines)
    return tick_columns(rows, warnings, lambda i: f"{path}:{lines[i]}")


def _sane_events(events: list[dict[str, Any]], path: Path, warnings: list[str]) -> list[dict[str, Any]]:
    """Keep events shaped like Event.as_dict(): numeric t, string kind, dict data."""
    out = []
    for i, e in enumerate(events):
        t, kind, data = e.get("t"), e.get("kind"), e.get("data", {})
        if not isinstance(kind, str) or not isinstance(data, dict) or not isinstance(t, (int, float)):
            warnings.append(f"{path}: event {i} ignored (needs numeric t, string kind, object data): {e!r:.120}")
            continue
        out.append(e)
    return out


def _read_parquet(path: Path) -> dict[str, np.ndarray]:
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    out: dict[str, np.ndarray] = {}
    for name in table.column_names:
        col = table.column(name)
        if col.type == "string" or str(col.type) in ("string", "large_string"):
            out[name] = np.array(col.to_pylist(), dtype=object)
        else:
            out[name] = col.to_numpy()
    missing = [c for c in column_names() if c not in out]
    if missing:
        raise RunLogError(f"{path}: missing columns {missing}")
    return out


# --- reading back ------------------------------------------------------------------------


@dataclass
class SegmentRecord:
    """One segment as the events describe it (``end`` is None for an incomplete segment)."""

    segment: int
    start: dict[str, Any]
    t_start: float
    end: dict[str, Any] | None = None
    t_end: float | None = None

    @property
    def complete(self) -> bool:
        return self.end is not None


@dataclass
class RunData:
    run_dir: Path
    meta: dict[str, Any]
    events: list[dict[str, Any]]
    ticks: dict[str, np.ndarray]
    source: str  # "parquet" or "jsonl"
    warnings: list[str] = field(default_factory=list)

    @property
    def n_ticks(self) -> int:
        return int(len(self.ticks.get("t", ())))

    def events_of(self, kind: str) -> list[dict[str, Any]]:
        return [e for e in self.events if e.get("kind") == kind]

    @property
    def run_start(self) -> dict[str, Any]:
        starts = self.events_of("run_start")
        return dict(starts[0].get("data") or {}) if starts else {}

    @property
    def mission_kind(self) -> str:
        return str(self.run_start.get("mission_kind") or self.meta.get("mission_kind") or "custom")

    @property
    def scenario(self) -> str:
        return str(self.run_start.get("scenario") or self.meta.get("scenario") or "none")

    @property
    def status(self) -> str:
        ends = self.events_of("run_end")
        if ends:
            return str((ends[-1].get("data") or {}).get("status", "unknown"))
        return "incomplete"

    def trial_info(self) -> dict[tuple[str, int], dict[str, Any]]:
        """trial_start data per (controller, trial): block, label ("SW"/"MW"), ... as the sequencer logged them."""
        out: dict[tuple[str, int], dict[str, Any]] = {}
        for e in self.events_of("trial_start"):
            d = dict(e.get("data") or {})
            try:
                out.setdefault((str(d.get("controller", "")), int(d.get("trial", 0))), d)
            except (TypeError, ValueError):
                self.warnings.append(f"{self.run_dir / EVENTS_JSONL}: trial_start with bad trial {d.get('trial')!r}")
        return out

    def segments(self) -> list[SegmentRecord]:
        """Segments in start order; each paired with its segment_end when one was logged."""
        by_index: dict[int, SegmentRecord] = {}
        order: list[int] = []
        for e in self.events:
            data = e.get("data") or {}
            kind = e.get("kind")
            if kind not in ("segment_start", "segment_end") or "segment" not in data:
                continue
            try:
                idx = int(data["segment"])
            except (TypeError, ValueError):
                self.warnings.append(f"{self.run_dir / EVENTS_JSONL}: {kind} with bad segment {data['segment']!r}")
                continue
            if kind == "segment_start":
                if idx in by_index:
                    self.warnings.append(f"{self.run_dir / EVENTS_JSONL}: segment {idx} started twice; keeping the first")
                    continue
                by_index[idx] = SegmentRecord(idx, dict(data), float(e.get("t", math.nan)))
                order.append(idx)
            else:
                seg = by_index.get(idx)
                if seg is None:
                    self.warnings.append(f"{self.run_dir / EVENTS_JSONL}: segment_end for {idx} without a start")
                elif seg.end is None:
                    seg.end = dict(data)
                    seg.t_end = float(e.get("t", math.nan))
        return [by_index[i] for i in order]

    def traces(self, *, include_incomplete: bool = False) -> dict[tuple[str, int, str], Trace]:
        """Ticks grouped into a ``Trace`` per (controller, trial, scenario).

        Segments come from the segment_start/segment_end events. A segment
        with no end (the run was killed) is left out unless
        ``include_incomplete``, in which case it is listed with
        ``complete=False`` and ends at its last tick; its ticks otherwise keep
        ``segment == -1`` so metrics never see half a waypoint.
        """
        return build_traces(self, include_incomplete=include_incomplete)


def _scenario_by_trial(run: RunData) -> dict[tuple[str, int], str]:
    out: dict[tuple[str, int], str] = {}
    for e in run.events_of("trial_start"):
        d = e.get("data") or {}
        if "scenario" in d:
            out[(str(d.get("controller", "")), int(d.get("trial", 0)))] = str(d["scenario"])
    return out


def build_traces(run: RunData, *, include_incomplete: bool = False) -> dict[tuple[str, int, str], Trace]:
    cols = run.ticks
    n = run.n_ticks
    if n == 0:
        return {}
    t = np.asarray(cols["t"], dtype=float)
    measured = np.column_stack([cols["position_x"], cols["position_y"], cols["position_z"]]).astype(float)
    truth = np.column_stack([cols["true_position_x"], cols["true_position_y"], cols["true_position_z"]]).astype(float)
    velocity = np.column_stack([cols["velocity_x"], cols["velocity_y"], cols["velocity_z"]]).astype(float)
    yaw = np.asarray(cols["yaw"], dtype=float)
    seg_global = np.asarray(cols["segment"], dtype=np.int64)
    controllers = np.asarray(cols["controller"], dtype=object)
    trials = np.asarray(cols["trial"], dtype=np.int64)
    extras_all = {
        "mode": np.asarray(cols["mode"], dtype=object),
        "fade": np.asarray(cols["fade"], dtype=float),
        "e_pos_logged": np.asarray(cols["e_pos"], dtype=float),
        "e_yaw_logged": np.asarray(cols["e_yaw"], dtype=float),
        "command": np.column_stack([cols[f"command_{s}"] for s in VECTOR_FIELDS["command"]]).astype(float),
        "reference": np.column_stack([cols[f"reference_{s}"] for s in "xyz"]).astype(float),
        "bias": np.column_stack([cols[f"bias_{s}"] for s in "xyz"]).astype(float),
        "pose_age": np.asarray(cols["pose_age"], dtype=float),
        "pose_ok": np.asarray(cols["pose_ok"], dtype=bool),
        "link_ok": np.asarray(cols["link_ok"], dtype=bool),
        "waypoint": np.asarray(cols["waypoint"], dtype=np.int64),
    }
    segs = {s.segment: s for s in run.segments()}
    scenario_default = run.scenario
    scenario_of = _scenario_by_trial(run)
    seed = run.run_start.get("seed", run.meta.get("seed"))
    try:
        seed = int(seed) if seed is not None else None
    except (TypeError, ValueError):
        seed = None

    out: dict[tuple[str, int, str], Trace] = {}
    keys = list(dict.fromkeys((str(c), int(k)) for c, k in zip(controllers, trials)))  # flight order
    for controller, trial in keys:
        mask = (controllers == controller) & (trials == trial)
        idx = np.flatnonzero(mask)
        tt = t[idx]
        tru = truth[idx]
        # evaluation judges truth when the whole trace has it, else what was measured
        pos = tru if np.all(np.isfinite(tru)) else measured[idx]
        local = np.full(len(idx), -1, dtype=np.int64)
        infos: list[SegmentInfo] = []
        for g in sorted(set(int(v) for v in seg_global[idx] if v >= 0)):
            rec = segs.get(g)
            in_seg = seg_global[idx] == g
            if rec is None:
                run.warnings.append(f"{run.run_dir}: ticks carry segment {g} but no segment_start was logged")
                continue
            if not rec.complete and not include_incomplete:
                continue
            try:
                target = _target_of(rec.start, run)
            except RunLogError as exc:
                run.warnings.append(f"{exc}; segment left out")
                continue
            t_end = rec.t_end if rec.t_end is not None else float(tt[in_seg][-1])
            local[in_seg] = len(infos)
            infos.append(
                SegmentInfo(
                    index=len(infos),
                    target=target,
                    t_start=rec.t_start,
                    t_end=float(t_end),
                    label=str(rec.start.get("label") or f"wp{rec.start.get('waypoint', g)}"),
                    complete=rec.complete,
                )
            )
        scenario = scenario_of.get((controller, trial), scenario_default)
        out[(controller, trial, scenario)] = Trace(
            t=tt,
            position=pos,
            yaw=yaw[idx],
            velocity=velocity[idx],
            segment=local,
            segments=infos,
            controller=controller,
            scenario=scenario,
            trial=trial,
            seed=seed,
            measured=measured[idx],
            extras={k: v[idx] for k, v in extras_all.items()},
        )
    return out


def _target_of(start: dict[str, Any], run: RunData) -> Target:
    raw = start.get("target")
    try:
        x, y, z = (float(c) for c in raw)  # type: ignore[union-attr]
        yaw = float(start.get("target_yaw", 0.0) or 0.0)
    except (TypeError, ValueError):
        raise RunLogError(
            f"{run.run_dir / EVENTS_JSONL}: segment_start {start.get('segment')} has bad target {raw!r}"
        ) from None
    return Target(position=(x, y, z), yaw=yaw)


def read_run(run_dir: str | Path) -> RunData:
    """Read a run directory written by RunLogSink (even one whose process was killed)."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunLogError(f"{run_dir}: not a directory")
    meta_path = run_dir / META_JSON
    try:
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        if not isinstance(meta, dict):
            raise ValueError("expected a JSON object")
    except FileNotFoundError:
        raise RunLogError(f"{meta_path}: missing; {run_dir} is not a run log directory") from None
    except ValueError as exc:
        raise RunLogError(f"{meta_path}: unreadable: {exc}") from None
    warnings: list[str] = []
    events = read_jsonl(run_dir / EVENTS_JSONL, warnings)
    ticks: dict[str, np.ndarray] | None = None
    source = "jsonl"
    pq_path = run_dir / TICKS_PARQUET
    if pq_path.is_file():
        try:
            ticks = _read_parquet(pq_path)
            source = "parquet"
        except Exception as exc:
            warnings.append(f"{pq_path}: unreadable ({exc}); using {TICKS_JSONL}")
    if ticks is None:
        if not (run_dir / TICKS_JSONL).is_file():
            raise RunLogError(f"{run_dir}: neither {TICKS_PARQUET} nor {TICKS_JSONL} present")
        ticks = _ticks_from_jsonl(run_dir / TICKS_JSONL, warnings)
    events = _sane_events(events, run_dir / EVENTS_JSONL, warnings)
    return RunData(run_dir=run_dir, meta=meta, events=events, ticks=ticks, source=source, warnings=warnings)
