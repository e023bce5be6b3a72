"""The model and the seat rule on generated windows cut like real takes (p2r_ros.training.takes).

Single-interaction takes: --seconds of a sequence centred on one target interaction, with no
other target in them; free takes: as long, using nothing. Printed for both predictors: the
take-level scores of the real-take comparison in docs/MODEL.md (class-agnostic AP@0.25, takes
with a box of IoU >= 0.25, seated takes with a seat-class box under the pelvis, stray boxes per
take, boxes per minute where nothing is used), over all single-interaction takes and over the
ones that sit or lie on a seat alone (the kind of the real takes), optionally with 5 cm joint noise
or a lower rate (at most the stored 5 Hz: subsampling can only slow a source down), or joints
that no frame has, and for the bodies of one range of statures alone.

    OMP_NUM_THREADS=2 .venv/bin/python bench/takes.py --data data/generated/v2 --split s1/test \
        [--every 2] [--noise 0.05] [--rate 2.5] [--missing left_knee neck] [--stature 1.5 1.63]
"""

import numpy as np
import torch

from p2r_ros.inference.preprocess import model_input
from p2r_ros.training.seat_rule import SeatRule
from p2r_ros.training.takes import cut_takes, degrade, predict_take, take_scores
from p2r_ros.training.validation import parse_part, part_parser

SEAT_USES = ('sit', 'lie')  # a seat is the take's object
FLOOR_OFF_M = 0.2  # m: a floor estimate this far above the true one is a bed's or a sofa's surface


def main() -> None:
    """One table row per predictor."""
    parser = part_parser(__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=30.0, help='take length (default 30)')
    parser.add_argument('--threshold', type=float, default=0.5, help='publish threshold (0.5)')
    parser.add_argument('--noise', type=float, default=0.0, help='joint noise std, m (default 0)')
    parser.add_argument('--rate', type=float, help='source rate, Hz (default: as stored)')
    parser.add_argument('--stature', nargs=2, type=float, metavar=('LOW', 'HIGH'),
                        help='only the sequences of bodies LOW <= height < HIGH m tall (default: all)')
    parser.add_argument('--missing', nargs='+', default=[], metavar='JOINT',
                        help='SMPL-22 joints no frame has, e.g. left_knee neck (default: none)')
    args, predictor, samples = parse_part(parser)
    torch.set_num_threads(1)
    if args.stature:
        samples = [s for s in samples if args.stature[0] <= s.body_height < args.stature[1]]
        if not samples:
            low, high = args.stature
            parser.error(f'no sequence of {args.split} has a body {low:g}-{high:g} m tall')
    try:
        samples = [degrade(s, args.noise, args.rate, np.random.default_rng(s.sequence_id), args.missing)
                   for s in samples]
    except ValueError as error:
        parser.error(str(error))
    single, free = cut_takes(samples, args.seconds)
    print(f'{len(single)} single-interaction takes and {len(free)} free takes of {args.seconds:g} s '
          f'from {len(samples)} sequences of {args.split}; noise {args.noise:g} m, rate '
          f'{args.rate or samples[0].fps:g} Hz, missing joints: {", ".join(args.missing) or "none"}\n')
    print('| predictor | class-agnostic AP@0.25 | takes with IoU >= 0.25 | seat under the sitting '
          'pelvis | best box of a plausible class | stray boxes per take | boxes per minute using '
          'nothing |\n|---|---|---|---|---|---|---|')
    # The real takes the targets are set on each sit or lie on a seat: that kind alone as well (a
    # typing take's object is the desk, and the chair under the typist is no target).
    on_seats = [take for take in single if take.kind in SEAT_USES]
    for name, who, takes in (('P2R-Net', predictor, single), ('seat rule', SeatRule(), single),
                             ('P2R-Net, sit and lie takes', predictor, on_seats),
                             ('seat rule, sit and lie takes', SeatRule(), on_seats)):
        s = take_scores(who, takes, free, args.threshold)
        print(f'| {name} | {s["agnostic_ap@0.25"]:.2f} | {s["hit@0.25"]:.2f} | '
              f'{s["seat_under_pelvis"]:.2f} ({s["seated_takes"]}) | {s["plausible_class"]:.2f} | '
              f'{s["strays_per_take"]:.2f} | '
              f'{s["free_boxes_per_minute"]:.2f} |', flush=True)
    print_lying_floors(predictor, [take for take in single if take.kind == 'lie'], args.threshold)


def print_lying_floors(predictor, lying: list, threshold: float) -> None:
    """How many lying takes have the floor put FLOOR_OFF_M or more above the generated one (z = 0)
    by the window's own estimate, the feet never touching it, and how many of those, and of the
    others, the model gives no box at all.
    """
    off = np.array([model_input(t.joints, np.isfinite(t.joints).all(axis=-1),
                                np.arange(len(t.joints)) / t.sample.fps, predictor.num_frames)[2][2]
                    >= FLOOR_OFF_M for t in lying], dtype=bool)
    empty = np.array([not len(predict_take(predictor, t, threshold).boxes) for t in lying], dtype=bool)
    print(f'\nlying takes: {len(lying)}; the floor {FLOOR_OFF_M:g} m or more too high in {int(off.sum())} '
          f'(no box in {int((off & empty).sum())} of them), no box in {int((~off & empty).sum())} of the '
          f'{int((~off).sum())} others')


if __name__ == '__main__':
    main()
