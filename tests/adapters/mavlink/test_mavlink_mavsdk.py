"""Unmodified MAVSDK (through our adapter) flying the PX4-like emulator over UDP on 127.0.0.1.

Few, seeded, condition-waiting socket tests; every check compares the command
the emulator actually received (its own clock) with the plant's response.
"""

import asyncio
import math
import socket

import pytest

from gcs.adapters.mavlink_sitl.client import MavsdkVehicle, MavsdkVehicleConfig, clamp_command
from gcs.adapters.mavlink_sitl.emulator import FailsafeAction, Px4Emulator, Px4EmulatorConfig
from gcs.runtime.interfaces import PoseSource, Vehicle, VehicleError
from gcs.sim import FlightState, wrap_angle
from gcs.types import BodyVelocityCommand


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def vehicle_config(port: int, **kw) -> MavsdkVehicleConfig:
    return MavsdkVehicleConfig(url=f"udpin://127.0.0.1:{port}", takeoff_alt_m=1.0, connect_timeout_s=10.0, **kw)


async def until(cond, timeout: float, what: str, period: float = 0.05) -> None:
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while not cond():
        assert loop.time() < deadline, f"timed out waiting for {what}"
        await asyncio.sleep(period)


def commanded_span(emu: Px4Emulator, since: float) -> float:
    """Emulator time covered by non-zero setpoints received after ``since``."""
    ts = [t for t, c in emu.setpoint_history if t >= since and (c.vx, c.vy, c.vz, c.yaw_rate) != (0, 0, 0, 0)]
    return ts[-1] - ts[0] if len(ts) > 1 else 0.0


def integrate_received(emu: Px4Emulator, since: float) -> tuple[float, float, float, float]:
    """Integral of the received body command (zero-order hold on emulator time)."""
    hist = [(t, c) for t, c in emu.setpoint_history if t >= since]
    acc = [0.0, 0.0, 0.0, 0.0]
    for (t0, c), (t1, _) in zip(hist, hist[1:]):
        for i, v in enumerate((c.vx, c.vy, c.vz, c.yaw_rate)):
            acc[i] += v * (t1 - t0)
    return tuple(acc)


async def fly_segment(v: MavsdkVehicle, emu: Px4Emulator, cmd: BodyVelocityCommand, emulator_s: float) -> float:
    """Command ``cmd`` until the vehicle has received it for ``emulator_s`` of its time, then hold until still."""
    t_start = emu.now()
    while commanded_span(emu, t_start) < emulator_s:
        v.send_velocity(cmd)
        await asyncio.sleep(0.05)
    await v.hold()

    def still() -> bool:
        s = emu.world.truth()
        return math.hypot(*s.velocity) < 0.01 and abs(s.yaw_rate) < 0.01

    await until(still, 15.0, "the vehicle to come to rest")
    return t_start


def test_clamp_command_is_the_last_line_of_the_limits():
    cfg = MavsdkVehicleConfig(max_xy_mps=1.0, max_z_mps=0.5, max_yaw_rate_radps=0.8)
    c, clamped = clamp_command(BodyVelocityCommand(3.0, 4.0, -2.0, 2.0), cfg)
    assert clamped and (c.vx, c.vy, c.vz, c.yaw_rate) == pytest.approx((0.6, 0.8, -0.5, 0.8))
    c, clamped = clamp_command(BodyVelocityCommand(0.3, 0.0, 0.1, -0.2), cfg)
    assert not clamped and c == BodyVelocityCommand(0.3, 0.0, 0.1, -0.2)
    c, clamped = clamp_command(BodyVelocityCommand(float("nan"), 0.0, 0.0, 0.0), cfg)
    assert clamped and c == BodyVelocityCommand.zero()


def test_vehicle_config_errors_name_the_field():
    with pytest.raises(ValueError, match="takeoff_alt_m"):
        MavsdkVehicleConfig(takeoff_alt_m=-1.0)
    with pytest.raises(ValueError, match="setpoint_rate_hz"):
        MavsdkVehicleConfig(setpoint_rate_hz=1.0)


@pytest.mark.sockets
def test_connect_fails_with_a_clear_error():
    async def main():
        port = free_udp_port()
        v = MavsdkVehicle(MavsdkVehicleConfig(url=f"udpin://127.0.0.1:{port}", connect_timeout_s=1.0))
        with pytest.raises(VehicleError, match="no autopilot heard"):
            async with v:
                pass
        with pytest.raises(VehicleError, match="cannot open connection"):
            async with MavsdkVehicle(MavsdkVehicleConfig(url="udpin://:14550")):
                pass
    asyncio.run(main())


@pytest.mark.sockets
def test_mavsdk_flies_the_emulator_and_the_motion_matches_the_command():
    async def main():
        port = free_udp_port()
        async with Px4Emulator(Px4EmulatorConfig(gcs_port=port, seed=11)) as emu, \
                MavsdkVehicle(vehicle_config(port)) as v:
            assert isinstance(v, Vehicle) and isinstance(v.pose_source, PoseSource)
            st = await v.status()
            assert st.connected and not st.armed and not st.flying
            assert v.pose_source.latest() is not None  # connect waited for a local position

            await v.takeoff()
            st = await v.status()
            assert st.armed and st.flying and st.mode == "OFFBOARD"
            assert emu.mode.name == "OFFBOARD" and emu.world.state is FlightState.FLYING
            assert emu.world.truth().position[2] == pytest.approx(1.0, abs=0.15)
            assert [e.data for e in emu.events_of("param_set")] == [{"name": "MIS_TAKEOFF_ALT", "value": 1.0}]

            # translation: forward 0.6, right 0.3 (our vy = -0.3) for 2 s of vehicle time
            s0, p0 = emu.world.truth(), v.pose_source.latest()
            t_a = await fly_segment(v, emu, BodyVelocityCommand(0.6, -0.3, 0.0, 0.0), 2.0)
            # the wire carried our command through MAVSDK's FRD conversion unchanged
            received = [c for t, c in emu.setpoint_history if t >= t_a and c.vx != 0.0]
            assert received and all(
                (c.vx, c.vy, c.vz, c.yaw_rate) == pytest.approx((0.6, -0.3, 0.0, 0.0), abs=1e-6) for c in received)
            ix, iy, _, _ = integrate_received(emu, t_a)
            c, s = math.cos(s0.yaw), math.sin(s0.yaw)
            expected = (c * ix - s * iy, s * ix + c * iy)
            s1, p1 = emu.world.truth(), v.pose_source.latest()
            moved = (s1.position[0] - s0.position[0], s1.position[1] - s0.position[1])
            # the harness really flew ~2 s (a stall on a loaded machine only stretches it)
            assert math.hypot(*expected) == pytest.approx(math.hypot(0.6, 0.3) * 2.0, rel=0.3)
            assert math.dist(moved, expected) < 0.1 + 0.05 * math.hypot(*expected)
            assert abs(s1.position[2] - s0.position[2]) < 0.05
            # and MAVSDK's view (LOCAL_POSITION_NED -> world) saw the same motion
            seen = (p1.position[0] - p0.position[0], p1.position[1] - p0.position[1])
            assert math.dist(seen, moved) < 0.05

            # heading: 0.5 rad/s counter-clockwise for 2 s of vehicle time
            s0, p0 = s1, p1
            t_b = await fly_segment(v, emu, BodyVelocityCommand(0.0, 0.0, 0.0, 0.5), 2.0)
            _, _, _, iyaw = integrate_received(emu, t_b)
            s1, p1 = emu.world.truth(), v.pose_source.latest()
            assert iyaw == pytest.approx(1.0, rel=0.3)
            assert wrap_angle(s1.yaw - s0.yaw) == pytest.approx(iyaw, abs=0.05 + 0.05 * iyaw)
            assert wrap_angle(p1.yaw - p0.yaw) == pytest.approx(wrap_angle(s1.yaw - s0.yaw), abs=0.03)
            assert math.dist(s1.position, s0.position) < 0.05

            await v.land()
            st = await v.status()
            assert not st.armed and not st.flying
            assert emu.world.state is FlightState.LANDED and not emu.armed
            assert [e.data["reason"] for e in emu.events_of("disarmed")] == ["landed"]
            assert v.counters["setpoint_errors"] == 0 and v.counters["link_losses"] == 0
    asyncio.run(main())


@pytest.mark.sockets
def test_link_loss_stops_offboard_vehicle_fails_safe_and_gcs_lands_on_regain():
    async def main():
        port = free_udp_port()
        emu_cfg = Px4EmulatorConfig(gcs_port=port, seed=5, offboard_loss_action=FailsafeAction.HOLD)
        vcfg = vehicle_config(port, link_timeout_s=1.0, max_xy_mps=0.3, max_yaw_rate_radps=0.2, command_timeout_s=0.3)
        async with Px4Emulator(emu_cfg) as emu, MavsdkVehicle(vcfg) as v:
            await v.takeoff()
            # one over-limit command, then silence: the wire carries it clamped, then zeros (stale command)
            t0 = emu.now()
            v.send_velocity(BodyVelocityCommand(3.0, 0.0, 0.0, 3.0))

            def nonzero_then_zero() -> bool:
                cs = [c for t, c in emu.setpoint_history if t >= t0]
                first = next((i for i, c in enumerate(cs) if c.vx != 0.0), None)
                return first is not None and any(c == BodyVelocityCommand(0.0, 0.0, 0.0, 0.0) for c in cs[first:])

            await until(nonzero_then_zero, 10.0, "a clamped command followed by a zero one")
            moving = [c for t, c in emu.setpoint_history if t >= t0 and c.vx != 0.0]
            assert all(c.vx == pytest.approx(0.3, abs=1e-6) and c.yaw_rate == pytest.approx(0.2, abs=1e-6) for c in moving)
            assert v.counters["clamped"] == 1 and v.counters["stale_commands"] >= 1

            emu.set_link_up(False)
            await until(lambda: any(e.kind == "link_lost" for e in v.events), 10.0, "the GCS to notice")
            await until(lambda: emu.events_of("failsafe_offboard_loss"), 10.0, "the vehicle failsafe")
            assert emu.mode.name == "AUTO_LOITER" and emu.world.airborne
            assert (await v.status()).connected is False
            with pytest.raises(VehicleError, match="link lost"):
                await v.start_offboard()
            emu.set_link_up(True)
            await until(lambda: any(e.kind == "land_after_link_loss" for e in v.events), 15.0, "land on regain")
            restored = next(e for e in v.events if e.kind == "link_restored")
            assert restored.data["was"]["mode"] == "OFFBOARD" and restored.data["mode"] == "HOLD"
            assert next(e for e in v.events if e.kind == "land_after_link_loss").data["result"] == "accepted"
            await v.land()  # already landing: waits for touchdown and disarm
            assert emu.world.state is FlightState.LANDED and not emu.armed
            assert v.counters["link_losses"] == 1
            kinds = [e.kind for e in emu.events]
            assert kinds.index("link_forced_down") < kinds.index("failsafe_offboard_loss") < kinds.index("link_forced_up")
    asyncio.run(main())


def test_vehicle_events_become_run_log_events():
    from gcs.adapters.mavlink_sitl.client import VehicleEvent

    ev = VehicleEvent(12.5, "link_lost", {"mode": "OFFBOARD"}).to_event("run-1", t0=10.0)
    assert (ev.t, ev.run_id, ev.kind, ev.data) == (2.5, "run-1", "mavlink.link_lost", {"mode": "OFFBOARD"})
