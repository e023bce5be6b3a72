"""Hand-made inputs for the model tests: a standing body that walks to boxes and uses them."""

import math

import numpy as np
import torch

from p2r_ros.core.classes import NUM_CLASSES
from p2r_ros.core.geometry import yaw_rotation
from p2r_ros.core.skeleton import JOINT_INDEX, NUM_JOINTS

# A standing body facing +x, as offsets from the pelvis (metres); the pelvis stands 0.92 m high.
_POSE = {
    'pelvis': (0, 0, 0), 'left_hip': (0, .09, -.08), 'right_hip': (0, -.09, -.08),
    'spine1': (0, 0, .10), 'left_knee': (0, .09, -.48), 'right_knee': (0, -.09, -.48),
    'spine2': (0, 0, .23), 'left_ankle': (0, .09, -.86), 'right_ankle': (0, -.09, -.86),
    'spine3': (0, 0, .28), 'left_foot': (.12, .09, -.90), 'right_foot': (.12, -.09, -.90),
    'neck': (0, 0, .50), 'left_collar': (0, .07, .45), 'right_collar': (0, -.07, .45),
    'head': (.03, 0, .62), 'left_shoulder': (0, .17, .45), 'right_shoulder': (0, -.17, .45),
    'left_elbow': (0, .20, .20), 'right_elbow': (0, -.20, .20), 'left_wrist': (0, .22, -.05),
    'right_wrist': (0, -.22, -.05),
}
TEMPLATE = np.array([_POSE[name] for name in sorted(_POSE, key=JOINT_INDEX.get)])
PELVIS_HEIGHT = 0.92


def walk_to_boxes(start, boxes, frames):
    """(frames, 22, 3) joints of a person visiting each box in turn for a third of a leg: sitting
    on the first (a low bench: the pelvis 5 cm above its top) and standing 0.5 m in front of the
    others' -x face, reaching towards their centre with the right wrist.
    """
    per_leg = frames // len(boxes)
    still = per_leg // 3
    pelvis, reach, facing = [], [], []
    here = np.array([*start, PELVIS_HEIGHT])
    for i, box in enumerate(boxes):
        if i == 0:
            stop = np.array([box[0], box[1], box[2] + box[5] / 2 + 0.05])
        else:
            stop = np.array([box[0] - box[3] / 2 - 0.5, box[1], PELVIS_HEIGHT])
        heading = math.atan2(stop[1] - here[1], stop[0] - here[0])
        walk = per_leg - still
        pelvis += [here + (stop - here) * (f + 1) / walk for f in range(walk)] + [stop] * still
        reach += [None] * (walk + (still if i == 0 else 0)) + [box[:3]] * (0 if i == 0 else still)
        facing += [heading] * walk + [0.0] * still
        here = stop
    rest = frames - len(pelvis)
    pelvis, reach, facing = pelvis + [here] * rest, reach + [None] * rest, facing + [0.0] * rest
    joints = np.zeros((frames, NUM_JOINTS, 3))
    for t in range(frames):
        rot = np.eye(3)
        rot[:2, :2] = yaw_rotation(np.array(facing[t]))
        joints[t] = pelvis[t] + TEMPLATE @ rot.T
        if reach[t] is not None:
            shoulder = joints[t, JOINT_INDEX['right_shoulder']]
            to_box = np.asarray(reach[t]) - shoulder
            to_box /= np.linalg.norm(to_box)
            joints[t, JOINT_INDEX['right_wrist']] = shoulder + 0.55 * to_box
    return joints


def synthetic_batch(frames, count=4, seed=0):
    """Joints (count, frames, 22, 3), GT boxes (count, 3, 7), labels and mask (third row padded
    in every other sample)."""
    rng = np.random.default_rng(seed)
    joints, boxes, labels, mask = [], [], [], []
    for i in range(count):
        k = 3 if i % 2 == 0 else 2
        b = np.zeros((3, 7))
        for j in range(k):
            size = rng.uniform(0.5, 1.2, 3)
            if j == 0:
                size[2] = 0.4
            b[j] = [1.5 * (j + 1) + rng.uniform(-0.3, 0.3), rng.uniform(-1.5, 1.5), size[2] / 2,
                    *size, 0.0]
        joints.append(walk_to_boxes(rng.uniform(-1, 0, 2), b[:k], frames))
        boxes.append(b)
        labels.append(rng.integers(0, NUM_CLASSES, 3))
        mask.append(np.arange(3) < k)
    return (torch.tensor(np.array(joints), dtype=torch.float32),
            torch.tensor(np.array(boxes), dtype=torch.float32),
            torch.tensor(np.array(labels)), torch.tensor(np.array(mask)))
