"""Validation mAP, MMD and TMD of one checkpoint for several numbers of draws per hypothesis.

A sampled hypothesis averages N_s gated draws of the mixture decoders (the paper draws N_s in
1..100). Few draws give diverse hypotheses that are each noisier than the maximum-likelihood
layout; many give hypotheses close to it. This scores 10 hypotheses per sequence for each N_s on
(every --every-th sequence of) the S1 validation part, where the preset's value was chosen.

    OMP_NUM_THREADS=1 .venv/bin/python bench/draws_variants.py --data data/generated/v1 --draws 10 30 100
"""

import argparse
from dataclasses import replace

from p2r_ros.inference.predictor import Predictor
from p2r_ros.training.data import open_dataset
from p2r_ros.training.evaluation import detect, evaluation_examples, ground_truth, score


def main() -> None:
    """Print one table row per number of draws."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--data', required=True)
    parser.add_argument('--checkpoint', default=None, help='default: the shipped weights')
    parser.add_argument('--draws', type=int, nargs='+', default=[10, 30, 100])
    parser.add_argument('--every', type=int, default=2, help='use every k-th validation sequence')
    args = parser.parse_args()
    predictor = Predictor.load(args.checkpoint)
    part = open_dataset(args.data, 's1/val')
    examples = evaluation_examples([part[k] for k in range(0, len(part), args.every)],
                                   predictor.num_frames)
    truth = ground_truth(examples)
    print(f'{len(examples)} sequences of s1/val, 10 hypotheses each')
    print('| draws per hypothesis | mAP@0.5 (ML) | MMD@0.5, per-sequence best | MMD@0.5, best whole run '
          '| TMD |\n|---|---|---|---|---|')
    for draws in args.draws:
        predictor.network.config = replace(predictor.network.config, num_draws=draws)
        ml, sampled_eval, sampled_pub = detect(predictor.network, examples, predictor.decode_config,
                                               predictor.class_sizes, hypotheses=10, seed=0)
        report = score(ml, truth, sampled_eval, sampled_pub)
        print(f'| {draws} | {100 * report["map@0.5"]:.1f} | {100 * report["mmd_best_of_n@0.5"]:.1f} | '
              f'{100 * report["mmd@0.5"]:.1f} | {report["tmd"]:.2f} |', flush=True)


if __name__ == '__main__':
    main()
