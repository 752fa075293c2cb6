"""Issue 2's Phase-I claims on the shipped settings (Tello-like plant, stochastic
wind, 10 seeds, the default multi-waypoint list, protocols/phase1.toml).

These are acceptance checks of the controllers as tuned, evaluated exactly as
`gcs bench` does; thresholds are the issue's, not tuned to pass.
"""

import pytest

from gcs.eval.benchmark import DEFAULT_TARGETS, load_targets, make_specs, run_benchmark
from gcs.eval.metrics import all_segments, late_stage_stats, reach_counts
from gcs.eval.protocol import load_protocol


@pytest.fixture(scope="module")
def results():
    specs = make_specs(["layered", "compact", "aggressive"], ["stochastic_wind", "none"], range(10),
                       load_targets(DEFAULT_TARGETS), load_protocol("phase1"), plant="tello")
    return run_benchmark(specs, workers=1)


def late_mean(results, controller, wind):
    return late_stage_stats(all_segments(r for r in results if r.controller == controller and r.wind == wind))[0]


@pytest.mark.slow
def test_layered_wind_late_mean_at_least_30_percent_below_both_baselines(results):
    layered = late_mean(results, "layered", True)
    for baseline in ("compact", "aggressive"):
        assert layered <= 0.7 * late_mean(results, baseline, True), baseline


@pytest.mark.slow
def test_layered_no_wind_late_mean_within_5_mm(results):
    assert late_mean(results, "layered", False) <= 0.005


@pytest.mark.slow
def test_every_controller_reaches_every_target_without_wind(results):
    for c in ("layered", "compact", "aggressive"):
        n, total = reach_counts(all_segments(r for r in results if r.controller == c and not r.wind))
        assert total == 10 * len(load_targets(DEFAULT_TARGETS)) and n == total, c
