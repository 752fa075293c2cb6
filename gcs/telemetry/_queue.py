"""A bounded hand-off from the control loop to a sink's own worker thread.

``offer`` is what ``on_tick``/``on_event`` call: a length check and a
``deque.append`` (atomic under the GIL), no lock and no wake-up of the
consumer, so the loop never waits on the worker. The worker polls with
``take``. A full queue drops the new item and counts it, unless the owner
asked for a lossless queue (only sensible on a virtual clock), where ``offer``
waits for room, but never longer than LOSSLESS_WAIT_S.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from typing import Any

LOSSLESS_WAIT_S = 5.0
_LOSSLESS_POLL_S = 0.0005


class BoundedHandoff:
    def __init__(self, maxsize: int, *, lossless: bool = False) -> None:
        if maxsize < 1:
            raise ValueError(f"queue size must be >= 1, got {maxsize}")
        self._items: deque[Any] = deque()
        self._maxsize = maxsize
        self._lossless = lossless
        self._dropped = 0
        self._closed = False
        self._closed_event = threading.Event()

    @property
    def dropped(self) -> int:
        return self._dropped

    @property
    def closed(self) -> bool:
        return self._closed

    def __len__(self) -> int:
        return len(self._items)

    def offer(self, item: Any) -> bool:
        """Queue ``item``; False (and counted) when full or closed."""
        if self._closed:
            self._dropped += 1
            return False
        if len(self._items) >= self._maxsize:
            if not self._lossless or not self._wait_for_room():
                self._dropped += 1
                return False
        self._items.append(item)
        return True

    def _wait_for_room(self) -> bool:
        deadline = time.monotonic() + LOSSLESS_WAIT_S  # the consumer may have died: never wait forever
        while len(self._items) >= self._maxsize:
            if time.monotonic() > deadline:
                return False
            time.sleep(_LOSSLESS_POLL_S)
        return True

    def close(self) -> None:
        """No more offers; ``take`` reports stopped once the queue is drained."""
        self._closed = True
        self._closed_event.set()

    def pause(self, seconds: float) -> None:
        """The consumer's idle wait between batches; returns early when the queue is closed."""
        self._closed_event.wait(seconds)

    def take(self, timeout: float, poll_s: float = 0.01) -> tuple[list[Any], bool]:
        """Everything queued, waiting (polling every ``poll_s``) up to ``timeout`` s for
        the first item; returns (items, stopped)."""
        deadline = time.monotonic() + timeout
        while not self._items and not self._closed and time.monotonic() < deadline:
            time.sleep(min(poll_s, max(0.0, deadline - time.monotonic())))
        items: list[Any] = []
        popleft = self._items.popleft
        try:
            while True:
                items.append(popleft())
        except IndexError:
            pass
        return items, self._closed and not self._items
