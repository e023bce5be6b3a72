"""Inference time of two or more checkpoints on the same real windows, interleaved in one process.

This machine's speed drifts by up to 2x within minutes, so timings taken in separate runs do not
compare; here every window is run by each checkpoint in turn, and the drift touches them alike.
Windows are the node's default (120 s, ending every --every seconds of the bundled bedroom
recording), with its 30 Hz poses as they come out of the bag.

    OMP_NUM_THREADS=1 .venv/bin/python bench/compare_checkpoints.py CKPT_A p2r_ros/weights/p2r_small
"""

import argparse
import time

import numpy as np
import torch

from p2r_ros.bags.bag import read_messages
from p2r_ros.core.resources import share_path
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.messages.poses import parse_pose_array
from p2r_ros.messages.topics import RECORDED_POSES_TOPIC


def bag_windows(bag: str, span_s: float, every_s: float) -> list[Trajectory]:
    """Windows of at most span_s of the bag's poses, one ending every every_s seconds."""
    frames = [parse_pose_array(m.raw) for m in read_messages(bag, [RECORDED_POSES_TOPIC])]
    stamps = np.array([stamp for stamp, _, _ in frames])
    joints = np.stack([points for _, _, points in frames])
    times = (stamps - stamps[0]) / 1e9
    windows = []
    for end in np.arange(every_s, times[-1] + 1e-9, every_s):
        rows = (times > end - span_s) & (times <= end)
        windows.append(Trajectory.from_array(joints[rows], timestamps_ns=stamps[rows],
                                             frame_id=frames[0][1]))
    return windows


def main() -> None:
    """Print each checkpoint's median and 90th percentile, ML layout and ML + samples."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('checkpoints', nargs='+')
    parser.add_argument('--bag', default=str(share_path('examples', 'bedroom_30hz.mcap')))
    parser.add_argument('--every', type=float, default=3.0, help='seconds between window ends')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--samples', type=int, default=10)
    args = parser.parse_args()
    torch.set_num_threads(1)
    predictors = [Predictor.load(c) for c in args.checkpoints]
    for predictor in predictors:
        predictor.warm_up()
    windows = bag_windows(args.bag, 120.0, args.every)
    # Per checkpoint in the order given (the same one twice times the drift between runs alone):
    # the ML layout's and ML + samples' seconds.
    times: list[tuple[list[float], list[float]]] = [([], []) for _ in predictors]
    for _ in range(args.repeats):
        for window in windows:
            for predictor, (ml, both) in zip(predictors, times, strict=True):
                began = time.perf_counter()
                predictor.predict(window)
                middle = time.perf_counter()
                predictor.predict_with_samples(window, args.samples)
                ml.append(middle - began)
                both.append(time.perf_counter() - middle)
    print(f'{len(windows)} windows x {args.repeats}, 1 thread, interleaved')
    print(f'| checkpoint | frames | ML layout, median / p90 | ML + {args.samples} samples, median / p90 |')
    print('|---|---|---|---|')
    for name, predictor, seconds in zip(args.checkpoints, predictors, times, strict=True):
        ml, both = (1000 * np.array(t) for t in seconds)
        print(f'| {name} | {predictor.num_frames} | {np.median(ml):.1f} / {np.quantile(ml, 0.9):.1f} ms '
              f'| {np.median(both):.1f} / {np.quantile(both, 0.9):.1f} ms |')


if __name__ == '__main__':
    main()
