"""Validation mAP with one realistic input difference at a time.

Each row scores the maximum-likelihood layouts of the validation sequences made with one setting
of `validation.INPUT_DIFFERENCES` (another yaw, mirroring, a small or tall body, tracker noise,
missing joints, a lower rate, timing jitter, a wrong floor), past what training varies; the ground
truth follows every change. The first row, as generated, is `p2r evaluate`'s mAP of the same part.

    OMP_NUM_THREADS=2 .venv/bin/python bench/robustness.py --data data/generated/v1 [--every 2]
"""

from p2r_ros.training.evaluation import evaluation_examples
from p2r_ros.training.validation import (
    INPUT_DIFFERENCES,
    map_cells,
    parse_part,
    part_parser,
    score_ml,
)


def main() -> None:
    """Print mAP@0.25 and mAP@0.5 per input difference."""
    args, predictor, samples = parse_part(part_parser(__doc__.splitlines()[0]))
    print(f'{len(samples)} sequences of {args.split}')
    print('| input | mAP@0.25 | mAP@0.5 |\n|---|---|---|')
    for name, config in INPUT_DIFFERENCES:
        examples = evaluation_examples(samples, predictor.num_frames, config)
        print(f'| {name} {map_cells(score_ml(predictor, examples))}', flush=True)


if __name__ == '__main__':
    main()
