"""Target-conditioned bias map (benchmark-only ``layered+map``): files, lookup, use at reset."""

import numpy as np
import pytest

from gcs.config import ConfigError
from gcs.control import make_controller
from gcs.control.bias_map import BiasRecorder, TargetBiasMap, build_bias_map, record_bias_map
from gcs.sim import load_plant_preset, run_trial
from gcs.sim.disturbance import Scenario
from gcs.types import Observation, Target


def test_nearest_and_idw_lookup():
    m = TargetBiasMap([(0, 0, 1), (2, 0, 1)], [(0.1, 0.0, 0.0), (0.0, 0.3, 0.0)])
    assert m.lookup((0.4, 0.0, 1.0)) == (0.1, 0.0, 0.0)
    assert m.lookup((1.9, 0.1, 1.0)) == (0.0, 0.3, 0.0)
    idw = TargetBiasMap(m.targets, m.biases, k=2)
    mid = idw.lookup((1.0, 0.0, 1.0))
    assert mid == pytest.approx((0.05, 0.15, 0.0))
    far = TargetBiasMap(m.targets, m.biases, max_distance_m=0.5)
    assert far.lookup((1.0, 0.0, 1.0)) == (0.0, 0.0, 0.0)


def test_save_load_roundtrip_and_bad_files(tmp_path):
    m = build_bias_map([((1, 0, 1), (0.2, 0, 0)), ((1, 0, 1), (0.4, 0, 0)), ((0, 1, 1), (0, -0.1, 0))])
    assert len(m) == 2 and m.lookup((1, 0, 1)) == pytest.approx((0.3, 0.0, 0.0))
    path = tmp_path / "map.npz"
    m.save(path)
    back = TargetBiasMap.load(path)
    assert back.targets == m.targets and back.biases == m.biases

    with pytest.raises(ConfigError, match="file not found"):
        TargetBiasMap.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "nobias.npz", targets=np.zeros((2, 3)))
    with pytest.raises(ConfigError, match="lacks array.*bias"):
        TargetBiasMap.load(tmp_path / "nobias.npz")
    np.savez(tmp_path / "shape.npz", targets=np.zeros((2, 2)), bias=np.zeros((2, 3)))
    with pytest.raises(ConfigError, match=r"targets has shape \(2, 2\)"):
        TargetBiasMap.load(tmp_path / "shape.npz")
    np.savez(tmp_path / "nan.npz", targets=np.zeros((1, 3)), bias=np.array([[np.nan, 0, 0]]))
    with pytest.raises(ConfigError, match=r"bias\[0\]"):
        TargetBiasMap.load(tmp_path / "nan.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(ConfigError, match="not a readable"):
        TargetBiasMap.load(tmp_path / "junk.npz")


def test_layered_plus_map_seeds_the_bias_at_reset(tmp_path):
    path = tmp_path / "map.npz"
    TargetBiasMap([(1.0, 0.0, 1.0)], [(0.0, 0.25, 0.0)]).save(path)
    ctrl = make_controller("layered+map", bias_map=path)
    assert ctrl.name == "layered+map"
    ctrl.reset(Observation(0.0, (0, 0, 1), (0, 0, 0), 0.0), Target((1.0, 0.0, 1.0)))
    assert ctrl.state.bias == (0.0, 0.25, 0.0)
    # the plain layered controller never uses a map
    plain = make_controller("layered")
    plain.reset(Observation(0.0, (0, 0, 1), (0, 0, 0), 0.0), Target((1.0, 0.0, 1.0)))
    assert plain.state.bias == (0.0, 0.0, 0.0)


def test_map_built_from_recorded_trials_learns_a_steady_drift():
    plant = load_plant_preset("tello")
    wind = Scenario("constant", 0, steady=(0.8, 0.0, 0.0))
    targets = [Target((1.0, 0.0, 1.0)), Target((0.0, 1.0, 1.0))]
    m = record_bias_map(
        lambda: make_controller("layered"),
        lambda c, s: run_trial(c, plant, wind, targets, seed=s, segment_s=10.0, record_extras=False),
        seeds=[0, 1],
    )
    assert len(m) == 2
    for t in targets:
        assert m.lookup(t.position)[0] == pytest.approx(plant.wind_coupling * 0.8, rel=0.15)


def test_recorder_passes_commands_through_unchanged():
    a, b = make_controller("layered"), BiasRecorder(make_controller("layered"))
    o, t = Observation(0.0, (0, 0, 1), (0, 0, 0), 0.0), Target((1.0, 0.0, 1.0))
    a.reset(o, t)
    b.reset(o, t)
    assert a.step(o, t, 0.05) == b.step(o, t, 0.05)


def test_build_tool_writes_a_loadable_map_and_rejects_bad_seeds(tmp_path, capsys):
    from gcs.control.bias_map import main

    out = tmp_path / "m.npz"
    assert main([str(out), "--seeds", "0:1"]) == 0
    assert len(TargetBiasMap.load(out)) == 5  # the Phase-I list has five waypoints
    assert main([str(out), "--scenario", "typhoon", "--seeds", "0:1"]) == 2
    assert "unknown disturbance scenario 'typhoon'" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main([str(out), "--seeds", "x"])
