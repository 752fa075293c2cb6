"""Pose sources for Vicon: the Tracker UDP object stream and the DataStream SDK.

Both implement ``gcs.runtime.interfaces.PoseSource``: ``async with`` starts
receiving, ``latest()`` is the newest sample, ``subscribe`` gets every accepted
sample in arrival order, ``counters`` feed the health log.

Semantics shared by both:

* newest frame wins: a frame number not newer than the last accepted one is
  ignored (``old_frames``), except a jump back by more than
  ``restart_frames`` which is taken as a Tracker restart (``restarts``);
* ``frame_gaps`` counts packets that skipped frame numbers and
  ``frames_missed`` the frames skipped;
* a packet without our object marks it occluded: ``latest()`` then returns
  the last pose with ``occluded=True`` and its old ``t_arrival``, so it ages
  into stale like any missing pose; subscribers are not called;
* ``age(now)`` is the time since the last accepted sample and
  ``is_stale(now)`` compares it with ``stale_after_s``;
* malformed packets are counted (``malformed``, message in ``last_error``)
  and never stop the reader.

``t_arrival`` is read from the clock you pass (anything with ``.now()``,
e.g. the runtime's ``WallClock``); by default the event loop's clock.
"""

from __future__ import annotations

import asyncio
import math
import threading
from typing import Any, Protocol

from pydantic import BaseModel, ConfigDict, Field

from gcs.adapters.vicon_stream import protocol as V
from gcs.runtime.interfaces import PoseCallback, PoseSample
from gcs.types import Vec3
from gcs.runtime.udp import DatagramEndpoint

DEFAULT_PORT = 51001


class _Clock(Protocol):
    def now(self) -> float: ...


class ViconUdpConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    host: str = "0.0.0.0"
    port: int = Field(DEFAULT_PORT, ge=0, le=65535, description="0 = ephemeral (tests)")
    object_name: str = Field(min_length=1, max_length=V.NAME_LEN)
    stale_after_s: float = Field(0.2, gt=0, description="no sample for this long = stale (s)")
    restart_frames: int = Field(1000, ge=1, description="a jump back this large is a Tracker restart")


class _FrameTracker:
    """Newest-frame-wins bookkeeping, shared by both sources."""

    def __init__(self, object_name: str, stale_after_s: float, restart_frames: int) -> None:
        self.object_name = object_name
        self.stale_after_s = stale_after_s
        self.restart_frames = restart_frames
        self.last_frame: int | None = None
        self.latest: PoseSample | None = None
        self.occluded = False
        self.last_error: str | None = None
        self.subscribers: list[PoseCallback] = []
        self.counters: dict[str, int] = {
            k: 0 for k in ("received", "accepted", "malformed", "old_frames", "frame_gaps",
                           "frames_missed", "occluded", "restarts", "subscriber_errors")
        }

    def accept_frame(self, frame: int) -> bool:
        """True if ``frame`` is newer than everything so far (updates gap counters)."""
        last = self.last_frame
        if last is not None:
            if frame <= last:
                if last - frame > self.restart_frames:
                    self.counters["restarts"] += 1
                else:
                    self.counters["old_frames"] += 1
                    return False
            elif frame > last + 1:
                self.counters["frame_gaps"] += 1
                self.counters["frames_missed"] += frame - last - 1
        self.last_frame = frame
        return True

    def publish(self, sample: PoseSample | None, t_arrival: float) -> None:
        if sample is None:
            self.counters["occluded"] += 1
            self.occluded = True
            if self.latest is not None and not self.latest.occluded:
                prev = self.latest
                self.latest = PoseSample(prev.t_arrival, prev.position, prev.yaw, prev.velocity,
                                         prev.t_source, prev.frame, occluded=True)
            return
        self.occluded = False
        self.latest = sample
        self.counters["accepted"] += 1
        for cb in self.subscribers:
            try:
                cb(sample)
            except Exception as exc:  # one subscriber's bug must not stop the reader
                self.counters["subscriber_errors"] += 1
                self.last_error = f"subscriber {cb!r} failed: {exc!r}"

    def age(self, now: float) -> float:
        if self.latest is None:
            return math.inf
        return now - self.latest.t_arrival

    def is_stale(self, now: float) -> bool:
        return self.age(now) > self.stale_after_s


class _TrackedSource:
    """The PoseSource face shared by both Vicon sources: everything reads the frame tracker."""

    _tracker: _FrameTracker

    def now(self) -> float:  # overridden by sources that own a clock
        raise NotImplementedError

    def latest(self) -> PoseSample | None:
        return self._tracker.latest

    def subscribe(self, callback: PoseCallback) -> None:
        self._tracker.subscribers.append(callback)

    @property
    def counters(self) -> dict[str, int]:
        return dict(self._tracker.counters)

    @property
    def occluded(self) -> bool:
        return self._tracker.occluded

    @property
    def last_error(self) -> str | None:
        return self._tracker.last_error

    def age(self, now: float | None = None) -> float:
        return self._tracker.age(self.now() if now is None else now)

    def is_stale(self, now: float | None = None) -> bool:
        return self._tracker.is_stale(self.now() if now is None else now)


class ViconUdpPoseSource(_TrackedSource):
    """Vicon Tracker UDP object stream → PoseSample (world frame, m, rad)."""

    def __init__(self, config: ViconUdpConfig, *, clock: _Clock | None = None, name: str = "vicon-udp") -> None:
        self.config = config
        self.name = name
        self._clock = clock
        self._tracker = _FrameTracker(config.object_name, config.stale_after_s, config.restart_frames)
        self._transport: asyncio.DatagramTransport | None = None

    def now(self) -> float:
        return self._clock.now() if self._clock is not None else asyncio.get_running_loop().time()

    @property
    def port(self) -> int:
        if self._transport is None:
            raise RuntimeError("ViconUdpPoseSource is not started")
        return self._transport.get_extra_info("sockname")[1]

    async def __aenter__(self) -> "ViconUdpPoseSource":
        loop = asyncio.get_running_loop()
        self._transport, _ = await loop.create_datagram_endpoint(
            lambda: DatagramEndpoint(lambda data, addr: self._on_packet(data), self._on_socket_error), local_addr=(self.config.host, self.config.port)
        )
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._transport is not None:
            self._transport.close()
            self._transport = None

    def _on_socket_error(self, exc: Exception) -> None:
        self._tracker.last_error = f"socket error: {exc!r}"

    def _on_packet(self, data: bytes) -> None:
        tr = self._tracker
        tr.counters["received"] += 1
        t_arrival = self.now()
        try:
            frame = V.decode_frame(data)
        except V.ViconDecodeError as exc:
            tr.counters["malformed"] += 1
            tr.last_error = f"malformed Vicon packet ({len(data)} bytes): {exc}"
            return
        if not tr.accept_frame(frame.frame):
            return
        obj = frame.find(self.config.object_name)
        if obj is None:
            tr.publish(None, t_arrival)
            return
        tr.publish(PoseSample(t_arrival=t_arrival, position=obj.position_m, yaw=obj.heading_rad, frame=frame.frame), t_arrival)


# ------------------------------------------------------------------ SDK


class MotionCaptureConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    system: str = Field("vicon", description="motioncapture type: vicon, optitrack, qualisys, vrpn, mock ...")
    hostname: str = "localhost"
    object_name: str = Field(min_length=1)
    stale_after_s: float = Field(0.2, gt=0)
    options: dict[str, str] = Field(default_factory=dict, description="extra backend options (strings)")


def heading_from_quaternion(w: float, x: float, y: float, z: float) -> float:
    """atan2(R[1,0], R[0,0]) of the rotation matrix of a unit quaternion."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _import_motioncapture() -> Any:
    try:
        import motioncapture  # type: ignore[import-not-found]
    except ImportError as exc:
        raise ImportError(
            "the DataStream SDK pose source needs the optional 'motioncapture' package: "
            "pip install 'gcs[vicon-sdk]'"
        ) from exc
    return motioncapture


class MotionCapturePoseSource(_TrackedSource):
    """Pose from a ``motioncapture`` backend (Vicon DataStream SDK, ...).

    The package's API blocks (``waitForNextFrame``), so a daemon thread reads
    frames and hands samples to the event loop with ``call_soon_threadsafe``.
    Positions from the package are already metres; rotations are quaternions.
    Frame numbers are counted locally (the package does not expose Vicon's).
    """

    def __init__(self, config: MotionCaptureConfig, *, clock: _Clock | None = None, name: str = "vicon-sdk") -> None:
        self.config = config
        self.name = name
        self._clock = clock
        self._tracker = _FrameTracker(config.object_name, config.stale_after_s, restart_frames=1)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._mc: Any = None

    def now(self) -> float:
        return self._clock.now() if self._clock is not None else asyncio.get_running_loop().time()

    async def __aenter__(self) -> "MotionCapturePoseSource":
        mc_mod = _import_motioncapture()
        cfg = {"hostname": self.config.hostname, **self.config.options}
        try:
            self._mc = await asyncio.to_thread(mc_mod.connect, self.config.system, cfg)
        except RuntimeError as exc:
            raise ConnectionError(
                f"motioncapture system {self.config.system!r} at {self.config.hostname!r}: {exc}"
            ) from None
        self._loop = asyncio.get_running_loop()
        self._stop.clear()
        self._thread = threading.Thread(target=self._reader, name=f"{self.name}-reader", daemon=True)
        self._thread.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            await asyncio.to_thread(self._thread.join, 2.0)
            self._thread = None
        self._mc = None

    def _reader(self) -> None:
        frame = 0
        assert self._loop is not None
        while not self._stop.is_set():
            try:
                self._mc.waitForNextFrame()
                body = self._mc.rigidBodies.get(self.config.object_name)
                if body is None:
                    pose = None
                else:
                    p = body.position
                    q = body.rotation
                    pose = ((float(p[0]), float(p[1]), float(p[2])), heading_from_quaternion(q.w, q.x, q.y, q.z))
            except Exception as exc:  # a bad frame is counted, the thread keeps reading
                self._loop.call_soon_threadsafe(self._on_error, f"motioncapture read failed: {exc!r}")
                continue
            frame += 1
            try:
                self._loop.call_soon_threadsafe(self._on_frame, frame, pose)
            except RuntimeError:  # loop closed
                return

    def _on_error(self, message: str) -> None:
        self._tracker.counters["malformed"] += 1
        self._tracker.last_error = message

    def _on_frame(self, frame: int, pose: tuple[Vec3, float] | None) -> None:
        tr = self._tracker
        tr.counters["received"] += 1
        if not tr.accept_frame(frame):
            return
        t = self.now()
        if pose is None:
            tr.publish(None, t)
            return
        position, yaw = pose
        if not all(math.isfinite(v) for v in (*position, yaw)):
            self._on_error(f"non-finite pose for {self.config.object_name!r}: {position}, {yaw}")
            return
        tr.publish(PoseSample(t_arrival=t, position=position, yaw=yaw, frame=frame), t)

