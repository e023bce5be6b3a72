"""Posture: which frames sit or lie on something above the floor."""

import math

import numpy as np
import pytest
import torch

from p2r_ros.core.skeleton import JOINT_INDEX, NUM_JOINTS
from p2r_ros.model.posture import RESTING_PELVIS_HEIGHT, RESTING_S, resting_frames, sitting_frames


def _pose(pelvis_z: float, thigh_deg: float, trunk_deg: float) -> np.ndarray:
    """A body facing +x: thighs `thigh_deg` below horizontal (90: standing), the trunk
    `trunk_deg` from vertical, leaning forward (90: flat)."""
    joints = np.zeros((NUM_JOINTS, 3))
    joints[:, 2] = pelvis_z
    thigh = math.radians(thigh_deg)
    for side, y in (('left', 0.1), ('right', -0.1)):
        joints[JOINT_INDEX[f'{side}_hip']] = [0.0, y, pelvis_z - 0.05]
        joints[JOINT_INDEX[f'{side}_knee']] = [0.42 * math.cos(thigh), y,
                                               pelvis_z - 0.05 - 0.42 * math.sin(thigh)]
    trunk = math.radians(trunk_deg)
    joints[JOINT_INDEX['neck']] = [0.5 * math.sin(trunk), 0.0, pelvis_z + 0.5 * math.cos(trunk)]
    return joints


CASES = {  # pose: (sits, rests on something)
    'sitting on a chair': (_pose(0.55, 5, 10), True, True),
    'reclined on a sofa': (_pose(0.5, 15, -30), True, True),
    'perched on a bar stool': (_pose(0.85, 30, 5), True, True),
    'lying on a bed': (_pose(0.6, 5, 85), False, True),
    'standing': (_pose(0.95, 85, 0), False, False),
    'bending forward from standing': (_pose(0.9, 85, 88), False, False),
    'squatting, the trunk forward': (_pose(0.45, 10, 55), False, False),
    'sitting on the floor': (_pose(0.12, 0, 10), True, False),
    'lying on the floor': (_pose(0.1, 0, 90), False, False),
}


def test_frames_sit_or_rest_by_thighs_trunk_and_pelvis_height():
    joints = torch.from_numpy(np.stack([pose for pose, _, _ in CASES.values()]))
    sits, rests = sitting_frames(joints).tolist(), resting_frames(joints).tolist()
    for name, (_, sit, rest), got_sit, got_rest in zip(CASES, CASES.values(), sits, rests,
                                                      strict=True):
        assert (got_sit, got_rest) == (sit, rest), name
    assert 0.12 < RESTING_PELVIS_HEIGHT < 0.3  # the lowest benches seat the pelvis at 0.3 m


def test_batches_keep_their_shape_and_missing_joints_do_not_rest():
    sitting = torch.from_numpy(CASES['sitting on a chair'][0])
    joints = sitting.expand(2, 5, NUM_JOINTS, 3).clone()
    mask = torch.ones(2, 5, NUM_JOINTS, dtype=torch.bool)
    mask[1, 3, JOINT_INDEX['left_knee']] = False  # filled in somewhere, not seen
    mask[0, 2, JOINT_INDEX['left_wrist']] = False  # a wrist says nothing about sitting
    rests = resting_frames(joints, mask)
    assert rests.shape == (2, 5) and rests.dtype == torch.bool
    assert rests.sum() == 9 and not rests[1, 3]
    assert resting_frames(joints).all()


@pytest.mark.parametrize('trunk_deg, rests', [(34.0, True), (36.0, False), (61.0, True), (59.0, False)])
def test_the_trunk_limits_are_those_of_sitting_and_lying(trunk_deg, rests):
    # Within 35 degrees of vertical it sits, within 30 of horizontal it lies, between it does neither.
    pose = torch.from_numpy(_pose(0.55, 5, trunk_deg))
    assert bool(resting_frames(pose)) is rests


def test_resting_counts_only_runs_that_last_a_second():
    # Per window, the seconds per frame: a 0.7 s squat bottom is not a sit, 1 s and more is.
    sitting = torch.from_numpy(CASES['sitting on a chair'][0])
    standing = torch.from_numpy(CASES['standing'][0])
    seven = [2 <= t < 9 for t in range(16)]  # frames 2-8
    two = [12 <= t < 14 for t in range(16)]  # frames 12-13
    joints = torch.stack([sitting if a or b else standing for a, b in zip(seven, two, strict=True)])
    batch = joints.expand(3, 16, NUM_JOINTS, 3)
    rests = resting_frames(batch, frame_s=torch.tensor([0.1, 0.5, 0.05]))
    both = [a or b for a, b in zip(seven, two, strict=True)]
    assert not rests[0].any()  # 0.7 s and 0.2 s: neither
    assert rests[1].tolist() == both  # 3.5 s and 1 s: both
    assert not rests[2].any()
    assert resting_frames(joints, frame_s=0.2).tolist() == seven  # 1.4 s, and 0.4 s
    # To the nearest frame: 2 frames of 0.4 s are 1 s; one frame of a 120 s window (0.94 s) is too.
    assert resting_frames(joints, frame_s=0.4).tolist() == both
    assert resting_frames(joints[11:14], frame_s=120 / 127).tolist() == [False, True, True]
    assert resting_frames(joints[13:16], frame_s=0.6).tolist() == [False, False, False]  # 0.6 s
    assert resting_frames(joints).tolist() == both  # no time known: every resting frame
    assert RESTING_S == 1.0


def test_the_encoding_carries_the_windows_resting_frames():
    from p2r_ros.inference.predictor import Predictor
    network = Predictor.untrained('small').network
    frames = network.config.num_frames
    sitting = torch.from_numpy(CASES['sitting on a chair'][0]).float()
    standing = torch.from_numpy(CASES['standing'][0]).float()
    joints = torch.stack([sitting if t < 10 else standing for t in range(frames)]).expand(2, -1, -1, -1)
    mask = torch.ones(joints.shape[:3], dtype=torch.bool)
    with torch.no_grad():
        enc = network.encode(joints, mask, torch.tensor([0.5, 0.05]))  # 5 s of sitting, 0.5 s
    assert enc.resting.shape == (2, frames)
    assert enc.resting[0].tolist() == [t < 10 for t in range(frames)] and not enc.resting[1].any()
