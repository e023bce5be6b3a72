"""What a layout puts under each stop of a trajectory.

A trajectory without ground truth, such as the Pose2Room paper's demo, can still be read stop by
stop: where the person stops they use something, and a seated stop calls for a seat-class box
under the pelvis. A stop is the pelvis moving slower than a speed for at least a minimum time;
each stop's mean pelvis position is compared with every box's footprint. A stop is seated when
the person sits through most of it (p2r_ros.model.posture.sitting_frames: both thighs within 35
degrees of horizontal, the trunk within 35 degrees of vertical).
"""

from dataclasses import dataclass

import numpy as np
import torch

from p2r_ros.core.geometry import footprint_distances
from p2r_ros.core.layout import Box, Layout
from p2r_ros.core.skeleton import ROOT
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.model.posture import sitting_frames
from p2r_ros.model.seats import seats_under


def stops(pelvis: np.ndarray, fps: float, speed: float, min_stop: float) -> list[tuple[int, int]]:
    """(first, end) frame ranges of pelvis (T, 3) at `fps` in which its horizontal speed, frame
    to frame, stays under `speed` m/s for at least `min_stop` s.
    """
    slow = np.r_[np.linalg.norm(np.diff(pelvis[:, :2], axis=0), axis=1) * fps < speed, False]
    edges = np.flatnonzero(np.diff(np.r_[0, slow.astype(int), 0]))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= min_stop * fps]


def seated(joints: np.ndarray) -> np.ndarray:
    """(T,) bool: frames of joints (T, 22, 3) that sit (see the module docstring)."""
    return sitting_frames(torch.from_numpy(np.asarray(joints, dtype=np.float64))).numpy()


def seat_under(point: np.ndarray, layout: Layout) -> Box | None:
    """The best-scored seat of a layout under an xy point, a mean pelvis (seats.seats_under, the
    test seat completion makes too), or None.
    """
    boxes, labels, scores = layout.arrays()
    under = np.flatnonzero(seats_under(np.asarray(point)[None], boxes, labels)[0])
    return layout.boxes[under[np.argmax(scores[under])]] if len(under) else None


@dataclass(frozen=True)
class StopReading:
    """One stop and the box of the layout whose footprint is nearest its mean pelvis position."""

    start_s: float
    end_s: float
    pelvis_mean: np.ndarray  # (3,) m
    pelvis_min_z: float
    box: Box
    to_footprint: float  # m, 0 when the pelvis is over the box
    to_centre: float  # m, horizontal
    seated: bool  # the person sits through most of the stop
    seat: Box | None  # the best-scored seat-class box under the mean pelvis, if any


def read_stops(trajectory: Trajectory, layout: Layout, speed: float = 0.15,
               min_stop: float = 1.0) -> list[StopReading]:
    """The stops of a trajectory (its median frame rate) with the nearest box of a non-empty layout
    and the seat-class box under the pelvis.
    """
    if not len(layout):
        raise ValueError('the layout has no boxes to read the stops against')
    pelvis = trajectory.joints[:, ROOT].astype(np.float64)
    fps = 1e9 / float(np.median(np.diff(trajectory.timestamps_ns)))
    boxes = layout.arrays()[0]
    sitting = seated(trajectory.joints.astype(np.float64))
    readings = []
    for first, end in stops(pelvis, fps, speed, min_stop):
        mean = pelvis[first:end].mean(axis=0)
        distances = footprint_distances(mean, boxes)
        k = int(np.argmin(distances))
        readings.append(StopReading(first / fps, end / fps, mean, float(pelvis[first:end, 2].min()),
                                    layout.boxes[k], float(distances[k]),
                                    float(np.linalg.norm(boxes[k, :2] - mean[:2])),
                                    bool(sitting[first:end].mean() >= 0.5),
                                    seat_under(mean, layout)))
    return readings
