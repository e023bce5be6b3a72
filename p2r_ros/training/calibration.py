"""Calibration: whether a box's score means what it says, as a reliability table and its ECE.

A score is calibrated when, of all boxes scored about p, a share p are real objects. The node
publishes what scores at least its threshold, so an over-confident model publishes phantoms at a
rate the threshold does not promise. The table bins boxes by score and sets each bin's mean score
beside the share of its boxes that match a true object; the expected calibration error (ECE) is
the boxes-weighted mean gap between the two.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from p2r_ros.training import metrics
from p2r_ros.training.metrics import GroundTruth, ScoredBoxes, true_positives


@dataclass(frozen=True)
class ReliabilityBin:
    """The boxes scored in [low, high): how many, their mean score, the share that are real."""

    low: float
    high: float
    count: int
    mean_score: float
    hit_rate: float


@dataclass(frozen=True)
class Reliability:
    """A reliability table (empty bins left out) and its expected calibration error."""

    bins: tuple[ReliabilityBin, ...]
    ece: float

    def markdown(self) -> str:
        """The table as Markdown, ECE last."""
        rows = ['| score | boxes | mean score | share real |', '|---|---|---|---|']
        rows += [f'| {b.low:.1f}-{b.high:.1f} | {b.count} | {b.mean_score:.3f} | {b.hit_rate:.3f} |'
                 for b in self.bins]
        return '\n'.join(rows) + f'\n\nexpected calibration error: {self.ece:.3f}'


def reliability(scores: np.ndarray, hits: np.ndarray, num_bins: int = 10) -> Reliability:
    """Bin boxes by score into num_bins equal bins of [0, 1] (a score of 1 in the last)."""
    scores, hits = np.asarray(scores, dtype=np.float64), np.asarray(hits, dtype=bool)
    if scores.shape != hits.shape or scores.ndim != 1:
        raise ValueError(f'scores and hits must be two (N,) arrays, got {scores.shape} and {hits.shape}')
    if not len(scores):
        raise ValueError('no boxes to calibrate')
    if not ((scores >= 0.0) & (scores <= 1.0)).all():
        raise ValueError('scores must lie in [0, 1]')
    which = np.minimum((scores * num_bins).astype(int), num_bins - 1)
    bins, gap = [], 0.0
    for b in range(num_bins):
        mine = which == b
        if not mine.any():
            continue
        confidence, rate = float(scores[mine].mean()), float(hits[mine].mean())
        bins.append(ReliabilityBin(b / num_bins, (b + 1) / num_bins, int(mine.sum()), confidence, rate))
        gap += mine.sum() * abs(rate - confidence)
    return Reliability(tuple(bins), gap / len(scores))


def box_hits(detections: Sequence[ScoredBoxes], ground_truth: Sequence[GroundTruth], iou_threshold: float,
             class_agnostic: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(scores, hits) of every box of every sample: hit = it matches a true box (of its class,
    unless class_agnostic: then any object there counts, the question a phantom asks).
    """
    if len(detections) != len(ground_truth):
        raise ValueError(f'{len(detections)} detection samples for {len(ground_truth)} ground-truth samples')
    if class_agnostic:
        detections, ground_truth = metrics.class_agnostic(detections, ground_truth)
    hits = [true_positives(d, g, iou_threshold) for d, g in zip(detections, ground_truth, strict=True)]
    return (np.concatenate([d.scores for d in detections] or [np.zeros(0)]),
            np.concatenate(hits or [np.zeros(0, bool)]))
