"""Long recordings offline: memory and speed of `p2r predict BAG` against the recording's length.

Builds bags of 10 min, 1 h and 3 h of 30 Hz poses by looping the bundled house recording (each
loop continues on the clock; the person jumps back to the start of the walk), then runs
`p2r predict BAG --out J --out-bag B` on each in its own process with the node's defaults (120 s
window, 1 Hz, 10 sampled layouts, 1 torch thread) and p2r predict's batches of 8 windows (or
--batch). The process's RSS is read from /proc every second; the table gives it at a quarter,
half and the end of the run and at its peak, and the real-time factor (recording duration / wall
time). Targets: RSS independent of the length, and
the real-time factor of 3 h that of 10 min.

    .venv/bin/python bench/long_recordings.py [--minutes 10 60 180] [--workdir /tmp/p2r_long] [--batch 8]
"""

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from p2r_ros.bags.bag import read_messages
from p2r_ros.bags.recording import write_recording
from p2r_ros.core.resources import share_path
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.messages.poses import joints_from_pose_array
from p2r_ros.messages.topics import RECORDED_POSES_TOPIC

RATE_HZ = 30.0
BIN = Path(sys.executable).parent


def looped(source: Path, minutes: float) -> Trajectory:
    """The source bag's poses repeated until `minutes` of 30 Hz frames."""
    messages = read_messages(source, [RECORDED_POSES_TOPIC])
    poses = np.stack([joints_from_pose_array(m.decode()) for m in messages])
    count = int(minutes * 60 * RATE_HZ)
    joints = np.resize(poses, (count, *poses.shape[1:]))  # np.resize repeats the frames in order
    return Trajectory.from_array(joints, fps=RATE_HZ)


def rss_mib(pid: int) -> float:
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS'):
            return int(line.split()[1]) / 1024
    return float('nan')


def run(bag: Path, workdir: Path, batch: int | None) -> tuple[float, list[float]]:
    """Wall seconds of one `p2r predict` over the bag, and its RSS sampled every second."""
    out = workdir / f'{bag.stem}_out'
    command = [str(BIN / 'p2r'), 'predict', str(bag), '--out', f'{out}.json', '--out-bag',
               f'{out}.mcap', '--force', '--quiet', *([] if batch is None else ['--batch', str(batch)])]
    began = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL)
    samples = []
    while proc.poll() is None:
        try:
            samples.append(rss_mib(proc.pid))
        except FileNotFoundError:
            break
        time.sleep(1.0)
    if proc.wait() != 0:
        raise SystemExit(f'{" ".join(command)} failed')
    return time.perf_counter() - began, samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, nargs='+', default=[10, 60, 180])
    parser.add_argument('--workdir', type=Path, default=Path('/tmp/p2r_long'),
                        help='where the bags are built (kept for another run)')
    parser.add_argument('--source', type=Path, default=share_path('examples', 'house_30hz.mcap'))
    parser.add_argument('--batch', type=int, help="p2r predict --batch (default: p2r predict's)")
    args = parser.parse_args()
    args.workdir.mkdir(parents=True, exist_ok=True)
    print('| recording | messages | RSS at 1/4, 1/2, end of the run (MiB) | peak RSS (MiB) '
          '| wall (s) | real-time factor |\n|---|---|---|---|---|---|', flush=True)
    for minutes in args.minutes:
        bag = args.workdir / f'loop_{minutes:g}min.mcap'
        if not bag.exists():
            write_recording(bag, looped(args.source, minutes), RATE_HZ)
        wall, rss = run(bag, args.workdir, args.batch)
        quarters = [rss[min(int(len(rss) * f), len(rss) - 1)] for f in (0.25, 0.5, 1.0)]
        print(f'| {minutes:g} min | {int(minutes * 60 * RATE_HZ):,} | '
              f'{", ".join(f"{v:.0f}" for v in quarters)} | {max(rss):.0f} | {wall:.0f} | '
              f'{minutes * 60 / wall:.1f}x |', flush=True)


if __name__ == '__main__':
    main()
