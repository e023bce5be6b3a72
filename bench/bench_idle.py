"""How idling between windows, as the node does at 1 Hz, slows each window's inference.

The node's inference thread sleeps between timer ticks. This runs `Predictor.predict` on the
bedroom recording's last 2-minute window back to back and then after a sleep of --idle seconds
each, alternating the two in cycles (the machine's speed drifts), and prints the thread's CPU time
(so time spent waiting for a core does not count), median of each cycle's runs.

    .venv/bin/python bench/bench_idle.py [--cycles 3] [--runs 10] [--idle 1.0]
"""

import argparse
import time

import numpy as np
import torch
from compare_checkpoints import bag_windows

from p2r_ros.core.resources import share_path
from p2r_ros.inference.predictor import Predictor


def main() -> None:
    """Print one line per cycle."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--checkpoint', default=None, help='default: the shipped weights')
    parser.add_argument('--cycles', type=int, default=3)
    parser.add_argument('--runs', type=int, default=10)
    parser.add_argument('--idle', type=float, default=1.0, help='seconds of sleep before each idle run')
    args = parser.parse_args()
    torch.set_num_threads(1)
    predictor = Predictor.load(args.checkpoint)
    predictor.warm_up()
    window = bag_windows(str(share_path('examples', 'bedroom_30hz.mcap')), 120.0, 3.0)[-1]

    def cpu_ms(idle_s: float) -> float:
        times = []
        for _ in range(args.runs):
            if idle_s:
                time.sleep(idle_s)
            began = time.thread_time()
            predictor.predict(window)
            times.append(time.thread_time() - began)
        return 1000 * float(np.median(times))

    for cycle in range(args.cycles):
        print(f'cycle {cycle}: back to back {cpu_ms(0.0):.1f} ms, after {args.idle:g} s idle '
              f'{cpu_ms(args.idle):.1f} ms (inference thread CPU time, median of {args.runs})', flush=True)


if __name__ == '__main__':
    main()
