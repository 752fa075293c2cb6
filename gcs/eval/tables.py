"""Result tables in the paper's forms (Tables III, IV and V), for the terminal and for files.

A :class:`Table` keeps raw cell values (floats stay floats) so CSV and JSON carry
full precision; Markdown and rich render them rounded. Builders take
:class:`~gcs.eval.metrics.TrialResult` lists, so the same tables come from
``gcs bench`` and from run logs read back by ``gcs report``.
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gcs.eval.completion import FAILURE_LABELS
from gcs.eval.metrics import (
    TrialResult,
    all_segments,
    group_results,
    hold_rms,
    late_stage_stats,
    late_yaw_stats,
    nanmax,
    nanmean,
    reach_counts,
)
from gcs.eval.protocol import Protocol

Cell = str | int | float | None


@dataclass
class Table:
    title: str
    columns: list[str]
    rows: list[list[Cell]]
    notes: list[str] = field(default_factory=list)
    digits: dict[str, int] = field(default_factory=dict)  # decimals per column (default 3)

    def __post_init__(self) -> None:
        for i, row in enumerate(self.rows):
            if len(row) != len(self.columns):
                raise ValueError(f"table {self.title!r}: row {i} has {len(row)} cells, expected {len(self.columns)}")

    def cell_text(self, col: int, value: Cell) -> str:
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return "–"
        if isinstance(value, float):
            return f"{value:.{self.digits.get(self.columns[col], 3)}f}"
        return str(value)

    def text_rows(self) -> list[list[str]]:
        return [[self.cell_text(i, v) for i, v in enumerate(row)] for row in self.rows]

    def to_markdown(self) -> str:
        lines = [f"**{self.title}**", ""]
        lines.append("| " + " | ".join(self.columns) + " |")
        lines.append("|" + "|".join("---" for _ in self.columns) + "|")
        lines += ["| " + " | ".join(r) + " |" for r in self.text_rows()]
        if self.notes:
            lines.append("")
            lines += [f"- {n}" for n in self.notes]
        return "\n".join(lines) + "\n"

    def to_rich(self):
        from rich.table import Table as RichTable

        from rich import box
        from rich.text import Text

        rows = self.text_rows()
        t = RichTable(
            title=Text(self.title, style="bold"), caption=Text("\n".join(self.notes)) if self.notes else None,
            caption_justify="left", box=box.SIMPLE_HEAD, padding=(0, 1), collapse_padding=True, pad_edge=False,
        )
        for i, c in enumerate(self.columns):
            # Headers are pre-wrapped at spaces to the column's data width, so a
            # wide table stays narrow; numbers are never cut, long text folds.
            prose = i == 0 or any(isinstance(r[i], str) and any(ch.isalpha() for ch in r[i]) for r in self.rows)
            data = max((len(r[i]) for r in rows), default=1)
            width = max(min(data, 18 if prose else data), max(len(w) for w in c.split()))
            t.add_column(Text(_wrap_words(c, width)), justify="left" if prose else "right",
                         min_width=width, overflow="fold")
        for r in rows:
            t.add_row(*(Text(x) for x in r))
        return t

    def to_csv(self, path: str | Path) -> Path:
        """Raw values (full precision), one header row; NaN/None as empty cells."""
        p = Path(path)
        with p.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(self.columns)
            for row in self.rows:
                w.writerow(["" if _missing(v) else v for v in row])
        return p

    def to_dict(self) -> dict[str, Any]:
        return {
            "title": self.title,
            "columns": list(self.columns),
            "rows": [[None if _missing(v) else v for v in row] for row in self.rows],
            "notes": list(self.notes),
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, allow_nan=False)


def _wrap_words(text: str, width: int) -> str:
    lines: list[str] = []
    for word in text.split():
        if lines and len(lines[-1]) + 1 + len(word) <= width:
            lines[-1] += " " + word
        else:
            lines.append(word)
    return "\n".join(lines)


def _missing(v: Cell) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def _fraction(n: int, total: int) -> str:
    return f"{n}/{total}"


def _tolerance_text(results: Sequence[TrialResult]) -> str:
    tols = sorted({r.reach_tolerance_m for r in results if not math.isnan(r.reach_tolerance_m)})
    return " / ".join(f"{t:g} m" for t in tols) or "? m"


def _protocol_notes(results: Sequence[TrialResult], protocol: Protocol | None) -> list[str]:
    names = sorted({r.protocol for r in results})
    notes = [f"protocol: {', '.join(names) or '?'}"]
    if protocol is not None:
        notes.append(
            f"late stage = last {protocol.late_window_s:g} s of each segment; terminal error = mean over "
            f"last {protocol.terminal_window_s:g} s; hold = RMS speed over last {protocol.hold_window_s:g} s; "
            f"reach at e_p <= {protocol.reach_tolerance_m:g} m"
        )
    return notes


def phase1_table(results: Iterable[TrialResult], protocol: Protocol | None = None) -> Table:
    """Table III form plus time-to-reach and yaw: late-stage e_p mean/std with and without wind.

    "Wind" pools every trial whose scenario has wind (``TrialResult.wind``). Means
    and stds pool every late-window sample of every segment of every trial.
    """
    results = list(results)
    columns = [
        "Controller", "Wind mean [m]", "Wind std [m]", "No-wind mean [m]", "No-wind std [m]",
        "Reach time [s]", "Yaw [rad]", "Reached wind", "Reached no-wind",
    ]
    rows: list[list[Cell]] = []
    for name, group in group_results(results, lambda r: r.controller).items():
        wind = all_segments(r for r in group if r.wind)
        calm = all_segments(r for r in group if not r.wind)
        wm, ws = late_stage_stats(wind)
        cm, cs = late_stage_stats(calm)
        rows.append([
            name, wm, ws, cm, cs,
            nanmean(s.time_to_reach_s for s in wind if s.reached), late_yaw_stats(wind)[0],
            _fraction(*reach_counts(wind)), _fraction(*reach_counts(calm)),
        ])
    wind_scenarios = sorted({r.scenario for r in results if r.wind})
    trials = Counter((r.controller, r.wind) for r in results)
    notes = _protocol_notes(results, protocol)
    notes.append(f"wind scenarios pooled: {', '.join(wind_scenarios) or 'none run'}")
    notes.append(
        "trials per controller (wind / no wind): "
        + ", ".join(f"{c} {trials[(c, True)]}/{trials[(c, False)]}" for c in dict.fromkeys(r.controller for r in results))
    )
    notes.append(
        f"reach time: first e_p <= {_tolerance_text(results)}, mean over reached wind segments; "
        "yaw: late-stage mean wrapped yaw error under wind"
    )
    digits = {c: 4 for c in columns[1:5]} | {"Reach time [s]": 2, "Yaw [rad]": 4}
    return Table("Phase I: late-stage position error", columns, rows, notes, digits)


def stage_a_table(results: Iterable[TrialResult], protocol: Protocol | None = None) -> Table:
    """Table V (Stage A) form: per controller, over every segment of every trial."""
    results = list(results)
    columns = [
        "Controller", "Trials", f"Reached at {_tolerance_text(results)}", "Reach time [s]",
        "Pos err [m]", "Yaw err [rad]", "Overshoot mean [m]", "Overshoot peak [m]", "Hold RMS speed [m/s]",
    ]
    rows: list[list[Cell]] = []
    for name, group in group_results(results, lambda r: r.controller).items():
        segs = all_segments(group)
        rows.append([
            name, len(group), _fraction(*reach_counts(segs)),
            nanmean(s.time_to_reach_s for s in segs if s.reached),
            nanmean(s.terminal_position_error_m for s in segs),
            nanmean(s.terminal_yaw_error_rad for s in segs),
            nanmean(s.overshoot_m for s in segs), nanmax(s.overshoot_m for s in segs),
            hold_rms(segs),
        ])
    notes = _protocol_notes(results, protocol)
    notes.append("pos/yaw err: terminal (mean over the last window of each segment), mean over segments")
    notes.append("overshoot: progress past the target along the approach direction after first reach")
    return Table("Stage A: method comparison", columns, rows, notes, {"Reach time [s]": 2})


def stage_b_table(results: Iterable[TrialResult], protocol: Protocol | None = None) -> Table:
    """Table V (Stage B) form: mission completion, time and per-waypoint terminal errors."""
    results = list(results)
    columns = [
        "Controller", "Missions", f"Segments reached at {_tolerance_text(results)}", "Mission time [s]",
        "Pos err / waypoint [m]", "Yaw err / waypoint [rad]", "Overshoot mean [m]", "Hold RMS speed [m/s]",
    ]
    rows: list[list[Cell]] = []
    for name, group in group_results(results, lambda r: r.controller).items():
        segs = all_segments(group)
        rows.append([
            name, len(group), _fraction(*reach_counts(segs)),
            nanmean(r.mission_time_s for r in group),
            nanmean(s.terminal_position_error_m for s in segs),
            nanmean(s.terminal_yaw_error_rad for s in segs),
            nanmean(s.overshoot_m for s in segs),
            hold_rms(segs),
        ])
    notes = _protocol_notes(results, protocol)
    notes.append("mission time: first segment start to last segment end, mean over missions")
    return Table("Stage B: mission validation", columns, rows, notes, {"Mission time [s]": 1})


def phase2_table(results: Iterable[TrialResult], protocol: Protocol | None = None) -> Table:
    """Table IV form: per controller x scenario, Strict and Grace success rate and final error.

    A trial succeeds when every one of its segments does; final position error is
    e_p at the end of the trial's last segment (the same number under both
    criteria), averaged over trials. Failure labels count Strict failures.
    """
    results = list(results)
    columns = [
        "Controller", "Scenario", "Trials", "Strict success", "Grace success", "Final pos err [m]",
        "Strict failures",
    ]
    rows: list[list[Cell]] = []
    for (ctrl, scen), group in group_results(results, lambda r: (r.controller, r.scenario)).items():
        labels = Counter(r.failure for r in group if not r.strict_success)
        failures = "; ".join(f"{lab}: {labels[lab]}" for lab in FAILURE_LABELS if labels.get(lab))
        n = len(group)
        rows.append([
            ctrl, scen, n,
            sum(r.strict_success for r in group) / n, sum(r.grace_success for r in group) / n,
            nanmean(r.final_position_error_m for r in group), failures or "–",
        ])
    notes = _protocol_notes(results, protocol)
    if protocol is not None:
        s, g = protocol.strict, protocol.grace
        notes.append(
            f"Strict: e_p <= {s.eps_p_m:g} m, e_yaw <= {s.eps_yaw_rad:g} rad, speed <= {s.eps_v_mps:g} m/s "
            f"for all t in [{s.t1_s:g}, {s.t2_s:g}] s"
        )
        notes.append(f"Grace: e_p <= {g.r_p_m:g} m, e_yaw <= {g.r_yaw_rad:g} rad held for {g.dwell_s:g} s")
    return Table(
        "Phase II: Strict (primary) and Grace (supplementary)", columns, rows, notes,
        {"Strict success": 2, "Grace success": 2},
    )
