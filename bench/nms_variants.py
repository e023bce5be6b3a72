"""Validation mAP of one checkpoint with the NMS IoU threshold set to several values.

The decoder suppresses boxes class-agnostically on their axis-aligned hulls at IoU 0.1, as the
official evaluation does. A chair pushed under a desk, or a lamp on a nightstand, could lose its
box to its neighbour's that way; this decodes the same encodings with other thresholds and scores
them on the S1 validation part, and first checks that the ground truth itself survives each one.

    OMP_NUM_THREADS=1 .venv/bin/python bench/nms_variants.py --data data/generated/v1
"""

from dataclasses import replace

import numpy as np
from validation_part import load_validation, ml_outputs, score_decoding

from p2r_ros.core.geometry import nms
from p2r_ros.training import metrics
from p2r_ros.training.evaluation import ground_truth

THRESHOLDS = (0.1, 0.15, 0.25, 0.35, 0.5)


def main() -> None:
    """Print the ground truth's own mAP after NMS, then the model's at each threshold."""
    args, predictor, examples = load_validation(__doc__.splitlines()[0])
    truth = ground_truth(examples)
    rng = np.random.default_rng(0)
    print(f'{len(examples)} sequences of {args.split}')
    print('| NMS IoU | ground truth through NMS, mAP@0.5 | model mAP@0.25 | model mAP@0.5 |')
    print('|---|---|---|---|')
    outputs = ml_outputs(predictor, examples)
    for threshold in THRESHOLDS:
        kept = []
        for gt in truth:
            scores = rng.random(len(gt.boxes))
            keep = nms(gt.boxes, scores, threshold, oriented=False)
            kept.append(metrics.ScoredBoxes(gt.boxes[keep], gt.labels[keep], scores[keep]))
        oracle = metrics.average_precision(kept, truth, 0.5).mean_ap
        config = replace(predictor.decode_config, nms_iou=threshold)
        result = score_decoding(outputs, truth, config, predictor.class_sizes)
        print(f'| {threshold:g} | {100 * oracle:.1f} | {100 * result[0.25].mean_ap:.1f} | '
              f'{100 * result[0.5].mean_ap:.1f} |', flush=True)


if __name__ == '__main__':
    main()
