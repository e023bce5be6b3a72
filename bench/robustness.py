"""How the shipped model holds up when its input is unlike the generator's: validation mAP with
one kind of difference at a time, beyond what training varies where it can be.

Each row builds the validation examples with `make_example` under `AugmentConfig.none()` with one
field changed (the same code that varies training data), so the ground truth follows every change.
Training varies body scale within 0.9-1.1, joint noise up to 2 cm and drops up to 4 joints in 30 %
of sequences; the rows go past that, to the other proportions, noisier trackers and missing joints
of real recordings. The boxes are decoded as shipped (class fit included).

    OMP_NUM_THREADS=2 .venv/bin/python bench/robustness.py --data data/generated/v1 [--every 2]
"""

import argparse
from dataclasses import replace

import numpy as np
from validation_part import fill_class_sizes, ml_outputs, score_decoding

from p2r_ros.augment import AugmentConfig, make_example
from p2r_ros.data import open_dataset
from p2r_ros.evaluation import ground_truth
from p2r_ros.predictor import Predictor

CLEAN = AugmentConfig.none()
VARIANTS: tuple[tuple[str, AugmentConfig], ...] = (
    ('as generated', CLEAN),
    ('any yaw', replace(CLEAN, rotate=True)),
    ('mirrored (left-handed)', replace(CLEAN, mirror_p=1.0)),
    ('body scale 0.85 (a small person)', replace(CLEAN, body_scale=(0.85, 0.85))),
    ('body scale 1.15 (a tall person)', replace(CLEAN, body_scale=(1.15, 1.15))),
    ('joint noise 2 cm', replace(CLEAN, noise_m=(0.02, 0.02))),
    ('joint noise 5 cm', replace(CLEAN, noise_m=(0.05, 0.05))),
    ('4 joints missing throughout', replace(CLEAN, drop_joint_p=1.0, max_dropped=4)),
    ('half the frames (2.5 Hz)', replace(CLEAN, rate_range=(0.5, 0.5))),
    ('timing jitter 0.5 frame', replace(CLEAN, time_jitter=0.5)),
    ('half given a floor, 5 cm std off', replace(CLEAN, floor_error_m=0.05)),
)


def main() -> None:
    """Print mAP@0.25 and mAP@0.5 per variant."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--data', required=True)
    parser.add_argument('--checkpoint', default=None, help='default: the shipped weights')
    parser.add_argument('--split', default='s1/val')
    parser.add_argument('--every', type=int, default=1, help='score every n-th sequence')
    args = parser.parse_args()
    predictor = Predictor.load(args.checkpoint)
    fill_class_sizes(predictor, args.data)
    part = open_dataset(args.data, args.split)
    samples = [part[k] for k in range(0, len(part), args.every)]
    print(f'{len(samples)} sequences of {args.split}')
    print('| input | mAP@0.25 | mAP@0.5 |\n|---|---|---|')
    for name, config in VARIANTS:
        # Seeded per sequence, as evaluation_examples: every run draws the same.
        examples = [make_example(s, predictor.num_frames, config, np.random.default_rng(s.sequence_id))
                    for s in samples]
        result = score_decoding(ml_outputs(predictor, examples), ground_truth(examples),
                                predictor.decode_config, predictor.class_sizes)
        print(f'| {name} | {100 * result[0.25].mean_ap:.1f} | {100 * result[0.5].mean_ap:.1f} |', flush=True)


if __name__ == '__main__':
    main()
