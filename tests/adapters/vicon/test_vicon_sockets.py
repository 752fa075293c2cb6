"""Vicon pose sources over real sockets (UDP) and through the motioncapture mock backend."""

from __future__ import annotations

import asyncio
import math
import socket
import struct
import sys

import pytest

from gcs.adapters.tello_udp.emulator import TelloEmulatorConfig, start_tello_world
from gcs.adapters.vicon_stream import protocol as V
from gcs.adapters.vicon_stream.client import (
    MotionCaptureConfig, MotionCapturePoseSource, ViconUdpConfig, ViconUdpPoseSource, heading_from_quaternion,
)
from gcs.adapters.vicon_stream.emulator import Decoy, ViconEmulator, ViconEmulatorConfig
from gcs.runtime.interfaces import PoseSource
from gcs.sim import load_plant_preset, World

pytestmark = pytest.mark.sockets


def run(coro, timeout=30.0):
    return asyncio.run(asyncio.wait_for(coro, timeout))


async def wait_for(cond, timeout=10.0, what="condition"):
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while not cond():
        if loop.time() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        await asyncio.sleep(0.005)


def packet(frame, objs, pad=None):
    return V.encode_frame(frame, [V.ViconObject(n, t, (0.0, 0.0, yaw)) for n, t, yaw in objs], pad)


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def now(self):
        return self.t


def test_newest_frame_wins_gaps_occlusion_stale_and_malformed():
    async def main():
        clock = FakeClock()
        src = ViconUdpPoseSource(ViconUdpConfig(host="127.0.0.1", port=0, object_name="tello", stale_after_s=0.2), clock=clock)
        assert isinstance(src, PoseSource)
        seen = []
        src.subscribe(seen.append)
        async with src:
            tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            dst = ("127.0.0.1", src.port)

            async def send(data, expect_received):
                tx.sendto(data, dst)
                await wait_for(lambda: src.counters["received"] >= expect_received, what=f"packet {expect_received}")

            try:
                await send(packet(10, [("wand", (5.0, 5.0, 5.0), 0.0), ("tello", (1000.0, -500.0, 250.0), 0.5)], 256), 1)
                s = src.latest()
                assert s.position == pytest.approx((1.0, -0.5, 0.25)) and s.yaw == pytest.approx(0.5)
                assert s.frame == 10 and s.t_arrival == 100.0 and not s.occluded
                clock.t = 100.05
                await send(packet(13, [("tello", (2000.0, 0.0, 0.0), 0.0)]), 2)  # skipped 11, 12
                assert src.counters["frame_gaps"] == 1 and src.counters["frames_missed"] == 2
                await send(packet(12, [("tello", (9.0, 9.0, 9.0), 0.0)]), 3)  # older: ignored
                await send(packet(13, [("tello", (9.0, 9.0, 9.0), 0.0)]), 4)  # duplicate: ignored
                assert src.counters["old_frames"] == 2 and src.latest().position == (2.0, 0.0, 0.0)
                # garbage of every kind, then a good packet: the reader keeps going
                bad_size = bytearray(packet(14, [("tello", (0.0, 0.0, 0.0), 0.0)]))
                bad_size[6:8] = struct.pack("<H", 80)
                junk = [b"\x01", b"", packet(14, [("tello", (0.0, 0.0, 0.0), 0.0)])[:40], bytes(bad_size), b"\xff" * 300]
                for i, data in enumerate(junk):
                    await send(data, 5 + i)
                assert src.counters["malformed"] == 5
                assert src.last_error.startswith("malformed Vicon packet (300 bytes): bad size field 65535 in item 0")
                clock.t = 100.1
                await send(packet(15, [("wand", (0.0, 0.0, 0.0), 0.0)]), 10)  # drone not in the packet
                assert src.occluded and src.latest().occluded
                assert src.latest().position == (2.0, 0.0, 0.0) and src.latest().t_arrival == 100.05
                assert src.counters["occluded"] == 1
                clock.t = 100.3
                assert src.is_stale() and src.age() == pytest.approx(0.25)
                await send(packet(16, [("tello", (3000.0, 0.0, 0.0), -1.0)]), 11)
                assert not src.occluded and not src.is_stale() and src.latest().frame == 16
                await send(packet(2, [("tello", (4000.0, 0.0, 0.0), 0.0)]), 12)  # small step back: stale frame
                assert src.latest().frame == 16
                await send(packet(17, [("tello", (4000.0, 0.0, 0.0), 0.0)]), 13)
                assert src.latest().frame == 17
            finally:
                tx.close()
        assert [s.frame for s in seen] == [10, 13, 16, 17]
    run(main())


def test_tracker_restart_is_accepted():
    async def main():
        src = ViconUdpPoseSource(ViconUdpConfig(host="127.0.0.1", port=0, object_name="t", restart_frames=1000))
        async with src:
            tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                tx.sendto(packet(50000, [("t", (0.0, 0.0, 0.0), 0.0)]), ("127.0.0.1", src.port))
                await wait_for(lambda: src.counters["accepted"] == 1)
                tx.sendto(packet(3, [("t", (1000.0, 0.0, 0.0), 0.0)]), ("127.0.0.1", src.port))
                await wait_for(lambda: src.counters["received"] == 2)
            finally:
                tx.close()
            assert src.counters["restarts"] == 1 and src.latest().frame == 3
    run(main())


def test_emulator_streams_the_true_pose_of_the_drone_not_a_decoy():
    async def main():
        async with ViconUdpPoseSource(ViconUdpConfig(host="127.0.0.1", port=0, object_name="tello")) as src:
            vicon = ViconEmulatorConfig(target_port=src.port, object_name="tello", pad_to=1024,
                                        decoys=[Decoy(name="wand", position_m=(3.0, 3.0, 1.0)),
                                                Decoy(name="ABCDEFGHIJKLMNOPQRSTUVWX")])
            async with start_tello_world(tello=TelloEmulatorConfig(command_port=0, takeoff_height_m=0.5), vicon=vicon) as w:
                w.world.plant.teleport((1.5, -0.75, 0.0), yaw=0.8)  # place the drone somewhere recognisable
                n = src.counters["accepted"]
                await wait_for(lambda: src.counters["accepted"] >= n + 20, what="20 frames")
                s = src.latest()
                truth = w.world.truth()
                assert s.position == pytest.approx(truth.position, abs=0.005)
                assert s.yaw == pytest.approx(truth.yaw, abs=0.02)
                assert src.counters["malformed"] == 0 and src.counters["frame_gaps"] == 0
    run(main())


def test_emulator_faults_reach_the_source_and_never_stop_it():
    async def main():
        world = World(load_plant_preset("tello"), "none", 0)
        async with ViconUdpPoseSource(ViconUdpConfig(host="127.0.0.1", port=0, object_name="tello")) as src:
            cfg = ViconEmulatorConfig(target_port=src.port, drive_world=True, rate_hz=200,
                                      faults={"seed": 3, "loss": 0.1, "garbage": 0.1, "occlusions": [(0.2, 0.4)]})
            async with ViconEmulator(world, cfg) as emu:
                await wait_for(lambda: emu.now() > 0.6 and src.counters["accepted"] > 30, what="stream past the occlusion")
                c = src.counters
                assert c["malformed"] > 0 and c["frame_gaps"] > 0 and c["occluded"] > 0
                n = c["accepted"]
                await wait_for(lambda: src.counters["accepted"] > n + 5, what="samples after faults")
                assert not src.latest().occluded
    run(main())


def test_motioncapture_mock_backend():
    async def main():
        cfg = MotionCaptureConfig(system="mock", object_name="tello",
                                  options={"rigid_bodies": "tello(1.0,2.0,0.5,0.7071068,0,0,0.7071068);wand(9,9,9,1,0,0,0)",
                                           "frequency": "200"})
        src = MotionCapturePoseSource(cfg)
        assert isinstance(src, PoseSource)
        got = []
        src.subscribe(got.append)
        async with src:
            await wait_for(lambda: len(got) >= 3, what="3 mock frames")
        s = src.latest()
        assert s.position == pytest.approx((1.0, 2.0, 0.5), abs=1e-6)
        assert s.yaw == pytest.approx(math.pi / 2, abs=1e-5)
        assert [g.frame for g in got[:3]] == [1, 2, 3]

        missing = MotionCapturePoseSource(MotionCaptureConfig(system="mock", object_name="nobody",
                                                               options={"rigid_bodies": "tello(0,0,0,1,0,0,0)"}))
        async with missing:
            await wait_for(lambda: missing.counters["occluded"] >= 2, what="occluded frames")
        assert missing.latest() is None and missing.occluded
    run(main())


def test_motioncapture_missing_package_gives_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "motioncapture", None)
    src = MotionCapturePoseSource(MotionCaptureConfig(system="mock", object_name="x"))
    with pytest.raises(ImportError, match=r"pip install 'gcs\[vicon-sdk\]'"):
        run(src.__aenter__())


def test_heading_from_quaternion():
    half = 0.3
    assert heading_from_quaternion(math.cos(half), 0.0, 0.0, math.sin(half)) == pytest.approx(0.6)


def test_tello_and_vicon_emulators_share_one_world():
    from gcs.adapters.tello_udp.client import TelloClientConfig, TelloVehicle

    async def main():
        async with ViconUdpPoseSource(ViconUdpConfig(host="127.0.0.1", port=0, object_name="tello")) as pose:
            tello_cfg = TelloEmulatorConfig(command_port=0, takeoff_height_m=0.6, takeoff_spinup_s=0.2, takeoff_settle_s=0.1)
            async with start_tello_world(tello=tello_cfg, vicon=ViconEmulatorConfig(target_port=pose.port)) as w:
                cl = TelloVehicle(TelloClientConfig(host="127.0.0.1", command_port=w.tello.command_port,
                                                    local_host="127.0.0.1", state_host="127.0.0.1", state_port=0))
                await cl.open()
                w.tello.state_port = cl.state_port
                async with cl:
                    await wait_for(lambda: pose.latest() is not None, what="first pose")
                    assert pose.latest().position[2] == pytest.approx(0.0, abs=0.005)
                    await cl.takeoff()
                    await cl.move("forward", 50)
                    n = pose.counters["accepted"]
                    await wait_for(lambda: pose.counters["accepted"] > n + 5, what="fresh poses")
                    p = pose.latest().position
                    assert p[2] == pytest.approx(0.6, abs=0.08)  # Vicon sees the flight the Tello emulator flew
                    assert p[0] == pytest.approx(0.5, abs=0.08)
                    assert p == pytest.approx(w.world.truth().position, abs=0.01)
                    await cl.land()
    run(main())
