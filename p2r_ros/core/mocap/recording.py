"""A BVH or MVNX file to SMPL-22 joints in REP 103 metres: read, map, convert, floor.

The steps, each in its own module: read the file (bvh.py: FK of its hierarchy; mvnx.py: segment
positions), map its skeleton onto SMPL-22 by names (names.py), find units, up axis and handedness
from the body (axes.py), rotate into REP 103 and put the floor at z = 0. The blends of a joint
layout are affine, so mapping before converting gives the same joints as converting first, on 22
joints instead of the file's 20 to 70.
"""

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from p2r_ros.core.mocap import axes, names
from p2r_ros.core.mocap.bvh import read_bvh
from p2r_ros.core.mocap.errors import MocapError
from p2r_ros.core.mocap.mvnx import read_mvnx
from p2r_ros.core.skeleton import JointLayout

JointMap = str | Path | Mapping[str, str | Mapping[str, float]] | None
# Frames whose positions the spine chain is measured on (evenly spread over the file).
_SAMPLE_FRAMES = 200
# A frame rate this close to a whole number of Hz is that number: "Frame Time: 0.0333333".
_RATE_SNAP = 1e-4


@dataclass(frozen=True)
class MocapRecording:
    """SMPL-22 joints (T, 22, 3) float32 in REP 103 metres (NaN where a source is missing), their
    stamps (T,) int64 ns from the first frame, and what was found out about the file.
    """

    path: Path
    joints: np.ndarray
    timestamps_ns: np.ndarray
    fps: float
    layout: JointLayout
    axes: axes.Axes

    def summary(self) -> str:
        """One line saying what was read and detected, for a user to check."""
        a = self.axes
        floor = ('the file\'s zero' if a.floor_from == 'file'
                 else f'{a.floor_m:+.3f} m, from the feet')
        return (f'{self.path.name}: {len(self.joints)} frames at {self.fps:g} Hz '
                f'({(self.timestamps_ns[-1] - self.timestamps_ns[0]) / 1e9:.1f} s), '
                f'{self.layout.num_joints} joints used, units {a.units}, {a.up_axis} up, '
                f'{a.handedness}-handed, floor at {floor}')


def _joint_map(joint_map: JointMap) -> Mapping[str, str | Mapping[str, float]] | None:
    if joint_map is None or isinstance(joint_map, Mapping):
        return joint_map
    return names.load_joint_map(joint_map)


def _rate(frame_time_s: float) -> float:
    rate = 1.0 / frame_time_s
    return float(round(rate)) if abs(rate - round(rate)) <= _RATE_SNAP * rate else rate


def load_bvh(path: str | Path, joint_map: JointMap = None, units: str | float = 'auto',
             up_axis: str = 'auto', handedness: str = 'auto', floor: str = 'auto',
             fps: float | None = None) -> MocapRecording:
    """A BVH file's SMPL-22 joints in REP 103; `fps` overrides its Frame Time."""
    clip = read_bvh(path)
    rows = np.unique(np.linspace(0, len(clip.values) - 1, _SAMPLE_FRAMES).astype(int))
    sample = clip.positions(clip.names, rows)
    layout = names.skeleton_layout(clip.names, clip.parents, sample, _joint_map(joint_map),
                                   source=str(clip.path))
    canonical = _canonical(clip.positions(layout.joint_names), layout)
    rate = _check_fps(fps) if fps is not None else _rate(clip.frame_time_s)
    stamps = np.round(np.arange(len(canonical)) * (1e9 / rate)).astype(np.int64)
    return _finish(clip.path, canonical, stamps, rate, layout, units, up_axis, handedness, floor)


def load_mvnx(path: str | Path, joint_map: JointMap = None, units: str | float = 'm',
              up_axis: str = 'z', handedness: str = 'right', floor: str = 'auto',
              fps: float | None = None) -> MocapRecording:
    """An MVNX file's SMPL-22 joints in REP 103. MVNX is metres, z up and right-handed by its
    specification, so those are the defaults ('auto' detects from the body as for BVH); a
    dropped frame keeps its gap in the stamps, which follow the frames' own indices.
    """
    clip = read_mvnx(path)
    layout = names.segment_layout(clip.labels, _joint_map(joint_map), source=str(clip.path))
    canonical = _canonical(clip.positions, layout)
    rate = _check_fps(fps) if fps is not None else clip.frame_rate
    frames = clip.frame_indices - clip.frame_indices[0]
    stamps = np.round(frames * (1e9 / rate)).astype(np.int64)
    return _finish(clip.path, canonical, stamps, rate, layout, units, up_axis, handedness, floor)


def _canonical(positions: np.ndarray, layout: JointLayout) -> np.ndarray:
    """(T, 22, 3) float64 SMPL-22 joints of finite source positions (T, J, 3): the layout's
    weight matrix applied as one product over all frames (skeleton.to_canonical's job, without
    its per-frame missing-joint bookkeeping, which finite mocap positions do not need).
    """
    return np.tensordot(positions, layout.weight_matrix, axes=([1], [1])).transpose(0, 2, 1)


def _check_fps(fps: float) -> float:
    if not np.isfinite(fps) or fps <= 0:
        raise MocapError(f'fps must be a positive number, got {fps}')
    return float(fps)


def _finish(path: Path, canonical: np.ndarray, stamps: np.ndarray, rate: float, layout: JointLayout,
            units: str | float, up_axis: str, handedness: str, floor: str) -> MocapRecording:
    """File-unit, file-axis SMPL-22 joints to REP 103 metres with the floor at z = 0."""
    source = str(path)
    unit_name, scale = axes.metres_per_unit(canonical, units, source)
    up, hand = axes.file_axes(canonical, up_axis, handedness, source)
    frame = axes.Axes(unit_name, scale, up, hand, 0.0, 'file')
    joints = canonical @ (frame.matrix * scale).T
    height, origin = axes.floor_height(joints, floor, source)
    joints[..., 2] -= height
    frame = axes.Axes(unit_name, scale, up, hand, height, origin)
    return MocapRecording(path, joints.astype(np.float32), stamps, rate, layout, frame)
