"""A person's pose trajectory in the canonical form everything downstream expects.

Whatever the source (an array, a BVH or MVNX motion-capture file, a bag, a live topic), a
Trajectory holds SMPL-22 joints in REP 103
metres, a mask of the joints actually observed, and one capture time per frame in integer
nanoseconds: conversion from the source's layout and convention happens once, here.
"""

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from p2r_ros.core.skeleton import JointLayout, get_layout, layout_from_names, to_canonical, to_ros_frame

if TYPE_CHECKING:
    from p2r_ros.core.mocap.recording import MocapRecording

# Beyond this a coordinate is not metres in a room: millimetres, or garbage.
MAX_ABS_COORDINATE_M = 1000.0


def _check_coordinates(present: np.ndarray) -> None:
    """Refuse present joint coordinates beyond MAX_ABS_COORDINATE_M."""
    if present.size and np.abs(present).max() > MAX_ABS_COORDINATE_M:
        raise ValueError(f'joint coordinates beyond {MAX_ABS_COORDINATE_M:g} m: are they in '
                         f'millimetres? (largest {np.abs(present).max():.3g})')


@dataclass(frozen=True)
class Trajectory:
    """Canonical joints (T, 22, 3) float32 (NaN where missing), mask (T, 22), stamps (T,) int64."""

    joints: np.ndarray
    mask: np.ndarray
    timestamps_ns: np.ndarray
    frame_id: str = 'world'

    @classmethod
    def from_array(
        cls,
        joints: np.ndarray,
        fps: float | None = None,
        layout: str = 'smpl22',
        convention: str = 'ros',
        timestamps_ns: Sequence[int] | np.ndarray | None = None,
        joint_names: Sequence[str] | None = None,
        frame_id: str = 'world',
    ) -> 'Trajectory':
        """Convert source joints (T, J, 3); give either `fps` or per-frame `timestamps_ns`.

        `joint_names` (the source's own joint order) overrides `layout` when given.
        """
        source: JointLayout = (layout_from_names(joint_names) if joint_names is not None
                               else get_layout(layout))
        canonical, mask = to_canonical(joints, source)
        canonical = to_ros_frame(canonical, convention).astype(np.float32)
        count = len(canonical)
        if (fps is None) == (timestamps_ns is None):
            raise ValueError('give exactly one of fps and timestamps_ns')
        if fps is not None:
            if not np.isfinite(fps) or fps <= 0:
                raise ValueError(f'fps must be a positive number, got {fps}')
            stamps = np.round(np.arange(count) * (1e9 / fps)).astype(np.int64)
        else:
            stamps = np.asarray(timestamps_ns)
            if stamps.shape != (count,) or not np.issubdtype(stamps.dtype, np.integer):
                raise ValueError(f'timestamps_ns must be {count} integers, got shape {stamps.shape}'
                                 f' of {stamps.dtype}')
            stamps = stamps.astype(np.int64)
            if (np.diff(stamps) <= 0).any():
                raise ValueError('timestamps_ns must be strictly increasing')
        _check_coordinates(canonical[mask])
        return cls(joints=canonical, mask=mask, timestamps_ns=stamps, frame_id=frame_id)

    @classmethod
    def from_bvh(
        cls,
        path: str | Path,
        joint_map: str | Path | Mapping[str, str | Mapping[str, float]] | None = None,
        units: str | float = 'auto',
        up_axis: str = 'auto',
        handedness: str = 'auto',
        floor: str = 'auto',
        fps: float | None = None,
        frame_id: str = 'world',
        notes: Callable[[str], None] | None = None,
    ) -> 'Trajectory':
        """A BVH file's joints by forward kinematics of its own hierarchy, mapped onto SMPL-22 by
        joint names, in REP 103 metres with the floor at z = 0 (core/mocap/).

        `joint_map` (a YAML path or a mapping) names the file's joint, or a blend, for SMPL joints
        the names do not give. `units` ('auto', 'm', 'cm', 'mm', 'inch', 'cmu' or metres per unit),
        `up_axis` ('auto', 'y', 'z') and `handedness` ('auto', 'right', 'left') are detected from
        the body unless given. `floor`: 'auto' keeps the file's zero where the feet touch it,
        else puts the floor under the feet; 'file' or 'feet' force one. `fps` overrides the
        file's Frame Time. `notes` gets a line saying what was read and detected. A malformed
        file raises a MocapError (a ValueError) of one line.
        """
        from p2r_ros.core.mocap.recording import load_bvh

        return cls._from_recording(load_bvh(path, joint_map=joint_map, units=units, up_axis=up_axis,
                                            handedness=handedness, floor=floor, fps=fps),
                                   frame_id, notes)

    @classmethod
    def from_mvnx(
        cls,
        path: str | Path,
        joint_map: str | Path | Mapping[str, str | Mapping[str, float]] | None = None,
        units: str | float = 'm',
        up_axis: str = 'z',
        handedness: str = 'right',
        floor: str = 'auto',
        fps: float | None = None,
        frame_id: str = 'world',
        notes: Callable[[str], None] | None = None,
    ) -> 'Trajectory':
        """An Xsens MVNX file's segment positions (the xsens23 layout) in REP 103 metres.

        MVNX is metres, z up and right-handed by its specification, hence the defaults; the
        other arguments are those of from_bvh. Stamps follow the frames' indices, so a dropped
        frame stays a gap.
        """
        from p2r_ros.core.mocap.recording import load_mvnx

        return cls._from_recording(load_mvnx(path, joint_map=joint_map, units=units,
                                             up_axis=up_axis, handedness=handedness, floor=floor,
                                             fps=fps), frame_id, notes)

    @classmethod
    def _from_recording(cls, recording: 'MocapRecording', frame_id: str,
                        notes: Callable[[str], None] | None) -> 'Trajectory':
        """A mocap recording's joints, already SMPL-22 in REP 103 (no second layout pass)."""
        mask = np.isfinite(recording.joints).all(axis=-1)
        _check_coordinates(recording.joints[mask])
        if notes is not None:
            notes(recording.summary())
        return cls(joints=recording.joints, mask=mask, timestamps_ns=recording.timestamps_ns,
                   frame_id=frame_id)

    def __len__(self) -> int:
        return len(self.joints)

    @property
    def times_s(self) -> np.ndarray:
        """(T,) seconds since the first frame."""
        return (self.timestamps_ns - self.timestamps_ns[0]) / 1e9

    @property
    def duration_s(self) -> float:
        """Time from the first to the last frame."""
        return float(self.times_s[-1]) if len(self) else 0.0
