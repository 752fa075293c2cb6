"""Byte-exact tests of the Vicon Tracker UDP object stream codec.

Expected bytes are built by hand, field by field, with struct.pack, never
with the encoder under test.
"""

import math
import struct

import numpy as np
import pytest

from gcs.adapters.vicon_stream import protocol as V

NAME24 = "ABCDEFGHIJKLMNOPQRSTUVWX"  # exactly 24 characters: no NUL terminator on the wire
assert len(NAME24) == 24


def hand_item(item_id, name, t_mm, r_rad):
    raw = name.encode("ascii")
    raw = raw + b"\x00" * (24 - len(raw))
    out = struct.pack("<B", item_id) + struct.pack("<H", 72) + raw
    for v in (*t_mm, *r_rad):
        out += struct.pack("<d", v)
    return out


def hand_packet(frame, items, pad_to=None):
    out = struct.pack("<I", frame) + struct.pack("<B", len(items))
    for it in items:
        out += hand_item(*it)
    if pad_to is not None:
        out += b"\x00" * (pad_to - len(out))
    return out


ONE = [(0, "tello", (1234.5, -250.0, 800.25), (0.01, -0.02, 1.25))]
THREE = [
    (0, "tello", (1000.0, 2000.0, 750.0), (0.0, 0.0, -0.5)),
    (1, NAME24, (-1.0, 0.5, 3000.0), (0.1, 0.2, 0.3)),
    (2, "wand", (0.0, 0.0, 0.0), (0.0, 0.0, 3.0)),
]


def objects(items):
    return [V.ViconObject(name, t, r, item_id=i) for i, name, t, r in items]


def test_one_object_unpadded_is_byte_exact():
    expected = hand_packet(70000, ONE)
    assert len(expected) == 5 + 75
    assert V.encode_frame(70000, objects(ONE)) == expected


@pytest.mark.parametrize("pad", [256, 512, 1024])
def test_one_object_padded(pad):
    expected = hand_packet(7, ONE, pad)
    assert len(expected) == pad
    assert V.encode_frame(7, objects(ONE), pad_to=pad) == expected


@pytest.mark.parametrize("pad", [256, 512, 1024])
def test_three_objects_with_24_char_name_padded(pad):
    expected = hand_packet(0xFFFFFFFE, THREE, pad)
    assert len(expected) == pad
    data = V.encode_frame(0xFFFFFFFE, objects(THREE), pad_to=pad)
    assert data == expected
    # the 24-character name fills its field completely, the next byte is the first float
    name_at = 5 + 75 + 3
    assert data[name_at:name_at + 24] == NAME24.encode()


@pytest.mark.parametrize("pad", [None, 256, 512, 1024])
def test_decode_hand_built_packets(pad):
    frame = V.decode_frame(hand_packet(42, THREE, pad))
    assert frame.frame == 42
    assert [o.name for o in frame.objects] == ["tello", NAME24, "wand"]
    assert [o.item_id for o in frame.objects] == [0, 1, 2]
    b = frame.find(NAME24)
    assert b is not None and b.translation_mm == (-1.0, 0.5, 3000.0)
    assert b.position_m == pytest.approx((-0.001, 0.0005, 3.0))
    assert frame.find("tello").heading_rad == pytest.approx(-0.5)
    assert frame.find("nobody") is None


def test_heading_matches_rx_ry_rz_matrix_built_independently():
    rx, ry, rz = 0.3, -0.2, 2.5

    def rot(axis, a):
        c, s = math.cos(a), math.sin(a)
        return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
                "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
                "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]

    R = rot("x", rx) @ rot("y", ry) @ rot("z", rz)
    assert np.allclose(np.array(V.rotation_from_euler_xyz(rx, ry, rz)), R)
    assert V.heading_from_euler_xyz(rx, ry, rz) == pytest.approx(math.atan2(R[1, 0], R[0, 0]))
    # pure yaw: heading is rz itself
    assert V.heading_from_euler_xyz(0.0, 0.0, -1.2) == pytest.approx(-1.2)


def test_truncated_header():
    with pytest.raises(V.ViconDecodeError, match="truncated header"):
        V.decode_frame(b"\x01\x00\x00")


def test_truncated_item():
    data = hand_packet(1, THREE)
    with pytest.raises(V.ViconDecodeError, match="truncated item 2 of 3"):
        V.decode_frame(data[:-10])
    with pytest.raises(V.ViconDecodeError, match="truncated at item 1 of 3"):
        V.decode_frame(data[:5 + 75 + 2])


def test_item_count_larger_than_data():
    data = bytearray(hand_packet(1, ONE))
    data[4] = 9
    with pytest.raises(V.ViconDecodeError, match="item 1 of 9"):
        V.decode_frame(bytes(data))


def test_bad_size_field():
    data = bytearray(hand_packet(1, ONE))
    data[6:8] = struct.pack("<H", 71)
    with pytest.raises(V.ViconDecodeError, match="bad size field 71 in item 0"):
        V.decode_frame(bytes(data))


def test_non_finite_and_non_ascii():
    with pytest.raises(V.ViconDecodeError, match="non-finite"):
        V.decode_frame(hand_packet(1, [(0, "x", (float("nan"), 0.0, 0.0), (0.0, 0.0, 0.0))]))
    data = bytearray(hand_packet(1, ONE))
    data[8] = 0xFF
    with pytest.raises(V.ViconDecodeError, match="not ASCII"):
        V.decode_frame(bytes(data))


def test_encoder_refuses_what_the_wire_cannot_hold():
    with pytest.raises(ValueError, match="at most 24"):
        V.encode_frame(1, [V.ViconObject(NAME24 + "Y", (0, 0, 0), (0, 0, 0))])
    with pytest.raises(ValueError, match="more than pad_to=256"):
        V.encode_frame(1, objects(THREE) + objects(THREE)[:1], pad_to=256)
    with pytest.raises(ValueError, match="pad_to must be one of"):
        V.encode_frame(1, objects(ONE), pad_to=300)
