"""What one interaction cannot tell: the centre of an object across its front.

In the generator, as in homes, a person reaches for a shelf, a cabinet door or a drawer anywhere
along the object's width (synth/furniture.py picks the contact point uniformly across it) and sits
anywhere along a sofa or a bench. From one interaction the object's centre across its front (its
lateral position) is then only known to within that spread, and the touching joint is the best
guess. These functions measure that spread in the data, the model's centre error split along the
true box's axes, and the mAP the model would have if one axis of its centres were right, which
bounds what resolving that axis could give.
"""

from dataclasses import replace

import numpy as np

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.geometry import distance_to_boxes, points_to_box_frames, yaw_rotation
from p2r_ros.model import Detections
from p2r_ros.training import metrics
from p2r_ros.training.data import Sample
from p2r_ros.training.evaluation import score

# Axes of a box's own frame: +x is its front (depth), y runs across it (lateral).
AXES: dict[str, int] = {'depth': 0, 'lateral': 1}
TRUE_AXES_ROWS: tuple[tuple[str, tuple[int, ...]], ...] = (
    ('nothing', ()), ('depth', (AXES['depth'],)), ('lateral', (AXES['lateral'],)),
    ('depth and lateral', (AXES['depth'], AXES['lateral'])))


def touch_offsets(samples: list[Sample]) -> tuple[np.ndarray, np.ndarray]:
    """(K,) class ids and (K,) |lateral| offsets from the box centre of the joint that comes
    nearest each target box over the frames in which it is used: the error of putting the centre
    at the hand. Targets never marked as used have no such joint and are left out.
    """
    labels, offsets = [], []
    for sample in samples:
        for item, label in zip(sample.target_items, sample.target_labels, strict=True):
            joints = sample.joints[sample.active_item == item].reshape(-1, 3).astype(np.float64)
            if not len(joints):
                continue
            box = sample.furniture_boxes[item][None].astype(np.float64)
            nearest = joints[distance_to_boxes(joints, box)[:, 0].argmin()]
            offsets.append(abs(points_to_box_frames(nearest[None], box)[0, 0, AXES['lateral']]))
            labels.append(CLASS_INDEX[label])
    return np.array(labels, dtype=np.int64), np.array(offsets)


def nearest_truth(boxes: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(N,) index of the true box (M, 7), M >= 1, whose centre is nearest each box's (N, 7) in xy."""
    return np.linalg.norm(boxes[:, None, :2] - truth[None, :, :2], axis=-1).argmin(axis=1)


def with_true_axes(boxes: np.ndarray, truth: np.ndarray, axes: tuple[int, ...]) -> np.ndarray:
    """A copy of boxes whose centre coordinates along `axes` of the nearest true box's frame are
    that box's; the other horizontal coordinate, the height and everything else stay the box's.
    """
    out = boxes.copy()
    if not len(out) or not len(truth) or not axes:
        return out
    nearest = nearest_truth(out, truth)
    local = points_to_box_frames(out[:, :3], truth)[np.arange(len(out)), nearest, :2]
    local[:, list(axes)] = 0.0
    out[:, :2] = truth[nearest, :2] + np.einsum('nij,nj->ni', yaw_rotation(truth[nearest, 6]), local)
    return out


def centre_errors(found: list[Detections], truth: list[metrics.GroundTruth],
                  reach: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(K,) class ids and (K, 2) |depth|, |lateral| errors in the true box's frame of the box whose
    centre is nearest each true box in xy, for the true boxes that have one within `reach` m.

    Evaluation-mode detections hold one copy per class of each box; the copies differ in size and
    height only (the class fit), so their horizontal centres, all that is measured here, are the
    published box's.
    """
    labels, errors = [], []
    for d, gt in zip(found, truth, strict=True):
        if not len(d.boxes):
            continue
        for box, label in zip(gt.boxes, gt.labels, strict=True):
            local = points_to_box_frames(d.boxes[:, :3], box[None])[:, 0, :2]
            distance = np.linalg.norm(local, axis=1)
            j = distance.argmin()
            if distance[j] <= reach:
                labels.append(label)
                errors.append(np.abs(local[j]))
    return np.array(labels, dtype=np.int64), np.array(errors).reshape(-1, 2)


def score_with_true_axes(found: list[Detections], truth: list[metrics.GroundTruth],
                         axes: tuple[int, ...]) -> dict:
    """evaluation.score of the detections with their centres made true along `axes` (with_true_axes)."""
    return score([replace(d, boxes=with_true_axes(d.boxes, gt.boxes, axes))
                  for d, gt in zip(found, truth, strict=True)], truth)
