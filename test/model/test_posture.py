"""Posture: which frames sit or lie on something above the floor."""

import math

import numpy as np
import pytest
import torch

from p2r_ros.core.skeleton import JOINT_INDEX, NUM_JOINTS
from p2r_ros.inference.preprocess import frame_picks, resting_model_frames
from p2r_ros.model.posture import (
    RESTING_GAP_S,
    RESTING_PELVIS_HEIGHT,
    RESTING_S,
    resting_frames,
    rests_that_last,
    sitting_frames,
)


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
    for name, up in (('spine3', 0.3), ('neck', 0.5), ('head', 0.65)):
        joints[JOINT_INDEX[name]] = [up * math.sin(trunk), 0.0, pelvis_z + up * math.cos(trunk)]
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


def test_batches_keep_their_shape():
    sitting = torch.from_numpy(CASES['sitting on a chair'][0])
    joints = sitting.expand(2, 5, NUM_JOINTS, 3).clone()
    rests = resting_frames(joints, torch.ones(2, 5, NUM_JOINTS, dtype=torch.bool))
    assert rests.shape == (2, 5) and rests.dtype == torch.bool and rests.all()
    assert resting_frames(joints).all()


@pytest.mark.parametrize('unseen, rests', [
    ((), True),
    (('left_wrist',), True),  # a wrist says nothing about sitting
    (('left_knee',), True),  # the other thigh still tells
    (('left_hip',), True),  # its thigh is taken from the pelvis
    (('neck',), True),  # the trunk up to the spine's top
    (('neck', 'spine3'), True),  # up to the head
    (('left_knee', 'right_knee'), False),  # no thigh seen
    (('neck', 'spine3', 'head'), False),  # no trunk seen
    (('pelvis',), False),
])
def test_a_frame_is_judged_on_the_joints_that_were_seen(unseen, rests):
    joints = torch.from_numpy(CASES['sitting on a chair'][0])
    mask = torch.ones(NUM_JOINTS, dtype=torch.bool)
    mask[[JOINT_INDEX[name] for name in unseen]] = False
    filled = joints.clone()
    filled[~mask] = float('nan')  # never read: NaN anywhere it would be would spoil the result
    assert bool(resting_frames(filled, mask)) is rests
    assert bool(sitting_frames(filled, mask)) is rests


def test_a_window_with_every_joint_seen_rests_as_one_judged_joint_by_joint():
    """The direct path of a complete window and the fallbacks' path give the same frames."""
    poses = torch.from_numpy(np.stack([pose for pose, _, _ in CASES.values()]))
    complete = torch.ones(len(poses), NUM_JOINTS, dtype=torch.bool)
    with_gap = torch.cat([complete, torch.ones(1, NUM_JOINTS, dtype=torch.bool)])
    with_gap[-1, JOINT_INDEX['left_knee']] = False  # one frame more, its knee unseen: the fallbacks run
    joints = torch.cat([poses, poses[:1]])
    for judge in (resting_frames, sitting_frames):
        direct = judge(poses, complete).tolist()
        assert judge(joints, with_gap)[:-1].tolist() == direct == judge(poses).tolist()


def test_filled_in_knees_are_not_read_whatever_they_look_like():
    knee, hip = JOINT_INDEX['left_knee'], JOINT_INDEX['left_hip']
    sitting = torch.from_numpy(CASES['sitting on a chair'][0]).clone()
    sitting[knee] = sitting[hip] - torch.tensor([0.0, 0.0, 0.42])  # a standing thigh, made up
    mask = torch.ones(NUM_JOINTS, dtype=torch.bool)
    assert not resting_frames(sitting, mask)  # read, it would say the body stands
    mask[knee] = False
    assert resting_frames(sitting, mask)  # unseen, the right thigh tells
    standing = torch.from_numpy(CASES['standing'][0]).clone()
    standing[:, 2] -= 0.4  # the pelvis 0.55 m up, as on a chair
    standing[knee] = standing[hip] + torch.tensor([0.42, 0.0, 0.0])  # a flat thigh, made up
    mask[JOINT_INDEX['right_knee']] = False
    assert not resting_frames(standing, mask)  # no knee seen: no thigh to judge


@pytest.mark.parametrize('trunk_deg, rests', [(34.0, True), (36.0, False), (61.0, True), (59.0, False)])
def test_the_trunk_limits_are_those_of_sitting_and_lying(trunk_deg, rests):
    # Within 35 degrees of vertical it sits, within 30 of horizontal it lies, between it does neither.
    pose = torch.from_numpy(_pose(0.55, 5, trunk_deg))
    assert bool(resting_frames(pose)) is rests


def test_only_rests_that_last_a_second_count_by_the_streams_stamps():
    # At 30 Hz: a 0.7 s squat bottom is not a sit, 1 s and more is; uneven stamps count as they are.
    rests = np.zeros(120, dtype=bool)
    rests[10:31] = True  # 21 frames: 0.7 s
    rests[50:80] = True  # 30 frames: 1.0 s
    rests[100:] = True  # 20 frames at the end: 0.67 s
    times = np.arange(120) / 30.0
    assert np.flatnonzero(rests_that_last(rests, times)).tolist() == list(range(50, 80))
    slow = np.arange(120) / 15.0  # the same frames at 15 Hz: every run lasts twice as long
    assert rests_that_last(rests, slow).tolist() == rests.tolist()
    assert not rests_that_last(np.ones(1, dtype=bool), np.zeros(1)).any()
    assert RESTING_S == 1.0
    # A tracker's jitter breaks a run for a few frames (0.1 s): the run goes on; 0.2 s ends it.
    flicker = np.zeros(120, dtype=bool)
    flicker[10:25] = flicker[28:43] = True  # 0.5 s, 3 frames off, 0.5 s
    assert rests_that_last(flicker, times).tolist() == flicker.tolist()
    flicker[25:28] = False
    flicker[28:31] = False  # now 6 frames off: two runs of 0.5 and 0.4 s
    assert not rests_that_last(flicker, times).any()
    assert 0.1 <= RESTING_GAP_S < 0.2
    # At 5 Hz one frame is 0.2 s: a single frame off goes on, two end the run.
    five_hz = np.arange(20) / 5.0
    noisy = np.zeros(20, dtype=bool)
    noisy[2:5] = noisy[6:9] = True  # 0.6 s, a frame off, 0.6 s
    assert rests_that_last(noisy, five_hz).tolist() == noisy.tolist()
    noisy[6] = False  # two frames off: runs of 0.6 and 0.4 s
    assert not rests_that_last(noisy, five_hz).any()


def test_model_frames_rest_where_their_source_frames_rested_long_enough():
    sitting, standing = CASES['sitting on a chair'][0], CASES['standing'][0]
    # 20 s at 30 Hz, the floor 0.3 m down: a 3 s sit, and 0.6 s crouched like a sit.
    joints = np.stack([sitting if 60 <= k < 150 or 400 <= k < 418 else standing for k in range(600)])
    joints[..., 2] += 0.3
    times = np.arange(600) / 30.0
    mask = np.ones(joints.shape[:2], dtype=bool)
    rests = resting_model_frames(joints, mask, times, 128, floor_z=0.3)
    picked = frame_picks(times, 128)
    assert rests.tolist() == [60 <= k < 150 for k in picked]
    # The floor 0.7 m down puts the sitting pelvis 0.15 m up: on the floor, resting on nothing.
    assert not resting_model_frames(joints, mask, times, 128, floor_z=0.7).any()
    mask[:, JOINT_INDEX['right_knee']] = False  # the left thigh still tells
    assert resting_model_frames(joints, mask, times, 128, floor_z=0.3).tolist() == rests.tolist()
    mask[:, JOINT_INDEX['left_knee']] = False
    assert not resting_model_frames(joints, mask, times, 128, floor_z=0.3).any()


def test_the_encoding_carries_the_windows_resting_frames():
    from p2r_ros.inference.predictor import Predictor
    network = Predictor.untrained('small').network
    frames = network.config.num_frames
    sitting = torch.from_numpy(CASES['sitting on a chair'][0]).float()
    standing = torch.from_numpy(CASES['standing'][0]).float()
    joints = torch.stack([sitting if t < 10 else standing for t in range(frames)]).expand(2, -1, -1, -1)
    mask = torch.ones(joints.shape[:3], dtype=torch.bool)
    given = torch.zeros(2, frames, dtype=torch.bool)
    given[1, 3:6] = True
    with torch.no_grad():
        assert torch.equal(network.encode(joints, mask, given).resting, given)
        # Without the source's frames, the model frames' posture alone.
        assert network.encode(joints, mask).resting.tolist() == [[t < 10 for t in range(frames)]] * 2
