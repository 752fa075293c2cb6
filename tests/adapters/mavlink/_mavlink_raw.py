"""A bare pymavlink GCS for driving the emulator below MAVSDK (tests only)."""

from __future__ import annotations

import asyncio
import socket
from typing import Any, Callable

from pymavlink.dialects.v20 import common as mavlink


class RawGcs:
    """Binds 127.0.0.1:0; the emulator is told to send here. Keeps every received message."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.received: list[Any] = []
        self._waiters: list[tuple[Callable[[Any], bool], asyncio.Future[Any]]] = []
        self._task: asyncio.Task[None] | None = None
        self.vehicle: tuple[str, int] | None = None

    async def __aenter__(self) -> "RawGcs":
        self._task = asyncio.create_task(self._read())
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
        self.sock.close()

    async def _read(self) -> None:
        loop = asyncio.get_running_loop()
        parser = mavlink.MAVLink(None)
        while True:
            data, addr = await loop.sock_recvfrom(self.sock, 65535)
            self.vehicle = addr
            for msg in parser.parse_buffer(data) or []:
                self.received.append(msg)
                for pred, fut in list(self._waiters):
                    if not fut.done() and pred(msg):
                        fut.set_result(msg)

    def send(self, msg: Any, to: tuple[str, int] | None = None) -> None:
        self.send_raw(msg.pack(self.mav), to)

    def send_raw(self, data: bytes, to: tuple[str, int] | None = None) -> None:
        target = to or self.vehicle
        assert target is not None, "the vehicle has not been heard yet"
        self.sock.sendto(data, target)

    def mark(self) -> int:
        return len(self.received)

    async def wait_for(self, pred: Callable[[Any], bool], timeout: float = 10.0, since: int | None = None) -> Any:
        """The first message matching ``pred``: among those received from index ``since`` on, or the next one."""
        if since is not None:
            for msg in self.received[since:]:
                if pred(msg):
                    return msg
        fut: asyncio.Future[Any] = asyncio.get_running_loop().create_future()
        self._waiters.append((pred, fut))
        try:
            return await asyncio.wait_for(fut, timeout)
        finally:
            self._waiters.remove((pred, fut))

    async def command(self, command: int, *params: float, timeout: float = 5.0) -> int:
        """COMMAND_LONG to sysid 1 / compid 1; returns the ACK's result."""
        p = list(params) + [0.0] * (7 - len(params))
        since = self.mark()
        self.send(mavlink.MAVLink_command_long_message(1, 1, command, 0, *p))
        ack = await self.wait_for(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command, timeout, since)
        return ack.result

    def velocity_setpoint(self, forward: float, right: float, down: float, yaw_rate: float) -> None:
        """What MAVSDK's set_velocity_body puts on the wire (BODY_NED, type_mask 0x05C7)."""
        self.send(mavlink.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, mavlink.MAV_FRAME_BODY_NED, 0x05C7, 0, 0, 0, forward, right, down, 0, 0, 0, 0, yaw_rate))
