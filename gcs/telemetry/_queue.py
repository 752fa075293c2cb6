"""A bounded hand-off from the control loop to a sink's own worker thread.

``offer`` is what ``on_tick``/``on_event`` call: it never waits (unless the
owner asked for a lossless queue, which only makes sense on a virtual clock),
and a full queue drops the item and counts it.
"""

from __future__ import annotations

import queue
from typing import Any


LOSSLESS_WAIT_S = 5.0


class BoundedHandoff:
    def __init__(self, maxsize: int, *, lossless: bool = False) -> None:
        if maxsize < 1:
            raise ValueError(f"queue size must be >= 1, got {maxsize}")
        self._q: queue.Queue[Any] = queue.Queue(maxsize=maxsize)
        self._lossless = lossless
        self._dropped = 0
        self._closed = False

    @property
    def dropped(self) -> int:
        return self._dropped

    @property
    def closed(self) -> bool:
        return self._closed

    def offer(self, item: Any) -> bool:
        """Queue ``item``; False (and counted) when full or closed."""
        if self._closed:
            self._dropped += 1
            return False
        try:
            if self._lossless:  # wait for the consumer, but never forever (it may have died)
                self._q.put(item, timeout=LOSSLESS_WAIT_S)
            else:
                self._q.put_nowait(item)
            return True
        except queue.Full:
            self._dropped += 1
            return False

    def close(self) -> None:
        """No more offers; ``take`` reports stopped once the queue is drained."""
        self._closed = True

    def take(self, timeout: float) -> tuple[list[Any], bool]:
        """Wait up to ``timeout`` s for items; return (items, stopped)."""
        items: list[Any] = []
        try:
            items.append(self._q.get(timeout=timeout) if timeout > 0 else self._q.get_nowait())
        except queue.Empty:
            return items, self._closed
        while True:
            try:
                items.append(self._q.get_nowait())
            except queue.Empty:
                return items, False
