"""Phantom furniture: boxes on real motion capture that involves no furniture at all.

Every .npz clip in DIR (joints (T, 22, 3) SMPL order, REP 103, `fps`, optional `activity`) is one
window (p2r_ros.training.phantoms); every box published at --threshold (the node's publish
threshold on objectness, 0.5) is a phantom, because nobody in these clips touches furniture. The
table
gives boxes per clip and per minute of motion by activity, for the model and for the seat rule
(p2r_ros.training.seat_rule, whose boxes all count: it has no score threshold of its own), and the
classes the model's phantoms take. Target: at most 0.2 phantom boxes per minute.

A second table gives what p2r_node itself would publish: the short clips of each body joined into
recordings (p2r_ros.training.joined_clips), and the long files as they are, each run through
every window the node runs over it (10 s at start-up growing to 120 s, one a second; the node's
parameter defaults), the boxes of every window's ML layout counted per minute of window, as the
model gave them and as the node publishes them, confirmed by the windows before
(p2r_ros.bags.window_phantoms).

    .venv/bin/python bench/phantoms.py [DIR] [--checkpoint NAME] [--threshold 0.5] [--confirm-windows 2]

DIR defaults to the clips bundled in examples/real_motion; ../shared/data/real_motion holds the
whole set they were taken from.
"""

import argparse
from pathlib import Path

import torch

from p2r_ros.bags.window_phantoms import WindowPhantoms, count_window_phantoms
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.inputs import load_trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.streaming.params import defaults
from p2r_ros.training.joined_clips import joined_recordings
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
    parser.add_argument('--confirm-windows', type=int, default=defaults()['confirm_windows'],
                        help="the node's confirm_windows for the published boxes (default: the node's)")
    args = parser.parse_args()
    paths = sorted(args.clips.glob('*.npz'))
    if not paths:
        parser.error(f'no .npz clips in {args.clips}')
    torch.set_num_threads(1)
    predictor = Predictor.load(args.checkpoint)
    model = count_phantoms(predictor, paths, args.threshold)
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
    node_windows(predictor, paths, {**defaults(), 'score_threshold': args.threshold,
                                    'confirm_windows': args.confirm_windows})


def node_windows(predictor: Predictor, paths: list[Path], values: dict) -> None:
    """The table of what the node's windows publish over the joined clips and the long files."""
    joined = [Trajectory.from_array(r.joints, fps=r.fps)
              for r in joined_recordings([p for p in paths if not p.name.startswith('long_')])]
    groups = {'short clips joined, one body each': joined,
              'long files': [load_trajectory(p) for p in paths if p.name.startswith('long_')]}
    print('\nThe node\'s windows (10 s to 120 s, one a second), boxes per minute of window:\n\n'
          '| recordings | count | minutes | windows | model gave | published (confirmed) '
          '| windows showing a box | rule gave | rule published |\n|---|---|---|---|---|---|---|---|---|')
    counts = {group: (count_window_phantoms(predictor, trajs, values),
                      count_window_phantoms(SeatRule(), trajs, {**values, 'score_threshold': 0.0}))
              for group, trajs in groups.items() if trajs}
    counts['all'] = tuple(sum(c, start=WindowPhantoms()) for c in zip(*counts.values(), strict=True))
    for group, (model, rule) in counts.items():
        print(f'| {group} | {model.recordings} | {model.seconds / 60:.1f} | {model.windows} '
              f'| {model.per_minute(published=False):.2f} | {model.per_minute():.2f} '
              f'| {model.share_published:.2f} | {rule.per_minute(published=False):.2f} '
              f'| {rule.per_minute():.2f} |', flush=True)
    classes = counts['all'][0].classes
    print('\nclasses of the model\'s published boxes in all windows: '
          + (', '.join(f'{label} {count}' for label, count in classes.most_common()) or 'none'))
    # A recording of 10-120 s is one window to `p2r predict`: the whole of each joined one.
    whole = [t for t in joined if t.duration_s >= values['min_window_s']]
    minutes = sum(t.duration_s for t in whole) / 60.0
    cells = [sum(len(who.predict(t, threshold=limit).boxes) for t in whole) / max(minutes, 1e-9)
             for who, limit in ((predictor, values['score_threshold']), (SeatRule(), 0.0))]
    print(f'\nthe {len(whole)} joined recordings of {values["min_window_s"]:g} s or more, each one window '
          f'(as p2r predict takes them; {minutes:.1f} min): model {cells[0]:.2f} boxes a minute, '
          f'rule {cells[1]:.2f}')


if __name__ == '__main__':
    main()
