"""Bag recordings of pose streams, with their ground truth, as a body tracker would have made them.

A recording holds one geometry_msgs/PoseArray per frame (p2r_ros.messages.poses), so
`p2r predict BAG`, the node and `ros2 bag play` all consume it unchanged.
"""

from pathlib import Path

import numpy as np

from p2r_ros.bags.bag import BagWriter, bag_topics, read_messages
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.messages.markers import (
    MARKER_ARRAY_TYPE,
    MarkerStyle,
    ground_truth_from_markers,
    ground_truth_markers,
    serialize_markers,
)
from p2r_ros.messages.poses import pose_array
from p2r_ros.messages.topics import GROUND_TRUTH_TOPIC, RECORDED_POSES_TOPIC

# A viewer that starts late (RViz opened mid-replay) sees the ground truth within this time.
GROUND_TRUTH_PERIOD_NS = 2_000_000_000
_NS_PER_S = 1e9


def resample_to_rate(traj: Trajectory, rate_hz: float) -> Trajectory:
    """The trajectory at uniform stamps rate_hz apart from its first frame, linearly interpolated.

    An interpolated joint needs both neighbouring frames to have seen it (unless the stamp falls
    exactly on one of them): inventing a position across a gap would hide that the joint was lost.
    """
    if not isinstance(traj, Trajectory):
        raise ValueError(f'expected a Trajectory, got {type(traj).__name__}')
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, int | float) or not np.isfinite(rate_hz) \
            or rate_hz <= 0:
        raise ValueError(f'rate must be a positive number of Hz, got {rate_hz!r}')
    if not len(traj):
        raise ValueError('cannot resample an empty trajectory')
    stamps = traj.timestamps_ns.astype(np.int64)
    span = int(stamps[-1] - stamps[0])
    # The tolerance keeps a frame that falls on the last stamp but for nanosecond rounding.
    count = int(np.floor(span * rate_hz / _NS_PER_S + 1e-6)) + 1
    out = stamps[0] + np.minimum(np.round(np.arange(count) * (_NS_PER_S / rate_hz)).astype(np.int64), span)
    if len(traj) == 1:
        return Trajectory(traj.joints.copy(), traj.mask.copy(), out, traj.frame_id)
    left = np.clip(np.searchsorted(stamps, out, side='right') - 1, 0, len(stamps) - 2)
    weight = ((out - stamps[left]) / (stamps[left + 1] - stamps[left]))[:, None]
    joints = np.nan_to_num(traj.joints.astype(np.float64))
    value = (1.0 - weight[..., None]) * joints[left] + weight[..., None] * joints[left + 1]
    mask = (traj.mask[left] | (weight == 1.0)) & (traj.mask[left + 1] | (weight == 0.0))
    value[~mask] = np.nan
    return Trajectory(value.astype(np.float32), mask, out, traj.frame_id)


def _bag_bytes(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(f.stat().st_size for f in path.iterdir() if f.is_file())


def write_recording(out: str | Path, traj: Trajectory, rate_hz: float, storage: str = 'mcap',
                    start_ns: int = 1_700_000_000_000_000_000,
                    ground_truth: tuple[np.ndarray, list[str]] | None = None, force: bool = False) -> dict:
    """Record the trajectory at rate_hz as PoseArrays (stamp = log time), with optional ground truth.

    Frame k is stamped start_ns plus its time since the first frame; the ground truth MarkerArray
    is repeated every GROUND_TRUTH_PERIOD_NS from the first stamp on.
    """
    if isinstance(start_ns, bool) or not isinstance(start_ns, int | np.integer) or start_ns < 0:
        raise ValueError(f'start_ns must be a non-negative integer, got {start_ns!r}')
    bag = BagWriter(out, storage=storage, force=force)  # refuses a bad output before any work
    frames = resample_to_rate(traj, rate_hz)
    stamps = int(start_ns) + (frames.timestamps_ns - frames.timestamps_ns[0])
    markers = None
    if ground_truth is not None:
        boxes, labels = ground_truth
        markers = ground_truth_markers(boxes, labels, MarkerStyle())
        serialize_markers(markers, frames.frame_id, int(stamps[0]))  # a bad frame fails before writing
    messages = 0
    with bag:
        for joints, stamp in zip(frames.joints, stamps.tolist(), strict=True):
            bag.write(RECORDED_POSES_TOPIC, pose_array(joints, stamp, frames.frame_id), stamp)
        messages += len(frames)
        if markers is not None:
            for stamp in range(int(stamps[0]), int(stamps[-1]) + 1, GROUND_TRUTH_PERIOD_NS):
                bag.write_raw(GROUND_TRUTH_TOPIC, MARKER_ARRAY_TYPE,
                              serialize_markers(markers, frames.frame_id, stamp), stamp)
                messages += 1
    return {'messages': messages, 'duration_s': frames.duration_s, 'bytes': _bag_bytes(Path(out))}


def read_ground_truth(bag: str | Path) -> tuple[np.ndarray, list[str]] | None:
    """The reference boxes and labels a recording carries on GROUND_TRUTH_TOPIC, or None."""
    if GROUND_TRUTH_TOPIC not in bag_topics(bag):
        return None
    first = next(read_messages(bag, [GROUND_TRUTH_TOPIC]))
    return ground_truth_from_markers(first.decode())
