r"""What the model puts under each stop of the Pose2Room demo trajectory.

The paper's demo trajectory (bundled in examples/, no ground truth) is read stop by stop in
docs/MODEL.md: does a low stop (sitting or crouching) get a seat-class box under the pelvis?
This prints the table that reading comes from (`p2r_ros.training.stops`): each stop (the pelvis
slower than --speed for at least --min-stop seconds), its mean and lowest pelvis, whether the
person sits there, the box of the maximum-likelihood layout whose footprint is nearest, and the
best seat-class box under the pelvis. The layout is the model's prediction of
the whole trajectory, as `p2r predict` makes it, or the ML layout of a given `p2r predict` JSON.

    .venv/bin/python bench/paper_stops.py [--checkpoint CKPT]
    .venv/bin/python bench/paper_stops.py JOINTS.npy [PREDICTION.json] --layout smpl22 --convention ros \
        --fps 30
"""

import argparse
import json
from pathlib import Path

from p2r_ros.core.layout import Prediction
from p2r_ros.core.resources import share_path
from p2r_ros.inference.inputs import load_trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.training.stops import read_stops

DEMO = 'pose2room_demo_input_joints.npy'


def main() -> None:
    """Print one table row per stop."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('joints', nargs='?', default=str(share_path('examples', DEMO)),
                        help='a .npy or .npz pose file (default: the bundled Pose2Room demo trajectory)')
    parser.add_argument('prediction', nargs='?',
                        help="p2r predict's JSON of that file (default: predict it here with --checkpoint)")
    parser.add_argument('--checkpoint', default=None, help='default: the shipped weights')
    # The defaults read the demo file as it is stored.
    parser.add_argument('--layout', default='unity53', help='joint layout of the pose file (default unity53)')
    parser.add_argument('--convention', default='unity', choices=('ros', 'unity'),
                        help='axes of the pose file (default unity)')
    parser.add_argument('--fps', type=float, default=5.0, help='frame rate of a .npy input (default 5)')
    parser.add_argument('--speed', type=float, default=0.15, help='m/s (default 0.15)')
    parser.add_argument('--min-stop', type=float, default=1.0, help='s (default 1)')
    args = parser.parse_args()
    try:
        trajectory = load_trajectory(args.joints, args.layout, args.convention, args.fps)  # as p2r predict
        if args.prediction:
            layout = Prediction.from_dict(json.loads(Path(args.prediction).read_text())).ml
        else:
            layout = Predictor.load(args.checkpoint).predict(trajectory)
        readings = read_stops(trajectory, layout, args.speed, args.min_stop)
    except (ValueError, OSError) as error:
        parser.error(str(error))
    print('| stop (s) | mean pelvis (x, y) | pelvis z mean / min (m) | seated | nearest box '
          '| to its footprint (m) | to its centre (m) | seat under the pelvis |')
    print('|---|---|---|---|---|---|---|---|')
    for r in readings:
        seat = f'{r.seat.label} {r.seat.score:.2f}' if r.seat else '-'
        print(f'| {r.start_s:.1f}-{r.end_s:.1f} | ({r.pelvis_mean[0]:.2f}, {r.pelvis_mean[1]:.2f}) '
              f'| {r.pelvis_mean[2]:.2f} / {r.pelvis_min_z:.2f} | {"yes" if r.seated else "no"} '
              f'| {r.box.label} {r.box.score:.2f} | {r.to_footprint:.2f} | {r.to_centre:.2f} | {seat} |')


if __name__ == '__main__':
    main()
