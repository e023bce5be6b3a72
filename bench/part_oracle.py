"""Which part of the maximum-likelihood boxes costs the most validation mAP: each part in turn taken
from the ground-truth box nearest in xy.

The network's boxes are decoded without the class fit (size_prior and floor_gap 0), then, per
variant, their yaw, centre height, size, centre xy, or a combination, are replaced by those of
the nearest ground-truth box of their sequence (whatever its class; evaluation mode lists every
box under every class) and scored on the S1 validation part. What a part's row gains over the
first is what a perfect estimate of that part alone could give.

    OMP_NUM_THREADS=1 .venv/bin/python bench/part_oracle.py --data data/generated/v1 --checkpoint CKPT
"""

from dataclasses import replace

import numpy as np
from validation_part import load_validation, ml_outputs, nearest_truth

from p2r_ros.model import decode_boxes
from p2r_ros.training import metrics
from p2r_ros.training.evaluation import ground_truth

COLUMNS = {'xy': [0, 1], 'z': [2], 'size': [3, 4, 5], 'yaw': [6]}
VARIANTS = ((), ('yaw',), ('z',), ('size',), ('z', 'size'), ('xy',), ('xy', 'z'), ('xy', 'yaw'),
            ('xy', 'z', 'size'))


def with_truth(boxes: np.ndarray, truth: np.ndarray, parts: tuple[str, ...]) -> np.ndarray:
    """Boxes (N, 7) with the columns of `parts` copied from the truth box nearest each in xy."""
    out = boxes.copy()
    if not len(out) or not len(truth) or not parts:
        return out
    nearest = nearest_truth(out, truth)
    columns = [c for part in parts for c in COLUMNS[part]]
    out[:, columns] = truth[nearest][:, columns]
    return out


def main() -> None:
    """Print mAP@0.25 and mAP@0.5 for each part taken from the ground truth."""
    args, predictor, examples = load_validation(__doc__.splitlines()[0])
    truth = ground_truth(examples)
    config = replace(predictor.decode_config, size_prior=0.0, floor_gap=0.0)
    found = [d for out, root in ml_outputs(predictor, examples)
             for d in decode_boxes(out, root, config, 'evaluate')]
    print(f'{len(examples)} sequences of {args.split}')
    print('| taken from the nearest ground truth | mAP@0.25 | mAP@0.5 |\n|---|---|---|')
    for parts in VARIANTS:
        result = metrics.evaluate([metrics.ScoredBoxes(with_truth(d.boxes, gt.boxes, parts), d.labels,
                                                      d.scores) for d, gt in zip(found, truth, strict=True)],
                                  truth)
        print(f'| {", ".join(parts) or "nothing"} | {100 * result[0.25].mean_ap:.1f} | '
              f'{100 * result[0.5].mean_ap:.1f} |', flush=True)


if __name__ == '__main__':
    main()
