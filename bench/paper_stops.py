r"""Where the person of a trajectory stops, how low the pelvis goes, and which predicted box is nearest.

docs/RESULTS.md reads the shipped model's layout of the paper's demo trajectory stop by stop: does
a low stop (sitting or crouching) get a seat-class box under the pelvis? This prints the table
that reading comes from. A stop is the pelvis moving slower than --speed for at least --min-stop
seconds; each stop's mean pelvis position is compared with every box's footprint.

    .venv/bin/p2r predict ../shared/data/pose2room_demo_input_joints.npy --layout unity53 \
        --convention unity --fps 5 --out docs/paper_demo_prediction.json
    .venv/bin/python bench/paper_stops.py ../shared/data/pose2room_demo_input_joints.npy \
        docs/paper_demo_prediction.json --layout unity53 --convention unity --fps 5
"""

import argparse
import json
from pathlib import Path

import numpy as np
from shapely.geometry import Point, Polygon

from p2r_ros.core.geometry import box_corners
from p2r_ros.core.skeleton import ROOT
from p2r_ros.inference.inputs import load_trajectory


def stops(pelvis: np.ndarray, fps: float, speed: float, min_stop: float) -> list[tuple[int, int]]:
    """(first, end) frame ranges in which the horizontal pelvis speed stays under `speed`."""
    slow = np.r_[np.linalg.norm(np.diff(pelvis[:, :2], axis=0), axis=1) * fps < speed, False]
    edges = np.flatnonzero(np.diff(np.r_[0, slow.astype(int), 0]))
    return [(a, b) for a, b in zip(edges[::2], edges[1::2], strict=True) if b - a >= min_stop * fps]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('joints', help='the .npy or .npz the prediction was made from')
    parser.add_argument('prediction', help="p2r predict's JSON")
    parser.add_argument('--layout', default='smpl22')
    parser.add_argument('--convention', default='ros')
    parser.add_argument('--fps', type=float, help='frame rate of a .npy input')
    parser.add_argument('--speed', type=float, default=0.15, help='m/s (default 0.15)')
    parser.add_argument('--min-stop', type=float, default=1.0, help='s (default 1)')
    args = parser.parse_args()

    trajectory = load_trajectory(args.joints, args.layout, args.convention, args.fps)  # as p2r predict
    pelvis = trajectory.joints[:, ROOT]
    fps = 1e9 / np.median(np.diff(trajectory.timestamps_ns))
    layout = json.loads(Path(args.prediction).read_text())['ml']
    boxes = np.array([[*b['center'], *b['size'], b['yaw']] for b in layout])
    footprints = [Polygon(corners[:4, :2]) for corners in box_corners(boxes)]
    print('| stop (s) | mean pelvis (x, y) | pelvis z mean / min (m) | nearest box | to its footprint (m) '
          '| to its centre (m) |')
    print('|---|---|---|---|---|---|')
    for first, end in stops(pelvis, fps, args.speed, args.min_stop):
        mean = pelvis[first:end].mean(axis=0)
        distances = [Point(mean[:2]).distance(footprint) for footprint in footprints]
        k = int(np.argmin(distances))
        print(f'| {first / fps:.1f}-{end / fps:.1f} | ({mean[0]:.2f}, {mean[1]:.2f}) '
              f'| {mean[2]:.2f} / {pelvis[first:end, 2].min():.2f} '
              f'| {layout[k]["label"]} {layout[k]["score"]:.2f} | {distances[k]:.2f} '
              f'| {np.linalg.norm(boxes[k, :2] - mean[:2]):.2f} |')


if __name__ == '__main__':
    main()
