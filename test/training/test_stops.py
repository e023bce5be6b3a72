import numpy as np
import pytest

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.layout import Layout
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.inputs import load_trajectory
from p2r_ros.training.stops import read_stops, stops

FPS = 5.0


def walk(*legs: tuple[float, float]) -> np.ndarray:
    """(T, 3) pelvis positions at FPS: per leg, (speed along x in m/s, seconds)."""
    steps = np.concatenate([np.full(int(round(seconds * FPS)), speed / FPS) for speed, seconds in legs])
    x = np.r_[0.0, np.cumsum(steps)]
    return np.column_stack([x, np.zeros_like(x), np.full_like(x, 0.9)])


def test_stops_are_the_slow_stretches_that_last_long_enough():
    pelvis = walk((1.0, 2.0), (0.0, 2.0), (1.0, 1.0), (0.05, 0.6), (1.0, 1.0), (0.0, 1.0))
    # Frame to frame: 0-10 walk, 10-20 stand, 20-25 walk, 25-28 creep at 0.05 m/s (0.6 s: too short
    # for a 1 s stop), 28-33 walk, 33-38 stand.
    assert stops(pelvis, FPS, speed=0.15, min_stop=1.0) == [(10, 20), (33, 38)]
    assert stops(pelvis, FPS, speed=0.15, min_stop=0.5) == [(10, 20), (25, 28), (33, 38)]
    assert stops(pelvis, FPS, speed=0.01, min_stop=0.5) == [(10, 20), (33, 38)]


def test_read_stops_names_the_box_under_each_stop():
    pelvis = walk((1.0, 2.0), (0.0, 2.0), (1.0, 2.0), (0.0, 1.2))
    pelvis[10:21, 2] = np.linspace(0.9, 0.5, 11)  # sitting down at x = 2
    joints = np.repeat(pelvis[:, None], 22, axis=1)
    trajectory = Trajectory.from_array(joints, fps=FPS)
    layout = Layout.from_arrays(np.array([[2.2, 0.2, 0.45, 0.6, 0.6, 0.9, 0.0],
                                          [4.5, 0.0, 0.3, 2.0, 1.6, 0.6, 0.0]]),
                                [CLASS_INDEX['chair'], CLASS_INDEX['bed']], [0.8, 0.6])
    first, second = read_stops(trajectory, layout)
    assert (first.start_s, first.end_s) == (2.0, 4.0)
    assert first.box.label == 'chair' and first.to_footprint == 0.0
    np.testing.assert_allclose(first.pelvis_mean, [2.0, 0.0, np.mean(np.linspace(0.9, 0.5, 11)[:10])],
                               atol=1e-6)
    assert first.pelvis_min_z == pytest.approx(0.54, abs=1e-6)  # frame 20, the stop's end, is not in it
    assert first.to_centre == pytest.approx(np.hypot(0.2, 0.2))
    # Standing at x = 4, 0.5 m short of the bed's centre and inside its footprint.
    assert (second.start_s, second.end_s, second.box.label) == (6.0, 7.2, 'bed')
    assert (second.to_footprint, second.to_centre) == (0.0, pytest.approx(0.5))
    with pytest.raises(ValueError, match='no boxes'):
        read_stops(trajectory, Layout())


def test_the_demo_trajectory_gives_the_stops_of_its_table(demo_joints_path):
    # The bundled Pose2Room trajectory walks between 9 places and stops at each, some more than
    # once; the 0.15 m/s rule finds 17 stops of at least 1 s in its 68 s, the lowest a sitting pelvis.
    trajectory = load_trajectory(demo_joints_path, 'unity53', 'unity', 5.0)
    layout = Layout.from_arrays(np.array([[0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]]), [CLASS_INDEX['bed']], [0.9])
    readings = read_stops(trajectory, layout)
    assert len(readings) == 17
    assert readings[0].start_s == pytest.approx(3.2) and readings[-1].end_s == pytest.approx(68.0)
    assert min(r.pelvis_min_z for r in readings) == pytest.approx(0.69, abs=0.01)


def test_the_demo_has_two_seated_stops_and_the_rest_stand_or_crouch(demo_joints_path):
    # By posture (thighs within 35 degrees of horizontal, trunk within 35 of vertical) the demo
    # sits twice, on the bed at 6.2-8.2 s and 51.8-53.6 s; its other low stops are reaches down
    # with the trunk bent 42-45 degrees forward.
    trajectory = load_trajectory(demo_joints_path, 'unity53', 'unity', 5.0)
    layout = Layout.from_arrays(np.array([[-1.4, -1.3, 0.3, 0.6, 0.6, 0.6, 0.0]]),
                                [CLASS_INDEX['chair']], [0.9])
    readings = read_stops(trajectory, layout)
    sitting = [r for r in readings if r.seated]
    assert [(r.start_s, r.end_s) for r in sitting] == [(6.2, 8.2), (51.8, 53.6)]
    assert sitting[0].seat is not None and sitting[0].seat.label == 'chair'
    assert sitting[1].seat is None  # no seat-class box near (-1.54, 1.69)
    crouched = [r for r in readings if r.pelvis_min_z < 0.76 and not r.seated]
    assert len(crouched) == 4


def test_seated_frames_need_level_thighs_and_an_upright_trunk():
    from p2r_ros.core.skeleton import JOINT_INDEX
    from p2r_ros.training.stops import seated

    pose = np.zeros((3, 22, 3))
    pose[:, JOINT_INDEX['left_hip']] = [0.0, 0.1, 0.5]
    pose[:, JOINT_INDEX['right_hip']] = [0.0, -0.1, 0.5]
    pose[:, JOINT_INDEX['neck']] = [0.0, 0.0, 1.0]
    pose[:, 0] = [0.0, 0.0, 0.5]
    knees = {'left_knee': 0.1, 'right_knee': -0.1}
    for name, y in knees.items():
        pose[0, JOINT_INDEX[name]] = [0.4, y, 0.45]  # seated: thighs ~7 degrees down
        pose[1, JOINT_INDEX[name]] = [0.05, y, 0.05]  # standing: thighs vertical
        pose[2, JOINT_INDEX[name]] = [0.4, y, 0.45]
    pose[2, JOINT_INDEX['neck']] = [0.45, 0.0, 0.8]  # trunk bent ~66 degrees forward
    assert seated(pose).tolist() == [True, False, False]
