"""Per-segment and per-trial metrics (Section IV; Tables III-V), vectorised with numpy.

Definitions (every window and tolerance from the :class:`Protocol`):

- ``e_p`` = ||p - p_t||, ``e_yaw`` = |wrap(psi - psi_t)|, ``speed`` = ||v||; ``tau`` =
  time since the segment started; ``D`` = segment duration (t_end - t_start).
- reached: e_p <= reach_tolerance_m at some sample; time_to_reach_s: tau of the
  first such sample (NaN if never). min_position_error_m (closest approach)
  gives the reach rate at any other tolerance (:func:`reach_rate`).
- overshoot_m (peak overshoot): the approach direction u points from the first
  sample of the segment to the target; after first reach, the largest progress
  beyond the target along u, max(0, max (p - p_t)·u). NaN if never reached or
  if the segment started inside the tolerance (no approach to overshoot).
- terminal errors: mean e_p / e_yaw over the last terminal_window_s of the
  segment; final errors: e_p / e_yaw at the last sample of the segment.
- late stage: mean and population std (ddof 0) of e_p (and e_yaw) over the
  last late_window_s; late_n keeps the sample count so several segments pool
  exactly (:func:`pooled_mean_std`).
- hold quality: RMS speed over the last hold_window_s (hold_n for pooling).
- Any "last N s" window longer than the segment is not computed (NaN, n = 0):
  a short segment never passes its approach off as late-stage behaviour.
- Strict, Grace and the failure label: :mod:`gcs.eval.completion`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from gcs.eval.completion import failure_label, grace_check, strict_check, worst_label
from gcs.eval.protocol import Protocol
from gcs.eval.trace import Trace
from gcs.types import Target

NAN = float("nan")
_TIME_EPS_S = 1e-9


@dataclass(frozen=True)
class SegmentMetrics:
    index: int
    label: str
    target_position: tuple[float, float, float]
    target_yaw: float
    duration_s: float
    n_samples: int
    reached: bool
    time_to_reach_s: float
    overshoot_m: float
    terminal_position_error_m: float
    terminal_yaw_error_rad: float
    final_position_error_m: float
    final_yaw_error_rad: float
    late_n: int
    late_mean_m: float
    late_std_m: float
    late_yaw_mean_rad: float
    late_yaw_std_rad: float
    hold_n: int
    hold_rms_speed_mps: float
    strict: bool
    strict_reason: str
    grace: bool
    grace_t_g_s: float | None
    grace_reason: str
    failure: str | None  # Strict failure label, None when Strict passed
    complete: bool = True
    min_position_error_m: float = NAN  # closest approach: reach rate at any other tolerance


@dataclass(frozen=True)
class TrialResult:
    controller: str
    scenario: str
    trial: int
    seed: int | None
    wind: bool
    protocol: str
    mission_time_s: float  # first segment start to last segment end
    segments: tuple[SegmentMetrics, ...] = field(default_factory=tuple)
    reach_tolerance_m: float = NAN  # the protocol's, so tables can say "n/N at 0.5 m"

    @property
    def segments_total(self) -> int:
        return len(self.segments)

    @property
    def segments_reached(self) -> int:
        return sum(s.reached for s in self.segments)

    @property
    def strict_passed(self) -> int:
        return sum(s.strict for s in self.segments)

    @property
    def grace_passed(self) -> int:
        return sum(s.grace for s in self.segments)

    @property
    def strict_success(self) -> bool:
        """The trial passes Strict when every segment does."""
        return bool(self.segments) and all(s.strict for s in self.segments)

    @property
    def grace_success(self) -> bool:
        return bool(self.segments) and all(s.grace for s in self.segments)

    @property
    def failure(self) -> str | None:
        """The most severe Strict failure label among the segments."""
        return worst_label([s.failure for s in self.segments])

    @property
    def final_position_error_m(self) -> float:
        """e_p at the end of the last segment."""
        return self.segments[-1].final_position_error_m if self.segments else NAN

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (NaN written as null)."""
        d = asdict(self)
        segments = [{k: _nan_to_none(v) for k, v in s.items()} for s in d.pop("segments")]
        return {**{k: _nan_to_none(v) for k, v in d.items()}, "segments": segments}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "TrialResult":
        seg_fields = {f.name for f in fields(SegmentMetrics)}
        segs = []
        for s in d["segments"]:
            s = dict(s)
            for k in seg_fields:
                if s.get(k, 0) is None and k not in ("grace_t_g_s", "failure"):
                    s[k] = NAN
            s["target_position"] = tuple(s["target_position"])
            segs.append(SegmentMetrics(**s))
        top = {k: v for k, v in d.items() if k != "segments"}
        for k in ("mission_time_s", "reach_tolerance_m"):
            if top.get(k) is None:
                top[k] = NAN
        return cls(**top, segments=tuple(segs))


def _nan_to_none(v: Any) -> Any:
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


def wrapped_abs(angle: np.ndarray) -> np.ndarray:
    return np.abs(np.arctan2(np.sin(angle), np.cos(angle)))


def _last_window(tau: np.ndarray, duration_s: float, window_s: float) -> np.ndarray | None:
    """Mask of samples in the last ``window_s`` of the segment, or None if it does not fit."""
    if window_s > duration_s + _TIME_EPS_S:
        return None
    mask = tau >= duration_s - window_s - _TIME_EPS_S
    return mask if mask.any() else None


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if x.size else NAN


def segment_metrics(
    t: np.ndarray,
    position: np.ndarray,
    yaw: np.ndarray,
    velocity: np.ndarray,
    target: Target,
    protocol: Protocol,
    *,
    t_start: float | None = None,
    t_end: float | None = None,
    index: int = 0,
    label: str = "",
    complete: bool = True,
) -> SegmentMetrics:
    """Metrics of one segment from its samples (time on any axis; t_start defaults to t[0])."""
    t = np.asarray(t, dtype=float).reshape(-1)
    position = np.asarray(position, dtype=float).reshape(-1, 3)
    velocity = np.asarray(velocity, dtype=float).reshape(-1, 3)
    yaw = np.asarray(yaw, dtype=float).reshape(-1)
    n = t.shape[0]
    if not (position.shape[0] == velocity.shape[0] == yaw.shape[0] == n):
        raise ValueError(
            f"segment {index}: sample arrays differ in length "
            f"(t {n}, position {position.shape[0]}, yaw {yaw.shape[0]}, velocity {velocity.shape[0]})"
        )
    if n == 0:
        raise ValueError(f"segment {index} ({label or 'unnamed'}): no samples")
    t0 = float(t[0]) if t_start is None else float(t_start)
    t1 = float(t[-1]) if t_end is None else float(t_end)
    tau = t - t0
    duration = t1 - t0
    p_t = np.asarray(target.position, dtype=float)
    delta = position - p_t
    e_p = np.linalg.norm(delta, axis=1)
    e_yaw = wrapped_abs(yaw - target.yaw)
    speed = np.linalg.norm(velocity, axis=1)

    tol = protocol.reach_tolerance_m
    hit = e_p <= tol
    reached = bool(hit.any())
    time_to_reach = overshoot = NAN
    if reached:
        k = int(np.argmax(hit))
        time_to_reach = float(tau[k])
        approach = p_t - position[0]
        dist = float(np.linalg.norm(approach))
        if dist > tol:
            beyond = delta[k:] @ (approach / dist)
            overshoot = max(0.0, float(beyond.max()))

    term = _last_window(tau, duration, protocol.terminal_window_s)
    late = _last_window(tau, duration, protocol.late_window_s)
    hold = _last_window(tau, duration, protocol.hold_window_s)

    st = strict_check(tau, e_p, e_yaw, speed, protocol)
    gr = grace_check(tau, e_p, e_yaw, protocol)
    return SegmentMetrics(
        index=index,
        label=label,
        target_position=tuple(float(x) for x in target.position),
        target_yaw=float(target.yaw),
        duration_s=duration,
        n_samples=n,
        reached=reached,
        time_to_reach_s=time_to_reach,
        overshoot_m=overshoot,
        terminal_position_error_m=_mean(e_p[term]) if term is not None else NAN,
        terminal_yaw_error_rad=_mean(e_yaw[term]) if term is not None else NAN,
        final_position_error_m=float(e_p[-1]),
        final_yaw_error_rad=float(e_yaw[-1]),
        late_n=int(late.sum()) if late is not None else 0,
        late_mean_m=_mean(e_p[late]) if late is not None else NAN,
        late_std_m=float(np.std(e_p[late])) if late is not None else NAN,
        late_yaw_mean_rad=_mean(e_yaw[late]) if late is not None else NAN,
        late_yaw_std_rad=float(np.std(e_yaw[late])) if late is not None else NAN,
        hold_n=int(hold.sum()) if hold is not None else 0,
        hold_rms_speed_mps=float(np.sqrt(np.mean(speed[hold] ** 2))) if hold is not None else NAN,
        strict=st.passed,
        strict_reason=st.reason,
        grace=gr.passed,
        grace_t_g_s=gr.t_g_s,
        grace_reason=gr.reason,
        failure=failure_label(tau, e_p, e_yaw, speed, protocol, st),
        complete=complete,
        min_position_error_m=float(e_p.min()),
    )


def evaluate_trace(
    trace: Trace,
    protocol: Protocol,
    *,
    controller: str | None = None,
    scenario: str | None = None,
    trial: int | None = None,
    seed: int | None = None,
    wind: bool | None = None,
) -> TrialResult:
    """All segments of one trace. Keyword fields default to the trace's own; ``wind``
    defaults to ``scenario != "none"``. Segments without samples are skipped."""
    controller = trace.controller if controller is None else controller
    scenario = trace.scenario if scenario is None else scenario
    trial = trace.trial if trial is None else trial
    seed = trace.seed if seed is None else seed
    wind = (scenario != "none") if wind is None else wind
    segs = []
    for info in trace.segments:
        view = trace.segment_slice(info.index)
        if view.t.size == 0:
            continue
        segs.append(
            segment_metrics(
                view.t, view.position, view.yaw, view.velocity, info.target, protocol,
                t_start=info.t_start, t_end=info.t_end, index=info.index, label=info.label,
                complete=info.complete,
            )
        )
    mission = trace.segments[-1].t_end - trace.segments[0].t_start if trace.segments else NAN
    return TrialResult(
        controller=controller, scenario=scenario, trial=int(trial), seed=seed, wind=bool(wind),
        protocol=protocol.name, mission_time_s=float(mission), segments=tuple(segs),
        reach_tolerance_m=protocol.reach_tolerance_m,
    )


# --- aggregation -------------------------------------------------------------------


def all_segments(results: Iterable[TrialResult]) -> list[SegmentMetrics]:
    return [s for r in results for s in r.segments]


def group_results(results: Iterable[TrialResult], key: Callable[[TrialResult], Any]) -> dict[Any, list[TrialResult]]:
    """Group preserving first-appearance order."""
    out: dict[Any, list[TrialResult]] = {}
    for r in results:
        out.setdefault(key(r), []).append(r)
    return out


def nanmean(values: Iterable[float | None]) -> float:
    """Mean of the finite values (NaN if none), without numpy's empty-slice warning."""
    v = [x for x in values if x is not None and math.isfinite(x)]
    return sum(v) / len(v) if v else NAN


def nanmax(values: Iterable[float | None]) -> float:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return max(v) if v else NAN


def pooled_mean_std(ns: Sequence[int], means: Sequence[float], stds: Sequence[float]) -> tuple[float, float]:
    """Mean and population std of the union of groups given (n, mean, std) of each."""
    n = np.asarray(ns, dtype=float)
    keep = n > 0
    if not keep.any():
        return NAN, NAN
    n, m, s = n[keep], np.asarray(means, float)[keep], np.asarray(stds, float)[keep]
    total = n.sum()
    mean = float((n * m).sum() / total)
    var = float((n * (s**2 + (m - mean) ** 2)).sum() / total)
    return mean, math.sqrt(max(var, 0.0))


def late_stage_stats(segments: Iterable[SegmentMetrics]) -> tuple[float, float]:
    """Late-stage e_p mean and std over every late-window sample of the segments."""
    segs = list(segments)
    return pooled_mean_std([s.late_n for s in segs], [s.late_mean_m for s in segs], [s.late_std_m for s in segs])


def late_yaw_stats(segments: Iterable[SegmentMetrics]) -> tuple[float, float]:
    segs = list(segments)
    return pooled_mean_std(
        [s.late_n for s in segs], [s.late_yaw_mean_rad for s in segs], [s.late_yaw_std_rad for s in segs]
    )


def pooled_rms(ns: Sequence[int], rms: Sequence[float]) -> float:
    """RMS of the union of groups given (n, rms) of each."""
    pairs = [(n, r) for n, r in zip(ns, rms) if n > 0 and math.isfinite(r)]
    if not pairs:
        return NAN
    total = sum(n for n, _ in pairs)
    return math.sqrt(sum(n * r * r for n, r in pairs) / total)


def hold_rms(segments: Iterable[SegmentMetrics]) -> float:
    segs = list(segments)
    return pooled_rms([s.hold_n for s in segs], [s.hold_rms_speed_mps for s in segs])


def reach_counts(segments: Iterable[SegmentMetrics], tolerance_m: float | None = None) -> tuple[int, int]:
    """(reached, total) at the protocol's tolerance, or at ``tolerance_m`` (closest approach <= it)."""
    segs = list(segments)
    if tolerance_m is None:
        return sum(s.reached for s in segs), len(segs)
    return sum(s.min_position_error_m <= tolerance_m for s in segs), len(segs)


def reach_rate(segments: Iterable[SegmentMetrics], tolerance_m: float | None = None) -> float:
    n, total = reach_counts(segments, tolerance_m)
    return n / total if total else NAN
