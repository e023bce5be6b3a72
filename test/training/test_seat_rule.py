"""The seat rule on hand-made motion: chairs under low pelvises, sofas under lying bodies, nothing else."""

import numpy as np
import pytest

from p2r_ros.core.geometry import wrap_angle
from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.training.seat_rule import SeatRule, SeatRuleConfig

FPS = 30.0
J = JOINT_INDEX


def body(pelvis: np.ndarray, facing: float, pelvis_height: float, lying: bool = False) -> np.ndarray:
    """(22, 3) joints of a person at `pelvis` (x, y) facing `facing` (rad), feet on the floor."""
    forward = np.array([np.cos(facing), np.sin(facing), 0.0])
    left = np.array([-np.sin(facing), np.cos(facing), 0.0])
    base = np.array([*pelvis, pelvis_height])
    up = forward if lying else np.array([0.0, 0.0, 1.0])  # lying: the head ahead of the pelvis
    joints = np.tile(base, (22, 1))
    for name, side in (('hip', 0.09), ('knee', 0.1), ('ankle', 0.1), ('foot', 0.1)):
        for sign, prefix in ((1, 'left_'), (-1, 'right_')):
            joints[J[prefix + name]] = base + sign * side * left
    for name in ('knee', 'ankle', 'foot'):
        for prefix in ('left_', 'right_'):
            if lying:
                joints[J[prefix + name]] += -{'knee': 0.45, 'ankle': 0.85, 'foot': 0.95}[name] * forward
            else:
                seated = pelvis_height < 0.75
                joints[J[prefix + name]][2] = {'knee': 0.5, 'ankle': 0.1, 'foot': 0.03}[name]
                if seated:
                    joints[J[prefix + name]] += 0.45 * forward
    for name, rise in (('spine1', 0.1), ('spine2', 0.22), ('spine3', 0.35), ('neck', 0.5), ('head', 0.62),
                       ('left_collar', 0.45), ('right_collar', 0.45), ('left_shoulder', 0.45),
                       ('right_shoulder', 0.45), ('left_elbow', 0.2), ('right_elbow', 0.2),
                       ('left_wrist', 0.0), ('right_wrist', 0.0)):
        joints[J[name]] = base + rise * up
    for name, sign in (('left_shoulder', 1), ('right_shoulder', -1), ('left_elbow', 1), ('right_elbow', -1),
                       ('left_wrist', 1), ('right_wrist', -1)):
        joints[J[name]] += sign * 0.2 * left
    if lying:  # feet on the floor for the floor estimate, even though the body lies on a sofa
        joints[[J['left_foot'], J['right_foot']], 2] = 0.03
    return joints


def walk(start: tuple[float, float], end: tuple[float, float], seconds: float) -> list[np.ndarray]:
    heading = np.arctan2(end[1] - start[1], end[0] - start[0])
    return [body(np.array(start) + (np.array(end) - np.array(start)) * t, heading, 0.95)
            for t in np.linspace(0.0, 1.0, int(seconds * FPS))]


def trajectory(frames: list[np.ndarray]) -> Trajectory:
    return Trajectory.from_array(np.array(frames), fps=FPS)


def test_a_seated_person_gets_a_chair_under_the_pelvis_facing_where_the_hips_face():
    frames = (walk((0, 0), (2, 1), 5.0) + [body(np.array([2.0, 1.0]), np.pi / 2, 0.5)] * int(10 * FPS)
              + walk((2, 1), (4, 1), 5.0))
    layout = SeatRule().predict(trajectory(frames))
    (chair,) = layout.boxes
    assert chair.label == 'chair'
    assert chair.center == pytest.approx((2.0, 1.0, 0.45), abs=1e-6)
    assert chair.size == pytest.approx((0.55, 0.55, 0.9))
    assert wrap_angle(chair.yaw - np.pi / 2) == pytest.approx(0.0, abs=1e-6)
    assert chair.score == pytest.approx(10.0 / 20.0, abs=0.01)  # the share of the window seated


def test_walking_a_short_dip_and_a_standing_rest_give_no_box():
    frames = walk((0, 0), (3, 0), 6.0) + [body(np.array([3.0, 0.0]), 0.0, 0.6)] * int(0.5 * FPS)
    frames += [body(np.array([3.0, 0.0]), 0.0, 0.95)] * int(20 * FPS) + walk((3, 0), (0, 2), 4.0)
    assert len(SeatRule().predict(trajectory(frames))) == 0


def test_a_lying_body_gets_a_sofa_along_it():
    frames = walk((0, 0), (1, 0), 3.0) + [body(np.array([1.0, 0.0]), 0.0, 0.45, lying=True)] * int(12 * FPS)
    (sofa,) = SeatRule().predict(trajectory(frames)).boxes
    assert sofa.label == 'sofa'
    # Along +x from the feet (0.95 m behind the pelvis) to the head (0.62 m ahead), plus the margin.
    assert sofa.size == pytest.approx((1.77, 0.9, 0.8))
    assert sofa.center == pytest.approx((1.0 + (0.62 - 0.95) / 2, 0.0, 0.4), abs=1e-6)
    assert abs(wrap_angle(sofa.yaw)) == pytest.approx(0.0, abs=1e-6)


def test_a_source_without_a_neck_still_tells_sitting_from_lying():
    """The trunk runs up to the spine's top or the head when no frame has a neck; a source that
    sees no trunk joint above the pelvis gives no box."""
    def without(frames, *names):
        joints = np.array(frames)
        joints[:, [J[name] for name in names]] = np.nan
        return Trajectory.from_array(joints, fps=FPS)

    sitting = walk((0, 0), (2, 1), 5.0) + [body(np.array([2.0, 1.0]), np.pi / 2, 0.5)] * int(10 * FPS)
    lying = walk((0, 0), (1, 0), 3.0) + [body(np.array([1.0, 0.0]), 0.0, 0.45, lying=True)] * int(12 * FPS)
    assert [b.label for b in SeatRule().predict(without(sitting, 'neck')).boxes] == ['chair']
    assert [b.label for b in SeatRule().predict(without(lying, 'neck', 'spine3')).boxes] == ['sofa']
    assert len(SeatRule().predict(without(sitting, 'neck', 'spine3', 'head'))) == 0


def test_sitting_twice_on_one_seat_is_one_chair_scored_by_both_stays():
    seat = [body(np.array([1.0, 1.0]), 0.0, 0.5)] * int(4 * FPS)
    frames = walk((0, 0), (1, 1), 2.0) + seat + walk((1, 1), (3, 1), 2.0) + walk((3, 1), (1, 1), 2.0) + seat
    rule = SeatRule()
    traj = trajectory(frames)
    (chair,) = rule.predict(traj).boxes
    assert chair.score == pytest.approx(2 * (4.0 - 1 / FPS) / traj.duration_s, abs=1e-6)
    assert len(rule.predict(traj, threshold=0.9)) == 0


def test_the_rule_serves_where_a_predictor_does():
    frames = walk((0, 0), (1, 0), 2.0) + [body(np.array([1.0, 0.0]), 0.0, 0.5)] * int(3 * FPS)
    rule = SeatRule(SeatRuleConfig(chair_size=(0.5, 0.5, 0.8)))
    prediction = rule.predict_with_samples(trajectory(frames), n=3)
    assert prediction.samples == (prediction.ml,) * 3
    assert prediction.ml.boxes[0].size == pytest.approx((0.5, 0.5, 0.8))
    with pytest.raises(ValueError, match='expected a Trajectory'):
        rule.predict(np.zeros((5, 22, 3)))
    # A batch of windows, as offline processing and the node's stream send them: each its own.
    standing = trajectory(walk((0, 0), (2, 0), 3.0))
    batch = rule.predict_many([trajectory(frames), standing], samples=2)
    assert batch[0] == rule.predict_with_samples(trajectory(frames), n=2)
    assert len(batch[0].ml) == 1 and batch[1].ml.boxes == () and batch[1].samples == (batch[1].ml,) * 2
    with pytest.raises(ValueError, match='one per window'):
        rule.predict_many([standing], floors=[0.0, 0.0])
