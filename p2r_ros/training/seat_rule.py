"""The seat rule: a baseline with no learning, for every table that scores a learned model.

Wherever the pelvis stays below 0.75 m above the floor for a second, a 0.55 x 0.55 x 0.9 m chair
stands under it, facing where the hips face; where the torso lies horizontal there, a sofa lies
along the body. A box's score is the share of the window the person spent in it. On recordings of
real people sitting down this simple rule beats a P2R-Net trained on generated data alone, so a
learned model is only worth shipping where it beats the rule (docs/MODEL.md).

`SeatRule` has the Predictor's interface (predict, sample, predict_with_samples, warm_up, meta),
so every tool that scores or streams a Predictor runs the rule unchanged. It is deterministic:
each sampled layout is the one layout it has.
"""

from dataclasses import dataclass

import numpy as np

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.geometry import wrap_angle
from p2r_ros.core.layout import Layout, Prediction
from p2r_ros.core.skeleton import JOINT_INDEX, ROOT
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.preprocess import estimate_floor, fill_missing

_NECK, _LEFT_HIP, _RIGHT_HIP = JOINT_INDEX['neck'], JOINT_INDEX['left_hip'], JOINT_INDEX['right_hip']


@dataclass(frozen=True)
class SeatRuleConfig:
    """The rule's thresholds and box sizes (metres, seconds)."""

    max_pelvis_height: float = 0.75    # a standing pelvis is at 0.85-1.1 m, a seated one at 0.4-0.7 m
    min_duration_s: float = 1.0        # shorter dips are steps, stumbles or a bend to pick something up
    max_gap_s: float = 0.5             # a longer hole in the input ends a stay
    lying_angle_deg: float = 60.0      # a torso further than this from vertical lies horizontal
    merge_distance: float = 0.5        # stays of one kind whose pelvis means are nearer share a box
    chair_size: tuple[float, float, float] = (0.55, 0.55, 0.9)
    sofa_width: float = 0.9
    sofa_height: float = 0.8
    sofa_min_length: float = 1.6       # a sofa is at least this long, whatever the body's extent
    sofa_margin: float = 0.2           # added to the body's extent along its axis


@dataclass
class _Stay:
    """One run of frames with the pelvis low: where, how the body was turned, and for how long."""

    lying: bool
    pelvis_xy: np.ndarray   # (2,) mean pelvis position
    direction: np.ndarray   # (2,) summed unit vectors: where the hips face (chair) or the body axis (sofa)
    extent: tuple[float, float]  # lying: nearest and farthest body joint along the axis, from the pelvis
    seconds: float


class SeatRule:
    """Chairs under low pelvises and sofas under lying bodies; see the module docstring."""

    def __init__(self, config: SeatRuleConfig | None = None) -> None:
        self.config = config or SeatRuleConfig()
        self.meta = {'preset': 'seat_rule'}

    def warm_up(self, samples: int = 2) -> None:
        """Nothing to warm: the rule has no model (kept for the Predictor's interface)."""

    def predict(self, traj: Trajectory, floor: float | None = None,
                threshold: float | None = None) -> Layout:
        """The rule's layout of a window; `threshold` drops boxes scored below it (default: none)."""
        if not isinstance(traj, Trajectory):
            raise ValueError(f'expected a Trajectory, got {type(traj).__name__}')
        joints = fill_missing(traj.joints.astype(np.float64), traj.mask)
        floor = estimate_floor(joints) if floor is None else floor
        span = max(traj.duration_s, 1e-9)
        boxes, labels, scores = [], [], []
        for stay in self._merged(self._stays(joints, traj.mask, traj.times_s, floor)):
            score = min(stay.seconds / span, 1.0)
            if threshold is not None and score < threshold:
                continue
            boxes.append(self._sofa(stay, floor) if stay.lying else self._chair(stay, floor))
            labels.append(CLASS_INDEX['sofa' if stay.lying else 'chair'])
            scores.append(score)
        return Layout.from_arrays(np.array(boxes).reshape(-1, 7), labels, scores, traj.frame_id,
                                  int(traj.timestamps_ns[-1]))

    def predict_with_samples(self, traj: Trajectory, n: int = 10, seed: int = 0,
                             floor: float | None = None, threshold: float | None = None) -> Prediction:
        """The layout, and n copies of it as the samples (the rule has no uncertainty to draw)."""
        ml = self.predict(traj, floor, threshold)
        return Prediction(ml=ml, samples=(ml,) * n)

    def sample(self, traj: Trajectory, n: int = 10, seed: int = 0, floor: float | None = None,
               threshold: float | None = None) -> list[Layout]:
        """The layout, n times over."""
        return list(self.predict_with_samples(traj, n, seed, floor, threshold).samples)

    def _stays(self, joints: np.ndarray, mask: np.ndarray, times: np.ndarray, floor: float) -> list[_Stay]:
        c = self.config
        seen = mask[:, ROOT] & mask[:, _NECK]
        low = seen & (joints[:, ROOT, 2] - floor < c.max_pelvis_height)
        torso = joints[:, _NECK] - joints[:, ROOT]
        lying = np.abs(torso[:, 2]) < np.cos(np.radians(c.lying_angle_deg)) * np.linalg.norm(torso, axis=1)
        stays, start = [], None
        for i in range(len(times) + 1):
            if i < len(times) and low[i] and (start is None or times[i] - times[i - 1] <= c.max_gap_s):
                start = i if start is None else start
                continue
            if start is not None and times[i - 1] - times[start] >= c.min_duration_s:
                stays.append(self._stay(joints[start:i], lying[start:i], times[i - 1] - times[start]))
            start = i if i < len(times) and low[i] else None
        return stays

    @staticmethod
    def _stay(joints: np.ndarray, lying: np.ndarray, seconds: float) -> _Stay:
        pelvis = joints[:, ROOT, :2].mean(axis=0)
        if lying.mean() > 0.5:
            axis = joints[lying][:, _NECK, :2] - joints[lying][:, ROOT, :2]
            axis /= np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-9)
            direction = axis.sum(axis=0)
            unit = direction / max(float(np.linalg.norm(direction)), 1e-9)
            along = (joints[:, :, :2] - pelvis) @ unit
            return _Stay(True, pelvis, direction, (float(along.min()), float(along.max())), seconds)
        left = joints[:, _LEFT_HIP, :2] - joints[:, _RIGHT_HIP, :2]
        facing = np.stack([left[:, 1], -left[:, 0]], axis=1)  # REP 103: forward is left turned by -90 deg
        facing /= np.maximum(np.linalg.norm(facing, axis=1, keepdims=True), 1e-9)
        return _Stay(False, pelvis, facing.sum(axis=0), (0.0, 0.0), seconds)

    def _merged(self, stays: list[_Stay]) -> list[_Stay]:
        """Stays of one kind at one spot (sitting down twice on the same chair) as one stay."""
        merged: list[_Stay] = []
        for stay in stays:
            near = next((m for m in merged if m.lying == stay.lying and np.linalg.norm(
                m.pelvis_xy - stay.pelvis_xy) < self.config.merge_distance), None)
            if near is None:
                merged.append(stay)
                continue
            total = near.seconds + stay.seconds
            near.pelvis_xy = (near.pelvis_xy * near.seconds + stay.pelvis_xy * stay.seconds) / total
            near.direction = near.direction + stay.direction
            near.extent = (min(near.extent[0], stay.extent[0]), max(near.extent[1], stay.extent[1]))
            near.seconds = total
        return merged

    def _chair(self, stay: _Stay, floor: float) -> np.ndarray:
        length, width, height = self.config.chair_size
        yaw = float(np.arctan2(stay.direction[1], stay.direction[0]))
        return np.array([*stay.pelvis_xy, floor + height / 2.0, length, width, height, yaw])

    def _sofa(self, stay: _Stay, floor: float) -> np.ndarray:
        c = self.config
        yaw = float(np.arctan2(stay.direction[1], stay.direction[0]))
        near, far = stay.extent
        length = max(far - near + c.sofa_margin, c.sofa_min_length)
        centre = stay.pelvis_xy + (near + far) / 2.0 * np.array([np.cos(yaw), np.sin(yaw)])
        return np.array([*centre, floor + c.sofa_height / 2.0, length, c.sofa_width, c.sofa_height,
                         wrap_angle(yaw)])
