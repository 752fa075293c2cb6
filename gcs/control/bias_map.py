"""Target-conditioned bias map: a BENCHMARK-ONLY extension (``layered+map``).

The paper (Section III-E) keeps this out of the main method: it is a prior
learned on a fixed benchmark target distribution and says nothing about the
architecture. Off by default; only ``make_controller("layered+map",
bias_map=path)`` uses it. At each waypoint switch the layered controller seeds
its persistent-bias state d_hat with the map's value for the new target.

File format (.npz): ``targets`` (N, 3) float, world m; ``bias`` (N, 3) float,
m/s, the d_hat convention of :mod:`gcs.control.bias_state`. Lookup is
nearest-neighbour, or inverse-distance weighted over the k nearest entries;
targets farther than ``max_distance_m`` from every entry get zero bias.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np

from gcs.config import ConfigError
from gcs.types import Observation, Target, Vec3


class TargetBiasMap:
    def __init__(self, targets: Sequence[Vec3], biases: Sequence[Vec3], *, k: int = 1,
                 max_distance_m: float = math.inf) -> None:
        if len(targets) != len(biases):
            raise ValueError(f"bias map: {len(targets)} targets but {len(biases)} bias vectors")
        if k < 1:
            raise ValueError(f"bias map: k = {k}: must be >= 1")
        self.targets = [tuple(float(c) for c in t) for t in targets]
        self.biases = [tuple(float(c) for c in b) for b in biases]
        for what, rows in (("targets", self.targets), ("bias", self.biases)):
            for i, row in enumerate(rows):
                if len(row) != 3 or not all(math.isfinite(c) for c in row):
                    raise ValueError(f"bias map: {what}[{i}] = {row}: not a finite 3-vector")
        self.k = k
        self.max_distance_m = max_distance_m

    def __len__(self) -> int:
        return len(self.targets)

    def lookup(self, target: Vec3) -> Vec3:
        """Bias (m/s, world) for ``target``: nearest entry, or IDW over the k nearest."""
        if not self.targets:
            return (0.0, 0.0, 0.0)
        d = sorted((math.dist(target, t), i) for i, t in enumerate(self.targets))
        near = [(dist, i) for dist, i in d[: self.k] if dist <= self.max_distance_m]
        if not near:
            return (0.0, 0.0, 0.0)
        if near[0][0] < 1e-9 or self.k == 1:
            return self.biases[near[0][1]]  # type: ignore[return-value]
        w = [1.0 / dist for dist, _ in near]
        total = sum(w)
        out = [0.0, 0.0, 0.0]
        for wi, (_, i) in zip(w, near):
            b = self.biases[i]
            for j in range(3):
                out[j] += wi * b[j] / total
        return (out[0], out[1], out[2])

    # ----------------------------------------------------------------- files
    @classmethod
    def load(cls, path: str | Path, *, k: int = 1, max_distance_m: float = math.inf) -> "TargetBiasMap":
        p = Path(path)
        try:
            with np.load(p) as data:
                missing = [key for key in ("targets", "bias") if key not in data]
                if missing:
                    raise ConfigError(f"{p}: bias map lacks array(s) {', '.join(missing)}")
                targets = np.asarray(data["targets"], dtype=float)
                bias = np.asarray(data["bias"], dtype=float)
        except FileNotFoundError:
            raise ConfigError(f"{p}: file not found") from None
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{p}: not a readable .npz bias map: {exc}") from None
        for key, arr in (("targets", targets), ("bias", bias)):
            if arr.ndim != 2 or arr.shape[1] != 3:
                raise ConfigError(f"{p}: {key} has shape {arr.shape}, expected (N, 3)")
        try:
            return cls([tuple(r) for r in targets], [tuple(r) for r in bias], k=k, max_distance_m=max_distance_m)
        except ValueError as exc:
            raise ConfigError(f"{p}: {exc}") from None

    def save(self, path: str | Path) -> None:
        np.savez(Path(path), targets=np.array(self.targets, dtype=float).reshape(-1, 3),
                 bias=np.array(self.biases, dtype=float).reshape(-1, 3))


def build_bias_map(samples: Iterable[tuple[Vec3, Vec3]], *, merge_radius_m: float = 1e-3) -> TargetBiasMap:
    """Average (target, bias) samples per target (targets within merge_radius_m are one entry)."""
    keys: list[Vec3] = []
    sums: list[list[float]] = []
    for target, bias in samples:
        for i, key in enumerate(keys):
            if math.dist(key, target) <= merge_radius_m:
                s = sums[i]
                break
        else:
            keys.append(tuple(float(c) for c in target))  # type: ignore[arg-type]
            s = [0.0, 0.0, 0.0, 0.0]
            sums.append(s)
        s[0] += bias[0]
        s[1] += bias[1]
        s[2] += bias[2]
        s[3] += 1.0
    return TargetBiasMap(keys, [(s[0] / s[3], s[1] / s[3], s[2] / s[3]) for s in sums])


class BiasRecorder:
    """Wraps a controller and records its bias estimate at the end of every segment.

    The recorded (target, d_hat) pairs, taken just before each waypoint switch
    (and on :meth:`finish`), are what :func:`build_bias_map` averages. Use it
    in place of the controller in ``run_trial``.
    """

    def __init__(self, inner) -> None:  # inner: Controller
        self.inner = inner
        self.name = inner.name
        self.samples: list[tuple[Vec3, Vec3]] = []
        self._target: Vec3 | None = None

    def reset(self, obs: Observation, target: Target) -> None:
        self.finish()
        self._target = target.position
        self.inner.reset(obs, target)

    def step(self, obs: Observation, target: Target, dt: float):
        if target.position != self._target:
            self.reset(obs, target)
        return self.inner.step(obs, target, dt)

    def finish(self) -> None:
        if self._target is not None:
            self.samples.append((self._target, self.inner.state.bias))
            self._target = None

    @property
    def state(self):
        return self.inner.state


def record_bias_map(
    make: Callable[[], object], run: Callable[[object, int], object], seeds: Iterable[int]
) -> TargetBiasMap:
    """Build a map from recorded trials: ``run(recorder, seed)`` flies one trial
    (e.g. ``lambda c, s: run_trial(c, plant, "stochastic_wind", targets, s)``)
    with a fresh ``make()`` controller wrapped in a :class:`BiasRecorder`."""
    samples: list[tuple[Vec3, Vec3]] = []
    for seed in seeds:
        rec = BiasRecorder(make())
        run(rec, seed)
        rec.finish()
        samples.extend(rec.samples)
    return build_bias_map(samples)


def build_from_benchmark(
    out: str | Path, *, plant: str = "tello", scenario: str = "stochastic_wind", seeds: Iterable[int] = range(10),
    targets: str | Path | None = None, segment_s: float = 15.0, preset: str | Path | None = None,
) -> TargetBiasMap:
    """Fly the plain layered controller through the benchmark targets headless and save the map.

    Use seeds disjoint from the ones the map is evaluated on.
    """
    from gcs.control import make_controller
    from gcs.eval.benchmark import DEFAULT_TARGETS, load_targets
    from gcs.sim import load_plant_preset, run_trial

    plant_params = load_plant_preset(plant)
    target_list = load_targets(targets if targets is not None else DEFAULT_TARGETS)
    m = record_bias_map(
        lambda: make_controller("layered", preset, plant),
        lambda c, s: run_trial(c, plant_params, scenario, target_list, seed=s, segment_s=segment_s,
                               record_extras=False),
        seeds,
    )
    m.save(out)
    return m


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m gcs.control.bias_map OUT.npz [--plant tello] [--scenario ...] [--seeds 100:110]``"""
    import argparse

    ap = argparse.ArgumentParser(prog="python -m gcs.control.bias_map",
                                 description="Build the benchmark-only target bias map (layered+map) from headless trials.")
    ap.add_argument("out", type=Path, help="output .npz")
    ap.add_argument("--plant", default="tello")
    ap.add_argument("--scenario", default="stochastic_wind")
    ap.add_argument("--seeds", default="100:110", help="first:stop (disjoint from the evaluation seeds)")
    ap.add_argument("--targets", type=Path, default=None, help="target list TOML (default: Phase-I list)")
    args = ap.parse_args(argv)
    try:
        lo, _, hi = args.seeds.partition(":")
        seeds = range(int(lo), int(hi)) if hi else range(int(lo), int(lo) + 1)
    except ValueError:
        ap.error(f"--seeds {args.seeds!r}: expected first:stop, e.g. 100:110")
    try:
        m = build_from_benchmark(args.out, plant=args.plant, scenario=args.scenario, seeds=seeds, targets=args.targets)
    except (ConfigError, ValueError) as exc:
        print(f"error: {exc}")
        return 2
    print(f"{args.out}: {len(m)} targets from {len(seeds)} trials")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
