"""Pure tests of the Tello text protocol: stick signs, state parsing, command and reply shapes."""

import math

import pytest

from gcs.adapters.tello_udp import protocol as P
from gcs.types import BodyVelocityCommand

K = 100.0  # stick units per m/s
KY = 50.0  # stick units per rad/s


# --------------------------------------------------------------- sticks


@pytest.mark.parametrize(
    "cmd, sticks",
    [
        # forward 0.5 m/s -> b = +50 (forward+)
        (BodyVelocityCommand(0.5, 0.0, 0.0, 0.0), (0, 50, 0, 0)),
        # left 0.3 m/s (FLU +y) -> a = -30 (a is right+)
        (BodyVelocityCommand(0.0, 0.3, 0.0, 0.0), (-30, 0, 0, 0)),
        # right 0.3 m/s -> a = +30
        (BodyVelocityCommand(0.0, -0.3, 0.0, 0.0), (30, 0, 0, 0)),
        # up 0.2 m/s -> c = +20; down -> negative
        (BodyVelocityCommand(0.0, 0.0, 0.2, 0.0), (0, 0, 20, 0)),
        (BodyVelocityCommand(0.0, 0.0, -0.2, 0.0), (0, 0, -20, 0)),
        # CCW 0.4 rad/s (our yaw+) -> d = -20 (d is clockwise+)
        (BodyVelocityCommand(0.0, 0.0, 0.0, 0.4), (0, 0, 0, -20)),
        (BodyVelocityCommand(0.0, 0.0, 0.0, -0.4), (0, 0, 0, 20)),
        # everything at once
        (BodyVelocityCommand(0.12, 0.34, -0.56, 0.78), (-34, 12, -56, -39)),
    ],
)
def test_velocity_to_sticks_worked_examples(cmd, sticks):
    assert P.velocity_to_sticks(cmd, K, KY) == sticks


def test_sticks_clamp_to_100_and_are_ints():
    s = P.velocity_to_sticks(BodyVelocityCommand(3.0, -2.5, 1.5, -9.0), K, KY)
    assert s == (100, 100, 100, 100)
    assert all(type(v) is int for v in s)
    s = P.velocity_to_sticks(BodyVelocityCommand(-3.0, 2.5, -1.5, 9.0), K, KY)
    assert s == (-100, -100, -100, -100)


def test_nan_velocity_becomes_zero_stick():
    assert P.velocity_to_sticks(BodyVelocityCommand(float("nan"), 0.1, 0.0, 0.0), K, KY) == (-10, 0, 0, 0)


def test_calibration_constant_scales_sticks():
    # a drone that needs 80 stick units per m/s: 0.5 m/s forward is b = 40
    assert P.velocity_to_sticks(BodyVelocityCommand(0.5, 0.0, 0.0, 0.0), 80.0, KY) == (0, 40, 0, 0)


def test_sticks_to_velocity_inverts_the_signs():
    v = P.sticks_to_velocity(30, 50, -20, 40, K, KY)
    assert v == BodyVelocityCommand(vx=0.5, vy=-0.3, vz=-0.2, yaw_rate=-0.8)
    back = P.velocity_to_sticks(v, K, KY)
    assert back == (30, 50, -20, 40)


def test_rc_text():
    assert P.format_rc((-34, 12, -56, -39)) == "rc -34 12 -56 -39"


# ---------------------------------------------------------------- state

REAL = (b"mid:-1;x:-100;y:-100;z:-100;mpry:0,0,0;pitch:1;roll:-2;yaw:-37;vgx:3;vgy:0;vgz:-1;"
        b"templ:63;temph:65;tof:87;h:80;bat:86;baro:12.34;time:17;agx:-4.00;agy:2.00;agz:-998.00;\r\n")


def test_parse_real_state_by_key():
    st = P.parse_state(REAL)
    assert st["yaw"] == -37.0
    assert st["h"] == 80.0
    assert st["bat"] == 86.0
    assert st["baro"] == pytest.approx(12.34)
    assert st["agz"] == pytest.approx(-998.0)
    assert st["mpry"] == "0,0,0"
    assert st["mid"] == -1.0


def test_parse_state_survives_truncation_and_garbage_fields():
    truncated = REAL[:60]  # cut in the middle of a field
    st = P.parse_state(truncated)
    assert st["pitch"] == 1.0 and st["roll"] == -2.0
    assert "bat" not in st
    st = P.parse_state(b"bat:notanumber;h:35;;:;yaw:;\xff\xfe:3;tof:12")
    assert st == {"h": 35.0, "tof": 12.0}


def test_parse_state_keeps_unknown_keys_as_text_and_order_free():
    st = P.parse_state(b"bat:50;newkey:abc;h:10;")
    assert st == {"bat": 50.0, "newkey": "abc", "h": 10.0}


@pytest.mark.parametrize("data", [b"", b"\x00\x01\x02", b"hello world", b";;;;", b"nan:", b"h:inf;"])
def test_parse_state_without_pairs_raises_clear_error(data):
    with pytest.raises(P.StateParseError, match="no key:value pairs"):
        P.parse_state(data)


def test_format_state_round_trips():
    values = {"mid": -1, "pitch": 0, "yaw": -90, "h": 80, "bat": 86, "baro": 12.5, "agz": -1000.0}
    data = P.format_state(values)
    assert data.endswith(b";\r\n")
    assert P.parse_state(data) == {k: float(v) for k, v in values.items()}


# ------------------------------------------------------------- commands


@pytest.mark.parametrize(
    "text, kind, args",
    [
        ("command", P.CommandKind.CONTROL, ()),
        ("speed 50", P.CommandKind.CONTROL, (50,)),
        ("battery?", P.CommandKind.READ, ()),
        ("takeoff", P.CommandKind.TAKEOFF, ()),
        ("land", P.CommandKind.LAND, ()),
        ("emergency", P.CommandKind.EMERGENCY, ()),
        ("forward 50", P.CommandKind.MOVE, (50,)),
        ("down 20", P.CommandKind.MOVE, (20,)),
        ("ccw 90", P.CommandKind.TURN, (90,)),
        ("rc -1 2 -3 4", P.CommandKind.RC, (-1, 2, -3, 4)),
    ],
)
def test_parse_command(text, kind, args):
    c = P.parse_command(text)
    assert (c.kind, c.args) == (kind, args)


@pytest.mark.parametrize("text", ["", "fly", "forward", "forward x", "rc 1 2 3", "battery? 3", "takeoff now"])
def test_parse_command_rejects(text):
    with pytest.raises(P.CommandSyntaxError):
        P.parse_command(text)


def test_reply_shapes_reject_strays():
    battery = P.parse_command("battery?")
    assert P.is_valid_reply(battery, "87")
    assert not P.is_valid_reply(battery, "ok")
    assert P.is_valid_reply(battery, "error")
    height = P.parse_command("height?")
    assert P.is_valid_reply(height, "10dm") and not P.is_valid_reply(height, "87")
    takeoff = P.parse_command("takeoff")
    assert P.is_valid_reply(takeoff, "ok") and P.is_valid_reply(takeoff, "error Motor stop")
    assert not P.is_valid_reply(takeoff, "87")
    assert P.is_valid_reply(P.parse_command("forward 600"), "out of range")


def test_decode_reply():
    assert P.decode_reply(b"ok\r\n") == "ok"
    assert P.decode_reply(b"\xcc\x18\x01") is None
    assert P.decode_reply(b"") is None
    assert P.decode_reply(b"o\x00k") is None
    assert math.isfinite(float(P.decode_reply(b"87")))
