"""How much of the centre error is the lateral position that one interaction cannot tell.

In the generator, as in homes, a person reaches for a shelf, a cabinet door or a drawer anywhere
along the object's width (synth/furniture.py `_contact`: uniform across it), and sits anywhere
along a sofa or bench. From one interaction the object's centre across its front is then only
known to within that spread: the touching joint is the best guess. Per class this prints, on the
validation part:

- data: the median lateral distance (along the box's width) from the box centre to the joint
  that comes nearest the box while it is used, i.e. the error of the "centre at the hand" guess;
- model: the median lateral and depth error of the nearest maximum-likelihood box (decoded as
  shipped, within 1 m), in the true box's frame;

then mAP of the ML layout with the true lateral position, the true depth position or both put in
(the nearest true box's frame), which bounds what resolving each could give.

    OMP_NUM_THREADS=2 .venv/bin/python bench/lateral_ambiguity.py --data data/generated/v1 [--checkpoint CKPT]
"""

import numpy as np
from validation_part import load_samples, ml_outputs, nearest_truth, validation_parser

from p2r_ros.core.classes import CLASS_INDEX, CLASSES
from p2r_ros.core.geometry import distance_to_boxes, points_to_box_frames, yaw_rotation
from p2r_ros.model import decode_boxes
from p2r_ros.training import metrics
from p2r_ros.training.evaluation import evaluation_examples, ground_truth

AXES = {'lateral': 1, 'depth': 0}  # box-frame axes: +x is the front (depth), y across it


def touch_offsets(samples: list) -> tuple[np.ndarray, np.ndarray]:
    """(K,) class ids and (K,) |lateral| offsets from box centre of the joint nearest each target
    box over the frames in which it is used.
    """
    labels, offsets = [], []
    for sample in samples:
        for item, label in zip(sample.target_items, sample.target_labels, strict=True):
            frames = sample.joints[sample.active_item == item].reshape(-1, 3).astype(np.float64)
            if not len(frames):
                continue
            box = sample.furniture_boxes[item][None].astype(np.float64)
            nearest = frames[distance_to_boxes(frames, box)[:, 0].argmin()]
            offsets.append(abs(points_to_box_frames(nearest[None], box)[0, 0, 1]))
            labels.append(CLASS_INDEX[label])
    return np.array(labels), np.array(offsets)


def with_true_axes(boxes: np.ndarray, truth: np.ndarray, axes: list[int]) -> np.ndarray:
    """Boxes whose centre coordinates along `axes` (0, 1) of the nearest true box's frame are made
    true; the height stays the box's own.
    """
    out = boxes.copy()
    if not len(out) or not len(truth) or not axes:
        return out
    nearest = nearest_truth(out, truth)
    local = points_to_box_frames(out[:, :3], truth)[np.arange(len(out)), nearest, :2]
    local[:, axes] = 0.0
    out[:, :2] = truth[nearest, :2] + np.einsum('nij,nj->ni', yaw_rotation(truth[nearest, 6]), local)
    return out


def model_errors(found: list, truth: list[metrics.GroundTruth]) -> tuple[np.ndarray, np.ndarray]:
    """(K,) class ids and (K, 2) |depth|, |lateral| errors of the ML box nearest each true box."""
    labels, errors = [], []
    for d, gt in zip(found, truth, strict=True):
        if not len(d.boxes) or not len(gt.boxes):
            continue
        for k, box in enumerate(gt.boxes):
            local = points_to_box_frames(d.boxes[:, :3], box[None])[:, 0]
            j = np.linalg.norm(local[:, :2], axis=1).argmin()
            if np.linalg.norm(local[j, :2]) <= 1.0:
                labels.append(gt.labels[k])
                errors.append(np.abs(local[j, :2]))
    return np.array(labels), np.array(errors)


def main() -> None:
    """Print the per-class table and the true-axis mAPs."""
    args = validation_parser(__doc__.splitlines()[0]).parse_args()
    predictor, samples = load_samples(args)
    examples = evaluation_examples(samples, predictor.num_frames)
    touch_labels, touch = touch_offsets(samples)
    truth = ground_truth(examples)
    outputs = ml_outputs(predictor, examples)
    config, sizes = predictor.decode_config, predictor.class_sizes
    published = [d for out, root in outputs
                 for d in decode_boxes(out, root, config, 'publish', config.eval_threshold, sizes)]
    error_labels, errors = model_errors(published, truth)
    print(f'{len(examples)} sequences of {args.split}; medians in metres')
    print('| class | data: hand lateral offset | model: lateral error | model: depth error |')
    print('|---|---|---|---|')
    for k, name in enumerate(CLASSES):
        mine = errors[error_labels == k]
        if len(mine):
            print(f'| {name} | {np.median(touch[touch_labels == k]):.3f} | {np.median(mine[:, 1]):.3f} | '
                  f'{np.median(mine[:, 0]):.3f} |')
    print(f'| all | {np.median(touch):.3f} | {np.median(errors[:, 1]):.3f} | {np.median(errors[:, 0]):.3f} |')
    found = [d for out, root in outputs for d in decode_boxes(out, root, config, 'evaluate', sizes=sizes)]
    print('\n| true in the ML boxes | mAP@0.25 | mAP@0.5 |\n|---|---|---|')
    for name, axes in (('nothing', []), ('depth', [AXES['depth']]), ('lateral', [AXES['lateral']]),
                       ('depth and lateral', list(AXES.values()))):
        result = metrics.evaluate([metrics.ScoredBoxes(with_true_axes(d.boxes, gt.boxes, axes), d.labels,
                                                      d.scores) for d, gt in zip(found, truth, strict=True)],
                                  truth)
        print(f'| {name} | {100 * result[0.25].mean_ap:.1f} | {100 * result[0.5].mean_ap:.1f} |', flush=True)


if __name__ == '__main__':
    main()
