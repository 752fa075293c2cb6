"""The one asyncio datagram endpoint every adapter and emulator binds."""

from __future__ import annotations

import asyncio
from collections.abc import Callable

Address = tuple[str, int]


class DatagramEndpoint(asyncio.DatagramProtocol):
    """Hands each datagram to ``on_datagram(data, addr)``; socket errors (e.g. ICMP
    port unreachable while the peer is not up yet) go to ``on_error`` and are never fatal."""

    def __init__(self, on_datagram: Callable[[bytes, Address], None],
                 on_error: Callable[[Exception], None] | None = None) -> None:
        self._on_datagram = on_datagram
        self._on_error = on_error

    def datagram_received(self, data: bytes, addr: Address) -> None:
        self._on_datagram(data, addr)

    def error_received(self, exc: Exception) -> None:
        if self._on_error is not None:
            self._on_error(exc)


def counting_errors(counters: dict[str, int], key: str = "socket_errors") -> Callable[[Exception], None]:
    """An ``on_error`` that counts socket errors in ``counters[key]``."""
    def on_error(exc: Exception) -> None:
        counters[key] = counters.get(key, 0) + 1
    return on_error
