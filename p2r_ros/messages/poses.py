"""The PoseArray wire format of the node's input: one geometry_msgs/PoseArray per frame and person.

Joints go in the order of the source layout, a NaN position for a joint the tracker did not see.
The node, offline bag processing and recordings all read and write poses through these functions.
"""

import struct

import numpy as np
from geometry_msgs.msg import Pose, PoseArray
from std_msgs.msg import Header

from p2r_ros.messages.markers import stamp_to_msg


def pose_array(joints: np.ndarray, stamp_ns: int, frame_id: str) -> PoseArray:
    """One frame of (J, 3) joint positions; NaN rows stay NaN so a missing joint stays missing."""
    points = np.asarray(joints, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or not len(points):
        raise ValueError(f'joints must have shape (J, 3) with J >= 1, got {np.shape(joints)}')
    if np.isinf(points).any():
        raise ValueError('joints contain infinite values (use NaN for a missing joint)')
    if not isinstance(frame_id, str) or not frame_id:
        raise ValueError(f'frame_id must be a non-empty string, got {frame_id!r}')
    poses = [Pose() for _ in range(len(points))]
    for pose, (x, y, z) in zip(poses, points.tolist(), strict=True):
        position = pose.position
        position.x, position.y, position.z = x, y, z
    return PoseArray(header=Header(stamp=stamp_to_msg(stamp_ns), frame_id=frame_id), poses=poses)


def joints_from_pose_array(msg: PoseArray) -> np.ndarray:
    """(J, 3) float64 joint positions of one PoseArray (NaN where missing); cheap enough for 240 Hz."""
    try:
        coords = [(p.position.x, p.position.y, p.position.z) for p in msg.poses]
    except AttributeError:
        raise ValueError(f'expected a geometry_msgs/PoseArray, got {type(msg).__name__}') from None
    return np.array(coords, dtype=np.float64).reshape(-1, 3)


# Serialised PoseArray (ROS 2 CDR, XCDR1): a 4-byte encapsulation header (0x00, 0x01 little endian
# or 0x00, 0x00 big endian), then Header {int32 sec, uint32 nanosec, string frame_id}, a uint32 pose
# count aligned to 4 and the poses as 7 float64 each aligned to 8, offsets counted after the header.
_CDR_ORDER = {0: '>', 1: '<'}


def parse_pose_array(raw: bytes) -> tuple[int, str, np.ndarray]:
    """(stamp_ns, frame_id, (J, 3) positions) straight from a serialised PoseArray.

    Fifty times faster than deserialising into rclpy objects (5 against 230 microseconds for 22
    joints), which is what lets the node take 240 Hz input and bags run far faster than real time.
    """
    data = memoryview(raw)
    if len(data) < 16 or data[0] != 0 or data[1] not in _CDR_ORDER:
        raise ValueError('not a CDR-serialised message')
    order, body = _CDR_ORDER[data[1]], data[4:]
    try:
        sec, nanosec, name_length = struct.unpack_from(order + 'iII', body, 0)
        frame_id = bytes(body[12:12 + name_length - 1]).decode()
        offset = (12 + name_length + 3) & ~3
        (count,) = struct.unpack_from(order + 'I', body, offset)
        offset = (offset + 4 + 7) & ~7
        poses = (np.frombuffer(body, dtype=order + 'f8', count=7 * count, offset=offset) if count
                 else np.zeros(0))
    except (struct.error, ValueError, UnicodeDecodeError) as error:
        raise ValueError(f'truncated or malformed PoseArray: {error}') from None
    return sec * 1_000_000_000 + nanosec, frame_id, poses.reshape(count, 7)[:, :3].astype(np.float64)
