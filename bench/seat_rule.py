"""The seat rule beside the model on generated sequences, both scored as users run them.

Each whole sequence of the part goes through `predict` (every box, threshold 0, so AP ranks them
all), and the layouts are scored against the sequence's targets: mAP over the classes, and
class-agnostic AP@0.25 (is something there?). The rule only ever says chair or sofa, so its mAP
over 17 classes is low by construction; class-agnostic AP is where it competes.

    OMP_NUM_THREADS=2 .venv/bin/python bench/seat_rule.py --data data/generated/v1 [--every 2]
"""

from p2r_ros.training.compare import layout_scores, sequence_layouts
from p2r_ros.training.seat_rule import SeatRule
from p2r_ros.training.validation import parse_part, part_parser


def main() -> None:
    """Print one row for the model and one for the rule."""
    args, predictor, samples = parse_part(part_parser(__doc__.splitlines()[0]))
    print(f'{len(samples)} sequences of {args.split}\n')
    print('| predictor | mAP@0.25 | mAP@0.5 | class-agnostic AP@0.25 |\n|---|---|---|---|')
    for name, who in (('P2R-Net (the checkpoint)', predictor), ('seat rule', SeatRule())):
        scores = layout_scores(*sequence_layouts(who, samples))
        print(f'| {name} | {100 * scores["map@0.25"]:.1f} | {100 * scores["map@0.5"]:.1f} | '
              f'{100 * scores["agnostic_ap@0.25"]:.1f} |', flush=True)


if __name__ == '__main__':
    main()
