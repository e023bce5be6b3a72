"""Load time of long motion-capture files: a BVH and an MVNX of 3 minutes at 120 Hz.

Builds the files from the bundled real clip long_hdm05_bk (75 s of HDM05 motion, looped to the
length asked for, 30 Hz frames repeated to 120 Hz): a BVH in Mixamo's naming and centimetres
(the SMPL tree with its helper joints, 81 channels), optionally with `--fingers` extra finger
joints a hand (as Mixamo and Rokoko rigs have, 3 channels each) that the reader parses but need
not compute, and an MVNX with the position, orientation and velocity of each of the 23 MVN
segments per frame (MVN writes more quantities still; see --mvnx-extra). Then times
Trajectory.from_bvh / from_mvnx (parse, FK, name mapping, detection, conversion) over --repeats
runs, in this process, and prints the median and the fastest.

    .venv/bin/python bench/read_mocap.py [--minutes 3] [--rate 120] [--repeats 5] [--fingers 15]
"""

import argparse
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from p2r_ros.core.resources import share_path
from p2r_ros.core.trajectory import Trajectory

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from mocap_files import write_bvh, write_mvnx  # noqa: E402  (the tests' writer)


def _with_fingers(path: Path, per_hand: int) -> None:
    """Add `per_hand` motionless finger joints under each hand, as full-body rigs have them: in
    the hierarchy after the hand's own channels, and as zero columns at that place in the motion.
    """
    lines = path.read_text().split('\n')
    motion = lines.index('MOTION')
    out: list[str] = []
    columns, inserts = 0, []
    for k, line in enumerate(lines[:motion]):
        out.append(line)
        if line.strip().startswith('CHANNELS'):
            columns += int(line.split()[1])
            if lines[k - 3].strip() in ('JOINT mixamorig:LeftHand', 'JOINT mixamorig:RightHand'):
                pad = line[:len(line) - len(line.lstrip())]
                name = lines[k - 3].split()[1]
                for f in range(per_hand):
                    out += [f'{pad}JOINT {name}Finger{f}', f'{pad}{{', f'{pad}  OFFSET 0 1 0',
                            f'{pad}  CHANNELS 3 Zrotation Xrotation Yrotation', f'{pad}  End Site',
                            f'{pad}  {{', f'{pad}    OFFSET 0 1 0', f'{pad}  }}', f'{pad}}}']
                inserts.append(columns)
    values = np.loadtxt(lines[motion + 3:], ndmin=2)
    for at in reversed(inserts):
        values = np.insert(values, [at] * 3 * per_hand, 0.0, axis=1)
    text = io.StringIO()
    np.savetxt(text, values, fmt='%.6f')
    path.write_text('\n'.join(out + lines[motion:motion + 3]) + '\n' + text.getvalue())


def _time(load, path: Path, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        load(path)
        times.append(time.perf_counter() - start)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=3.0)
    parser.add_argument('--rate', type=float, default=120.0)
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--fingers', type=int, default=15, help='finger joints per hand in the BVH')
    args = parser.parse_args()
    with np.load(share_path('examples', 'real_motion/long_hdm05_bk.npz')) as archive:
        clip = archive['joints'].astype(np.float64)
    count = int(args.minutes * 60 * args.rate)
    joints = clip[(np.arange(count) * 30.0 / args.rate).astype(int) % len(clip)]
    with tempfile.TemporaryDirectory() as work:
        bvh = write_bvh(Path(work) / 'long.bvh', joints, fps=args.rate, scheme='mixamo')
        plain = bvh.stat().st_size
        _with_fingers(bvh, args.fingers)
        mvnx = write_mvnx(Path(work) / 'long.mvnx', joints, fps=args.rate)
        rows = [('BVH', bvh, Trajectory.from_bvh), ('MVNX', mvnx, Trajectory.from_mvnx)]
        print(f'{count} frames ({args.minutes:g} min at {args.rate:g} Hz); BVH {plain / 1e6:.1f} MB '
              f'without fingers, {bvh.stat().st_size / 1e6:.1f} MB with {args.fingers} a hand; '
              f'MVNX {mvnx.stat().st_size / 1e6:.1f} MB')
        print('| file | median s | fastest s | runs |\n|---|---|---|---|')
        for name, path, load in rows:
            times = _time(load, path, args.repeats)
            print(f'| {name} | {statistics.median(times):.2f} | {min(times):.2f} | {len(times)} |')


if __name__ == '__main__':
    main()
