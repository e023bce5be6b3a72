"""Scoring the scene map of a long recording against everything the person used in it.

A window's layout can only find what was used within its window; the scene map should find all
of it by the end, keep one object per piece of furniture, and keep its id when the person comes
back. So the final map is scored against every object used during the recording (mAP at IoU 0.25
and 0.5, object recall at 0.25), beside each window's layout against the objects used within that
window and against all; duplicates count the map's extra objects of a true one's class on it; an
id switch is a true object found under another id than at its previous visit.

The figures here are pure arrays; bags/map_replay.py records a recording's windows once and
rebuilds the map from them, so map settings are tuned without inference.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from p2r_ros.core.geometry import box_iou
from p2r_ros.training import metrics
from p2r_ros.training.data import Sample

MATCH_IOU = 0.25  # IoU at which a box finds a true object (recall, duplicates, ids)
VISIT_GAP_S = 10.0  # uses of one object this far apart are two visits (the map's revisit_s)


@dataclass(frozen=True)
class Truth:
    """The objects a recording's person used: boxes (K, 7), class ids (K,), and per object the
    frames of its use (active_item), whose stamps say when it was used.
    """

    boxes: np.ndarray
    labels: np.ndarray
    use_frames: tuple[np.ndarray, ...]

    @classmethod
    def of_sample(cls, sample: Sample) -> 'Truth':
        """A generated sample's targets, each with the frames it is the active item in."""
        return cls(sample.target_boxes, sample.target_class_ids,
                   tuple(np.flatnonzero(sample.active_item == i) for i in sample.target_items))

    def used_within(self, first: int, end: int) -> np.ndarray:
        """Indices of the objects used in frames [first, end)."""
        return np.array([k for k, frames in enumerate(self.use_frames)
                         if ((frames >= first) & (frames < end)).any()], dtype=np.int64)

    def visits(self, k: int, fps: float, gap_s: float = VISIT_GAP_S) -> list[tuple[int, int]]:
        """(first, last) frames of each visit to object k: its uses split where gap_s passes."""
        frames = self.use_frames[k]
        if not len(frames):
            return []
        cuts = np.flatnonzero(np.diff(frames) > gap_s * fps) + 1
        return [(int(run[0]), int(run[-1])) for run in np.split(frames, cuts)]


@dataclass(frozen=True)
class Score:
    """Detections against true objects: mAP at IoU 0.25 and 0.5 (over the classes present) and
    the share of true objects a detection of their class finds at IoU 0.25.
    """

    ap25: float
    ap50: float
    recall25: float
    detections: int
    truth: int


def score(boxes: np.ndarray, labels: np.ndarray, scores: np.ndarray, truth_boxes: np.ndarray,
          truth_labels: np.ndarray) -> Score:
    """One set of detections against one set of true objects (VOC AP, greedy in score order)."""
    results = metrics.evaluate([metrics.ScoredBoxes(boxes, labels, scores)],
                               [metrics.GroundTruth(truth_boxes, truth_labels)], (0.25, 0.5))
    found = sum(r.num_tp for r in results[0.25].per_class.values())
    return Score(results[0.25].mean_ap, results[0.5].mean_ap, found / max(len(truth_labels), 1),
                 len(labels), len(truth_labels))


def mean_score(scores: Sequence[Score]) -> Score:
    """The average of several scores (the windows of a recording), field by field."""
    if not scores:
        raise ValueError('no scores to average')
    return Score(*(float(np.mean([getattr(s, f) for s in scores])) for f in ('ap25', 'ap50', 'recall25')),
                 round(float(np.mean([s.detections for s in scores]))),
                 round(float(np.mean([s.truth for s in scores]))))


def _same_class_iou(boxes: np.ndarray, labels: np.ndarray, truth: Truth) -> np.ndarray:
    """(N, K) IoU of each box with each true object, 0 across classes."""
    if not len(boxes) or not len(truth.labels):
        return np.zeros((len(boxes), len(truth.labels)))
    return np.where(labels[:, None] == truth.labels[None], box_iou(boxes, truth.boxes), 0.0)


def duplicates(boxes: np.ndarray, labels: np.ndarray, truth: Truth) -> int:
    """Boxes beyond the first of a true object's class on it (IoU at least MATCH_IOU), summed over
    the true objects: the map's second cabinet where there is one.
    """
    hits = (_same_class_iou(boxes, labels, truth) >= MATCH_IOU).sum(axis=0)
    return int(np.maximum(hits - 1, 0).sum())


@dataclass(frozen=True)
class Snapshot:
    """The map after one window: its end frame and every object (ids, boxes, classes, beliefs)."""

    end: int
    ids: np.ndarray
    boxes: np.ndarray
    labels: np.ndarray
    beliefs: np.ndarray


def matched_id(snapshot: Snapshot, truth: Truth, k: int) -> tuple[int, float] | None:
    """The id and belief of the map object on true object k (its class, best IoU at least
    MATCH_IOU), None when no object is on it.
    """
    iou = _same_class_iou(snapshot.boxes, snapshot.labels,
                          Truth(truth.boxes[k:k + 1], truth.labels[k:k + 1], ()))[:, 0]
    if not len(iou) or iou.max() < MATCH_IOU:
        return None
    best = int(np.argmax(iou))
    return int(snapshot.ids[best]), float(snapshot.beliefs[best])


@dataclass(frozen=True)
class VisitTrack:
    """One true object across its visits: the id and belief the map held on it after each visit
    (None: nothing on it), and the id switches between visits where it was found.
    """

    label: int
    after_visits: tuple[tuple[int, float] | None, ...]

    @property
    def switches(self) -> int:
        found = [v[0] for v in self.after_visits if v is not None]
        return sum(a != b for a, b in zip(found, found[1:], strict=False))


def visit_tracks(snapshots: Sequence[Snapshot], truth: Truth, fps: float,
                 settle_s: float = VISIT_GAP_S) -> list[VisitTrack]:
    """Per true object, what the map held on it `settle_s` after the end of each visit (the first
    snapshot at or after then; the last one for a visit at the end of the recording).
    """
    ends = np.array([s.end for s in snapshots])
    tracks = []
    for k in range(len(truth.labels)):
        after = []
        for _, last in truth.visits(k, fps):
            at = min(int(np.searchsorted(ends, last + settle_s * fps)), len(snapshots) - 1)
            after.append(matched_id(snapshots[at], truth, k))
        tracks.append(VisitTrack(int(truth.labels[k]), tuple(after)))
    return tracks
