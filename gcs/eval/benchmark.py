"""The Phase-I benchmark: controllers x scenarios x seeds, headless and in-process.

Each trial is fully determined by its :class:`TrialSpec` (controller, presets,
scenario, seed, targets, protocol), so a batch gives the same numbers whether
it runs in one process or in many: :func:`run_spec` is a top-level function
that builds everything it needs from the spec, which is all a spawned worker
receives. Every controller faces the same wind realisation for a given seed.
"""

from __future__ import annotations

import importlib
import multiprocessing
from collections.abc import Callable, Sequence
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from gcs.config import ConfigError, load_toml_model
from gcs.eval.metrics import TrialResult, evaluate_trace
from gcs.eval.protocol import PROTOCOLS_DIR, Protocol
from gcs.types import Target

DEFAULT_TARGETS = PROTOCOLS_DIR / "phase1_targets.toml"
DEFAULT_FACTORY = "gcs.control:make_controller"


class Waypoint(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    position: tuple[float, float, float] = Field(description="world frame x, y, z (m)")
    yaw: float = Field(default=0.0, description="heading (rad, CCW positive)")


class TargetList(BaseModel):
    """A ``[[waypoints]]`` TOML list (see ``protocols/phase1_targets.toml``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    waypoints: list[Waypoint] = Field(min_length=1)


def load_targets(path: str | Path) -> tuple[Target, ...]:
    """Read a target list file; ConfigError names the file, field and value."""
    tl = load_toml_model(path, TargetList)
    return tuple(Target(w.position, w.yaw) for w in tl.waypoints)


@dataclass(frozen=True)
class TrialSpec:
    """Everything one trial depends on (picklable: this is what a worker receives)."""

    controller: str
    scenario: str
    seed: int
    targets: tuple[Target, ...]
    protocol: Protocol
    plant: str = "tello"  # plant preset, also the vehicle whose controller presets are used
    controller_preset: str | None = None  # None: <controller>_<plant>
    trial: int = 0
    dt_s: float = 0.05  # control period (the paper's stacks ran at 20 Hz)
    factory: str = DEFAULT_FACTORY  # "module:function" building a controller (name, preset, vehicle)
    bias_map: str | None = None  # .npz for the benchmark-only "layered+map" extension


def controller_factory(factory: str) -> Callable:
    """The callable named by ``module:function``."""
    module, _, attr = factory.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"controller factory {factory!r} not found: {exc}") from None


def segment_length_s(protocol: Protocol) -> float:
    if protocol.segment_s is None:
        raise ConfigError(f"protocol {protocol.name!r} has no segment_s; the headless benchmark needs one")
    return protocol.segment_s


def run_spec(spec: TrialSpec) -> TrialResult:
    """Fly and evaluate one trial (top-level so a spawned worker can run it)."""
    from gcs.sim import load_plant_preset, run_trial

    extra = {"bias_map": spec.bias_map} if spec.bias_map is not None else {}
    controller = controller_factory(spec.factory)(spec.controller.partition(":")[0], spec.controller_preset,
                                                  spec.plant, **extra)
    trace = run_trial(
        controller, load_plant_preset(spec.plant), spec.scenario, spec.targets, spec.seed,
        dt=spec.dt_s, segment_s=segment_length_s(spec.protocol), record_extras=False,
    )
    return evaluate_trace(
        trace, spec.protocol, controller=spec.controller, scenario=spec.scenario, trial=spec.trial, seed=spec.seed
    )


def make_specs(
    controllers: Sequence[str],
    scenarios: Sequence[str],
    seeds: Sequence[int],
    targets: Sequence[Target],
    protocol: Protocol,
    *,
    plant: str = "tello",
    dt_s: float = 0.05,
    factory: str = DEFAULT_FACTORY,
    bias_map: str | Path | None = None,
) -> list[TrialSpec]:
    """The full grid, controller-major; trial numbers count seeds within a (controller, scenario).

    A controller may name its preset as ``name:preset`` (e.g. ``compact:compact_tight_tello``);
    the whole string labels its results. ``bias_map`` goes only to the benchmark-only map
    controllers (names ending in ``+map``).
    """
    return [
        TrialSpec(c, s, seed, tuple(targets), protocol, plant=plant, trial=i, dt_s=dt_s, factory=factory,
                  controller_preset=c.partition(":")[2] or None,
                  bias_map=str(bias_map) if bias_map is not None and c.partition(":")[0].endswith("+map") else None)
        for c in controllers
        for s in scenarios
        for i, seed in enumerate(seeds)
    ]


def run_benchmark(
    specs: Sequence[TrialSpec],
    workers: int = 1,
    on_result: Callable[[TrialSpec, TrialResult], None] | None = None,
) -> list[TrialResult]:
    """Run every spec; results come back in spec order whatever the worker count.

    ``workers = N > 1`` uses this process plus N - 1 spawned processes (spawn,
    not fork: safe with threads such as a progress bar). This process runs
    trials itself while the others start up, so a small batch does not wait
    for their imports. ``on_result`` is called in this process as each trial finishes.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    results: list[TrialResult | None] = [None] * len(specs)

    def finish(i: int, result: TrialResult) -> None:
        results[i] = result
        if on_result:
            on_result(specs[i], result)

    pending = deque(range(len(specs)))
    children = min(workers, len(specs)) - 1
    if children < 1:
        while pending:
            i = pending.popleft()
            finish(i, run_spec(specs[i]))
        return results  # type: ignore[return-value]
    with ProcessPoolExecutor(max_workers=children, mp_context=multiprocessing.get_context("spawn")) as pool:
        in_flight: dict[Future, int] = {}
        try:
            while pending or in_flight:
                # keep every child busy with one trial queued behind the running one
                while pending and len(in_flight) < 2 * children:
                    i = pending.pop()  # children take from the back, this process from the front
                    in_flight[pool.submit(run_spec, specs[i])] = i
                if pending:
                    i = pending.popleft()
                    finish(i, run_spec(specs[i]))
                    done = [f for f in in_flight if f.done()]
                else:
                    done = list(wait(in_flight, return_when=FIRST_COMPLETED).done)
                for fut in done:
                    finish(in_flight.pop(fut), fut.result())
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)  # one failed (or Ctrl-C): drop the rest
            raise
    return results  # type: ignore[return-value]
