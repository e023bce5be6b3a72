"""Phantom furniture: boxes on real motion capture that involves no furniture at all.

Every .npz clip in DIR (joints (T, 22, 3) SMPL order, REP 103, `fps`, optional `activity`) is one
window (p2r_ros.training.phantoms); every box published at --threshold (the node's publish
threshold on objectness, 0.5) is a phantom, because nobody in these clips touches furniture. The
table
gives boxes per clip and per minute of motion by activity, for the model and for the seat rule
(p2r_ros.training.seat_rule, whose boxes all count: it has no score threshold of its own), and the
classes the model's phantoms take. Target: at most 0.2 phantom boxes per minute.

    .venv/bin/python bench/phantoms.py [DIR] [--checkpoint NAME] [--threshold 0.5]

DIR defaults to the clips bundled in examples/real_motion; ../shared/data/real_motion holds the
whole set they were taken from.
"""

import argparse
from pathlib import Path

import torch

from p2r_ros.inference.predictor import Predictor
from p2r_ros.training.phantoms import ALL, count_phantoms
from p2r_ros.training.seat_rule import SeatRule


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('clips', type=Path, nargs='?', default=Path('examples/real_motion'),
                        help='directory of .npz clips with no furniture in them '
                             '(default: the bundled examples/real_motion)')
    parser.add_argument('--checkpoint', help='checkpoint (default: the shipped weights)')
    parser.add_argument('--threshold', type=float, default=0.5,
                        help='objectness a box needs to be published (default 0.5, the node\'s)')
    args = parser.parse_args()
    paths = sorted(args.clips.glob('*.npz'))
    if not paths:
        parser.error(f'no .npz clips in {args.clips}')
    torch.set_num_threads(1)
    model = count_phantoms(Predictor.load(args.checkpoint), paths, args.threshold)
    rule = count_phantoms(SeatRule(), paths, threshold=0.0)
    print(f'{len(paths)} clips, {model.seconds[ALL] / 60:.1f} min, boxes published at objectness '
          f'{args.threshold:g}\n')
    print('| activity | clips | minutes | model boxes per clip | model per minute | '
          'rule boxes per clip | rule per minute |\n|---|---|---|---|---|---|---|')
    for group in model.activities:
        cells = [f'{who.per_clip(group):.2f} | {who.per_minute(group):.2f}' for who in (model, rule)]
        print(f'| {group} | {model.clips[group]} | {model.seconds[group] / 60:.1f} | {cells[0]} '
              f'| {cells[1]} |')
    print('\nclasses of the model\'s phantoms: '
          + (', '.join(f'{label} {count}' for label, count in model.classes.most_common()) or 'none'))


if __name__ == '__main__':
    main()
