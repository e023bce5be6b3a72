"""How well predicted layouts match the truth: VOC AP and mAP, MMD over hypotheses, and TMD.

Definitions, with the places where p2r_ros deliberately departs from the official code
(docs/DEPARTURES.md):

- **AP** (average_precision): per class, the detections of the whole test set are pooled and sorted
  by score (ties keep sample order, then detection order). Within its sample a detection is a true
  positive when its oriented IoU (geometry.box_iou) with the best *still unmatched* ground-truth
  box of its class is strictly greater than the threshold; that box is then used up, so a second
  hit on it is a false positive. AP is the VOC 2010+ all-point area under the monotone precision
  envelope (voc_ap). The official code instead compares against the best box overall and calls
  the hit a false positive if that box is taken; the two only differ when one detection clears
  the threshold against two boxes of its class, which cannot happen at IoU 0.5 unless those
  boxes overlap each other.
- **mAP**: the mean AP over the classes that have at least one ground-truth box in the test set;
  the others are left out rather than averaged in as NaN. Results are keyed by class name, so
  the official misalignment between its class list and its results (§5.1, §8.2 item 11) cannot
  occur. Reported at AP_IOU_THRESHOLDS, 0.25 and 0.5.
- **MMD** (minimal matching distance, here a best mAP over N hypotheses): p2r_ros reports
  mmd_whole_run as "MMD", the official definition (the best dataset-level mAP of N whole runs),
  so that numbers compare with the paper. mmd_best_of_n, reported beside it, picks a hypothesis
  per sequence, the one whose detections match the most ground-truth boxes at the threshold
  (ties go to the lower hypothesis index), and scores the selected set. It is the per-sample
  reading of the paper's wording; it usually beats mmd_whole_run but need not, since AP also
  weighs the false positives that the chosen hypotheses bring along.
- **TMD** (total mutual diversity): per (sample, proposal slot) that survived in at least one
  hypothesis, (1 + H) * (1 + shape_var), with H the base-2 entropy of the slot's labels across the
  hypotheses where it appears and shape_var the mean over those hypotheses of the summed mean
  corner distance to all of them; TMD is the mean over slots, at least 1, and exactly 1 when
  every slot's hypotheses agree.
- **mAP interval** (map_interval): a test set of a few hundred sequences gives an mAP that another
  draw of the same kind of data would move by points, so `p2r evaluate` reports the central
  interval of mAP over test sets drawn from the samples with replacement (a percentile
  bootstrap: whole samples are drawn, since boxes of one sample are matched together, and whole
  rooms where the samples say which room they are in, since sequences of one room share its
  furniture).
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from p2r_ros.core.checks import require_count
from p2r_ros.core.classes import CLASSES, NUM_CLASSES
from p2r_ros.core.geometry import BOX_DIM, box_corners, box_iou, check_boxes, check_iou_threshold

AP_IOU_THRESHOLDS: tuple[float, ...] = (0.25, 0.5)
_RESAMPLE_CHUNK = 100  # test sets scored in one pass by resampled_maps: bounds its arrays' size


def _as_boxes(boxes: np.ndarray, name: str) -> np.ndarray:
    """check_boxes, but an empty list of any shape is zero boxes, and one bare box is an error."""
    if np.size(boxes) == 0:
        return np.zeros((0, BOX_DIM))
    if np.ndim(boxes) != 2:
        raise ValueError(f'{name} must have shape (N, {BOX_DIM}), got {np.shape(boxes)}')
    return check_boxes(boxes, name)


def _as_ids(values: np.ndarray, count: int, name: str, upper: int | None) -> np.ndarray:
    """(count,) int64 ids in [0, upper), or a ValueError naming what is wrong."""
    arr = np.asarray(values)
    if arr.size == 0:
        arr = arr.astype(np.int64)
    if arr.shape != (count,):
        raise ValueError(f'{name} must have shape ({count},), got {arr.shape}')
    if arr.dtype.kind not in 'iu':
        raise ValueError(f'{name} must be integers, got dtype {arr.dtype}')
    arr = arr.astype(np.int64)
    if (arr < 0).any() or (upper is not None and (arr >= upper).any()):
        bound = f'[0, {upper})' if upper is not None else 'non-negative'
        raise ValueError(f'{name} must be {bound}, got values {np.unique(arr).tolist()}')
    return arr


def _as_scores(values: np.ndarray, count: int, name: str) -> np.ndarray:
    arr = np.asarray(values, dtype=np.float64)
    if arr.size == 0:
        arr = arr.reshape(0)
    if arr.shape != (count,):
        raise ValueError(f'{name} must have shape ({count},), got {arr.shape}')
    if not np.isfinite(arr).all():
        raise ValueError(f'{name} contain NaN or infinite values')
    return arr


@dataclass(frozen=True)
class ScoredBoxes:
    """One sample's detections: boxes (N, 7), labels (N,) ids into CLASSES, scores (N,).

    Validated and converted on construction, so everything downstream can trust the arrays.
    """

    boxes: np.ndarray
    labels: np.ndarray
    scores: np.ndarray

    def __post_init__(self) -> None:
        """Check shapes, values and class ids once, here."""
        boxes = _as_boxes(self.boxes, 'detection boxes')
        object.__setattr__(self, 'boxes', boxes)
        object.__setattr__(self, 'labels',
                           _as_ids(self.labels, len(boxes), 'detection labels', NUM_CLASSES))
        object.__setattr__(self, 'scores', _as_scores(self.scores, len(boxes), 'detection scores'))


@dataclass(frozen=True)
class GroundTruth:
    """One sample's true objects: boxes (K, 7) and labels (K,) ids into CLASSES."""

    boxes: np.ndarray
    labels: np.ndarray

    def __post_init__(self) -> None:
        """Check shapes, values and class ids once, here."""
        boxes = _as_boxes(self.boxes, 'ground-truth boxes')
        object.__setattr__(self, 'boxes', boxes)
        object.__setattr__(self, 'labels',
                           _as_ids(self.labels, len(boxes), 'ground-truth labels', NUM_CLASSES))


@dataclass(frozen=True)
class ClassResult:
    """One class's score: AP, recall after all detections, and the counts behind them."""

    ap: float
    recall: float
    num_gt: int
    num_detections: int
    num_tp: int


@dataclass(frozen=True)
class DetectionResult:
    """Scores at one IoU threshold; per_class holds only classes with ground truth, CLASSES order."""

    iou_threshold: float
    per_class: dict[str, ClassResult]
    mean_ap: float
    mean_recall: float


@dataclass(frozen=True)
class MMDResult:
    """A best-of-N score: the chosen detections' result and which hypothesis each sample used."""

    result: DetectionResult
    selection: np.ndarray  # (S,) hypothesis index per sample

    @property
    def mean_ap(self) -> float:
        """The MMD value itself, the mAP of the selected detections."""
        return self.result.mean_ap


@dataclass(frozen=True)
class SlotPrediction:
    """One hypothesis of one sample as TMD sees it: surviving proposal slots (n,), boxes, labels.

    Slot ids index the model's proposals, which are the same clusters in every hypothesis, so
    they are what ties a box in one hypothesis to its counterparts in the others.
    """

    slots: np.ndarray
    boxes: np.ndarray
    labels: np.ndarray

    def __post_init__(self) -> None:
        """Check shapes, values and that no slot appears twice in one hypothesis."""
        boxes = _as_boxes(self.boxes, 'slot boxes')
        slots = _as_ids(self.slots, len(boxes), 'slot ids', None)
        if len(np.unique(slots)) != len(slots):
            raise ValueError('slot ids repeat within one hypothesis')
        object.__setattr__(self, 'boxes', boxes)
        object.__setattr__(self, 'slots', slots)
        object.__setattr__(self, 'labels', _as_ids(self.labels, len(boxes), 'slot labels',
                                                   NUM_CLASSES))


def voc_ap(recall: np.ndarray, precision: np.ndarray) -> float:
    """VOC 2010+ all-point AP: the area under the precision envelope, max precision to the right.

    recall and precision are the curve after each detection in score order; an empty curve
    (no detections) has AP 0.
    """
    rec = np.asarray(recall, dtype=np.float64)
    prec = np.asarray(precision, dtype=np.float64)
    if rec.ndim != 1 or rec.shape != prec.shape:
        raise ValueError(f'recall and precision must be equal-length 1-D arrays, got '
                         f'{rec.shape} and {prec.shape}')
    if not (np.isfinite(rec).all() and np.isfinite(prec).all()):
        raise ValueError('recall or precision contain NaN or infinite values')
    if ((rec < 0) | (rec > 1) | (prec < 0) | (prec > 1)).any():
        raise ValueError('recall and precision must lie in [0, 1]')
    if (np.diff(rec) < 0).any():
        raise ValueError('recall must be non-decreasing')
    envelope = np.maximum.accumulate(np.concatenate([prec, [0.0]])[::-1])[::-1]
    steps = np.diff(np.concatenate([[0.0], rec]))
    return float(np.sum(steps * envelope[:-1]))


def _check_samples(detections: Sequence[ScoredBoxes],
                   ground_truth: Sequence[GroundTruth]) -> None:
    if len(ground_truth) == 0:
        raise ValueError('ground_truth holds no samples')
    if len(detections) != len(ground_truth):
        raise ValueError(f'{len(detections)} detection samples for {len(ground_truth)} '
                         'ground-truth samples')
    if not all(isinstance(d, ScoredBoxes) for d in detections):
        raise ValueError('every detection sample must be a ScoredBoxes')
    if not all(isinstance(g, GroundTruth) for g in ground_truth):
        raise ValueError('every ground-truth sample must be a GroundTruth')
    if sum(len(g.labels) for g in ground_truth) == 0:
        raise ValueError('ground_truth holds no boxes, so mAP is undefined')


def _class_ious(det: ScoredBoxes, gt: GroundTruth) -> np.ndarray:
    """(N, K) IoU of each detection with each ground-truth box of the same class, -1 elsewhere."""
    ious = np.full((len(det.labels), len(gt.labels)), -1.0)
    for c in np.unique(gt.labels):
        rows, cols = np.flatnonzero(det.labels == c), np.flatnonzero(gt.labels == c)
        if len(rows):
            ious[np.ix_(rows, cols)] = box_iou(det.boxes[rows], gt.boxes[cols])
    return ious


def _match(det: ScoredBoxes, ious: np.ndarray, thr: float) -> np.ndarray:
    """(N,) true-positive flags from greedy matching in score order within one sample."""
    tp = np.zeros(len(det.scores), dtype=bool)
    matched = np.zeros(ious.shape[1], dtype=bool)
    order = np.argsort(-det.scores, kind='stable')
    for d in order[ious[order].max(axis=1, initial=-1.0) > thr]:
        row = np.where(matched, -1.0, ious[d])
        best = int(np.argmax(row))
        if row[best] > thr:
            tp[d] = matched[best] = True
    return tp


def class_agnostic(detections: Sequence[ScoredBoxes], ground_truth: Sequence[GroundTruth],
                   ) -> tuple[list[ScoredBoxes], list[GroundTruth]]:
    """The same boxes with one class for all: scores whether something is there, whatever it is
    called (the question a phantom box and a seat rule ask).
    """
    return ([ScoredBoxes(d.boxes, np.zeros(len(d.boxes), int), d.scores) for d in detections],
            [GroundTruth(g.boxes, np.zeros(len(g.boxes), int)) for g in ground_truth])


def true_positives(det: ScoredBoxes, gt: GroundTruth, iou_threshold: float) -> np.ndarray:
    """(N,) whether each detection of one sample matches a true box of its class, matched greedily
    in score order as AP matches them: what a calibration table scores each box's confidence by.
    """
    return _match(det, _class_ious(det, gt), check_iou_threshold(iou_threshold))


def _summarise(detections: Sequence[ScoredBoxes], ground_truth: Sequence[GroundTruth],
               tps: Sequence[np.ndarray], thr: float) -> DetectionResult:
    """Pool the matched detections of all samples into per-class curves, AP and mAP."""
    labels = np.concatenate([d.labels for d in detections])
    scores = np.concatenate([d.scores for d in detections])
    tp = np.concatenate(tps)
    num_gt = np.bincount(np.concatenate([g.labels for g in ground_truth]),
                         minlength=NUM_CLASSES)
    per_class = {}
    for c in np.flatnonzero(num_gt):
        mine = labels == c
        hits = tp[mine][np.argsort(-scores[mine], kind='stable')]
        cum = np.cumsum(hits)
        recall = cum / num_gt[c]
        precision = cum / np.arange(1, len(hits) + 1)
        per_class[CLASSES[c]] = ClassResult(
            ap=voc_ap(recall, precision), recall=float(recall[-1]) if len(hits) else 0.0,
            num_gt=int(num_gt[c]), num_detections=len(hits), num_tp=int(cum[-1]) if len(hits) else 0)
    return DetectionResult(
        iou_threshold=thr, per_class=per_class,
        mean_ap=float(np.mean([r.ap for r in per_class.values()])),
        mean_recall=float(np.mean([r.recall for r in per_class.values()])))


def evaluate(detections: Sequence[ScoredBoxes], ground_truth: Sequence[GroundTruth],
             iou_thresholds: Sequence[float] = AP_IOU_THRESHOLDS) -> dict[float, DetectionResult]:
    """average_precision at several thresholds, computing the IoUs, the costly part, only once."""
    _check_samples(detections, ground_truth)
    thresholds = [check_iou_threshold(t) for t in iou_thresholds]
    ious = [_class_ious(d, g) for d, g in zip(detections, ground_truth, strict=True)]
    results = {}
    for thr in thresholds:
        tps = [_match(d, iou, thr) for d, iou in zip(detections, ious, strict=True)]
        results[thr] = _summarise(detections, ground_truth, tps, thr)
    return results


def average_precision(detections: Sequence[ScoredBoxes], ground_truth: Sequence[GroundTruth],
                      iou_threshold: float) -> DetectionResult:
    """Per-class VOC AP, final recall and mAP over a test set (one ScoredBoxes per GroundTruth)."""
    thr = check_iou_threshold(iou_threshold)
    return evaluate(detections, ground_truth, (thr,))[thr]


def resampled_maps(detections: Sequence[ScoredBoxes], ground_truth: Sequence[GroundTruth],
                   iou_threshold: float, weights: np.ndarray) -> np.ndarray:
    """(R,) mAP of R test sets that hold sample s weights[r, s] times (a row of ones: the test
    set itself).

    A sample's matches do not depend on the others, so they are taken once for all R; a sample
    held k times then weighs its detections and true boxes k times in the pooled curves, which
    is the AP of the test set with k copies of it.
    """
    _check_samples(detections, ground_truth)
    thr = check_iou_threshold(iou_threshold)
    weights = np.asarray(weights, dtype=np.float64)
    if weights.ndim != 2 or weights.shape[1] != len(ground_truth) or (weights < 0).any():
        raise ValueError(f'weights must be (R, {len(ground_truth)}) non-negative counts, '
                         f'got shape {weights.shape}')
    tp = np.concatenate([true_positives(d, g, thr) for d, g in zip(detections, ground_truth,
                                                                    strict=True)])
    owner = np.concatenate([np.full(len(d.labels), s) for s, d in enumerate(detections)])
    labels = np.concatenate([d.labels for d in detections])
    scores = np.concatenate([d.scores for d in detections])
    true_boxes = np.stack([np.bincount(g.labels, minlength=NUM_CLASSES) for g in ground_truth])
    by_class = [(c, mine[np.argsort(-scores[mine], kind='stable')])
                for c in np.flatnonzero(true_boxes.sum(axis=0))
                for mine in [np.flatnonzero(labels == c)]]
    return np.concatenate([  # in chunks of rows: each holds (chunk, detections of a class) arrays
        _weighted_maps(weights[k:k + _RESAMPLE_CHUNK], tp, owner, true_boxes, by_class)
        for k in range(0, len(weights), _RESAMPLE_CHUNK)])


def _weighted_maps(weights: np.ndarray, tp: np.ndarray, owner: np.ndarray, true_boxes: np.ndarray,
                   by_class: list[tuple[int, np.ndarray]]) -> np.ndarray:
    """(R,) mAP of the pooled curves with every detection and true box weighed by its sample's
    weight: tp and owner per detection, true_boxes (S, classes), each class's detections in
    score order.
    """
    true_counts = weights @ true_boxes  # (R, classes)
    aps = np.full(true_counts.shape, np.nan)
    for c, mine in by_class:
        held = weights[:, owner[mine]]  # (R, n): each detection as many times as its sample
        hits = np.cumsum(held * tp[mine], axis=1)
        with np.errstate(invalid='ignore', divide='ignore'):
            precision = np.nan_to_num(hits / np.cumsum(held, axis=1))
            recall = hits / true_counts[:, c:c + 1]
        envelope = np.maximum.accumulate(precision[:, ::-1], axis=1)[:, ::-1]
        steps = np.diff(recall, axis=1, prepend=0.0)
        present = true_counts[:, c] > 0
        aps[present, c] = np.sum(steps * envelope, axis=1)[present]
    return np.nanmean(aps, axis=1)


def map_interval(detections: Sequence[ScoredBoxes], ground_truth: Sequence[GroundTruth],
                 iou_threshold: float, level: float = 0.9, resamples: int = 1000, seed: int = 0,
                 groups: Sequence | None = None) -> tuple[float, float]:
    """The central `level` interval of mAP over `resamples` test sets drawn from these samples
    with replacement (percentile bootstrap; seeded, so a report is reproducible).

    With `groups` (one label per sample, e.g. its room) whole groups are drawn, as many as there
    are: samples of one room share its furniture, so their scores move together, and an interval
    that drew them one by one would be too narrow for another draw of rooms.
    """
    if not 0 < level < 1:
        raise ValueError(f'level must lie in (0, 1), got {level!r}')
    require_count(resamples, 'resamples')
    _check_samples(detections, ground_truth)
    if groups is None:
        groups = np.arange(len(ground_truth))
    if len(groups) != len(ground_truth):
        raise ValueError(f'{len(groups)} groups for {len(ground_truth)} samples')
    _, member = np.unique(np.asarray(groups), return_inverse=True)
    count = member.max() + 1
    draws = np.random.default_rng(seed).multinomial(count, np.full(count, 1 / count), size=resamples)
    maps = resampled_maps(detections, ground_truth, iou_threshold, draws[:, member])
    low, high = np.quantile(maps, [(1 - level) / 2, (1 + level) / 2])
    return float(low), float(high)


def _check_hypotheses(hypotheses: Sequence[Sequence[ScoredBoxes]],
                      ground_truth: Sequence[GroundTruth]) -> None:
    if len(hypotheses) == 0:
        raise ValueError('hypotheses is empty; MMD needs at least one')
    for h, run in enumerate(hypotheses):
        if len(run) != len(ground_truth):
            raise ValueError(f'hypothesis {h} has {len(run)} samples for {len(ground_truth)} '
                             'ground-truth samples')


def _matched_runs(hypotheses: Sequence[Sequence[ScoredBoxes]],
                  ground_truth: Sequence[GroundTruth], thr: float) -> list[list[np.ndarray]]:
    """True-positive flags per hypothesis and sample; matching never crosses samples."""
    _check_hypotheses(hypotheses, ground_truth)
    for run in hypotheses:
        _check_samples(run, ground_truth)
    return [[_match(d, _class_ious(d, g), thr) for d, g in zip(run, ground_truth, strict=True)]
            for run in hypotheses]


def mmd_whole_run(hypotheses: Sequence[Sequence[ScoredBoxes]],
                  ground_truth: Sequence[GroundTruth], iou_threshold: float = 0.5) -> MMDResult:
    """The official MMD: the best dataset-level mAP among N whole runs; ties go to the first run.

    hypotheses[h][s] is hypothesis h's detections for sample s.
    """
    thr = check_iou_threshold(iou_threshold)
    tps = _matched_runs(hypotheses, ground_truth, thr)
    results = [_summarise(run, ground_truth, t, thr) for run, t in zip(hypotheses, tps,
                                                                        strict=True)]
    best = int(np.argmax([r.mean_ap for r in results]))
    return MMDResult(result=results[best], selection=np.full(len(ground_truth), best))


def mmd_best_of_n(hypotheses: Sequence[Sequence[ScoredBoxes]],
                  ground_truth: Sequence[GroundTruth], iou_threshold: float = 0.5) -> MMDResult:
    """Per-sample best of N: each sample takes its hypothesis with the most matched GT boxes.

    Ties go to the lower hypothesis index; the selected detections are then scored as one set.
    A sample's matches depend only on its own detections, so they are the same here as in the
    pooled evaluation of the selected set.
    """
    thr = check_iou_threshold(iou_threshold)
    tps = _matched_runs(hypotheses, ground_truth, thr)
    counts = np.array([[int(t.sum()) for t in run] for run in tps])  # (H, S)
    selection = np.argmax(counts, axis=0)
    chosen = [hypotheses[h][s] for s, h in enumerate(selection)]
    chosen_tps = [tps[h][s] for s, h in enumerate(selection)]
    return MMDResult(result=_summarise(chosen, ground_truth, chosen_tps, thr),
                     selection=selection)


def _slot_diversity(labels: np.ndarray, corners: np.ndarray) -> float:
    """(1 + H) * (1 + shape_var) of one slot's m appearances: labels (m,), corners (m, 8, 3)."""
    _, counts = np.unique(labels, return_counts=True)
    p = counts / counts.sum()
    entropy = float(-(p * np.log2(p)).sum())
    dist = np.linalg.norm(corners[:, None] - corners[None], axis=-1).mean(axis=-1)  # (m, m)
    shape_var = float(dist.sum(axis=1).mean())
    return (1.0 + entropy) * (1.0 + shape_var)


def total_mutual_diversity(samples: Sequence[Sequence[SlotPrediction]]) -> float:
    """Mean TMD over every (sample, slot) that survived in at least one hypothesis.

    samples[s][h] is hypothesis h of sample s; every sample needs the same number of hypotheses.
    Corners pair up by index (geometry.box_corners order), as in the official code, so a box
    turned by pi counts as different even though it covers the same space.
    """
    if len(samples) == 0:
        raise ValueError('samples is empty; TMD needs at least one sample')
    n_hyp = len(samples[0])
    if n_hyp == 0:
        raise ValueError('sample 0 has an empty hypothesis list')
    values = []
    for s, hyps in enumerate(samples):
        if len(hyps) != n_hyp:
            raise ValueError(f'sample {s} has {len(hyps)} hypotheses, sample 0 has {n_hyp}')
        if not all(isinstance(h, SlotPrediction) for h in hyps):
            raise ValueError(f'every hypothesis of sample {s} must be a SlotPrediction')
        slots = np.concatenate([h.slots for h in hyps])
        if len(slots) == 0:
            continue
        labels = np.concatenate([h.labels for h in hyps])
        corners = box_corners(np.concatenate([h.boxes for h in hyps]))
        order = np.argsort(slots, kind='stable')
        groups = np.split(order, np.flatnonzero(np.diff(slots[order])) + 1)
        values.extend(_slot_diversity(labels[g], corners[g]) for g in groups)
    if not values:
        raise ValueError('no proposal slot survived in any hypothesis, so TMD is undefined')
    return float(np.mean(values))
