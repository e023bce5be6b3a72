"""Validation mAP for a high-rate tracker with per-frame jitter, the input real sensors give.

The stored sequences are 5 fps. Each is played back as a source at --rate Hz (linear
interpolation of the stored frames), with independent Gaussian noise of the given std on every
joint of every source frame, and goes through `preprocess.model_input` as live input does. A
window then holds many noisy source frames per model frame, which is what resampling by the mean
(`preprocess.resample_average`) is for.

    OMP_NUM_THREADS=2 .venv/bin/python bench/tracker_noise.py --data data/generated/v1 [--every 2]
"""

import numpy as np
from validation_part import load_samples, score_examples, validation_parser

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.inference.preprocess import model_input, resample_uniform
from p2r_ros.training.augment import pad_ground_truth
from p2r_ros.training.data import Sample


def tracker_example(sample: Sample, rate: float, noise_m: float, num_frames: int) -> dict[str, np.ndarray]:
    """The model view of one sequence played back at `rate` Hz with per-frame joint noise."""
    stored = np.arange(len(sample.joints)) / sample.fps
    times = np.arange(0.0, stored[-1], 1.0 / rate)
    joints = resample_uniform(sample.joints.astype(np.float64), stored, len(times))
    joints += np.random.default_rng(sample.sequence_id).normal(0.0, noise_m, joints.shape)
    model_joints, mask, offset = model_input(joints, np.ones(joints.shape[:2], dtype=bool), times, num_frames)
    boxes = sample.target_boxes.astype(np.float64)
    boxes[:, :3] -= offset
    labels = np.array([CLASS_INDEX[name] for name in sample.target_labels])
    return {'joints': model_joints, 'mask': mask, **pad_ground_truth(boxes, labels)}


def main() -> None:
    """Print mAP@0.25 and mAP@0.5 per noise level."""
    parser = validation_parser(__doc__.splitlines()[0])
    parser.add_argument('--rate', type=float, default=30.0, help='source rate, Hz')
    parser.add_argument('--noise', type=float, nargs='+', default=[0.0, 0.03, 0.05], help='std, m')
    args = parser.parse_args()
    predictor, samples = load_samples(args)
    print(f'{len(samples)} sequences of {args.split} at {args.rate:g} Hz')
    print('| joint noise per source frame | mAP@0.25 | mAP@0.5 |\n|---|---|---|')
    for noise in args.noise:
        examples = [tracker_example(s, args.rate, noise, predictor.num_frames) for s in samples]
        result = score_examples(predictor, examples)
        print(f'| {100 * noise:g} cm | {100 * result[0.25].mean_ap:.1f} | {100 * result[0.5].mean_ap:.1f} |',
              flush=True)


if __name__ == '__main__':
    main()
