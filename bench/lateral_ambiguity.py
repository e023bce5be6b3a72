"""How much of the centre error is the lateral position that one interaction cannot tell.

A person uses a shelf, a cabinet or a sofa anywhere along its width, so one interaction leaves the
object's centre across its front unknown within that spread (`p2r_ros.training.ambiguity`). Per
class, on the validation part, this prints:

- data: the median lateral distance from the box centre to the joint that comes nearest the box
  while it is used, the error of putting the centre at the hand;
- model: the median lateral and depth error, in the true box's frame, of the maximum-likelihood
  box nearest each true box (decoded as `p2r evaluate` decodes, within 1 m);

then the mAP of the ML layout with the true lateral position, the true depth position or both put
into its centres (from the nearest true box), which bounds what resolving each could give.

    OMP_NUM_THREADS=2 .venv/bin/python bench/lateral_ambiguity.py --data data/generated/v1 [--checkpoint CKPT]
"""

import numpy as np

from p2r_ros.core.classes import CLASSES
from p2r_ros.training.ambiguity import (
    AXES,
    TRUE_AXES_ROWS,
    centre_errors,
    score_with_true_axes,
    touch_offsets,
)
from p2r_ros.training.evaluation import evaluation_examples, ground_truth
from p2r_ros.training.validation import map_cells, ml_detections, parse_part, part_parser


def main() -> None:
    """Print the per-class table and the true-axis mAPs."""
    args, predictor, samples = parse_part(part_parser(__doc__.splitlines()[0]))
    examples = evaluation_examples(samples, predictor.num_frames)
    touch_labels, touch = touch_offsets(samples)
    truth = ground_truth(examples)
    found = ml_detections(predictor, examples)
    error_labels, errors = centre_errors(found, truth)
    print(f'{len(examples)} sequences of {args.split}; medians in metres')
    print('| class | data: hand lateral offset | model: lateral error | model: depth error |')
    print('|---|---|---|---|')
    lateral, depth = AXES['lateral'], AXES['depth']
    for k, name in enumerate(CLASSES):
        mine = errors[error_labels == k]
        if len(mine):
            print(f'| {name} | {np.median(touch[touch_labels == k]):.3f} '
                  f'| {np.median(mine[:, lateral]):.3f} | {np.median(mine[:, depth]):.3f} |')
    print(f'| all | {np.median(touch):.3f} | {np.median(errors[:, lateral]):.3f} '
          f'| {np.median(errors[:, depth]):.3f} |')
    print('\n| true in the ML boxes | mAP@0.25 | mAP@0.5 |\n|---|---|---|')
    for name, axes in TRUE_AXES_ROWS:
        print(f'| {name} {map_cells(score_with_true_axes(found, truth, axes))}', flush=True)


if __name__ == '__main__':
    main()
