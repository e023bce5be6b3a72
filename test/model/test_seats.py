"""Seats completed from posture: a seat under a resting body in an interaction that has none."""

import numpy as np
import pytest

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.skeleton import FOOT_JOINTS, JOINT_INDEX, NUM_JOINTS, ROOT
from p2r_ros.model.seats import CHAIR_SIZE, MIN_REST_S, UNSUPPORTED_FEET_M, feet_ahead, rest_seats, stay_of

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


def _feet_out(joints: np.ndarray, ahead: float) -> np.ndarray:
    """The body with both ankles `ahead` m in front of the pelvis (+x, where its hips face)."""
    out = joints.copy()
    for foot in ('left_ankle', 'right_ankle'):
        out[:, JOINT_INDEX[foot], 0] = joints[:, ROOT, 0] + ahead
    return out


def _complete(joints, resting, interaction, boxes=None, labels=None, frame_s=1.0, overlap=0.1,
              feet=None):
    """The seats a layout of boxes (N, 7) and labels (N,) (default: none) gets for the rests."""
    boxes = np.zeros((0, 7)) if boxes is None else boxes
    labels = np.zeros(0, np.int64) if labels is None else labels
    feet = joints[:, list(FOOT_JOINTS)] if feet is None else feet  # every joint seen
    seats = rest_seats(joints, resting, interaction, frame_s, threshold=0.5, feet=feet)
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


def test_a_short_rest_with_the_feet_out_in_front_gets_a_chair_and_a_crouch_over_them_none():
    short = np.zeros(T, dtype=bool)
    short[5:7] = True  # 2 s: under MIN_REST_S
    assert UNSUPPORTED_FEET_M == 0.25
    assert len(_complete(_body(), short, np.ones(T))[0]) == 0  # feet under the pelvis: a crouch
    assert len(_complete(_feet_out(_body(), 0.2), short, np.ones(T))[0]) == 0  # balanced on them
    boxes, labels, objectness = _complete(_feet_out(_body(), 0.45), short, np.ones(T))
    assert labels.tolist() == [CLASS_INDEX['chair']]
    assert boxes[0, :2] == pytest.approx([1.0, 2.0])
    behind = _body()[:, :, [1, 0, 2]] * [-1.0, 1.0, 1.0]  # turned to face +y, feet out along +x:
    assert len(_complete(_feet_out(behind, 0.45), short, np.ones(T))[0]) == 0  # beside, not ahead
    assert len(_complete(_feet_out(_body(), 0.45), short, np.full(T, 0.4))[0]) == 0  # no use


def test_the_feet_test_reads_only_ankles_that_were_seen():
    sitting = _feet_out(_body(), 0.45)
    stay = stay_of(sitting, np.zeros(T, dtype=bool), 2.0)
    feet = sitting[:, list(FOOT_JOINTS)].copy()
    assert feet_ahead(sitting, stay, feet) == pytest.approx(0.45)
    feet[:10, 0] = np.nan  # the left ankle unseen in half the frames: the others still tell
    assert feet_ahead(sitting, stay, feet) == pytest.approx(0.45)
    feet[:, 0] = np.nan  # never seen: the filled-in joint (at the knee) is not read
    assert np.isnan(feet_ahead(sitting, stay, feet))
    short = np.zeros(T, dtype=bool)
    short[5:7] = True
    assert len(_complete(sitting, short, np.ones(T), feet=feet)[0]) == 0
