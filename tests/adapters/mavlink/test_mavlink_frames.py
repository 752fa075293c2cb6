"""Worked examples pinning the PX4 NED/FRD <-> world/body FLU signs (frames.py)."""

import math

import pytest

from gcs.adapters.mavlink_sitl import frames
from gcs.adapters.mavlink_sitl.px4_modes import Px4Mode
from gcs.types import BodyVelocityCommand


def approx3(a, b, tol=1e-9):
    return all(abs(x - y) <= tol for x, y in zip(a, b, strict=True))


def test_position_world_is_north_west_up():
    # 3 m north, 2 m east, 1.5 m above home in NED -> world x=3 (north), y=-2 (west is +y), z=1.5 (up)
    assert frames.ned_to_world((3.0, 2.0, -1.5)) == (3.0, -2.0, 1.5)
    assert frames.world_to_ned((3.0, -2.0, 1.5)) == (3.0, 2.0, -1.5)


def test_yaw_east_in_ned_is_minus_90_in_world():
    # PX4 heading east (+90 deg clockwise from north) = facing world -y = -90 deg CCW
    assert frames.ned_yaw_to_world(math.radians(90.0)) == pytest.approx(math.radians(-90.0))
    assert frames.world_yaw_to_ned(math.radians(30.0)) == pytest.approx(math.radians(-30.0))
    # wrapping stays in [-pi, pi)
    assert frames.ned_yaw_to_world(math.radians(-179.0)) == pytest.approx(math.radians(179.0))


def test_body_command_to_mavsdk_velocity_body():
    # forward 1, left 0.5, up 0.2, turning left (CCW) at 0.1 rad/s
    fwd, right, down, yaw_deg_s = frames.body_flu_to_frd(BodyVelocityCommand(1.0, 0.5, 0.2, 0.1))
    assert (fwd, right, down) == (1.0, -0.5, -0.2)
    assert yaw_deg_s == pytest.approx(-math.degrees(0.1))  # MAVSDK: deg/s, clockwise positive


def test_wire_setpoint_back_to_body_command_is_the_inverse():
    cmd = BodyVelocityCommand(0.7, -0.3, 0.4, -0.25)
    fwd, right, down, yaw_deg_s = frames.body_flu_to_frd(cmd)
    # on the wire MAVSDK sends yaw_rate in rad/s
    back = frames.body_frd_to_flu(fwd, right, down, math.radians(yaw_deg_s))
    assert approx3((back.vx, back.vy, back.vz, back.yaw_rate), (0.7, -0.3, 0.4, -0.25), 1e-12)


def test_forward_while_facing_east_moves_world_minus_y():
    # facing east in NED; 1 m/s forward is +1 east in NED, i.e. world (0, -1, 0);
    # back in body FLU it is forward again (world->body rotation from CONTRACTS.md)
    yaw_ned = math.radians(90.0)
    v_ned = (0.0, 1.0, 0.0)
    assert approx3(frames.ned_to_world(v_ned), (0.0, -1.0, 0.0))
    assert approx3(frames.ned_velocity_to_body_flu(v_ned, yaw_ned), (1.0, 0.0, 0.0), 1e-12)


def test_quaternion_heading_roundtrip_and_tilt_does_not_leak_into_yaw():
    for deg in (-170.0, -45.0, 0.0, 60.0, 135.0):
        q = frames.quaternion_ned_from_euler(0.0, 0.0, math.radians(deg))
        assert frames.yaw_from_quaternion_ned(*q) == pytest.approx(math.radians(deg))
    # 20 deg roll and 10 deg pitch at heading 60 deg: atan2(R10, R00) is still 60 deg
    q = frames.quaternion_ned_from_euler(math.radians(20.0), math.radians(10.0), math.radians(60.0))
    assert frames.yaw_from_quaternion_ned(*q) == pytest.approx(math.radians(60.0), abs=1e-9)


def test_geodetic_offset_north_and_east():
    lat, lon, alt = frames.ned_to_geodetic((111.32, 0.0, -10.0), 47.0, 8.0, 500.0)
    assert lat == pytest.approx(47.0 + 111.32 / 6_378_137.0 * 180.0 / math.pi)
    assert lon == pytest.approx(8.0) and alt == pytest.approx(510.0)
    _, lon_e, _ = frames.ned_to_geodetic((0.0, 100.0, 0.0), 47.0, 8.0, 500.0)
    assert lon_e > 8.0  # east is increasing longitude


def test_px4_custom_mode_encoding():
    assert Px4Mode.OFFBOARD.custom_mode == 6 << 16
    assert Px4Mode.AUTO_LOITER.custom_mode == (4 << 16) | (3 << 24)
    assert Px4Mode.from_custom_mode((4 << 16) | (6 << 24)) is Px4Mode.AUTO_LAND
    assert Px4Mode.from_main_sub(6, 0) is Px4Mode.OFFBOARD
    assert Px4Mode.from_main_sub(4, 9) is None
