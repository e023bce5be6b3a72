"""How the shipped model holds up when its input is unlike the generator's: validation mAP with
one kind of difference at a time, beyond what training varies where it can be.

Each row builds the validation examples with `make_example` under `AugmentConfig.none()` with one
field changed (the same code that varies training data), so the ground truth follows every change.
Training varies body scale within 0.9-1.1, joint noise up to 2 cm and drops up to 4 joints in 30 %
of sequences; the rows go past that, to the other proportions, noisier trackers and missing joints
of real recordings. The boxes are decoded as shipped (class fit included).

    OMP_NUM_THREADS=2 .venv/bin/python bench/robustness.py --data data/generated/v1 [--every 2]
"""

from dataclasses import replace

import numpy as np
from validation_part import load_samples, score_examples, validation_parser

from p2r_ros.training.augment import AugmentConfig, make_example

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
    args = validation_parser(__doc__.splitlines()[0]).parse_args()
    predictor, samples = load_samples(args)
    print(f'{len(samples)} sequences of {args.split}')
    print('| input | mAP@0.25 | mAP@0.5 |\n|---|---|---|')
    for name, config in VARIANTS:
        # Seeded per sequence, as evaluation_examples: every run draws the same.
        examples = [make_example(s, predictor.num_frames, config, np.random.default_rng(s.sequence_id))
                    for s in samples]
        result = score_examples(predictor, examples)
        print(f'| {name} | {100 * result[0.25].mean_ap:.1f} | {100 * result[0.5].mean_ap:.1f} |', flush=True)


if __name__ == '__main__':
    main()
