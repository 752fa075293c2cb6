"""A Vicon Tracker that streams the simulated drone's TRUE pose over UDP.

Every ``1/rate_hz`` it reads ``world.truth()``, adds measurement noise, encodes
one object-stream datagram (protocol.py) with a rising frame number and sends
it after ``latency_s`` to ``(target_host, target_port)``, as Tracker does to its
configured destination. Decoy objects, occlusion windows, packet loss and
garbage are fault knobs drawn from one seeded RNG.

Sharing a world: with a Tello emulator on the same ``World`` the Tello
emulator advances it and this one only reads (``drive_world=False``, the
default); standalone, set ``drive_world=True`` and it advances the world on
the wall clock itself (the drone then just sits on the ground).
"""

from __future__ import annotations

import asyncio
import random

from pydantic import BaseModel, ConfigDict, Field, field_validator

from gcs.adapters.vicon_stream import protocol as V
from gcs.adapters.vicon_stream.client import DEFAULT_PORT
from gcs.runtime.tasks import cancel_and_wait
from gcs.sim import World


class Decoy(BaseModel):
    """Another tracked object in the room (it never moves)."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(min_length=1, max_length=V.NAME_LEN)
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0


class ViconFaults(BaseModel):
    model_config = ConfigDict(extra="forbid")

    seed: int = 0
    loss: float = Field(0.0, ge=0, le=1, description="probability a datagram is not sent (its frame number is used up)")
    garbage: float = Field(0.0, ge=0, le=1, description="probability a datagram is replaced by a malformed one")
    occlusions: list[tuple[float, float]] = Field(
        default_factory=list, description="[t_start, t_end) windows (s since start) with the drone missing"
    )


class ViconEmulatorConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    target_host: str = "127.0.0.1"
    target_port: int = Field(DEFAULT_PORT, ge=1, le=65535)
    bind_host: str = "127.0.0.1"
    rate_hz: float = Field(100.0, gt=0, le=1000)
    object_name: str = Field("tello", min_length=1, max_length=V.NAME_LEN)
    pos_noise_std_mm: float = Field(0.5, ge=0)
    yaw_noise_std_rad: float = Field(0.002, ge=0)
    latency_s: float = Field(0.01, ge=0, description="capture-to-send delay (s)")
    pad_to: int | None = Field(None, description="pad datagrams to 256/512/1024 bytes like Tracker can")
    first_frame: int = Field(1, ge=0)
    decoys: list[Decoy] = Field(default_factory=list)
    drive_world: bool = False
    faults: ViconFaults = Field(default_factory=ViconFaults)

    @field_validator("pad_to")
    @classmethod
    def _known_pad(cls, v: int | None) -> int | None:
        if v is not None and v not in V.PAD_SIZES:
            raise ValueError(f"pad_to must be one of {V.PAD_SIZES} (or None), got {v}")
        return v


class ViconEmulator:
    """``async with ViconEmulator(world, config):`` streams until exit."""

    def __init__(self, world: World, config: ViconEmulatorConfig | None = None) -> None:
        self.world = world
        self.config = config or ViconEmulatorConfig()
        self.frame = self.config.first_frame
        self.counters: dict[str, int] = {k: 0 for k in ("sent", "lost", "garbage", "occluded")}
        self._rng = random.Random(f"vicon-emulator:{self.config.faults.seed}")
        self._transport: asyncio.DatagramTransport | None = None
        self._task: asyncio.Task[None] | None = None
        self._t0 = 0.0

    @property
    def target(self) -> tuple[str, int]:
        return (self.config.target_host, self.config.target_port)

    def retarget(self, port: int, host: str | None = None) -> None:
        """Send to another destination from now on (e.g. a pose source bound to port 0)."""
        self.config = self.config.model_copy(update={"target_port": port, "target_host": host or self.config.target_host})

    def now(self) -> float:
        return asyncio.get_running_loop().time() - self._t0

    async def __aenter__(self) -> "ViconEmulator":
        loop = asyncio.get_running_loop()
        self._t0 = loop.time()
        self._world_t0 = loop.time() - self.world.t
        self._transport, _ = await loop.create_datagram_endpoint(
            asyncio.DatagramProtocol, local_addr=(self.config.bind_host, 0)
        )
        self._task = loop.create_task(self._stream())
        return self

    async def __aexit__(self, *exc: object) -> None:
        await cancel_and_wait([self._task])
        self._task = None
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    def packet(self, t: float) -> bytes:
        """The datagram for the current frame at emulator time ``t`` (before faults other than occlusion)."""
        cfg = self.config
        objects: list[V.ViconObject] = []
        occluded = any(a <= t < b for a, b in cfg.faults.occlusions)
        if occluded:
            self.counters["occluded"] += 1
        else:
            s = self.world.truth()
            g = self._rng.gauss
            n = cfg.pos_noise_std_mm
            tx, ty, tz = (s.position[i] * 1000.0 + (g(0.0, n) if n else 0.0) for i in range(3))
            yaw = s.yaw + (g(0.0, cfg.yaw_noise_std_rad) if cfg.yaw_noise_std_rad else 0.0)
            objects.append(V.ViconObject(cfg.object_name, (tx, ty, tz), (0.0, 0.0, yaw), item_id=0))
        for i, d in enumerate(cfg.decoys, start=1):
            p = d.position_m
            objects.append(V.ViconObject(d.name, (p[0] * 1000.0, p[1] * 1000.0, p[2] * 1000.0), (0.0, 0.0, d.yaw_rad), item_id=i))
        return V.encode_frame(self.frame, objects, cfg.pad_to)

    def _garbage(self, good: bytes) -> bytes:
        choice = self._rng.randrange(3)
        if choice == 0:
            return good[: self._rng.randrange(1, max(2, len(good) - 1))]  # truncated
        if choice == 1:
            bad = bytearray(good)
            if len(bad) >= 8:
                bad[6:8] = (999).to_bytes(2, "little")  # wrong size field
            return bytes(bad)
        return bytes(self._rng.randrange(256) for _ in range(self._rng.randrange(1, 40)))

    async def _stream(self) -> None:
        loop = asyncio.get_running_loop()
        period = 1.0 / self.config.rate_hz
        next_t = loop.time()
        while True:
            next_t += period
            delay = next_t - loop.time()
            if delay < -period:
                next_t = loop.time()
                delay = 0.0
            await asyncio.sleep(max(0.0, delay))
            if self.config.drive_world:
                self.world.advance_to(loop.time() - self._world_t0)
            data = self.packet(self.now())
            self.frame = (self.frame + 1) & 0xFFFFFFFF
            faults = self.config.faults
            if faults.loss and self._rng.random() < faults.loss:
                self.counters["lost"] += 1
                continue
            if faults.garbage and self._rng.random() < faults.garbage:
                self.counters["garbage"] += 1
                data = self._garbage(data)
            if self.config.latency_s > 0:
                loop.call_later(self.config.latency_s, self._send, data)
            else:
                self._send(data)

    def _send(self, data: bytes) -> None:
        if self._transport is not None:
            self._transport.sendto(data, self.target)
            self.counters["sent"] += 1

