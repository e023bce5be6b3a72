"""Exercise at a free spot: each move raises what it should, stays under the speed limit and ends
in the stance it began in."""

import numpy as np
import pytest

from p2r_ros.core.skeleton import JOINT_INDEX, bone_lengths
from p2r_ros.synth import exercise as ex
from p2r_ros.synth.body import sample_body
from p2r_ros.synth.gait import Stance, standing
from p2r_ros.synth.poses import skeleton
from p2r_ros.synth.sequence import MAX_JOINT_SPEED

FPS = 120.0
ANKLES = [JOINT_INDEX['left_ankle'], JOINT_INDEX['right_ankle']]
WRISTS = [JOINT_INDEX['left_wrist'], JOINT_INDEX['right_wrist']]
PELVIS = JOINT_INDEX['pelvis']


def perform(move, seed, jog=(0.0, 1.0), seconds=12.0, monkeypatch=None):
    """Joints of one run of only `move`, its body and stance."""
    monkeypatch.setattr(ex, 'MOVES', (move,))
    rng = np.random.default_rng(seed)
    body = sample_body(rng)
    stance = Stance.at(body, np.array([1.0, -2.0]), 0.7)
    t = np.arange(int(seconds * FPS)) / FPS
    controls = ex.exercise(body, stance, t, rng, jog)
    rest = skeleton(body, standing(body, stance, 1))[0]
    return skeleton(body, controls), rest, body


def peak_speed(joints):
    return float(np.linalg.norm(np.diff(joints, axis=0), axis=-1).max() * FPS)


@pytest.mark.parametrize('move', ex.MOVES)
@pytest.mark.parametrize('seed', range(6))
def test_every_move_starts_and_ends_standing_under_the_speed_limit(move, seed, monkeypatch):
    joints, rest, _ = perform(move, seed, jog=(1.2, -1.0) if seed % 2 else (0.0, 1.0),
                              monkeypatch=monkeypatch)
    assert np.abs(joints[0] - rest).max() < 1e-6
    assert np.abs(joints[-1] - rest).max() < 1e-3
    assert peak_speed(joints) < MAX_JOINT_SPEED
    lengths = bone_lengths(joints)
    assert np.ptp(lengths, axis=0).max() < 1e-6


@pytest.mark.parametrize('seed', range(4))
def test_a_kick_swings_one_ankle_up_in_front(seed, monkeypatch):
    joints, rest, body = perform('kick', seed, monkeypatch=monkeypatch)
    heights = joints[:, ANKLES, 2]
    assert (heights.min(axis=1) < body.ankle_height + 0.02).all()  # one foot always down
    frame, kicking = np.unravel_index(heights.argmax(), heights.shape)
    assert heights[frame, kicking] > 0.3
    forward = np.array([np.cos(0.7), np.sin(0.7)])
    assert (joints[frame, ANKLES[kicking], :2] - rest[PELVIS, :2]) @ forward > 0.3


@pytest.mark.parametrize('seed', range(4))
def test_a_knee_lift_raises_the_knee_toward_hip_height_with_the_hands_up(seed, monkeypatch):
    joints, rest, _ = perform('knee_lift', seed, monkeypatch=monkeypatch)
    knees = joints[:, [JOINT_INDEX['left_knee'], JOINT_INDEX['right_knee']], 2].max(axis=0)
    assert knees.max() > rest[JOINT_INDEX['left_hip'], 2] - 0.25
    assert joints[:, WRISTS, 2].max() > rest[JOINT_INDEX['neck'], 2]


@pytest.mark.parametrize('seed', range(4))
def test_a_throw_takes_a_hand_above_the_head(seed, monkeypatch):
    joints, rest, _ = perform('throw', seed, monkeypatch=monkeypatch)
    assert joints[:, WRISTS, 2].max() > rest[JOINT_INDEX['head'], 2]


@pytest.mark.parametrize('seed', range(4))
def test_jogging_round_a_circle_follows_it_and_comes_back(seed, monkeypatch):
    radius, turn = 1.3, (-1.0) ** seed
    joints, rest, _ = perform('jog', seed, jog=(radius, turn), seconds=20.0,
                              monkeypatch=monkeypatch)
    pelvis = joints[:, PELVIS, :2]
    heading = 0.7
    center = rest[PELVIS, :2] + radius * turn * np.array([-np.sin(heading), np.cos(heading)])
    away = np.linalg.norm(pelvis - center, axis=1)
    moving = np.linalg.norm(pelvis - rest[PELVIS, :2], axis=1) > 0.1
    assert moving.any()
    assert np.abs(away[moving] - radius).max() < 0.1
    assert np.linalg.norm(pelvis - rest[PELVIS, :2], axis=1).max() > 1.8 * radius
    # both feet leave the floor in turn
    assert (joints[:, ANKLES, 2].max(axis=0) > rest[ANKLES, 2] + 0.1).all()


def test_the_jog_circle_points_start_at_the_stance_and_keep_the_radius():
    points = ex.circle_points(np.array([2.0, 3.0]), 0.0, 1.0, 1.0, count=8)
    assert np.allclose(points[0], [2.0, 3.0])
    assert np.allclose(np.linalg.norm(points - [2.0, 4.0], axis=1), 1.0)
    assert points[2, 0] > 2.9  # turning left from facing +x: round through x = 3
