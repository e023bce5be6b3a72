"""What the decoding-variant benches share: their command line and the examples they score.

Variants are chosen on the validation part (s1/val by default); the test part only reports them.
"""

import argparse

import numpy as np
import torch

from p2r_ros.inference.predictor import Predictor
from p2r_ros.model import BoxOutputs, DecodeConfig, decode_boxes
from p2r_ros.training import metrics
from p2r_ros.training.data import Sample, open_dataset
from p2r_ros.training.evaluation import _batches, evaluation_examples, ground_truth
from p2r_ros.training.train import target_class_sizes


def training_class_sizes(data: str, templates: int, split: str = 's1/train') -> np.ndarray:
    """class_sizes of a split's targets, as `p2r train` records them in its checkpoints."""
    part = open_dataset(data, split)
    return target_class_sizes([part[k] for k in range(len(part))], templates)


def fill_class_sizes(predictor: Predictor, data: str) -> None:
    """Give a checkpoint older than the class sizes (session 8) those of the data's S1 training
    split, so that a bench decodes it the way `p2r evaluate` decodes new weights.
    """
    if predictor.class_sizes is None:
        print('the checkpoint records no class sizes; using those of s1/train')
        predictor.class_sizes = training_class_sizes(data, predictor.decode_config.size_templates)


def validation_parser(description: str) -> argparse.ArgumentParser:
    """--data, --checkpoint, --split and --every, which every validation bench takes."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument('--data', required=True)
    parser.add_argument('--checkpoint', default=None, help='default: the shipped weights')
    parser.add_argument('--split', default='s1/val')
    parser.add_argument('--every', type=int, default=1, help='score every n-th sequence')
    return parser


def load_samples(args: argparse.Namespace) -> tuple[Predictor, list[Sample]]:
    """The predictor (fill_class_sizes) and every args.every-th sequence of args.split."""
    predictor = Predictor.load(args.checkpoint)
    fill_class_sizes(predictor, args.data)
    part = open_dataset(args.data, args.split)
    return predictor, [part[k] for k in range(0, len(part), args.every)]


def load_validation(description: str) -> tuple[argparse.Namespace, Predictor, list[dict]]:
    """The parsed validation_parser arguments, the predictor and the split's un-augmented examples."""
    args = validation_parser(description).parse_args()
    predictor, samples = load_samples(args)
    return args, predictor, evaluation_examples(samples, predictor.num_frames)


def nearest_truth(boxes: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(N,) index of the true box (M, 7) whose centre is nearest each box's (N, 7) in xy."""
    return np.linalg.norm(boxes[:, None, :2] - truth[None, :, :2], axis=-1).argmin(axis=1)


@torch.no_grad()
def ml_outputs(predictor: Predictor, examples: list[dict]) -> list[tuple[BoxOutputs, torch.Tensor]]:
    """(maximum-likelihood outputs, root) of every batch: encoded once, decoded per variant."""
    outputs = []
    for batch in _batches(examples, 16, predictor.device):
        enc = predictor.network.encode(batch['joints'], batch['mask'])
        outputs.append((predictor.network.decode_ml(enc), enc.root))
    return outputs


def score_decoding(outputs: list[tuple[BoxOutputs, torch.Tensor]], truth: list[metrics.GroundTruth],
                   config: DecodeConfig, sizes: np.ndarray | None) -> dict[float, metrics.DetectionResult]:
    """metrics.evaluate of the evaluation-mode detections that `config` and `sizes` decode."""
    found = [metrics.ScoredBoxes(d.boxes, d.labels, d.scores) for out, root in outputs
             for d in decode_boxes(out, root, config, 'evaluate', sizes=sizes)]
    return metrics.evaluate(found, truth)


def score_examples(predictor: Predictor, examples: list[dict]) -> dict[float, metrics.DetectionResult]:
    """metrics.evaluate of the predictor's maximum-likelihood layouts of examples, decoded as shipped."""
    return score_decoding(ml_outputs(predictor, examples), ground_truth(examples), predictor.decode_config,
                          predictor.class_sizes)
