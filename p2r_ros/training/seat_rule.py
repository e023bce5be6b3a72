"""The seat rule: a baseline with no learning, for every table that scores a learned model.

Wherever the pelvis stays below 0.75 m above the floor for a second, a 0.55 x 0.55 x 0.9 m chair
stands under it, facing where the hips face; where the torso lies horizontal there, a sofa lies
along the body. A box's score is the share of the window the person spent in it. On recordings of
real people sitting down this simple rule beats a P2R-Net trained on generated data alone, so a
learned model is only worth shipping where it beats the rule (docs/MODEL.md). The boxes are drawn
as p2r_ros.model.seats draws the seats that decoding adds under a resting body.

`SeatRule` has the Predictor's interface (predict, sample, predict_with_samples, predict_many,
warm_up, meta), so every tool that scores or streams a Predictor runs the rule unchanged. It is
deterministic: each sampled layout is the one layout it has.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.layout import Layout, Prediction
from p2r_ros.core.skeleton import ROOT
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.preprocess import estimate_floor, fill_missing
from p2r_ros.model.posture import TRUNK_TOPS
from p2r_ros.model.seats import (
    CHAIR_SIZE,
    LYING_ANGLE_DEG,
    SOFA_HEIGHT,
    SOFA_MARGIN,
    SOFA_MIN_LENGTH,
    SOFA_WIDTH,
    Stay,
    chair_box,
    lying_frames,
    sofa_box,
    stay_of,
)


@dataclass(frozen=True)
class SeatRuleConfig:
    """The rule's thresholds and box sizes (metres, seconds)."""

    max_pelvis_height: float = 0.75    # a standing pelvis is at 0.85-1.1 m, a seated one at 0.4-0.7 m
    min_duration_s: float = 1.0        # shorter dips are steps, stumbles or a bend to pick something up
    max_gap_s: float = 0.5             # a longer hole in the input ends a stay
    lying_angle_deg: float = LYING_ANGLE_DEG  # a torso further than this from vertical lies
    merge_distance: float = 0.5        # stays of one kind whose pelvis means are nearer share a box
    chair_size: tuple[float, float, float] = CHAIR_SIZE
    sofa_width: float = SOFA_WIDTH
    sofa_height: float = SOFA_HEIGHT
    sofa_min_length: float = SOFA_MIN_LENGTH  # a sofa is at least this long, whatever the body's extent
    sofa_margin: float = SOFA_MARGIN   # added to the body's extent along its axis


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
        floor = estimate_floor(joints, traj.mask) if floor is None else floor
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

    def predict_many(self, trajs: Sequence[Trajectory], floors: Sequence[float | None] | None = None,
                     samples: int = 0, seed: int = 0,
                     threshold: float | None = None) -> list[Prediction]:
        """Each window's prediction in turn (what offline processing and the node's stream call)."""
        floors = [None] * len(trajs) if floors is None else list(floors)
        if len(floors) != len(trajs):
            raise ValueError(f'floors: expected one per window ({len(trajs)}), got {len(floors)}')
        return [self.predict_with_samples(traj, samples, seed, floor, threshold)
                for traj, floor in zip(trajs, floors, strict=True)]

    def _stays(self, joints: np.ndarray, mask: np.ndarray, times: np.ndarray, floor: float) -> list[Stay]:
        c = self.config
        # The trunk as posture takes it: up to the neck, or the spine's top or the head for a
        # source without a neck (the filled-in joints then put the neck on the trunk's line).
        seen = mask[:, ROOT] & mask[:, TRUNK_TOPS].any(axis=1)
        low = seen & (joints[:, ROOT, 2] - floor < c.max_pelvis_height)
        lying = lying_frames(joints, c.lying_angle_deg)
        stays, start = [], None
        for i in range(len(times) + 1):
            if i < len(times) and low[i] and (start is None or times[i] - times[i - 1] <= c.max_gap_s):
                start = i if start is None else start
                continue
            if start is not None and times[i - 1] - times[start] >= c.min_duration_s:
                stays.append(stay_of(joints[start:i], lying[start:i], times[i - 1] - times[start]))
            start = i if i < len(times) and low[i] else None
        return stays

    def _merged(self, stays: list[Stay]) -> list[Stay]:
        """Stays of one kind at one spot (sitting down twice on the same chair) as one stay."""
        merged: list[Stay] = []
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

    def _chair(self, stay: Stay, floor: float) -> np.ndarray:
        return chair_box(stay, floor, self.config.chair_size)

    def _sofa(self, stay: Stay, floor: float) -> np.ndarray:
        c = self.config
        return sofa_box(stay, floor, c.sofa_width, c.sofa_height, c.sofa_min_length, c.sofa_margin)
