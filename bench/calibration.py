"""Calibration of the maximum-likelihood boxes' scores on a validation part.

Each sequence is cut as a running node cuts it (one 120 s window, `AugmentConfig.node_window`).
Every box of every window scored at least --min-score (evaluation mode keeps them all; the
thousands of proposals scored near 0 would otherwise make any model look calibrated), binned by
score, beside the share that match a true object at IoU 0.25: class-agnostically (is anything
there? the phantom question) and of their class. The expected calibration error (ECE) is the
boxes-weighted mean gap between the two.

    OMP_NUM_THREADS=2 .venv/bin/python bench/calibration.py --data data/generated/v1 [--every 2]
"""

from p2r_ros.training.augment import AugmentConfig
from p2r_ros.training.calibration import box_hits, reliability
from p2r_ros.training.evaluation import evaluation_examples, ground_truth
from p2r_ros.training.metrics import ScoredBoxes
from p2r_ros.training.validation import ml_detections, parse_part, part_parser

IOU = 0.25


def main() -> None:
    """Print the two reliability tables."""
    parser = part_parser(__doc__.splitlines()[0])
    parser.add_argument('--bins', type=int, default=10, help='score bins over [0, 1] (default 10)')
    parser.add_argument('--min-score', type=float, default=0.1, help='boxes scored lower are left out')
    args, predictor, samples = parse_part(parser)
    examples = evaluation_examples(samples, predictor.num_frames, AugmentConfig.node_window())
    found = [ScoredBoxes(d.boxes, d.labels, d.scores) for d in ml_detections(predictor, examples)]
    truth = ground_truth(examples)
    print(f'{len(samples)} sequences of {args.split}, {sum(len(f.scores) for f in found)} boxes, IoU {IOU}')
    for title, agnostic in (('any object there', True), ('an object of its class', False)):
        scores, hits = box_hits(found, truth, IOU, class_agnostic=agnostic)
        kept = scores >= args.min_score
        print(f'\n### A box scored >= {args.min_score:g} is real when it matches {title}\n')
        print(reliability(scores[kept], hits[kept], args.bins).markdown())


if __name__ == '__main__':
    main()
