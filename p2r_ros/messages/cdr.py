"""visualization_msgs/MarkerArray straight to its CDR bytes, from light marker records.

Building rclpy Marker objects is the slow part of publishing a layout: every field assignment runs
a checking setter, and a tick of ten sampled layouts makes about 100 Markers with 2,400 Points
(25 ms, then 12 ms more to serialise them). Our markers use a handful of fields, so they are kept
as MarkerRecords and written here in the wire format rclpy's `Publisher.publish(bytes)` and a bag's
raw write take: plain CDR, little endian, with each primitive aligned to its size counted from the
end of the 4-byte encapsulation header (the ROS 2 default, XCDR1). The field order follows
visualization_msgs/msg/Marker of ROS 2 Jazzy; the unused fields (per-point colours, texture, UV
coordinates, mesh) are written empty. Padding bytes are zero, so the same records always give
the same bytes.
"""

import struct
from typing import NamedTuple

import numpy as np
from visualization_msgs.msg import Marker

_ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little endian, no options
_EMPTY_STRING = struct.pack('<I', 1) + b'\x00'  # length 1: the terminating NUL only
_ZERO_U32 = struct.pack('<I', 0)
_ID_TYPE_ACTION = struct.Struct('<iii')
_POSE_SCALE = struct.Struct('<10d')  # position (3), orientation (4), scale (3)
_COLOR_LIFETIME_LOCKED = struct.Struct('<4fiI?')  # color, lifetime sec, nanosec, frame_locked
_STAMP = struct.Struct('<iI')


class MarkerRecord(NamedTuple):
    """The fields of one Marker that our layouts set; the header is the array's (see encode)."""

    ns: str
    id: int
    type: int
    action: int = Marker.ADD
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)  # x, y, z, w
    scale: tuple[float, float, float] = (0.0, 0.0, 0.0)
    color: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)  # r, g, b, a
    lifetime_ns: int = 0
    points: np.ndarray | None = None  # (P, 3) float64, for LINE_LIST
    text: str = ''


class _Writer:
    """A CDR byte buffer that pads each value to its alignment from the start of the payload."""

    def __init__(self) -> None:
        self.buffer = bytearray()

    def align(self, size: int) -> None:
        self.buffer += bytes(-len(self.buffer) % size)

    def raw(self, data: bytes, alignment: int) -> None:
        self.align(alignment)
        self.buffer += data

    def string(self, text: str) -> None:
        if not text:
            self.raw(_EMPTY_STRING, 4)
            return
        data = text.encode('utf-8')
        self.raw(struct.pack('<I', len(data) + 1), 4)
        self.buffer += data + b'\x00'


def _constant(*parts: bytes) -> bytes:
    """Fields after a 4-aligned position whose bytes never change: empty strings and sequences."""
    writer = _Writer()
    for part in parts:
        writer.raw(part, 4)
    return bytes(writer.buffer)


# colors, texture_resource, texture (header stamp, frame_id, format, data), uv_coordinates; all
# 4-aligned items, and the field before them (the points) ends 4-aligned.
_AFTER_POINTS = _constant(_ZERO_U32, _EMPTY_STRING, _STAMP.pack(0, 0), _EMPTY_STRING, _EMPTY_STRING,
                          _ZERO_U32, _ZERO_U32)
# mesh_resource, mesh_file (filename, data); mesh_use_embedded_materials follows unaligned.
_AFTER_TEXT = _constant(_EMPTY_STRING, _EMPTY_STRING, _ZERO_U32) + b'\x00'


def _marker(writer: _Writer, record: MarkerRecord, header: bytes) -> None:
    writer.raw(header, 4)
    writer.string(record.ns)
    writer.raw(_ID_TYPE_ACTION.pack(record.id, record.type, record.action), 4)
    writer.raw(_POSE_SCALE.pack(*record.position, *record.orientation, *record.scale), 8)
    life_sec, life_nanosec = divmod(record.lifetime_ns, 1_000_000_000)
    writer.raw(_COLOR_LIFETIME_LOCKED.pack(*record.color, life_sec, life_nanosec, False), 4)
    points = record.points
    if points is None or not len(points):
        writer.raw(_ZERO_U32, 4)
    else:
        writer.raw(struct.pack('<I', len(points)), 4)
        writer.raw(np.ascontiguousarray(points, dtype='<f8').tobytes(), 8)
    writer.raw(_AFTER_POINTS, 4)
    writer.string(record.text)
    writer.raw(_AFTER_TEXT, 4)


def encode_marker_array(records: list[MarkerRecord], sec: int, nanosec: int, frame_id: str) -> bytes:
    """The serialised MarkerArray of the records, every marker with header (sec, nanosec, frame_id)."""
    header = _Writer()  # stamp and frame_id: 4-aligned, the same bytes for every marker
    header.raw(_STAMP.pack(sec, nanosec), 4)
    header.string(frame_id)
    header_bytes = bytes(header.buffer)
    writer = _Writer()
    writer.raw(struct.pack('<I', len(records)), 4)
    for record in records:
        _marker(writer, record, header_bytes)
    return _ENCAPSULATION + bytes(writer.buffer)
