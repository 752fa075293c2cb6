"""An in-memory sink that turns a flight's ticks back into ``Trace`` objects.

Used to print the results table at the end of ``fly``/``dry-run`` without
re-reading the run log; the report command builds the same traces from disk.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gcs.eval.trace import SegmentInfo, Trace
from gcs.telemetry.base import Event, SinkBase, TickRecord
from gcs.types import Target


@dataclass
class _TrialBuf:
    controller: str
    block: int
    label: str
    t: list = field(default_factory=list)
    pos: list = field(default_factory=list)
    meas: list = field(default_factory=list)
    yaw: list = field(default_factory=list)
    vel: list = field(default_factory=list)
    seg: list = field(default_factory=list)
    mode: list = field(default_factory=list)
    segments: list = field(default_factory=list)
    open_seg: dict | None = None
    local_index: dict = field(default_factory=dict)
    mission_time_s: float | None = None


class TraceRecorder(SinkBase):
    name = "recorder"

    def __init__(self, scenario: str = "", seed: int | None = None) -> None:
        self.scenario = scenario
        self.seed = seed
        self._trials: dict[int, _TrialBuf] = {}
        self._current: int | None = None

    def on_event(self, ev: Event) -> None:
        d = ev.data
        if ev.kind == "trial_start":
            self._trials[d["trial"]] = _TrialBuf(d["controller"], d.get("block", 0), d.get("label", ""))
            self._current = d["trial"]
        elif ev.kind == "segment_start" and self._current is not None:
            tb = self._trials[self._current]
            tb.local_index[d["segment"]] = len(tb.local_index)
            tb.open_seg = dict(d, t_start=ev.t)
        elif ev.kind == "segment_end" and self._current is not None:
            tb = self._trials[self._current]
            s = tb.open_seg
            if s is not None and s["segment"] == d["segment"]:
                tb.segments.append(SegmentInfo(
                    index=tb.local_index[s["segment"]],
                    target=Target(tuple(s["target"]), s["target_yaw"]),
                    t_start=s["t_start"], t_end=ev.t, label=s.get("label", ""),
                ))
                tb.open_seg = None
        elif ev.kind == "trial_end" and d.get("trial") in self._trials:
            self._trials[d["trial"]].mission_time_s = d.get("mission_time_s")

    def on_tick(self, rec: TickRecord) -> None:
        if rec.segment < 0 or rec.trial not in self._trials:
            return
        tb = self._trials[rec.trial]
        if rec.segment not in tb.local_index:
            return
        tb.t.append(rec.t)
        tb.meas.append(rec.position)
        tb.pos.append(rec.true_position if rec.true_position is not None else rec.position)
        tb.yaw.append(rec.yaw)
        tb.vel.append(rec.velocity)
        tb.seg.append(tb.local_index[rec.segment])
        tb.mode.append(rec.mode)

    def traces(self) -> list[tuple[dict, Trace]]:
        """(info, trace) per trial with at least one completed segment; info has block, label, mission_time_s."""
        out = []
        for trial, tb in sorted(self._trials.items()):
            if not tb.segments:
                continue
            done = {s.index for s in tb.segments}
            seg = np.asarray(tb.seg, dtype=np.int64)
            seg = np.where(np.isin(seg, list(done)), seg, -1)
            tr = Trace(
                t=np.asarray(tb.t, float), position=np.asarray(tb.pos, float).reshape(-1, 3),
                yaw=np.asarray(tb.yaw, float), velocity=np.asarray(tb.vel, float).reshape(-1, 3),
                segment=seg, segments=sorted(tb.segments, key=lambda s: s.index),
                controller=tb.controller, scenario=self.scenario, trial=trial, seed=self.seed,
                measured=np.asarray(tb.meas, float).reshape(-1, 3), extras={"mode": np.asarray(tb.mode)},
            )
            out.append(({"block": tb.block, "label": tb.label, "mission_time_s": tb.mission_time_s}, tr))
        return out
