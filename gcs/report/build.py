"""`gcs report`: the paper's tables and figures from run logs alone.

Runs are grouped by (mission_kind, protocol). Each group gets its table
(Stage A / Stage B: Table V form; Phase II: Table IV form with failure labels;
Phase I and custom missions: Table III form), a per-waypoint table, and four
figures. Metrics and tables come from ``gcs.eval``; this module only picks the
protocol, feeds it the traces read back by ``gcs.telemetry.runlog`` and writes
``report.md`` with the PNGs beside it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from gcs.eval.metrics import TrialResult, evaluate_trace
from gcs.eval.protocol import Protocol, load_protocol
from gcs.eval.tables import Table, phase1_table, phase2_table, stage_a_table, stage_b_table
from gcs.report import figures as fig
from gcs.telemetry.runlog import RunData, RunLogError, git_revision, read_run

# mission_kind -> (default protocol, table builders, heading)
KINDS: dict[str, tuple[str, tuple[Callable[..., Table], ...], str]] = {
    "stage_a": ("stage_a", (stage_a_table,), "Stage A: method comparison (Table V, part A)"),
    "stage_b": ("stage_b", (stage_b_table,), "Stage B: mission validation (Table V, part B)"),
    "phase1": ("phase1", (phase1_table,), "Phase I: late-stage benchmark (Table III)"),
    "phase2": ("phase2", (phase2_table,), "Phase II: Strict / Grace (Table IV)"),
    "custom": ("phase1", (phase1_table,), "Custom mission (Table III form)"),
}
PROTOCOL_COPY = "protocol.toml"


@dataclass
class Group:
    kind: str
    protocol: Protocol
    flown: list[fig.Flown] = field(default_factory=list)
    runs: list[RunData] = field(default_factory=list)

    @property
    def results(self) -> list[TrialResult]:
        return [f.result for f in self.flown]

    @property
    def slug(self) -> str:
        name = self.kind if self.protocol.name == self.kind else f"{self.kind}_{self.protocol.name}"
        return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


@dataclass
class Report:
    out_dir: Path
    markdown: Path
    tables: list[Table]
    figures: list[Path]
    warnings: list[str]
    groups: list[Group]


def _protocol_for(run: RunData, override: str | Path | None) -> Protocol:
    if override is not None:
        return load_protocol(override)
    copy = run.run_dir / PROTOCOL_COPY
    if copy.is_file():
        return load_protocol(copy)
    named = run.meta.get("protocol") or run.run_start.get("protocol")
    if named:
        return load_protocol(str(named))
    kind = run.mission_kind if run.mission_kind in KINDS else "custom"
    return load_protocol(KINDS[kind][0])


def collect(run_dirs: Sequence[Path], protocol: str | Path | None = None) -> tuple[list[Group], list[str]]:
    """Read every run, evaluate every trace, group by (kind, protocol)."""
    groups: dict[tuple[str, str], Group] = {}
    warnings: list[str] = []
    seen: set[Path] = set()
    for d in run_dirs:
        d = Path(d)
        if d.resolve() in seen:
            warnings.append(f"{d}: given twice; read once")
            continue
        seen.add(d.resolve())
        run = read_run(d)
        kind = run.mission_kind if run.mission_kind in KINDS else "custom"
        if kind != run.mission_kind:
            warnings.append(f"{d}: unknown mission_kind {run.mission_kind!r}; reported as custom")
        proto = _protocol_for(run, protocol)
        group = groups.setdefault((kind, proto.name), Group(kind, proto))
        group.runs.append(run)
        traces = run.traces()
        incomplete = [s for s in run.segments() if not s.complete]
        if incomplete:
            warnings.append(
                f"{d}: {len(incomplete)} segment(s) without segment_end (run {run.status}); "
                "left out of tables and metrics"
            )
        info = run.trial_info()
        for tr in traces.values():
            if not tr.segments:
                continue
            label = str(info.get((tr.controller, tr.trial), {}).get("label", ""))
            group.flown.append(fig.Flown(str(run.meta.get("run_id", d.name)), tr, evaluate_trace(tr, proto), label))
        warnings.extend(run.warnings)
    return list(groups.values()), warnings


def _table_inputs(g: Group, builders) -> list[tuple[Callable[..., Table], str, list[TrialResult]]]:
    """Stage A reports its single-waypoint trials (block label "SW") as the method comparison, as in
    the paper, and the multi-waypoint checks ("MW") in a second table; unlabelled trials count as SW."""
    if g.kind != "stage_a":
        return [(b, "", g.results) for b in builders]
    sw = [f.result for f in g.flown if f.block_label != "MW"]
    mw = [f.result for f in g.flown if f.block_label == "MW"]
    out = [(b, "", sw) for b in builders if sw]
    out += [(b, " — multi-waypoint consistency checks", mw) for b in builders if mw]
    return out


# Strict/Grace judge a protocol-fixed window of a fixed-length segment (Phase II); Stage A/B
# segments end once the vehicle has held, so those columns would only ever say "window not covered".
_HOLD_ADVANCED = ("stage_a", "stage_b")


def segment_table(group: Group) -> Table:
    """One row per completed segment: what the eval layer said about it."""
    judged = group.kind not in _HOLD_ADVANCED
    columns = [
        "Run", "Controller", "Trial", "Block", "Waypoint", "Reached", "Reach time [s]", "Terminal pos err [m]",
        "Terminal yaw err [rad]", "Overshoot [m]", "Hold RMS [m/s]",
    ] + (["Strict", "Grace", "Failure"] if judged else [])
    rows = []
    for f in group.flown:
        for s in f.result.segments:
            row = [
                f.run_id, f.result.controller, f.result.trial, f.block_label or "–", s.label or str(s.index),
                "yes" if s.reached else "no", s.time_to_reach_s, s.terminal_position_error_m,
                s.terminal_yaw_error_rad, s.overshoot_m, s.hold_rms_speed_mps,
            ]
            if judged:
                row += ["pass" if s.strict else "fail", "pass" if s.grace else "fail", s.failure or "–"]
            rows.append(row)
    notes = [f"only segments with a logged segment_end; protocol {group.protocol.name}"]
    if not judged:
        notes.append("Strict/Grace omitted: they judge a fixed window of fixed-length segments (Phase II); "
                     "these segments end once the hold is met")
    return Table(f"Per waypoint ({group.kind}, protocol {group.protocol.name})", columns, rows, notes,
                 {"Reach time [s]": 2})


def _runs_table(groups: Sequence[Group]) -> Table:
    columns = ["Run", "Directory", "Mission", "Kind", "Vehicle", "Scenario", "Status", "Ticks", "Read from",
               "Git revision"]
    rows = []
    for g in groups:
        for r in g.runs:
            rs = r.run_start
            rows.append([
                str(r.meta.get("run_id", "")), str(r.run_dir), str(rs.get("mission", r.meta.get("mission", ""))),
                g.kind, str(rs.get("vehicle", r.meta.get("vehicle", ""))), r.scenario, r.status, r.n_ticks,
                r.source, str(r.meta.get("git_revision", "unknown"))[:12],
            ])
    return Table("Runs", columns, rows)


def build_report(
    run_dirs: Sequence[Path],
    out_dir: Path,
    *,
    protocol: str | Path | None = None,
    figures: bool = True,
) -> Report:
    """Write ``out_dir/report.md`` (+ PNGs and tables as CSV/JSON); raises RunLogError / ConfigError."""
    if not run_dirs:
        raise RunLogError("no run directory given")
    groups, warnings = collect(run_dirs, protocol)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tables: list[Table] = []
    pngs: list[Path] = []
    md: list[str] = [
        "# Flight report",
        "",
        f"Generated {datetime.now(timezone.utc).isoformat(timespec='seconds')} by gcs "
        f"{git_revision()['git_revision'][:12]} from {len(run_dirs)} run log(s). Every number below is "
        "computed from the logs by `gcs.eval`; the protocol file named under each table fixes every "
        "threshold and window.",
        "",
        _runs_table(groups).to_markdown(),
    ]
    for g in groups:
        _, builders, heading = KINDS[g.kind]
        md += [f"## {heading}", ""]
        if not g.flown:
            md += ["No completed segment in these runs: nothing to evaluate.", ""]
            continue
        for build, title_suffix, results in _table_inputs(g, builders):
            table = build(results, g.protocol)
            if title_suffix:
                table.title += title_suffix
            tables.append(table)
            md += [table.to_markdown(), ""]
            stem = f"{g.slug}_table" if build.__name__ == f"{g.kind}_table" else f"{g.slug}_{build.__name__}"
            if title_suffix:
                stem += "_mw"
            table.to_csv(out_dir / f"{stem}.csv")
            (out_dir / f"{stem}.json").write_text(table.to_json())
        seg = segment_table(g)
        tables.append(seg)
        md += ["<details><summary>Per-waypoint results</summary>", "", seg.to_markdown(), "</details>", ""]
        seg.to_csv(out_dir / f"{g.slug}_segments.csv")
        if figures:
            tol = g.protocol.reach_tolerance_m
            made = [
                ("Top view", fig.top_view(g.flown, out_dir / f"{g.slug}_top_view.png",
                                          title=f"{g.kind}: trajectories (top view)", tolerance_m=tol)),
                ("Error vs time per waypoint", fig.error_vs_time(
                    g.flown, out_dir / f"{g.slug}_error_vs_time.png",
                    title=f"{g.kind}: position error per waypoint (background: supervisor mode)", tolerance_m=tol)),
                ("Speed decay after arrival", fig.speed_decay(
                    g.flown, out_dir / f"{g.slug}_speed_decay.png", title=f"{g.kind}: speed after first reach")),
                ("Late-stage cloud", fig.late_stage_cloud(
                    g.flown, out_dir / f"{g.slug}_late_cloud.png", title=f"{g.kind}: late-stage cloud",
                    protocol=g.protocol)),
            ]
            for caption, path in made:
                pngs.append(path)
                md += [f"### {caption}", "", f"![{caption}]({path.name})", ""]
    if warnings:
        md += ["## Warnings", ""] + [f"- {w}" for w in warnings] + [""]
    report_md = out_dir / "report.md"
    report_md.write_text("\n".join(md))
    return Report(out_dir, report_md, tables, pngs, warnings, groups)
