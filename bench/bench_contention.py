"""How a busy neighbour process slows one window's inference on this machine.

The node's inference thread shares the CPUs with the node's own DDS threads and, in
bench/bench_node.py, with the publisher. This runs `Predictor.predict` on a 2-minute 30 Hz window
alone and beside a neighbour process of each kind, alternating the conditions in cycles so that the
machine's slow drift touches them all alike, and prints the inference thread's CPU time (median of
each cycle's runs, then the median over cycles).

    .venv/bin/python bench/bench_contention.py [--cycles 6] [--runs 15]
"""

import argparse
import subprocess
import sys
import time

import numpy as np
import torch

from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.predictor import Predictor

NEIGHBOURS = {
    'alone': None,
    'python loop (no memory traffic)': 'while True: pass',
    'numpy streaming 32 MB': 'import numpy as np\na = np.random.rand(4_000_000)\nwhile True: a *= 1.0',
}


def window() -> Trajectory:
    """120 s at 30 Hz of a slowly drifting body: the node's default window size."""
    rng = np.random.default_rng(0)
    joints = np.cumsum(rng.normal(0.0, 0.01, (3600, 22, 3)), axis=0)
    joints[..., 2] += 1.0
    return Trajectory.from_array(joints, fps=30.0)


def main() -> None:
    """Print one line per condition."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--cycles', type=int, default=6)
    parser.add_argument('--runs', type=int, default=15, help='predict calls per condition and cycle')
    args = parser.parse_args()
    torch.set_num_threads(1)
    predictor = Predictor.load()
    predictor.warm_up()
    traj = window()
    medians: dict[str, list[float]] = {name: [] for name in NEIGHBOURS}
    for _ in range(args.cycles):
        for name, code in NEIGHBOURS.items():
            neighbour = None if code is None else subprocess.Popen([sys.executable, '-c', code])
            time.sleep(0.3)  # the neighbour is up and running
            times = []
            for _ in range(args.runs):
                began = time.thread_time()
                predictor.predict(traj)
                times.append(1000 * (time.thread_time() - began))
            medians[name].append(float(np.median(times)))
            if neighbour is not None:
                neighbour.kill()
                neighbour.wait()
    for name, values in medians.items():
        print(f'{name:32s} {np.median(values):5.1f} ms (cycles: {", ".join(f"{v:.1f}" for v in values)})')


if __name__ == '__main__':
    main()
