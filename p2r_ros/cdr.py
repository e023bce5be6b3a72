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

    def empty_sequence(self) -> None:
        self.raw(_ZERO_U32, 4)


def _header(writer: _Writer, sec: int, nanosec: int, frame_id: str) -> None:
    writer.raw(_STAMP.pack(sec, nanosec), 4)
    writer.string(frame_id)


def _marker(writer: _Writer, record: MarkerRecord, sec: int, nanosec: int, frame_id: str) -> None:
    _header(writer, sec, nanosec, frame_id)
    writer.string(record.ns)
    writer.raw(_ID_TYPE_ACTION.pack(record.id, record.type, record.action), 4)
    writer.raw(_POSE_SCALE.pack(*record.position, *record.orientation, *record.scale), 8)
    life_sec, life_nanosec = divmod(record.lifetime_ns, 1_000_000_000)
    writer.raw(_COLOR_LIFETIME_LOCKED.pack(*record.color, life_sec, life_nanosec, False), 4)
    points = record.points
    if points is None or not len(points):
        writer.empty_sequence()
    else:
        writer.raw(struct.pack('<I', len(points)), 4)
        writer.raw(np.ascontiguousarray(points, dtype='<f8').tobytes(), 8)
    writer.empty_sequence()  # colors
    writer.string('')  # texture_resource
    _header(writer, 0, 0, '')  # texture: sensor_msgs/CompressedImage with an empty header,
    writer.string('')  # format
    writer.empty_sequence()  # and no data
    writer.empty_sequence()  # uv_coordinates
    writer.string(record.text)
    writer.string('')  # mesh_resource
    writer.string('')  # mesh_file.filename
    writer.empty_sequence()  # mesh_file.data
    writer.raw(b'\x00', 1)  # mesh_use_embedded_materials


def encode_marker_array(records: list[MarkerRecord], sec: int, nanosec: int, frame_id: str) -> bytes:
    """The serialised MarkerArray of the records, every marker with header (sec, nanosec, frame_id)."""
    writer = _Writer()
    writer.raw(struct.pack('<I', len(records)), 4)
    for record in records:
        _marker(writer, record, sec, nanosec, frame_id)
    return _ENCAPSULATION + bytes(writer.buffer)
