"""Calibration: whether a box's score means what it says, as a reliability table and its ECE.

A score is calibrated when, of all boxes scored about p, a share p are real objects. The node
publishes what scores at least its threshold, so an over-confident model publishes phantoms at a
rate the threshold does not promise. The table bins boxes by score and sets each bin's mean score
beside the share of its boxes that match a true object; the expected calibration error (ECE) is
the boxes-weighted mean gap between the two. `fit_calibration` fits the logistic map of the
objectness that `p2r calibrate` writes into a checkpoint's decode settings.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from p2r_ros.model.decode import Detections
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


def slot_hits(detections: Sequence[Detections], ground_truth: Sequence[GroundTruth],
              iou_threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """(objectness, hits) of every proposal slot that decoding kept, once per slot (evaluate
    mode emits a copy per class): box_hits of the slots scored by their objectness, whatever
    their class. What the objectness calibration is fitted to.
    """
    slots = []
    for det in detections:
        _, first = np.unique(det.slots, return_index=True)
        slots.append(ScoredBoxes(det.boxes[first], det.labels[first], det.objectness[first]))
    return box_hits(slots, ground_truth, iou_threshold, class_agnostic=True)


def _logit_design(p: np.ndarray) -> np.ndarray:
    """(N, 2) [logit(p), 1] of scores clipped off 0 and 1: the logistic map's inputs."""
    clipped = np.clip(p, 1e-6, 1 - 1e-6)
    return np.column_stack([np.log(clipped) - np.log1p(-clipped), np.ones_like(clipped)])


def _log_loss_sum(design: np.ndarray, hits: np.ndarray, params: np.ndarray) -> float:
    z = design @ params
    return float(np.sum(np.logaddexp(0.0, z) - hits * z))


def mean_log_loss(p: np.ndarray, hits: np.ndarray, scale: float = 1.0, shift: float = 0.0) -> float:
    """The mean negative log-likelihood of hits under sigmoid(scale * logit(p) + shift): what
    fit_calibration minimises, so the fitted map's is never above the identity's (1, 0).
    """
    p, hits = np.asarray(p, dtype=np.float64), np.asarray(hits, dtype=np.float64)
    return _log_loss_sum(_logit_design(p), hits, np.array([scale, shift])) / max(len(p), 1)


def fit_calibration(p: np.ndarray, hits: np.ndarray, iterations: int = 50) -> tuple[float, float]:
    """(scale, shift) of the logistic map sigmoid(scale * logit(p) + shift) that best predicts
    hits from p (maximum likelihood, Newton's method; Platt scaling on the logit).

    The map is monotone, so it reorders nothing: AP is unchanged, and only what a score means,
    and so which boxes pass a threshold, moves.
    """
    p, hits = np.asarray(p, dtype=np.float64), np.asarray(hits, dtype=np.float64)
    if p.shape != hits.shape or p.ndim != 1 or len(p) < 2:
        raise ValueError(f'need two (N,) arrays with N >= 2, got {p.shape} and {hits.shape}')
    if hits.min() == hits.max():
        raise ValueError('calibration needs boxes that are real and boxes that are not')
    design = _logit_design(p)

    def nll(params: np.ndarray) -> float:
        return _log_loss_sum(design, hits, params)

    params = np.array([1.0, 0.0])
    for _ in range(iterations):  # Newton's method, each step halved until the likelihood rises
        q = 0.5 * (1.0 + np.tanh(0.5 * (design @ params)))
        gradient = design.T @ (hits - q)
        hessian = design.T @ (design * (q * (1 - q))[:, None]) + 1e-6 * np.eye(2)
        step = np.linalg.solve(hessian, gradient)
        current = nll(params)
        while nll(params + step) > current and np.abs(step).max() > 1e-12:
            step = step / 2.0
        params = params + step
        if np.abs(step).max() < 1e-10:
            break
    if not params[0] > 0.0:
        raise ValueError(f'the fitted scale {params[0]:.3g} is not positive: these scores do not '
                         'rank real boxes above the others')
    return float(params[0]), float(params[1])
