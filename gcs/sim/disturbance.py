"""Disturbance scenarios, each fully determined by (name, seed).

A scenario yields the physical wind velocity w(t) in the world frame (m/s);
the plant turns it into the outer-loop disturbance d(t) = wind_coupling * w(t)
(eq. 1). Gusts are raised-cosine pulses, g(t) = A (1 - cos(2 pi (t - t0) / T)) / 2
on [t0, t0 + T]. Some scenarios also add observation delay (``combo_hard``).
"""

from __future__ import annotations

import math
import random
from bisect import bisect_right
from dataclasses import dataclass, field

from gcs.types import Vec3

SCENARIOS = ("none", "stochastic_wind", "steady_wind_2ms", "gust_step_y", "combo_hard")


@dataclass(frozen=True, slots=True)
class Gust:
    t0: float  # s
    duration: float  # s
    amplitude: Vec3  # m/s peak, world

    def at(self, t: float) -> Vec3:
        s = (t - self.t0) / self.duration
        if s <= 0.0 or s >= 1.0:
            return (0.0, 0.0, 0.0)
        k = 0.5 * (1.0 - math.cos(2.0 * math.pi * s))
        a = self.amplitude
        return (a[0] * k, a[1] * k, a[2] * k)


@dataclass(frozen=True, slots=True)
class Sinusoid:
    amplitude: Vec3
    period_s: float
    phase: float

    def at(self, t: float) -> Vec3:
        k = math.sin(2.0 * math.pi * t / self.period_s + self.phase)
        a = self.amplitude
        return (a[0] * k, a[1] * k, a[2] * k)


@dataclass(frozen=True, slots=True)
class Step:
    """A raised-cosine ramp from 0 to ``amplitude`` starting at t0, held afterwards."""

    t0: float
    ramp_s: float
    amplitude: Vec3

    def at(self, t: float) -> Vec3:
        if t <= self.t0:
            return (0.0, 0.0, 0.0)
        s = min(1.0, (t - self.t0) / self.ramp_s)
        k = 0.5 * (1.0 - math.cos(math.pi * s))
        a = self.amplitude
        return (a[0] * k, a[1] * k, a[2] * k)


@dataclass(slots=True)
class Scenario:
    """Wind field and extra delays of one named, seeded scenario."""

    name: str
    seed: int
    steady: Vec3 = (0.0, 0.0, 0.0)
    slow: tuple[Sinusoid, ...] = ()
    steps: tuple[Step, ...] = ()
    gusts: tuple[Gust, ...] = ()  # sorted by t0
    extra_obs_delay_s: float = 0.0
    extra_cmd_delay_s: float = 0.0
    _gust_t0: list[float] = field(default_factory=list)
    _max_gust_s: float = 0.0

    def __post_init__(self) -> None:
        self._gust_t0 = [g.t0 for g in self.gusts]
        self._max_gust_s = max((g.duration for g in self.gusts), default=0.0)

    @property
    def is_calm(self) -> bool:
        return not (any(self.steady) or self.slow or self.steps or self.gusts)

    def wind(self, t: float) -> Vec3:
        wx, wy, wz = self.steady
        for comp in self.slow:
            a = comp.at(t)
            wx += a[0]; wy += a[1]; wz += a[2]
        for comp in self.steps:
            a = comp.at(t)
            wx += a[0]; wy += a[1]; wz += a[2]
        if self.gusts:
            # only gusts that started within the longest gust duration can be active
            hi = bisect_right(self._gust_t0, t)
            lo = bisect_right(self._gust_t0, t - self._max_gust_s)
            for g in self.gusts[lo:hi]:
                a = g.at(t)
                wx += a[0]; wy += a[1]; wz += a[2]
        return (wx, wy, wz)


def _horizontal(rng: random.Random, magnitude: float) -> Vec3:
    th = rng.uniform(-math.pi, math.pi)
    return (magnitude * math.cos(th), magnitude * math.sin(th), 0.0)


def _gust_train(rng: random.Random, rate_hz: float, dur: tuple[float, float],
                peak: tuple[float, float], horizon_s: float, vertical_frac: float = 0.1) -> tuple[Gust, ...]:
    gusts = []
    t = rng.expovariate(rate_hz)
    while t < horizon_s:
        a = _horizontal(rng, rng.uniform(*peak))
        gusts.append(Gust(t, rng.uniform(*dur), (a[0], a[1], vertical_frac * rng.uniform(-1, 1) * abs(a[0] + a[1]))))
        t += rng.expovariate(rate_hz)
    return tuple(gusts)


def _slow_variation(rng: random.Random, amp: float) -> tuple[Sinusoid, ...]:
    return tuple(
        Sinusoid(_horizontal(rng, rng.uniform(0.5, 1.0) * amp), rng.uniform(8.0, 25.0), rng.uniform(0, 2 * math.pi))
        for _ in range(2)
    )


def make_disturbance(name: str, seed: int, horizon_s: float = 3600.0) -> Scenario:
    """Build the named scenario; the same (name, seed) always gives the same wind."""
    rng = random.Random(f"{name}:{seed}")
    if name == "none":
        return Scenario(name, seed)
    if name == "stochastic_wind":
        # Phase-I style wind: a steady component of 0.4-0.9 m/s with slow
        # variation, plus random raised-cosine gusts (about one per 6 s, 1-3 s long).
        return Scenario(
            name, seed,
            steady=_horizontal(rng, rng.uniform(0.4, 0.9)),
            slow=_slow_variation(rng, 0.25),
            gusts=_gust_train(rng, 1 / 6.0, (1.0, 3.0), (0.3, 0.8), horizon_s),
        )
    if name == "steady_wind_2ms":
        # 2 m/s from a random horizontal direction, with a little slow variation.
        return Scenario(name, seed, steady=_horizontal(rng, 2.0), slow=_slow_variation(rng, 0.1))
    if name == "gust_step_y":
        # A lateral (+y or -y) 2.5 m/s step gust arriving 4-7 s into the flight,
        # ramping up over 0.5 s and then persisting, on top of light turbulence.
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return Scenario(
            name, seed,
            steps=(Step(rng.uniform(4.0, 7.0), 0.5, (0.0, sign * 2.5, 0.0)),),
            gusts=_gust_train(rng, 1 / 4.0, (0.5, 1.5), (0.1, 0.3), horizon_s),
        )
    if name == "combo_hard":
        # Several at once: 1.5 m/s steady wind, slow variation, stronger gusts,
        # a lateral step, and 60 ms of extra pose delay.
        sign = 1.0 if rng.random() < 0.5 else -1.0
        return Scenario(
            name, seed,
            steady=_horizontal(rng, 1.5),
            slow=_slow_variation(rng, 0.4),
            steps=(Step(rng.uniform(5.0, 8.0), 1.0, (0.0, sign * 1.0, 0.0)),),
            gusts=_gust_train(rng, 1 / 5.0, (1.0, 2.5), (0.5, 1.5), horizon_s),
            extra_obs_delay_s=0.06,
        )
    raise ValueError(f"unknown disturbance scenario {name!r} (known: {', '.join(SCENARIOS)})")
