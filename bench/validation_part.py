"""What the decoding-variant benches share: their command line and the examples they score.

Variants are chosen on the validation part (s1/val by default); the test part only reports them.
"""

import argparse

import numpy as np

from p2r_ros.classes import CLASSES
from p2r_ros.data import open_dataset
from p2r_ros.evaluation import evaluation_examples
from p2r_ros.model import class_sizes
from p2r_ros.predictor import Predictor


def training_class_sizes(data: str, templates: int, split: str = 's1/train') -> np.ndarray:
    """class_sizes of a split's targets, as `p2r train` records them in its checkpoints."""
    part = open_dataset(data, split)
    samples = [part[k] for k in range(len(part))]
    return class_sizes(np.concatenate([s.target_boxes for s in samples]),
                       np.array([CLASSES.index(n) for s in samples for n in s.target_labels]), templates)


def load_validation(description: str) -> tuple[argparse.Namespace, Predictor, list[dict]]:
    """Parse --data, --checkpoint and --split; the predictor and the split's un-augmented examples.

    A checkpoint older than the class sizes (session 8) gets those of the data's S1 training split,
    so that every bench decodes the way `p2r evaluate` does for new weights.
    """
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument('--data', required=True)
    parser.add_argument('--checkpoint', default=None, help='default: the shipped weights')
    parser.add_argument('--split', default='s1/val')
    args = parser.parse_args()
    predictor = Predictor.load(args.checkpoint)
    if predictor.class_sizes is None:
        print('the checkpoint records no class sizes; using those of s1/train')
        predictor.class_sizes = training_class_sizes(args.data, predictor.decode_config.size_templates)
    part = open_dataset(args.data, args.split)
    return args, predictor, evaluation_examples([part[k] for k in range(len(part))], predictor.num_frames)
