"""PX4 NED/FRD <-> our world (ENU-like, Z up) and body (yaw-aligned FLU) frames.

The only place in the project that knows PX4's frames. Convention, chosen so
our world stays right-handed with Z up and its x axis is PX4's north:

    world (x, y, z) = (north, -east, -down) = (x_ned, -y_ned, -z_ned)
    yaw_world       = -yaw_ned               (NED yaw is clockwise from north)
    yaw_rate_world  = -yaw_rate_ned

Body: PX4's FRD (forward, right, down) vs our FLU (forward, left, up):

    forward = vx,  right = -vy,  down = -vz,  yawspeed = -yaw_rate

All functions are pure and take/return plain floats (radians unless the name
says deg). Worked examples are pinned in tests/adapters/mavlink/test_frames.py.
"""

from __future__ import annotations

import math

from gcs.types import BodyVelocityCommand, Vec3

# WGS-84 equatorial radius; the flat-earth projection below is what PX4's
# map_projection does for small offsets around a reference point.
EARTH_RADIUS_M = 6_378_137.0


def wrap_pi(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


# --- positions, velocities, headings (world <-> local NED) -----------------


def ned_to_world(v_ned: Vec3) -> Vec3:
    """A local-NED position or velocity in our world frame."""
    n, e, d = v_ned
    return (n, -e, -d)


def world_to_ned(v_world: Vec3) -> Vec3:
    """A world position or velocity in PX4's local NED frame (the map is its own inverse)."""
    x, y, z = v_world
    return (x, -y, -z)


def ned_yaw_to_world(yaw_ned: float) -> float:
    return wrap_pi(-yaw_ned)


def world_yaw_to_ned(yaw_world: float) -> float:
    return wrap_pi(-yaw_world)


def yaw_from_quaternion_ned(w: float, x: float, y: float, z: float) -> float:
    """Heading of a NED->FRD attitude quaternion, atan2(R[1,0], R[0,0]) (not a raw Euler angle)."""
    r10 = 2.0 * (x * y + w * z)
    r00 = 1.0 - 2.0 * (y * y + z * z)
    return math.atan2(r10, r00)


def quaternion_ned_from_euler(roll: float, pitch: float, yaw_ned: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the NED->FRD rotation for ZYX Euler angles (PX4's convention)."""
    cr, sr = math.cos(roll / 2.0), math.sin(roll / 2.0)
    cp, sp = math.cos(pitch / 2.0), math.sin(pitch / 2.0)
    cy, sy = math.cos(yaw_ned / 2.0), math.sin(yaw_ned / 2.0)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


# --- body-frame velocity setpoints (FLU <-> FRD) ---------------------------


def body_flu_to_frd(cmd: BodyVelocityCommand) -> tuple[float, float, float, float]:
    """Our body command as MAVSDK's VelocityBodyYawspeed fields.

    Returns (forward_m_s, right_m_s, down_m_s, yawspeed_deg_s); MAVSDK's yaw
    speed is in degrees per second, clockwise positive seen from above.
    """
    return (cmd.vx, -cmd.vy, -cmd.vz, -math.degrees(cmd.yaw_rate))


def body_frd_to_flu(forward: float, right: float, down: float, yaw_rate_frd_rad_s: float) -> BodyVelocityCommand:
    """A BODY_NED SET_POSITION_TARGET_LOCAL_NED velocity setpoint (yaw rate in rad/s, as on the wire)."""
    return BodyVelocityCommand(forward, -right, -down, -yaw_rate_frd_rad_s)


def ned_velocity_to_body_flu(v_ned: Vec3, yaw_ned: float) -> Vec3:
    """A LOCAL_NED velocity expressed in our yaw-aligned body FLU frame."""
    vx_w, vy_w, vz_w = ned_to_world(v_ned)
    yaw_w = ned_yaw_to_world(yaw_ned)
    c, s = math.cos(yaw_w), math.sin(yaw_w)
    return (c * vx_w + s * vy_w, -s * vx_w + c * vy_w, vz_w)


# --- geodetic (GLOBAL_POSITION_INT around a fixed home) --------------------


def ned_to_geodetic(v_ned: Vec3, home_lat_deg: float, home_lon_deg: float, home_alt_m: float) -> tuple[float, float, float]:
    """Flat-earth projection of a local NED offset to (lat_deg, lon_deg, alt_amsl_m)."""
    n, e, d = v_ned
    lat = home_lat_deg + math.degrees(n / EARTH_RADIUS_M)
    lon = home_lon_deg + math.degrees(e / (EARTH_RADIUS_M * math.cos(math.radians(home_lat_deg))))
    return (lat, lon, home_alt_m - d)
