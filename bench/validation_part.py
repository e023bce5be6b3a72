"""What the decoding-variant benches share: their command line and the examples they score.

Variants are chosen on the validation part (s1/val by default); the test part only reports them.
"""

import argparse

from p2r_ros.data import open_dataset
from p2r_ros.evaluation import evaluation_examples
from p2r_ros.predictor import Predictor


def load_validation(description: str) -> tuple[argparse.Namespace, Predictor, list[dict]]:
    """Parse --data, --checkpoint and --split; the predictor and the split's un-augmented examples."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument('--data', required=True)
    parser.add_argument('--checkpoint', default=None, help='default: the shipped weights')
    parser.add_argument('--split', default='s1/val')
    args = parser.parse_args()
    predictor = Predictor.load(args.checkpoint)
    part = open_dataset(args.data, args.split)
    return args, predictor, evaluation_examples([part[k] for k in range(len(part))], predictor.num_frames)
