"""Phantom furniture: boxes on real motion capture that involves no furniture at all.

Every .npz clip in DIR (joints (T, 22, 3) SMPL order, REP 103, `fps`, optional `activity`) is one
window, as `p2r predict clip.npz` sees it; every box scored at or above --threshold (the node's
publish threshold, 0.5) is a phantom, because nobody in these clips touches furniture. The table
gives boxes per clip and per minute of motion by activity, for the model and for the seat rule
(p2r_ros.training.seat_rule, whose boxes all count: it has no score threshold of its own), and the
classes the model's phantoms take. Target: at most 0.2 phantom boxes per minute.

    .venv/bin/python bench/phantoms.py ../shared/data/real_motion [--checkpoint NAME] [--threshold 0.5]
"""

import argparse
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import torch

from p2r_ros.inference.inputs import load_trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.training.seat_rule import SeatRule


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('clips', type=Path, help='directory of .npz clips with no furniture in them')
    parser.add_argument('--checkpoint', help='checkpoint (default: the shipped weights)')
    parser.add_argument('--threshold', type=float, default=0.5, help='score a box needs to count')
    args = parser.parse_args()
    paths = sorted(args.clips.glob('*.npz'))
    if not paths:
        parser.error(f'no .npz clips in {args.clips}')
    torch.set_num_threads(1)
    model, rule = Predictor.load(args.checkpoint), SeatRule()
    seconds, clips = Counter(), Counter()
    boxes: dict[str, Counter] = defaultdict(Counter)
    classes = Counter()
    for path in paths:
        with np.load(path, allow_pickle=False) as archive:
            activity = str(archive['activity']) if 'activity' in archive.files else 'unknown'
        traj = load_trajectory(path)
        found = [b for b in model.predict(traj).boxes if b.score >= args.threshold]
        classes.update(b.label for b in found)
        for group in (activity, 'all'):
            seconds[group] += traj.duration_s
            clips[group] += 1
            boxes['model'][group] += len(found)
            boxes['rule'][group] += len(rule.predict(traj))
    print(f'{len(paths)} clips, {seconds["all"] / 60:.1f} min, boxes scored >= {args.threshold:g}\n')
    print('| activity | clips | minutes | model boxes per clip | model per minute | '
          'rule boxes per clip | rule per minute |\n|---|---|---|---|---|---|---|')
    for group in sorted(clips, key=lambda g: (g == 'all', g)):
        minutes = seconds[group] / 60
        cells = [f'{boxes[who][group] / clips[group]:.2f} | {boxes[who][group] / minutes:.2f}'
                 for who in ('model', 'rule')]
        print(f'| {group} | {clips[group]} | {minutes:.1f} | {cells[0]} | {cells[1]} |')
    print('\nclasses of the model\'s phantoms: '
          + (', '.join(f'{label} {count}' for label, count in classes.most_common()) or 'none'))


if __name__ == '__main__':
    main()
