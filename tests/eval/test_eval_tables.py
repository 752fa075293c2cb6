"""Table builders on results whose numbers are known."""

import csv
import json

import numpy as np
import pytest
from rich.console import Console

from evalcase import make_protocol
from gcs.eval.metrics import TrialResult, segment_metrics
from gcs.eval.tables import Table, phase1_table, phase2_table, stage_a_table, stage_b_table
from gcs.types import Target

DT = 0.05


def held_trial(controller, scenario, offsets, protocol, trial=0, late_offset=None):
    """One trial: per segment, hold a constant sideways offset (m) for 8 s."""
    segs = []
    for i, off in enumerate(offsets):
        t = DT * np.arange(1, 161)
        target = Target((float(i), 0.0, 1.0))
        pos = np.tile([float(i), off, 1.0], (t.size, 1))
        segs.append(segment_metrics(t, pos, np.zeros(t.size), np.zeros((t.size, 3)), target, protocol,
                                    t_start=0.0, t_end=8.0, index=i))
    return TrialResult(controller, scenario, trial, trial, scenario != "none", protocol.name,
                       8.0 * len(offsets), tuple(segs), protocol.reach_tolerance_m)


@pytest.fixture
def results(protocol):
    return [
        held_trial("layered", "stochastic_wind", [0.02, 0.02], protocol),
        held_trial("layered", "stochastic_wind", [0.04, 0.04], protocol, trial=1),
        held_trial("layered", "none", [0.001, 0.003], protocol),
        held_trial("compact", "stochastic_wind", [0.2, 0.6], protocol),  # second segment never reached
        held_trial("compact", "none", [0.01, 0.01], protocol),
    ]


def test_phase1_table_values(results, protocol):
    tab = phase1_table(results, protocol)
    assert [r[0] for r in tab.rows] == ["layered", "compact"]
    lay = dict(zip(tab.columns, tab.rows[0]))
    assert lay["Wind mean [m]"] == pytest.approx(0.03)
    assert lay["Wind std [m]"] == pytest.approx(0.01)
    assert lay["No-wind mean [m]"] == pytest.approx(0.002)
    assert lay["No-wind std [m]"] == pytest.approx(0.001)
    assert lay["Reached wind"] == "4/4"
    com = dict(zip(tab.columns, tab.rows[1]))
    assert com["Reached wind"] == "1/2" and com["Reached no-wind"] == "2/2"
    assert any("stochastic_wind" in n for n in tab.notes)


def test_stage_tables(results, protocol):
    a = stage_a_table(results, protocol)
    assert "Reached at 0.5 m" in a.columns
    lay = dict(zip(a.columns, a.rows[0]))
    assert lay["Trials"] == 3
    assert lay["Pos err [m]"] == pytest.approx((0.02 * 2 + 0.04 * 2 + 0.001 + 0.003) / 6)
    b = stage_b_table(results, protocol)
    lay = dict(zip(b.columns, b.rows[0]))
    assert lay["Missions"] == 3 and lay["Mission time [s]"] == pytest.approx(16.0)
    assert lay["Segments reached at 0.5 m"] == "6/6"


def test_phase2_table_rates_and_labels(results):
    proto = make_protocol()
    tab = phase2_table(results, proto)
    rows = {(r[0], r[1]): dict(zip(tab.columns, r)) for r in tab.rows}
    lay_wind = rows[("layered", "stochastic_wind")]
    assert lay_wind["Trials"] == 2
    # offsets 0.02 and 0.04 are inside eps_p = 0.1: both pass Strict and Grace
    assert lay_wind["Strict success"] == 1.0 and lay_wind["Grace success"] == 1.0
    com_wind = rows[("compact", "stochastic_wind")]
    # 0.6 m is outside the 0.3 m tube: never reached, both criteria fail
    assert com_wind["Strict success"] == 0.0 and com_wind["Grace success"] == 0.0
    assert com_wind["Strict failures"] == "never reached: 1"
    assert com_wind["Final pos err [m]"] == pytest.approx(0.6)


def test_renderings(tmp_path, results, protocol):
    tab = phase1_table(results, protocol)
    md = tab.to_markdown()
    assert md.count("\n|") == len(tab.rows) + 2  # header, rule, rows
    assert "0.0300" in md  # 4 decimals for the Table III columns
    data = json.loads(tab.to_json())
    assert data["columns"] == tab.columns and len(data["rows"]) == 2
    path = tab.to_csv(tmp_path / "t.csv")
    with path.open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == tab.columns and float(rows[1][1]) == pytest.approx(0.03)
    console = Console(record=True, width=200)
    console.print(tab.to_rich())
    assert "layered" in console.export_text()


def test_missing_values_render_as_dash_and_null(tmp_path):
    tab = Table("t", ["a", "b"], [["x", float("nan")]])
    assert "| x | – |" in tab.to_markdown()
    assert json.loads(tab.to_json())["rows"] == [["x", None]]
    with pytest.raises(ValueError, match="row 0 has 1 cells"):
        Table("t", ["a", "b"], [["x"]])
