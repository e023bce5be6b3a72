"""What a split gives away when its test rooms were seen in training: a baseline with no network
that only remembers each room's training targets.

S1 splits sequences, not rooms (DATASET.md): a v1 test sequence's room has about 14 of its 20
sequences (at least 8) in s1/train. VirtualHome's S1 is built the same way from 28 rooms, and there
the sequences of one room share the very same boxes (notes/official-implementation.md §6.6). This
baseline takes every target box that a training sequence of the test sequence's room had, exactly
as stored (room frame, box and class), and scores it by how long the test person stood still
within reach of it. It learns nothing about people, so what it scores measures how much of S1 is
knowing the room rather than reading the motion.

No network here can do this lookup: P2R-Net sees hip-relative poses and root displacements (the
official code too, apart from the seeds' positions), and p2r_ros also re-centres every window and
trains at any yaw and offset. The comparison that needs no memory is S2, whose test rooms are new.

    .venv/bin/python bench/room_memory.py --data data/generated/v1 [--split s1|s2]
"""

import argparse
from collections import defaultdict

import numpy as np

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.geometry import distance_to_boxes
from p2r_ros.core.skeleton import ROOT
from p2r_ros.training import metrics
from p2r_ros.training.data import open_dataset

STILL_SPEED = 0.2  # m/s: the pelvis slower than this is standing, sitting or lying
REACH = 0.8  # m from the box: within arm's reach or sitting on it


def remembered_boxes(train: list) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per room id, the distinct target boxes (N, 7) and class ids (N,) of its training sequences."""
    seen: dict[str, dict[tuple, int]] = defaultdict(dict)
    for sample in train:
        for box, label in zip(sample.target_boxes, sample.target_labels, strict=True):
            seen[sample.room_id][tuple(np.round(box, 4))] = CLASS_INDEX[label]
    return {room: (np.array(list(boxes), dtype=np.float64), np.array(list(boxes.values())))
            for room, boxes in seen.items()}


def still_time_near(joints: np.ndarray, fps: float, boxes: np.ndarray) -> np.ndarray:
    """(N,) seconds the pelvis spent still and within REACH of each box."""
    root = joints[:, ROOT].astype(np.float64)
    speed = np.r_[0.0, np.linalg.norm(np.diff(root[:, :2], axis=0), axis=1) * fps]
    still = root[speed < STILL_SPEED]
    if not len(still) or not len(boxes):
        return np.zeros(len(boxes))
    floor = np.c_[still[:, :2], np.full(len(still), 0.5)]  # the box's reach at waist height
    return (distance_to_boxes(floor, boxes) < REACH).sum(axis=0) / fps


def main() -> None:
    """Print the memorising baseline's mAP@0.25 and mAP@0.5 on the split's test part."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--data', required=True)
    parser.add_argument('--split', default='s1', choices=('s1', 's2'))
    args = parser.parse_args()
    train, test = (open_dataset(args.data, f'{args.split}/{part}') for part in ('train', 'test'))
    memory = remembered_boxes([train[k] for k in range(len(train))])
    found, truth = [], []
    for k in range(len(test)):
        sample = test[k]
        boxes, labels = memory.get(sample.room_id, (np.zeros((0, 7)), np.zeros(0, dtype=np.int64)))
        scores = still_time_near(sample.joints, sample.fps, boxes)
        keep = scores > 0
        found.append(metrics.ScoredBoxes(boxes[keep], labels[keep], scores[keep] / (1.0 + scores[keep])))
        truth.append(metrics.GroundTruth(sample.target_boxes.astype(np.float64),
                                         np.array([CLASS_INDEX[n] for n in sample.target_labels])))
    rooms_seen = sum(test[k].room_id in memory for k in range(len(test)))
    result = metrics.evaluate(found, truth)
    print(f'{args.split}: {len(test)} test sequences, {rooms_seen} in a room with training sequences')
    print(f'room-memory baseline: mAP@0.25 {100 * result[0.25].mean_ap:.1f}, '
          f'mAP@0.5 {100 * result[0.5].mean_ap:.1f}')
    print('| class | AP@0.5 |\n|---|---|')
    for name, per_class in result[0.5].per_class.items():
        print(f'| {name} | {100 * per_class.ap:.1f} |')


if __name__ == '__main__':
    main()
