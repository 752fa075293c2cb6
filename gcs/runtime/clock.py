"""Clock abstraction: the same loop and sequencer run on wall or virtual time."""

from __future__ import annotations

import asyncio
from typing import Callable, Protocol


class Clock(Protocol):
    def now(self) -> float:
        """Seconds, monotonic."""

    async def sleep_until(self, t: float) -> None: ...

    async def sleep(self, dt: float) -> None: ...


class WallClock:
    """asyncio's monotonic loop clock.

    ``sleep_until`` sleeps to ``spin_s`` before the deadline, then yields to the
    event loop (``sleep(0)``, so sockets keep being served) until it is reached:
    epoll's millisecond timeouts alone wake a tick up to ~1 ms late. The spin
    costs spin_s of CPU per tick (2 % of a core at 20 Hz with the default).
    """

    def __init__(self, spin_s: float = 0.001) -> None:
        self.spin_s = spin_s

    def now(self) -> float:
        return asyncio.get_running_loop().time()

    async def sleep_until(self, t: float) -> None:
        loop = asyncio.get_running_loop()
        delay = t - loop.time()
        if delay > self.spin_s:
            await asyncio.sleep(delay - self.spin_s)
        while loop.time() < t:
            await asyncio.sleep(0)

    async def sleep(self, dt: float) -> None:
        await asyncio.sleep(max(0.0, dt))


class VirtualClock:
    """Time advances only when someone sleeps; listeners advance the world.

    Used with in-process simulated vehicles (``--vehicle sim``): each
    ``sleep_until`` first lets every listener (e.g. the plant) integrate up to
    the new time, then yields once to the event loop.
    """

    def __init__(self, t0: float = 0.0) -> None:
        self._t = t0
        self._listeners: list[Callable[[float], None]] = []

    def now(self) -> float:
        return self._t

    def on_advance(self, listener: Callable[[float], None]) -> None:
        self._listeners.append(listener)

    async def sleep_until(self, t: float) -> None:
        if t > self._t:
            for listener in self._listeners:
                listener(t)
            self._t = t
        await asyncio.sleep(0)

    async def sleep(self, dt: float) -> None:
        await self.sleep_until(self._t + max(0.0, dt))
