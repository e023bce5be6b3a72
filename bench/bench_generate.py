"""Generator throughput and memory: sequences per second and peak RSS for `p2r generate`.

    .venv/bin/python bench/bench_generate.py --sequences 14000 --workers 2

The target: 14,000 sequences in at most 20 minutes on a 2-core machine, with memory bounded
(peak RSS independent of the sequence count, since shards stream to disk).
"""

import argparse
import resource
import tempfile
import time
from pathlib import Path

from p2r_ros.synth.behaviour import LATEST
from p2r_ros.synth.dataset import default_options, generate_dataset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sequences', type=int, default=1000)
    parser.add_argument('--workers', type=int, default=2)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--behaviour', type=int, default=LATEST, help=f'profile (default {LATEST})')
    parser.add_argument('--out', help='keep the dataset here (default: a temporary directory)')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / 'data'
        start = time.perf_counter()
        manifest = generate_dataset(out, default_options(args.sequences, seed=args.seed,
                                                              behaviour_version=args.behaviour),
                                    workers=args.workers, force=bool(args.out))
        elapsed = time.perf_counter() - start
    counts = manifest['counts']
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f'sequences: {counts["sequences"]} stored, {counts["failed_sequences"]} dropped, '
          f'{counts["rooms"]} rooms, {counts["frames"]} frames at {manifest["fps"]:g} fps')
    print(f'wall time: {elapsed:.1f} s with {args.workers} workers')
    print(f'throughput: {counts["requested_sequences"] / elapsed:.2f} sequences/s '
          f'(14,000 would take {14000 / (counts["requested_sequences"] / elapsed) / 60:.1f} min)')
    print(f'peak RSS: main process {own:.0f} MiB, largest worker {children:.0f} MiB')


if __name__ == '__main__':
    main()
