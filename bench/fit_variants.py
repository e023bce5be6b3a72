"""Validation mAP of one checkpoint with decoding's class fitting at several settings.

After NMS, decoding fits each box to its class: its log size moves by the weight size_prior towards
the nearest of its class's typical training sizes (size_templates k-means centres per class,
`with_class_sizes` in p2r_ros/model/decode.py), then a box of a floor-standing class whose bottom
is within floor_gap of the floor is set down on it (`set_on_floor`). This decodes the same
encodings with each setting and scores them on the S1 validation part, where the preset's values
were chosen (the test part only reports them). Templates other than the checkpoint's are
recomputed from the data's S1 training split, as `p2r train` computes them.

    OMP_NUM_THREADS=1 .venv/bin/python bench/fit_variants.py --data data/generated/v1
"""

from dataclasses import replace

from validation_part import load_validation, ml_outputs, score_decoding, training_class_sizes

from p2r_ros.training.evaluation import ground_truth

# (templates per class, size_prior, floor_gap); templates None: the checkpoint's own.
SETTINGS = ((None, 0.0, 0.0), (None, 0.0, 0.3), (None, 0.0, 0.5), (None, 0.0, 1.0), (None, 0.0, 10.0),
            (1, 0.7, 1.0), (1, 0.85, 1.0), (2, 0.85, 1.0), (6, 0.85, 1.0),
            (None, 0.5, 1.0), (None, 0.7, 1.0), (None, 0.85, 1.0), (None, 1.0, 1.0), (None, 0.85, 0.5))


def main() -> None:
    """Print mAP@0.25 and mAP@0.5 per setting; (-, 0, 0): the network's own boxes."""
    args, predictor, examples = load_validation(__doc__.splitlines()[0])
    truth = ground_truth(examples)
    own = predictor.class_sizes.shape[1]
    print(f'{len(examples)} sequences of {args.split}')
    print('| templates per class | size_prior | floor_gap (m) | mAP@0.25 | mAP@0.5 |')
    print('|---|---|---|---|---|')
    outputs = ml_outputs(predictor, examples)
    templates = {own: predictor.class_sizes}
    for count, size_prior, floor_gap in SETTINGS:
        count = count or own
        if count not in templates:
            templates[count] = training_class_sizes(args.data, count)
        config = replace(predictor.decode_config, size_prior=size_prior, floor_gap=floor_gap)
        result = score_decoding(outputs, truth, config, templates[count])
        print(f'| {count if size_prior else "-"} | {size_prior:g} | {floor_gap:g} | '
              f'{100 * result[0.25].mean_ap:.1f} | {100 * result[0.5].mean_ap:.1f} |', flush=True)


if __name__ == '__main__':
    main()
