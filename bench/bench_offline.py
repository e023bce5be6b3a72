"""`p2r predict BAG` speed: how much faster than real time the node's pipeline runs on a bag.

Processes the bundled 30 Hz bedroom recording (128 s) with the node's default parameters and the
shipped model, with and without sampled layouts and an output bag, and prints the real-time factor
(recording duration / wall time) and the CPU seconds of each, one window per encoder pass and
--batch of them, at 1 and 2 torch threads, and with worker processes. The configurations take
turns within each repeat, so the ratios within one run hold on a machine shared with other jobs.

    .venv/bin/python bench/bench_offline.py [--bag examples/bedroom_30hz.mcap] [--repeats 3]
    .venv/bin/python bench/bench_offline.py --batches 1 2 4 8 16 32   # the choice of the default
    .venv/bin/python bench/bench_offline.py --stages [--batch 1]   # where one process's time goes
"""

import argparse
import collections
import functools
import os
import tempfile
import time
from pathlib import Path

import torch

import p2r_ros.inference.predictor
import p2r_ros.streaming.output
import p2r_ros.streaming.stream
from p2r_ros.bags.bag import BagWriter, read_messages
from p2r_ros.bags.offline import DEFAULT_BATCH, process_bag
from p2r_ros.core.resources import share_path
from p2r_ros.inference.predictor import Predictor
from p2r_ros.messages.topics import RECORDED_POSES_TOPIC
from p2r_ros.model import P2RNet
from p2r_ros.streaming.params import defaults
from p2r_ros.streaming.scene_map import SceneMap
from p2r_ros.streaming.stream import LayoutStream


def duration_s(bag: Path) -> float:
    """Span of the recording's log times."""
    times = [m.log_time_ns for m in read_messages(bag, [RECORDED_POSES_TOPIC])]
    return (times[-1] - times[0]) / 1e9


def timed_stages() -> collections.Counter:
    """Wrap the pipeline's stages in CPU-time timers (the stages run in this one thread, and other
    jobs on the machine slow CPU time down less than wall time); returns the Counter they add
    seconds to.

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
              (p2r_ros.streaming.output, 'scene_markers', 'scene markers'),
              (SceneMap, 'update', 'scene map update'),
              (p2r_ros.streaming.output, 'serialize_markers', 'marker serialisation'),
              (BagWriter, 'write_raw', 'bag writing'),
              (LayoutStream, 'add', 'pose conversion and window'),
              (p2r_ros.streaming.stream, 'parse_pose_array', 'pose parsing')]
    for owner, name, label in stages:
        inner = getattr(owner, name)

        @functools.wraps(inner)
        def timed(*args, _inner=inner, _label=label, **kwargs):
            began = time.process_time()
            try:
                return _inner(*args, **kwargs)
            finally:
                spent[_label] += time.process_time() - began
        setattr(owner, name, timed)
    return spent


def cpu_seconds() -> float:
    """CPU time of this process, its threads and its finished worker processes: the work done,
    which other jobs on the machine slow down far less than the wall time.
    """
    times = os.times()
    return times.user + times.system + times.children_user + times.children_system


def run_seconds(bag: Path, predictor: Predictor, threads: int, workers: int, batch: int,
                samples: int, write: bool) -> tuple[float, float]:
    """Wall and CPU seconds of one process_bag over the bag in one configuration."""
    torch.set_num_threads(threads)
    values = {**defaults(), 'num_samples': samples}
    with tempfile.TemporaryDirectory() as tmp:
        began, cpu = time.perf_counter(), cpu_seconds()
        process_bag(bag, RECORDED_POSES_TOPIC, predictor, values, progress=False,
                    out_bag=Path(tmp) / 'out.mcap' if write else None, workers=workers, batch=batch)
        return time.perf_counter() - began, cpu_seconds() - cpu


def print_stages(bag: Path, predictor: Predictor, span: float, batch: int, repeats: int) -> None:
    """One window per pass and `batch` of them, in turns: per tick, the CPU time of each stage of
    the run whose CPU time was least.
    """
    torch.set_num_threads(1)
    predictor.warm_up()
    spent = timed_stages()
    best: dict[int, tuple[float, float, collections.Counter]] = {}
    for _ in range(repeats):
        for size in (1, batch):
            spent.clear()
            with tempfile.TemporaryDirectory() as tmp:
                began, cpu = time.perf_counter(), time.process_time()
                result = process_bag(bag, RECORDED_POSES_TOPIC, predictor, defaults(), progress=False,
                                     out_bag=Path(tmp) / 'out.mcap', batch=size)
                wall, cpu = time.perf_counter() - began, time.process_time() - cpu
            if size not in best or cpu < best[size][1]:
                best[size] = (wall, cpu, collections.Counter(spent))
    ticks = result.layouts
    for size, (wall, cpu, _) in best.items():
        print(f'batch {size}: {ticks} layouts in {wall:.2f} s = {span / wall:.1f}x real time, '
              f'{cpu:.2f} CPU s')
    print(f'CPU per tick, ms: {"":30s} ' + ' '.join(f'batch {size:<3d}' for size in best))
    rows = [(label, [stages[label] for *_, stages in best.values()])
            for label, _ in best[batch][2].most_common()]
    rows.append(('everything else', [cpu - sum(stages.values()) for _, cpu, stages in best.values()]))
    for label, seconds in rows:
        print(f'  {label:46s} ' + ' '.join(f'{1000 * value / ticks:9.1f}' for value in seconds))


def main() -> None:
    """Print one line per configuration: the best of --repeats runs, the configurations taking
    turns within each repeat so that a drift of the machine's speed reaches all of them alike.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--bag', type=Path, default=share_path('examples', 'bedroom_30hz.mcap'))
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--workers', type=int, default=2, help='worker processes of the pool runs')
    parser.add_argument('--batch', type=int, default=DEFAULT_BATCH, help='windows per encoder pass '
                        'of the batched runs (the unbatched runs take 1)')
    parser.add_argument('--batches', type=int, nargs='+',
                        help='instead: these batch sizes, samples and output bag, one process, one thread')
    parser.add_argument('--stages', action='store_true',
                        help='instead: the full pipeline in one process at 1 and --batch windows a pass, '
                        'timed stage by stage')
    args = parser.parse_args()
    span = duration_s(args.bag)
    predictor = Predictor.load()
    print(f'{args.bag.name}: {span:.1f} s of poses')
    if args.stages:
        print_stages(args.bag, predictor, span, args.batch, args.repeats)
        return
    # (threads, workers, batch, samples, output bag)
    if args.batches:
        configs = [(1, 1, batch, 10, True) for batch in args.batches]
    else:
        configs = [(1, 1, batch, samples, write) for samples, write in ((0, False), (10, True))
                   for batch in (1, args.batch)]
        configs += [(2, 1, batch, 10, True) for batch in (1, args.batch)]
        configs += [(1, args.workers, batch, 10, True) for batch in (1, args.batch)]
    predictor.warm_up()
    best = dict.fromkeys(configs, (float('inf'), float('inf')))
    for _ in range(args.repeats):
        for config in configs:
            best[config] = min(best[config], run_seconds(args.bag, predictor, *config))
    for (threads, workers, batch, samples, write), (seconds, cpu) in best.items():
        print(f'threads={threads} workers={workers} batch={batch} samples={samples} out_bag={write}: '
              f'{seconds:.2f} s = {span / seconds:.1f}x real time, {cpu:.2f} CPU s', flush=True)


if __name__ == '__main__':
    main()
