"""A person's pose trajectory in the canonical form everything downstream expects.

Whatever the source (a file, a bag, a live topic), a Trajectory holds SMPL-22 joints in REP 103
metres, a mask of the joints actually observed, and one capture time per frame in integer
nanoseconds: conversion from the source's layout and convention happens once, here.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from p2r_ros.core.skeleton import JointLayout, get_layout, layout_from_names, to_canonical, to_ros_frame

# Beyond this a coordinate is not metres in a room: millimetres, or garbage.
MAX_ABS_COORDINATE_M = 1000.0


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
        present = canonical[mask]
        if present.size and np.abs(present).max() > MAX_ABS_COORDINATE_M:
            raise ValueError(f'joint coordinates beyond {MAX_ABS_COORDINATE_M:g} m: are they in '
                             f'millimetres? (largest {np.abs(present).max():.3g})')
        return cls(joints=canonical, mask=mask, timestamps_ns=stamps, frame_id=frame_id)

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
