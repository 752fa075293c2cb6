"""Vicon Tracker UDP object stream: pure encode/decode, no sockets.

Wire layout (DESIGN.md §7; agreed by several independent parsers, not by a
Vicon document), little-endian::

    uint32 frame
    uint8  items
    items x { uint8 id; uint16 size (=72); char name[24] NUL-padded;
              float64 tx, ty, tz (mm); float64 rx, ry, rz (rad, Euler XYZ) }
    optional zero padding up to 256 / 512 / 1024 bytes

The rotation is R = Rx(rx) · Ry(ry) · Rz(rz); our heading is
atan2(R[1,0], R[0,0]) (CONTRACTS.md), and positions convert mm → m here and
nowhere else.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from gcs.types import Vec3

HEADER = struct.Struct("<IB")  # frame, item count
ITEM_HEADER = struct.Struct("<BH")  # id, size of the item body
ITEM_BODY = struct.Struct("<24s6d")  # name, tx ty tz (mm), rx ry rz (rad)
ITEM_SIZE = ITEM_BODY.size  # 72: the value of the size field
NAME_LEN = 24
PAD_SIZES = (256, 512, 1024)
MAX_ITEMS = 255


class ViconDecodeError(ValueError):
    """A datagram is not a valid object-stream packet; the message says what is wrong."""


@dataclass(frozen=True, slots=True)
class ViconObject:
    """One tracked object as it is on the wire (mm, rad)."""

    name: str
    translation_mm: Vec3
    rotation_xyz_rad: Vec3
    item_id: int = 0

    @property
    def position_m(self) -> Vec3:
        tx, ty, tz = self.translation_mm
        return (tx / 1000.0, ty / 1000.0, tz / 1000.0)

    @property
    def heading_rad(self) -> float:
        return heading_from_euler_xyz(*self.rotation_xyz_rad)


@dataclass(frozen=True, slots=True)
class ViconFrame:
    frame: int
    objects: tuple[ViconObject, ...]

    def find(self, name: str) -> ViconObject | None:
        for obj in self.objects:
            if obj.name == name:
                return obj
        return None


def rotation_from_euler_xyz(rx: float, ry: float, rz: float) -> tuple[Vec3, Vec3, Vec3]:
    """R = Rx(rx) · Ry(ry) · Rz(rz) as three rows."""
    cx, sx = math.cos(rx), math.sin(rx)
    cy, sy = math.cos(ry), math.sin(ry)
    cz, sz = math.cos(rz), math.sin(rz)
    return (
        (cy * cz, -cy * sz, sy),
        (sx * sy * cz + cx * sz, -sx * sy * sz + cx * cz, -sx * cy),
        (-cx * sy * cz + sx * sz, cx * sy * sz + sx * cz, cx * cy),
    )


def heading_from_euler_xyz(rx: float, ry: float, rz: float) -> float:
    """Heading (rad, CCW+) of R = Rx·Ry·Rz: atan2(R[1,0], R[0,0])."""
    r = rotation_from_euler_xyz(rx, ry, rz)
    return math.atan2(r[1][0], r[0][0])


def encode_name(name: str) -> bytes:
    raw = name.encode("ascii")
    if len(raw) > NAME_LEN:
        raise ValueError(f"Vicon object name {name!r} is {len(raw)} bytes; the field holds at most {NAME_LEN}")
    if b"\x00" in raw:
        raise ValueError(f"Vicon object name {name!r} contains a NUL byte")
    return raw.ljust(NAME_LEN, b"\x00")


def encode_frame(frame: int, objects: list[ViconObject] | tuple[ViconObject, ...], pad_to: int | None = None) -> bytes:
    """Bytes of one datagram; ``pad_to`` (256/512/1024) zero-pads it like Tracker does."""
    if not 0 <= frame <= 0xFFFFFFFF:
        raise ValueError(f"frame number {frame} does not fit in uint32")
    if len(objects) > MAX_ITEMS:
        raise ValueError(f"{len(objects)} objects do not fit in the uint8 item count")
    parts = [HEADER.pack(frame, len(objects))]
    for obj in objects:
        parts.append(ITEM_HEADER.pack(obj.item_id, ITEM_SIZE))
        parts.append(ITEM_BODY.pack(encode_name(obj.name), *obj.translation_mm, *obj.rotation_xyz_rad))
    data = b"".join(parts)
    if pad_to is not None:
        if pad_to not in PAD_SIZES:
            raise ValueError(f"pad_to must be one of {PAD_SIZES}, got {pad_to}")
        if len(data) > pad_to:
            raise ValueError(f"{len(objects)} objects need {len(data)} bytes, more than pad_to={pad_to}")
        data = data.ljust(pad_to, b"\x00")
    return data


def decode_frame(data: bytes) -> ViconFrame:
    """Parse one datagram; raises ViconDecodeError naming what is wrong and where."""
    if len(data) < HEADER.size:
        raise ViconDecodeError(f"truncated header: {len(data)} bytes, need {HEADER.size}")
    frame, count = HEADER.unpack_from(data, 0)
    offset = HEADER.size
    objects = []
    for i in range(count):
        if len(data) < offset + ITEM_HEADER.size:
            raise ViconDecodeError(
                f"truncated at item {i} of {count}: header needs bytes {offset}..{offset + ITEM_HEADER.size}, "
                f"datagram has {len(data)}"
            )
        item_id, size = ITEM_HEADER.unpack_from(data, offset)
        if size != ITEM_SIZE:
            raise ViconDecodeError(f"bad size field {size} in item {i} at byte {offset + 1}, expected {ITEM_SIZE}")
        offset += ITEM_HEADER.size
        if len(data) < offset + ITEM_SIZE:
            raise ViconDecodeError(
                f"truncated item {i} of {count}: needs bytes {offset}..{offset + ITEM_SIZE}, datagram has {len(data)}"
            )
        raw_name, tx, ty, tz, rx, ry, rz = ITEM_BODY.unpack_from(data, offset)
        offset += ITEM_SIZE
        name_bytes = raw_name.split(b"\x00", 1)[0]
        try:
            name = name_bytes.decode("ascii")
        except UnicodeDecodeError:
            raise ViconDecodeError(f"item {i}: object name {name_bytes!r} is not ASCII") from None
        values = (tx, ty, tz, rx, ry, rz)
        if not all(math.isfinite(v) for v in values):
            raise ViconDecodeError(f"item {i} ({name!r}): non-finite pose values {values}")
        objects.append(ViconObject(name, (tx, ty, tz), (rx, ry, rz), item_id))
    return ViconFrame(frame, tuple(objects))
