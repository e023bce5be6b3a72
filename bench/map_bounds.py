"""What the mAP@0.5 target asks of a model on our data: oracle bounds and the shipped model's errors.

Not a speed bench: it measures the test split. Three parts, on the S1 test sequences:
- oracle layouts built from the ground truth with one thing taken away (the size replaced by the
  class median of the training targets, the centre moved by Gaussian noise), scored with the
  evaluation's own AP: which errors alone cost how much mAP;
- the checkpoint's maximum-likelihood boxes against the ground truth: for every target, the
  detected box nearest to it in xy (evaluation mode lists every box under every class, so this is
  the nearest box whatever its class), its centre, height, yaw and size errors;
- for the targets some box covers at IoU >= 0.25, whether that box is given the target's class.

    .venv/bin/python bench/map_bounds.py --data data/generated/v1 [--checkpoint CKPT] [--every 1]
"""

import argparse

import numpy as np
import torch
from validation_part import fill_class_sizes

from p2r_ros.core.classes import CLASS_INDEX, CLASSES
from p2r_ros.core.geometry import box_iou, wrap_angle
from p2r_ros.inference.predictor import Predictor
from p2r_ros.training import metrics
from p2r_ros.training.data import open_dataset
from p2r_ros.training.evaluation import detect, evaluation_examples, ground_truth


def median_log_sizes(data: str, every: int) -> np.ndarray:
    """(classes, 3) median log size of the training targets of each class."""
    train = open_dataset(data, 's1/train')
    logs: list[list[np.ndarray]] = [[] for _ in CLASSES]
    for k in range(0, len(train), every):
        sample = train[k]
        for box, label in zip(sample.target_boxes, sample.target_labels, strict=True):
            logs[CLASS_INDEX[label]].append(np.log(box[3:6]))
    return np.array([np.median(rows, axis=0) for rows in logs])


def oracle_map(truth: list[metrics.GroundTruth], log_sizes: np.ndarray, jitter_m: float,
               class_size: bool, seed: int = 0) -> metrics.DetectionResult:
    """mAP@0.5 of the ground truth with its centre jittered in xy and/or its size replaced."""
    rng = np.random.default_rng(seed)
    found = []
    for gt in truth:
        boxes = gt.boxes.copy()
        if class_size:
            boxes[:, 3:6] = np.exp(log_sizes[gt.labels])
        boxes[:, :2] += rng.normal(0.0, jitter_m, (len(boxes), 2))
        found.append(metrics.ScoredBoxes(boxes, gt.labels, np.ones(len(boxes))))
    return metrics.average_precision(found, truth, 0.5)


def nearest_errors(ml: list, truth: list[metrics.GroundTruth]) -> np.ndarray:
    """Rows (class, xy error, z error, yaw error in degrees mod 180, mean |log size ratio|, IoU)
    for every target, against the nearest box listed under its class; NaN errors where none is.
    """
    rows = []
    for found, gt in zip(ml, truth, strict=True):
        for box, label in zip(gt.boxes, gt.labels, strict=True):
            mine = found.boxes[found.labels == label]
            if not len(mine):
                rows.append((label, np.nan, np.nan, np.nan, np.nan, 0.0))
                continue
            distance = np.linalg.norm(mine[:, :2] - box[:2], axis=1)
            best = mine[distance.argmin()]
            turn = abs(wrap_angle(best[6] - box[6]))
            rows.append((label, distance.min(), abs(best[2] - box[2]),
                         np.degrees(min(turn, np.pi - turn)),
                         np.abs(np.log(best[3:6] / box[3:6])).mean(),
                         box_iou(best[None], box[None])[0, 0]))
    return np.array(rows, dtype=np.float64)


def covering_labels(ml: list, truth: list[metrics.GroundTruth]) -> list[tuple[int, int]]:
    """(target class, label) for every target that some box covers at 3D IoU >= 0.25: the label
    is the class the best-covering box's proposal scores highest, the one a published layout shows.
    """
    pairs = []
    for found, gt in zip(ml, truth, strict=True):
        if not len(found):
            continue
        ious = box_iou(found.boxes, gt.boxes)
        for k, label in enumerate(gt.labels):
            best = int(ious[:, k].argmax())
            if ious[best, k] >= 0.25:
                copies = np.flatnonzero(found.slots == found.slots[best])
                pairs.append((int(label), int(found.labels[copies[found.scores[copies].argmax()]])))
    return pairs


def main() -> None:
    """Print the oracle table, then the error table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--data', required=True)
    parser.add_argument('--checkpoint', default=None, help='default: the shipped weights')
    parser.add_argument('--every', type=int, default=1, help='use every k-th test sequence')
    args = parser.parse_args()
    predictor = Predictor.load(args.checkpoint)
    fill_class_sizes(predictor, args.data)
    test = open_dataset(args.data, 's1/test')
    samples = [test[k] for k in range(0, len(test), args.every)]
    examples = evaluation_examples(samples, predictor.num_frames)
    truth = ground_truth(examples)
    log_sizes = median_log_sizes(args.data, every=5)
    print(f'{len(samples)} S1 test sequences, {sum(len(g.labels) for g in truth)} targets')
    print('| oracle layout | mAP@0.5 |\n|---|---|')
    for jitter in (0.0, 0.05, 0.1, 0.15):
        for class_size in (False, True):
            if jitter == 0.0 and not class_size:
                continue
            result = oracle_map(truth, log_sizes, jitter, class_size)
            size = 'class median size' if class_size else 'true size'
            print(f'| true yaw, {size}, centre noise {100 * jitter:.0f} cm per axis | '
                  f'{100 * result.mean_ap:.1f} |')
    with torch.no_grad():
        ml, _, _ = detect(predictor.network, examples, predictor.decode_config, predictor.class_sizes)
    errors = nearest_errors(ml, truth)
    found = np.isfinite(errors[:, 1])
    print(f'\n{found.mean():.0%} of targets have a box listed under their class; the nearest, medians:')
    print('| class | targets | xy error (m) | z error (m) | yaw error (deg) | mean abs log size ratio '
          '| IoU > 0.5 |')
    print('|---|---|---|---|---|---|---|')
    for c, name in [(None, 'all'), *enumerate(CLASSES)]:
        rows = errors[found] if c is None else errors[found & (errors[:, 0] == c)]
        if len(rows) < 5:
            continue
        medians = np.median(rows[:, 1:5], axis=0)
        print(f'| {name} | {len(rows)} | {medians[0]:.2f} | {medians[1]:.2f} | {medians[2]:.1f} | '
              f'{medians[3]:.2f} | {np.mean(rows[:, 5] > 0.5):.2f} |')
    pairs = np.array(covering_labels(ml, truth)).reshape(-1, 2)
    print('\nTargets some box covers at IoU >= 0.25, and the class that box is given:')
    print('| class | targets | covered | labelled right | most often labelled instead |')
    print('|---|---|---|---|---|')
    for c, name in enumerate(CLASSES):
        targets = int(sum((g.labels == c).sum() for g in truth))
        mine = pairs[pairs[:, 0] == c]
        if not targets:
            continue
        wrong = mine[mine[:, 1] != c, 1]
        instead = CLASSES[np.bincount(wrong).argmax()] if len(wrong) else '-'
        right = f'{np.mean(mine[:, 1] == c):.2f}' if len(mine) else '-'
        print(f'| {name} | {targets} | {len(mine) / targets:.2f} | {right} | {instead} |')


if __name__ == '__main__':
    main()
