"""What one window costs the scene map, and what the map's memory grows with.

A map of --objects known objects (a grid of chairs, cabinets, desks and beds 4 m apart) takes
windows of --window-s at --rate Hz in which the person walks past and sits at some of them, each
window's ML layout holding --boxes boxes on known objects with --samples sampled layouts: the
node's case after a long day. Prints the median and p90 wall time (and the median thread CPU
time, which a busy neighbour inflates less) of SceneMap.update over --updates windows ticked 1 s
apart (each new second of poses is fresh evidence, as in the node), and, in a second pass, the
memory traced (tracemalloc) after building the map, after half the updates and after all, with
the last window let go: memory that follows the objects, not the windows. Target: under 1 ms
per window for 100 objects.

    OMP_NUM_THREADS=1 .venv/bin/python bench/scene_map_cost.py [--objects 10 100 1000] [--updates 300]
"""

import argparse
import time
import tracemalloc

import numpy as np

from p2r_ros.core.layout import Box, Layout, Prediction
from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.streaming.scene_map import SceneMap

LABELS = ('chair', 'cabinet', 'desk', 'bed')
SIZES = {'chair': (0.5, 0.5, 0.9), 'cabinet': (0.9, 0.45, 1.8), 'desk': (1.4, 0.8, 0.75),
         'bed': (2.0, 1.6, 0.5)}
SPACING_M = 4.0  # far enough that no stop is within reach_m of a neighbour
STAND_M = 1.3  # the person stands this far from a centre: outside every footprint, turned as it is


def grid_boxes(count: int) -> list[Box]:
    """`count` objects on a square grid SPACING_M apart, classes in turn."""
    side = int(np.ceil(np.sqrt(count)))
    return [Box(LABELS[k % 4], 0.8, (SPACING_M * (k % side), SPACING_M * (k // side), 0.4),
                SIZES[LABELS[k % 4]], 0.1 * k) for k in range(count)]


def walk(start_s: float, seconds: float, rate: float, targets: list[Box], rng: np.random.Generator
         ) -> Trajectory:
    """A person going from one target to the next (STAND_M in front of each), standing there a while."""
    count = round(seconds * rate)
    t = np.arange(count) / count
    stops = np.array([(b.center[0], b.center[1] - STAND_M) for b in targets])
    leg = np.minimum((t * len(stops)).astype(int), len(stops) - 1)
    pelvis = np.c_[stops[leg] + rng.normal(0, 0.02, (count, 2)), np.full(count, 0.95)]
    joints = np.repeat(pelvis[:, None], 22, axis=1)
    for foot in ('left_foot', 'right_foot'):
        joints[:, JOINT_INDEX[foot], 2] = 0.05
    stamps = np.round((start_s + np.arange(count) / rate) * 1e9).astype(np.int64) + 1_700_000_000 * 10**9
    return Trajectory.from_array(joints, timestamps_ns=stamps)


def jittered(boxes: list[Box], rng: np.random.Generator, metres: float) -> Layout:
    return Layout(tuple(Box(b.label, b.score, tuple(np.add(b.center, rng.normal(0, metres, 3)).tolist()),
                            b.size, b.yaw) for b in boxes))


def run(objects: int, updates: int, window_s: float, rate: float, boxes: int, samples: int,
        traced: bool) -> tuple[np.ndarray, np.ndarray, list[float]]:
    """Build the map and take the windows: per update wall and thread-CPU ms, and with `traced`
    the traced MiB held (the map, the window and prediction let go) after building, after half
    the updates and after all (else none: tracing slows numpy).
    """
    rng = np.random.default_rng(0)
    known = grid_boxes(objects)
    if traced:
        tracemalloc.start()
    scene = SceneMap()
    scene.update(Prediction(Layout(tuple(known)), ()), walk(0.0, window_s, rate, known[:1], rng))
    held = [tracemalloc.get_traced_memory()[0] / 2**20] if traced else []
    wall, cpu = [], []
    for k in range(updates):
        targets = [known[int(i)] for i in rng.choice(objects, size=min(boxes, objects), replace=False)]
        window = walk(1.0 + k, window_s, rate, targets, rng)
        prediction = Prediction(jittered(targets, rng, 0.05),
                                tuple(jittered(targets, rng, 0.1) for _ in range(samples)))
        began, began_cpu = time.perf_counter(), time.thread_time()
        scene.update(prediction, window)
        if not traced:  # the timings would be traced too: two floats a window
            wall.append(time.perf_counter() - began)
            cpu.append(time.thread_time() - began_cpu)
        del window, prediction
        if traced and k + 1 in (updates // 2, updates):
            held.append(tracemalloc.get_traced_memory()[0] / 2**20)
    if traced:
        tracemalloc.stop()
    # Every box is on a known object and no stop is within reach of another: none added or lost.
    assert len(scene) == scene.to_dict()['next_id'] == objects, f'{len(scene)} objects, not {objects}'
    return np.array(wall) * 1e3, np.array(cpu) * 1e3, held


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--objects', type=int, nargs='+', default=[10, 100, 1000])
    parser.add_argument('--updates', type=int, default=300)
    parser.add_argument('--window-s', type=float, default=120.0)
    parser.add_argument('--rate', type=float, default=30.0)
    parser.add_argument('--boxes', type=int, default=8, help='ML boxes per window, each on a known object')
    parser.add_argument('--samples', type=int, default=10)
    args = parser.parse_args()
    print('| objects | update wall median / p90 (ms) | thread CPU median (ms) | traced memory after '
          f'building / {args.updates // 2} / {args.updates} updates (MiB) |\n|---|---|---|---|')
    for objects in args.objects:
        common = (objects, args.updates, args.window_s, args.rate, args.boxes, args.samples)
        wall, cpu, _ = run(*common, traced=False)
        _, _, held = run(*common, traced=True)
        print(f'| {objects} | {np.median(wall):.2f} / {np.percentile(wall, 90):.2f} | {np.median(cpu):.2f} '
              f'| {" / ".join(f"{m:.3f}" for m in held)} |', flush=True)

if __name__ == '__main__':
    main()
