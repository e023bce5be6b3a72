"""Validation mAP for a 30 Hz tracker with per-frame joint noise, the input real sensors give.

The stored sequences are 5 fps. Each is played back at about --rate Hz (linear interpolation of
the stored frames) with independent Gaussian noise of each given std on every joint of every
frame, and goes through `preprocess.model_input` as live input does (`validation.tracker_example`):
a window then holds many noisy source frames per model frame, which the mean resampling of
`preprocess.resample_average` is for.

    OMP_NUM_THREADS=2 .venv/bin/python bench/tracker_noise.py --data data/generated/v1 [--every 2]
"""

from p2r_ros.training.validation import map_cells, parse_part, part_parser, score_ml, tracker_example


def main() -> None:
    """Print mAP@0.25 and mAP@0.5 per noise level."""
    parser = part_parser(__doc__.splitlines()[0])
    parser.add_argument('--rate', type=float, default=30.0, help='source rate, Hz (default 30)')
    parser.add_argument('--noise', type=float, nargs='+', default=[0.0, 0.03, 0.05],
                        help='joint noise std per source frame, m (default 0 0.03 0.05)')
    args, predictor, samples = parse_part(parser)
    print(f'{len(samples)} sequences of {args.split} at {args.rate:g} Hz')
    print('| joint noise per source frame | mAP@0.25 | mAP@0.5 |\n|---|---|---|')
    for noise in args.noise:
        examples = [tracker_example(s, args.rate, noise, predictor.num_frames) for s in samples]
        print(f'| {100 * noise:g} cm {map_cells(score_ml(predictor, examples))}', flush=True)


if __name__ == '__main__':
    main()
