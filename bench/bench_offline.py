"""`p2r predict BAG` speed: how much faster than real time the node's pipeline runs on a bag.

Processes the bundled 30 Hz bedroom recording (128 s) with the node's default parameters and the
shipped model, with and without sampled layouts and an output bag, and prints the real-time factor
(recording duration / wall time) of each, at 1 and 2 torch threads, and with worker processes.

    .venv/bin/python bench/bench_offline.py [--bag examples/bedroom_30hz.mcap] [--repeats 3]
    .venv/bin/python bench/bench_offline.py --stages   # where one process's time goes, per tick
"""

import argparse
import collections
import functools
import tempfile
import time
from pathlib import Path

import torch

import p2r_ros.bags.offline
import p2r_ros.inference.predictor
import p2r_ros.streaming.output
from p2r_ros.bags.bag import BagWriter, read_messages
from p2r_ros.bags.offline import process_bag
from p2r_ros.core.resources import share_path
from p2r_ros.inference.predictor import Predictor
from p2r_ros.messages.topics import RECORDED_POSES_TOPIC
from p2r_ros.model import P2RNet
from p2r_ros.streaming.params import defaults
from p2r_ros.streaming.stream import LayoutStream


def duration_s(bag: Path) -> float:
    """Span of the recording's log times."""
    times = [m.log_time_ns for m in read_messages(bag, [RECORDED_POSES_TOPIC])]
    return (times[-1] - times[0]) / 1e9


def timed_stages() -> collections.Counter:
    """Wrap the pipeline's stages in wall-clock timers; returns the Counter they add seconds to.

    The stages are public functions and methods that offline processing reaches by name, so the
    wrapping measures the real pipeline (cProfile would inflate its many small Python calls
    instead). The module-level functions are wrapped where they are looked up.
    """
    spent: collections.Counter = collections.Counter()
    stages = [(p2r_ros.inference.predictor, 'model_input', 'window resampling and offset'),
              (P2RNet, 'encode', 'encoder'),
              (P2RNet, 'decode_ml', 'ML decoders'),
              (P2RNet, 'decode_samples', 'sample draws'),
              (p2r_ros.inference.predictor, 'decode_boxes', 'decoding and NMS (ML + samples)'),
              (p2r_ros.streaming.output, 'sample_markers', 'sample markers'),
              (p2r_ros.streaming.output, 'layout_markers', 'layout markers'),
              (p2r_ros.streaming.output, 'serialize_markers', 'marker serialisation'),
              (BagWriter, 'write_raw', 'bag writing'),
              (LayoutStream, 'add', 'pose conversion and window'),
              (p2r_ros.bags.offline, 'parse_pose_array', 'pose parsing')]
    for owner, name, label in stages:
        inner = getattr(owner, name)

        @functools.wraps(inner)
        def timed(*args, _inner=inner, _label=label, **kwargs):
            began = time.perf_counter()
            try:
                return _inner(*args, **kwargs)
            finally:
                spent[_label] += time.perf_counter() - began
        setattr(owner, name, timed)
    return spent


def main() -> None:
    """Print one line per configuration: the best of --repeats runs."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--bag', type=Path, default=share_path('examples', 'bedroom_30hz.mcap'))
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--workers', type=int, default=2, help='worker processes of the last run')
    parser.add_argument('--stages', action='store_true',
                        help='one run of the full pipeline in one process, timed stage by stage')
    args = parser.parse_args()
    span = duration_s(args.bag)
    predictor = Predictor.load()
    print(f'{args.bag.name}: {span:.1f} s of poses')
    if args.stages:
        torch.set_num_threads(1)
        predictor.warm_up()
        spent = timed_stages()
        with tempfile.TemporaryDirectory() as tmp:
            began = time.perf_counter()
            result = process_bag(args.bag, RECORDED_POSES_TOPIC, predictor, defaults(), progress=False,
                                 out_bag=Path(tmp) / 'out.mcap')
            total = time.perf_counter() - began
        ticks = len(result.predictions)
        print(f'{ticks} layouts in {total:.2f} s = {span / total:.1f}x real time; per tick:')
        for label, seconds in spent.most_common():
            print(f'  {label:34s} {1000 * seconds / ticks:5.1f} ms')
        print(f'  {"everything else":34s} {1000 * (total - sum(spent.values())) / ticks:5.1f} ms')
        return
    configs = [(threads, 1, samples, write) for threads in (1, 2)
               for samples, write in ((0, False), (10, False), (10, True))]
    configs += [(1, args.workers, 10, True)]
    for threads, workers, samples, write in configs:
        torch.set_num_threads(threads)
        values = {**defaults(), 'num_samples': samples}
        best = float('inf')
        for _ in range(args.repeats):
            with tempfile.TemporaryDirectory() as tmp:
                began = time.perf_counter()
                result = process_bag(args.bag, RECORDED_POSES_TOPIC, predictor, values, progress=False,
                                     out_bag=Path(tmp) / 'out.mcap' if write else None, workers=workers)
                best = min(best, time.perf_counter() - began)
        print(f'threads={threads} workers={workers} samples={samples} out_bag={write}: '
              f'{len(result.predictions)} layouts in {best:.2f} s = {span / best:.1f}x real time', flush=True)


if __name__ == '__main__':
    main()
