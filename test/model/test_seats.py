"""Seats completed from posture: a seat under a resting body in an interaction that has none."""

import numpy as np
import pytest

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.skeleton import JOINT_INDEX, NUM_JOINTS, ROOT
from p2r_ros.model.seats import CHAIR_SIZE, MIN_REST_S, rest_seats

T = 20


def _body(pelvis=(1.0, 2.0, 0.5), neck_offset=(0.0, 0.0, 0.5)) -> np.ndarray:
    """(T, 22, 3): every joint at the pelvis but the hips (0.1 m to either side along y, so the
    hips face +x), the neck and the head (further along the trunk) and the feet (behind the
    pelvis, along the trunk's line)."""
    pelvis = np.array(pelvis)
    neck = pelvis + np.array(neck_offset)
    joints = np.repeat(pelvis[None, None], T, axis=0).repeat(NUM_JOINTS, axis=1)
    joints[:, JOINT_INDEX['left_hip']] = pelvis + [0.0, 0.1, 0.0]
    joints[:, JOINT_INDEX['right_hip']] = pelvis + [0.0, -0.1, 0.0]
    joints[:, JOINT_INDEX['neck']] = neck
    joints[:, JOINT_INDEX['head']] = pelvis + 1.4 * (neck - pelvis)
    for foot in ('left_ankle', 'right_ankle'):
        joints[:, JOINT_INDEX[foot]] = pelvis - 1.8 * (neck - pelvis)
    return joints


def _complete(joints, resting, interaction, boxes=None, labels=None, frame_s=1.0, overlap=0.1):
    """The seats a layout of boxes (N, 7) and labels (N,) (default: none) gets for the rests."""
    boxes = np.zeros((0, 7)) if boxes is None else boxes
    labels = np.zeros(0, np.int64) if labels is None else labels
    seats = rest_seats(joints, resting, interaction, frame_s, threshold=0.5)
    add = seats.missing_from(boxes, labels, overlap)
    return seats.boxes[add], seats.labels[add], seats.objectness[add]


def test_a_body_resting_in_an_interaction_gets_a_chair_under_the_pelvis_facing_its_hips():
    resting = np.zeros(T, dtype=bool)
    resting[5:15] = True
    interaction = np.full(T, 0.2)
    interaction[5:15] = 0.9  # the frames around are no interaction: only the rest's mean counts
    boxes, labels, objectness = _complete(_body(), resting, interaction)
    np.testing.assert_allclose(boxes, [[1.0, 2.0, CHAIR_SIZE[2] / 2, *CHAIR_SIZE, 0.0]], atol=1e-12)
    assert labels.tolist() == [CLASS_INDEX['chair']]
    assert objectness == pytest.approx([0.9])
    turned = _body()[:, :, [1, 0, 2]] * [-1.0, 1.0, 1.0]  # the same body turned by +90 degrees
    assert _complete(turned, resting, interaction)[0][0, 6] == pytest.approx(np.pi / 2)


def test_no_seat_is_added_outside_an_interaction_or_where_the_network_gave_one():
    resting = np.ones(T, dtype=bool)
    assert len(_complete(_body(), resting, np.full(T, 0.4))[0]) == 0  # a squat held: no use
    assert len(_complete(_body(), np.zeros(T, dtype=bool), np.ones(T))[0]) == 0  # nobody rested
    crouch = np.zeros(T, dtype=bool)
    crouch[5:9] = True  # 4 frames of 0.9 s: 3.6 s, a crouch to a low shelf, under MIN_REST_S
    assert MIN_REST_S == 4.0
    assert len(_complete(_body(), crouch, np.ones(T), frame_s=0.9)[0]) == 0
    assert len(_complete(_body(), crouch, np.ones(T), frame_s=1.0)[0]) == 1  # 4 s: sat
    sofa = np.array([[1.59, 2.0, 0.4, 1.0, 2.0, 0.8, 0.0]])  # its footprint 0.09 m from the pelvis
    assert len(_complete(_body(), resting, np.ones(T), sofa, np.array([CLASS_INDEX['sofa']]))[0]) == 0
    cabinet = np.array([[1.0, 2.0, 0.4, 0.5, 0.5, 0.8, 0.0]])  # under the pelvis, but no seat
    boxes, labels, _ = _complete(_body(), resting, np.ones(T), cabinet, np.array([CLASS_INDEX['cabinet']]))
    assert labels.tolist() == [CLASS_INDEX['chair']]
    far = sofa + [0.06, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]  # 0.15 m from the pelvis: not under it,
    assert len(_complete(_body(), resting, np.ones(T), far, np.array([CLASS_INDEX['sofa']]))[0]) == 1
    # A bench whose footprint starts 0.12 m behind the pelvis overlaps the chair (IoU 0.07 of the
    # hulls): the same seat when overlaps above 0.05 count, another one at 0.1.
    bench = np.array([[1.0, 2.42, 0.225, 1.2, 0.6, 0.45, 0.0]])
    kinds = np.array([CLASS_INDEX['bench']])
    assert len(_complete(_body(), resting, np.ones(T), bench, kinds, overlap=0.05)[0]) == 0
    assert len(_complete(_body(), resting, np.ones(T), bench, kinds, overlap=0.1)[0]) == 1


def test_a_lying_body_gets_no_seat_and_one_chair_serves_two_rests():
    lying = _body(neck_offset=(0.5, 0.0, 0.0))  # trunk along +x: the network finds beds and sofas
    assert len(_complete(lying, np.ones(T, dtype=bool), np.ones(T))[0]) == 0
    twice = np.ones(T, dtype=bool)
    twice[8:12] = False  # sat down, up and down again at the same spot
    boxes, labels, objectness = _complete(_body(), twice, np.linspace(0.6, 1.0, T))
    assert labels.tolist() == [CLASS_INDEX['chair']]
    assert objectness[0] == pytest.approx(np.linspace(0.6, 1.0, T)[:8].mean())
    assert boxes[0, ROOT] == pytest.approx(1.0)
