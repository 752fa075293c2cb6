"""Trace: the one data shape every metric, table and figure reads.

It comes either from the headless simulator (``gcs.sim.run_trial``) or from a
run log read back from disk, so evaluation never knows which.

``position`` is what evaluation judges: the true position when it is known
(simulation, emulators) and the measured one otherwise (real flights, where
the motion-capture pose is the best truth there is). ``measured`` is always
what the controller saw.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gcs.types import Target


@dataclass(frozen=True, slots=True)
class SegmentInfo:
    index: int  # segment number within the trace (0-based)
    target: Target
    t_start: float  # s, on the trace's time axis
    t_end: float  # s
    label: str = ""  # e.g. waypoint name
    complete: bool = True  # False when the run stopped before the segment ended


@dataclass(slots=True)
class Trace:
    t: np.ndarray  # (N,) s
    position: np.ndarray  # (N, 3) m, world
    yaw: np.ndarray  # (N,) rad
    velocity: np.ndarray  # (N, 3) m/s, world
    segment: np.ndarray  # (N,) int, index into ``segments``; -1 outside segments
    segments: list[SegmentInfo]
    controller: str = ""
    scenario: str = ""
    trial: int = 0
    seed: int | None = None
    measured: np.ndarray | None = None  # (N, 3) what the controller saw
    extras: dict[str, np.ndarray] = field(default_factory=dict)  # mode, fade, command, ...

    def __post_init__(self) -> None:
        n = len(self.t)
        for name in ("position", "velocity"):
            arr = getattr(self, name)
            if arr.shape != (n, 3):
                raise ValueError(f"Trace.{name} has shape {arr.shape}, expected ({n}, 3)")
        for name in ("yaw", "segment"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"Trace.{name} has length {len(getattr(self, name))}, expected {n}")

    def __len__(self) -> int:
        return len(self.t)

    def segment_slice(self, index: int) -> "SegmentView":
        mask = self.segment == index
        return SegmentView(
            info=self.segments[index],
            t=self.t[mask],
            position=self.position[mask],
            yaw=self.yaw[mask],
            velocity=self.velocity[mask],
            extras={k: v[mask] for k, v in self.extras.items()},
        )


@dataclass(frozen=True, slots=True)
class SegmentView:
    """The samples of one segment, with time still on the trace's axis."""

    info: SegmentInfo
    t: np.ndarray
    position: np.ndarray
    yaw: np.ndarray
    velocity: np.ndarray
    extras: dict[str, np.ndarray]

    @property
    def t_rel(self) -> np.ndarray:
        """Time since the segment started (s)."""
        return self.t - self.info.t_start

    def e_pos(self) -> np.ndarray:
        return np.linalg.norm(self.position - np.asarray(self.info.target.position), axis=1)

    def e_yaw(self) -> np.ndarray:
        d = self.yaw - self.info.target.yaw
        return np.abs(np.arctan2(np.sin(d), np.cos(d)))

    def speed(self) -> np.ndarray:
        return np.linalg.norm(self.velocity, axis=1)
