"""Bounded pose buffer: newest sample, or a sample a fixed offset back (injected delay)."""

from __future__ import annotations

from collections import deque

from gcs.runtime.interfaces import PoseSample
from gcs.types import Vec3


class PoseBuffer:
    """Keeps the last ``capacity`` samples in arrival order.

    ``get(offset)`` returns the sample ``offset`` places behind the newest, the
    way the paper injects observation delay. ``velocity(offset)`` is the source's
    own velocity when it has one, else a finite difference over ``span``
    samples (on source time when the source stamps its samples).
    """

    def __init__(self, capacity: int = 256, span: int = 4) -> None:
        if capacity < 2 or span < 1 or span >= capacity:
            raise ValueError(f"PoseBuffer needs capacity >= 2 and 1 <= span < capacity (got {capacity}, {span})")
        self._buf: deque[PoseSample] = deque(maxlen=capacity)
        self._span = span
        self.received = 0

    def push(self, sample: PoseSample) -> None:
        if sample.occluded:
            return
        self._buf.append(sample)
        self.received += 1

    __call__ = push  # usable directly as a PoseSource subscriber

    def __len__(self) -> int:
        return len(self._buf)

    def get(self, offset: int = 0) -> PoseSample | None:
        n = len(self._buf)
        if n == 0:
            return None
        return self._buf[max(0, n - 1 - offset)]

    def velocity(self, offset: int = 0) -> Vec3:
        n = len(self._buf)
        if n == 0:
            return (0.0, 0.0, 0.0)
        i = max(0, n - 1 - offset)
        s = self._buf[i]
        if s.velocity is not None:
            return s.velocity
        j = max(0, i - self._span)
        if j == i:
            return (0.0, 0.0, 0.0)
        a = self._buf[j]
        ta = a.t_source if (a.t_source is not None and s.t_source is not None) else a.t_arrival
        ts = s.t_source if (a.t_source is not None and s.t_source is not None) else s.t_arrival
        dt = ts - ta
        if dt <= 1e-6:
            return (0.0, 0.0, 0.0)
        return tuple((s.position[k] - a.position[k]) / dt for k in range(3))  # type: ignore[return-value]
