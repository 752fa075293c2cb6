"""A Tello client wired to a Tello emulator on 127.0.0.1 ephemeral ports, for socket tests."""

from __future__ import annotations

import asyncio
import socket
from contextlib import asynccontextmanager
from typing import Any, AsyncIterator, Callable

from gcs.adapters.tello_udp.client import TelloClientConfig, TelloVehicle
from gcs.adapters.tello_udp.emulator import TelloEmulator, TelloEmulatorConfig, TelloFaults, make_tello_world

# fast but honest: a short climb, generous timeouts (tests wait on conditions, never on luck)
FAST_EMULATOR = dict(command_port=0, takeoff_height_m=0.5, takeoff_spinup_s=0.2, takeoff_settle_s=0.1)
FAST_CLIENT = dict(
    host="127.0.0.1", local_host="127.0.0.1", state_host="127.0.0.1", state_port=0,
    takeoff_timeout_s=10.0, land_timeout_s=10.0, move_base_timeout_s=6.0,
    manoeuvre_start_s=1.5, lost_reply_quiet_s=2.0, late_reply_guard_s=3.0, state_fresh_s=1.0,
)


@asynccontextmanager
async def rig(emulator: dict[str, Any] | None = None, client: dict[str, Any] | None = None,
              faults: dict[str, Any] | None = None, scenario: str = "none") -> AsyncIterator[tuple[TelloEmulator, TelloVehicle]]:
    ecfg = TelloEmulatorConfig(**{**FAST_EMULATOR, **(emulator or {})}, faults=TelloFaults(**(faults or {})))
    async with TelloEmulator(make_tello_world(scenario, seed=1), ecfg) as emu:
        cl = TelloVehicle(TelloClientConfig(**{**FAST_CLIENT, "command_port": emu.command_port, **(client or {})}))
        await cl.open()
        emu.state_port = cl.state_port  # the real drone sends state to 8890; here we tell it the bound port
        async with cl:
            yield emu, cl


async def wait_for(cond: Callable[[], bool], timeout: float = 10.0, what: str = "condition") -> None:
    deadline = asyncio.get_running_loop().time() + timeout
    while not cond():
        if asyncio.get_running_loop().time() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        await asyncio.sleep(0.01)


def run(coro, timeout: float = 60.0):  # type: ignore[no-untyped-def]
    """asyncio.run with an overall cap so a bug cannot hang the suite."""
    return asyncio.run(asyncio.wait_for(coro, timeout))


def raw_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(5.0)
    return s
