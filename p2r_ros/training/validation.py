"""The validation part and how the evaluation tools of bench/ score the model on it.

Choices about decoding and about what the input may look like are read on the validation part
(s1/val by default); the test part only reports them, so it stays an honest estimate. Every figure
here is the maximum-likelihood layout scored the way `p2r evaluate` scores it (evaluation.detect
and evaluation.score, the class fit included): a tool's row for unchanged input is the mAP that
`p2r evaluate` prints for the same weights and sequences.
"""

import argparse
from dataclasses import replace

import numpy as np

from p2r_ros.inference.predictor import Predictor
from p2r_ros.inference.preprocess import model_input, resample_uniform, resting_model_frames
from p2r_ros.model import Detections
from p2r_ros.training.augment import AugmentConfig, pad_ground_truth
from p2r_ros.training.data import Sample, open_dataset
from p2r_ros.training.evaluation import detect, ground_truth, score

_CLEAN = AugmentConfig.none()

# One realistic difference from the generator's output per row, past what training varies (body
# scale 0.9-1.1, joint noise up to 2 cm, up to 4 joints dropped in 30 % of sequences) to the other
# proportions, noisier trackers and missing joints of real recordings. They are augmentation
# settings, so the ground truth follows every change.
INPUT_DIFFERENCES: tuple[tuple[str, AugmentConfig], ...] = (
    ('as generated', _CLEAN),
    ('any yaw', replace(_CLEAN, rotate=True)),
    ('mirrored (left-handed)', replace(_CLEAN, mirror_p=1.0)),
    ('body scale 0.85 (a small person)', replace(_CLEAN, body_scale=(0.85, 0.85))),
    ('body scale 1.15 (a tall person)', replace(_CLEAN, body_scale=(1.15, 1.15))),
    ('joint noise 2 cm', replace(_CLEAN, noise_m=(0.02, 0.02))),
    ('joint noise 5 cm', replace(_CLEAN, noise_m=(0.05, 0.05))),
    ('4 joints missing throughout', replace(_CLEAN, drop_joint_p=1.0, max_dropped=4)),
    ('half the frames (2.5 Hz)', replace(_CLEAN, rate_range=(0.5, 0.5))),
    ('timing jitter 0.5 frame', replace(_CLEAN, time_jitter=0.5)),
    ('half given a floor, 5 cm std off', replace(_CLEAN, floor_error_m=0.05)),
)


def part_parser(description: str) -> argparse.ArgumentParser:
    """The arguments every validation tool takes: --data, --checkpoint, --split and --every."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument('--data', required=True, help='a generated dataset directory')
    parser.add_argument('--checkpoint', default=None, help='default: the shipped weights')
    parser.add_argument('--split', default='s1/val')
    parser.add_argument('--every', type=int, default=1, help='score every n-th sequence (default 1)')
    return parser


def load_predictor(checkpoint: str | None) -> Predictor:
    """The checkpoint's Predictor, refused without the class sizes its boxes are fitted to.

    Without them the boxes would be decoded unlike the shipped model's, and a figure would not
    compare with `p2r evaluate`'s: an older checkpoint is to be upgraded first, not guessed for.
    """
    predictor = Predictor.load(checkpoint)
    if predictor.class_sizes is None:
        raise ValueError(f'checkpoint {predictor.meta["checkpoint"]} records no data.class_sizes: '
                         'upgrade it before scoring it')
    return predictor


def load_part(data: str, split: str, every: int = 1) -> list[Sample]:
    """Every `every`-th sequence of a split: a quicker, still spread-out look at it."""
    if every < 1:
        raise ValueError(f'every must be >= 1, got {every}')
    part = open_dataset(data, split)
    return [part[k] for k in range(0, len(part), every)]


def parse_part(parser: argparse.ArgumentParser) -> tuple[argparse.Namespace, Predictor, list[Sample]]:
    """The parsed arguments of a part_parser, the predictor and the sequences, or the parser's
    one-line error for a checkpoint, dataset or split that cannot be used.
    """
    args = parser.parse_args()
    try:
        return args, load_predictor(args.checkpoint), load_part(args.data, args.split, args.every)
    except ValueError as error:
        parser.error(str(error))


def tracker_example(sample: Sample, rate: float, noise_m: float, num_frames: int) -> dict[str, np.ndarray]:
    """The model view of one sequence as a tracker would send it: about `rate` frames a second
    (linear interpolation of the stored ones over the same span), each joint of each frame off by
    Gaussian noise of std `noise_m` (seeded by the sequence id), through preprocess.model_input as
    live input goes. Many noisy source frames then fall in each model frame, as with real sensors.
    """
    stored = np.arange(len(sample.joints)) / sample.fps
    count = int(stored[-1] * rate) + 1
    times = np.linspace(0.0, stored[-1], count)
    joints = resample_uniform(sample.joints.astype(np.float64), stored, count)
    joints += np.random.default_rng(sample.sequence_id).normal(0.0, noise_m, joints.shape)
    seen = np.ones(joints.shape[:2], dtype=bool)
    model_joints, mask, offset = model_input(joints, seen, times, num_frames)
    resting = resting_model_frames(joints, seen, times, num_frames, offset[2])
    boxes = sample.target_boxes.astype(np.float64)
    boxes[:, :3] -= offset
    return {'joints': model_joints, 'mask': mask, 'resting': resting,
            **pad_ground_truth(boxes, sample.target_class_ids)}


def ml_detections(predictor: Predictor, examples: list[dict[str, np.ndarray]]) -> list[Detections]:
    """Evaluation-mode detections of the maximum-likelihood layout of every example, decoded as
    the predictor decodes (its settings and class sizes), by the network inference runs.
    """
    ml, _, _ = detect(predictor.network, examples, predictor.decode_config, predictor.class_sizes)
    return ml


def score_ml(predictor: Predictor, examples: list[dict[str, np.ndarray]]) -> dict:
    """evaluation.score of the maximum-likelihood layouts of examples against their ground truth."""
    return score(ml_detections(predictor, examples), ground_truth(examples))


def map_cells(report: dict) -> str:
    """'| mAP@0.25 | mAP@0.5 |' of an evaluation.score report, in percent: a table row's end."""
    return f'| {100 * report["map@0.25"]:.1f} | {100 * report["map@0.5"]:.1f} |'
