"""Validation mAP of one checkpoint with the proposal centre defined in several ways.

A box's centre is its proposal's centre plus the decoded offset. The official code centres a
proposal on the one vote furthest point sampling picked; p2r_ros centres it on the centroid of the
votes within cluster_radius of that pick (`ball_centroids` in p2r_ros/model/p2rnet.py). This
decodes the same encodings with each definition and scores them on the S1 validation part, which
is where the choice was made (the test part only reports it).

    OMP_NUM_THREADS=1 .venv/bin/python bench/centre_variants.py --data data/generated/v1
"""

from dataclasses import replace

import torch
from validation_part import load_validation

from p2r_ros.model import decode_boxes
from p2r_ros.model.p2rnet import _gather, ball_centroids, ball_query
from p2r_ros.training import metrics
from p2r_ros.training.evaluation import _batches, ground_truth


def main() -> None:
    """Print mAP@0.25 and mAP@0.5 of each definition."""
    args, predictor, examples = load_validation(__doc__.splitlines()[0])
    network, radius = predictor.network, predictor.network.config.cluster_radius
    found: dict[str, list] = {}
    with torch.no_grad():
        for batch in _batches(examples, 16, predictor.device):
            enc = network.encode(batch['joints'], batch['mask'])
            out = network.decode_ml(enc)
            offset = out.center - enc.proposal_xyz
            picked = _gather(enc.vote_xyz, enc.proposal_index)
            first = _gather(enc.vote_xyz, ball_query(enc.vote_xyz, picked, radius,
                                                     network.config.cluster_size)).mean(dim=2)
            centres = {
                'picked vote + offset (official)': picked + offset,
                f'centroid of the votes within {radius:g} m + offset (p2r_ros)': enc.proposal_xyz + offset,
                f'centroid within {radius:g} m, no offset': enc.proposal_xyz,
                f'centroid within {radius / 2:g} m + offset': ball_centroids(enc.vote_xyz, picked,
                                                                          radius / 2) + offset,
                'mean of the ball query group (first hits, repeats) + offset': first + offset,
            }
            for name, centre in centres.items():
                found.setdefault(name, []).extend(
                    decode_boxes(replace(out, center=centre), enc.root, predictor.decode_config,
                                 'evaluate', sizes=predictor.class_sizes))
    truth = ground_truth(examples)
    print(f'{len(examples)} sequences of {args.split}')
    print('| proposal centre | mAP@0.25 | mAP@0.5 |\n|---|---|---|')
    for name, detections in found.items():
        result = metrics.evaluate([metrics.ScoredBoxes(d.boxes, d.labels, d.scores) for d in detections],
                                  truth)
        print(f'| {name} | {100 * result[0.25].mean_ap:.1f} | {100 * result[0.5].mean_ap:.1f} |')


if __name__ == '__main__':
    main()
