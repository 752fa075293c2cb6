"""PNG figures for `gcs report` (matplotlib, Agg): what the paper's figures show.

Each function takes ``Flown`` items (a trace with its evaluated result) and
writes one PNG. Numbers that define "arrived" or "late stage" come from the
evaluation layer (``TrialResult.segments[i].time_to_reach_s``) and the protocol
(``late_window_s``); nothing here recomputes a metric.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Patch  # noqa: E402

from gcs.eval.metrics import TrialResult  # noqa: E402
from gcs.eval.protocol import Protocol  # noqa: E402
from gcs.eval.trace import Trace  # noqa: E402

MODE_COLOURS = {"T": "#dbe9f6", "C": "#fde7c8", "S": "#d9f0d3", "HOLD": "#f4c7c3"}
MODE_NAMES = {"T": "transit", "C": "capture", "S": "settle", "HOLD": "safety hold"}
DPI = 110
E_FLOOR_M = 1e-3


@dataclass(frozen=True)
class Flown:
    run_id: str
    trace: Trace
    result: TrialResult
    block_label: str = ""  # the mission block's label from trial_start ("SW", "MW", ...)


def _controllers(items: Sequence[Flown]) -> list[str]:
    return list(dict.fromkeys(f.trace.controller for f in items))


def _colour(i: int) -> str:
    return plt.rcParams["axes.prop_cycle"].by_key()["color"][i % 10]


def _save(fig: plt.Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    return path


def top_view(items: Sequence[Flown], path: Path, *, title: str, tolerance_m: float | None = None) -> Path:
    """x-y trajectories, one panel per controller, every trial overlaid; waypoints numbered."""
    ctrls = _controllers(items)
    fig, axes = plt.subplots(1, len(ctrls), figsize=(4.6 * len(ctrls), 4.4), squeeze=False, sharex=True, sharey=True)
    for ax, ctrl in zip(axes[0], ctrls):
        waypoints: dict[tuple[float, float], str] = {}
        for k, f in enumerate(x for x in items if x.trace.controller == ctrl):
            tr = f.trace
            ax.plot(tr.position[:, 0], tr.position[:, 1], lw=1.0, color=_colour(k), alpha=0.8,
                    label=f"trial {tr.trial}" + (f" ({f.run_id})" if len({x.run_id for x in items}) > 1 else ""))
            ax.plot(tr.position[0, 0], tr.position[0, 1], "o", ms=4, color=_colour(k))
            for s in tr.segments:
                waypoints.setdefault((s.target.position[0], s.target.position[1]), s.label or str(s.index))
        for (x, y), label in waypoints.items():
            ax.plot(x, y, marker="x", ms=9, mew=2, color="black")
            ax.annotate(label, (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8)
            if tolerance_m:
                ax.add_patch(Circle((x, y), tolerance_m, fill=False, ls=":", lw=0.8, color="grey"))
        ax.set_title(ctrl)
        ax.set_xlabel("x [m]")
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
        if len(ax.get_lines()) <= 12:
            ax.legend(fontsize=7, loc="best")
    axes[0][0].set_ylabel("y [m]")
    fig.suptitle(title)
    return _save(fig, path)


def _shade_modes(ax: plt.Axes, tau: np.ndarray, modes: np.ndarray) -> set[str]:
    seen: set[str] = set()
    if len(tau) == 0:
        return seen
    start = 0
    for i in range(1, len(tau) + 1):
        if i == len(tau) or modes[i] != modes[start]:
            m = str(modes[start])
            if m in MODE_COLOURS:
                ax.axvspan(tau[start], tau[min(i, len(tau) - 1)], color=MODE_COLOURS[m], lw=0, zorder=0)
                seen.add(m)
            start = i
    return seen


def _waypoint_columns(items: Sequence[Flown]) -> list[str]:
    """One column per waypoint label, in order of first appearance (SW and MW blocks share "T")."""
    return list(dict.fromkeys(info.label or f"segment {info.index}" for f in items for info in f.trace.segments))


def error_vs_time(items: Sequence[Flown], path: Path, *, title: str, tolerance_m: float | None = None) -> Path:
    """e_p against time since the segment started: rows = controllers, columns = waypoints (by label).

    The background shows the supervisor mode of the first trace drawn in each panel.
    """
    ctrls = _controllers(items)
    cols = _waypoint_columns(items) or ["(no segment)"]
    fig, axes = plt.subplots(len(ctrls), len(cols), figsize=(3.2 * len(cols), 2.4 * len(ctrls)), squeeze=False,
                             sharey="row")
    modes_seen: set[str] = set()
    for r, ctrl in enumerate(ctrls):
        mine = [f for f in items if f.trace.controller == ctrl]
        for c, label in enumerate(cols):
            ax = axes[r][c]
            shaded = False
            for k, f in enumerate(mine):
                for info in f.trace.segments:
                    if (info.label or f"segment {info.index}") != label:
                        continue
                    view = f.trace.segment_slice(info.index)
                    tau = view.t_rel
                    if not shaded and "mode" in view.extras:
                        modes_seen |= _shade_modes(ax, tau, view.extras["mode"])
                        shaded = True
                    # log axis: terminal errors span mm to m; clip at 1 mm so exact hits stay on the plot
                    ax.plot(tau, np.maximum(view.e_pos(), E_FLOOR_M), lw=0.9, color=_colour(k), alpha=0.85)
            if r == 0:
                ax.set_title(label, fontsize=9)
            if tolerance_m:
                ax.axhline(tolerance_m, ls=":", lw=0.8, color="grey")
            ax.set_yscale("log")
            ax.grid(alpha=0.3)
            if c == 0:
                ax.set_ylabel(f"{ctrl}\ne_p [m]")
            if r == len(ctrls) - 1:
                ax.set_xlabel("t since switch [s]")
    if modes_seen:
        handles = [Patch(color=MODE_COLOURS[m], label=f"{m}: {MODE_NAMES[m]}") for m in MODE_COLOURS if m in modes_seen]
        fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8, bbox_to_anchor=(0.5, -0.02))
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.03, 1, 0.97))
    return _save(fig, path)


def speed_decay(items: Sequence[Flown], path: Path, *, title: str) -> Path:
    """Speed against time since first reach (the eval layer's time_to_reach_s), every reached segment."""
    ctrls = _controllers(items)
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    for i, ctrl in enumerate(ctrls):
        curves: list[tuple[np.ndarray, np.ndarray]] = []
        for f in (x for x in items if x.trace.controller == ctrl):
            by_index = {s.index: s for s in f.result.segments}
            for info in f.trace.segments:
                m = by_index.get(info.index)
                if m is None or not m.reached or not np.isfinite(m.time_to_reach_s):
                    continue
                view = f.trace.segment_slice(info.index)
                after = view.t_rel - m.time_to_reach_s
                keep = after >= 0
                curves.append((after[keep], view.speed()[keep]))
        for j, (x, y) in enumerate(curves):
            ax.plot(x, y, lw=0.6, alpha=0.35, color=_colour(i), label=None)
        if curves:
            grid = np.linspace(0.0, max(float(x[-1]) for x, _ in curves if len(x)), 200)
            stacked = np.vstack([np.interp(grid, x, y, right=np.nan) for x, y in curves if len(x) > 1])
            with np.errstate(all="ignore"):
                med = np.nanmedian(stacked, axis=0)
            ax.plot(grid, med, lw=2.0, color=_colour(i), label=f"{ctrl} (median of {len(curves)})")
        else:
            ax.plot([], [], color=_colour(i), label=f"{ctrl} (no reached segment)")
    ax.set_xlabel("t since first reach [s]")
    ax.set_ylabel("speed [m/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return _save(fig, path)


def late_stage_cloud(items: Sequence[Flown], path: Path, *, title: str, protocol: Protocol) -> Path:
    """Horizontal offset p - p_t after nominal arrival, per controller: the samples of the last
    late_window_s of each completed segment that also come after its first reach (segments that
    end soon after arrival would otherwise smear their approach into the cloud)."""
    ctrls = _controllers(items)
    scenarios = list(dict.fromkeys(f.trace.scenario for f in items))
    fig, axes = plt.subplots(1, len(ctrls), figsize=(3.8 * len(ctrls), 3.9), squeeze=False, sharex=True, sharey=True)
    lim = 0.0
    for ax, ctrl in zip(axes[0], ctrls):
        for si, scen in enumerate(scenarios):
            pts = []
            for f in (x for x in items if x.trace.controller == ctrl and x.trace.scenario == scen):
                by_index = {m.index: m for m in f.result.segments}
                for info in f.trace.segments:
                    view = f.trace.segment_slice(info.index)
                    duration = info.t_end - info.t_start
                    m = by_index.get(info.index)
                    if view.t.size == 0 or protocol.late_window_s > duration or m is None or not m.reached:
                        continue  # same rule as the metrics: no late stage in a short segment
                    late = (view.t_rel >= duration - protocol.late_window_s) & (view.t_rel >= m.time_to_reach_s)
                    pts.append(view.position[late, :2] - np.asarray(info.target.position[:2]))
            if not pts:
                continue
            xy = np.vstack(pts)
            ax.scatter(xy[:, 0], xy[:, 1], s=3, alpha=0.35, color=_colour(si), label=f"{scen} ({len(xy)} samples)")
            lim = max(lim, float(np.nanmax(np.abs(xy))) if xy.size else 0.0)
        ax.axhline(0, lw=0.5, color="black")
        ax.axvline(0, lw=0.5, color="black")
        ax.set_title(ctrl)
        ax.set_xlabel("x - x_t [m]")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        if ax.collections:
            ax.legend(fontsize=7, loc="upper right", markerscale=3)
    lim = lim * 1.1 if lim > 0 else 0.1
    axes[0][0].set_xlim(-lim, lim)
    axes[0][0].set_ylim(-lim, lim)
    axes[0][0].set_ylabel("y - y_t [m]")
    fig.suptitle(f"{title} (last {protocol.late_window_s:g} s of each segment, after first reach)")
    return _save(fig, path)
