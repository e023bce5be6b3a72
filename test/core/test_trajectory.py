import numpy as np
import pytest

from p2r_ros.core.skeleton import JOINT_INDEX, get_layout
from p2r_ros.core.trajectory import Trajectory


def test_unity_demo_becomes_canonical_ros_with_stamps(demo_joints_path):
    raw = np.load(demo_joints_path)
    traj = Trajectory.from_array(raw, fps=5.0, layout='unity53', convention='unity')
    assert traj.joints.shape == (341, 22, 3) and traj.mask.all()
    assert traj.timestamps_ns[:3].tolist() == [0, 200_000_000, 400_000_000]
    assert traj.duration_s == pytest.approx(68.0)
    head, pelvis = traj.joints[:, JOINT_INDEX['head']], traj.joints[:, JOINT_INDEX['pelvis']]
    assert (head[:, 2] > pelvis[:, 2]).all()
    # Unity (x, y, z) -> REP 103 (z, -x, y), for the pelvis which is a direct copy of Hips.
    np.testing.assert_allclose(pelvis, np.stack([raw[:, 0, 2], -raw[:, 0, 0], raw[:, 0, 1]], -1))


def test_joint_names_give_a_custom_order():
    names = list(get_layout('smpl22').joint_names)[::-1]
    joints = np.random.default_rng(0).normal(size=(3, 22, 3))
    traj = Trajectory.from_array(joints, fps=30.0, joint_names=names)
    np.testing.assert_allclose(traj.joints, joints[:, ::-1].astype(np.float32))


def test_nan_joints_are_masked_not_zeroed():
    joints = np.random.default_rng(1).normal(size=(4, 22, 3))
    joints[2, JOINT_INDEX['left_wrist']] = np.nan
    traj = Trajectory.from_array(joints, timestamps_ns=np.array([0, 10, 20, 35]))
    assert not traj.mask[2, JOINT_INDEX['left_wrist']] and traj.mask.sum() == 4 * 22 - 1


@pytest.mark.parametrize('kwargs, message', [
    (dict(), 'exactly one of fps'),
    (dict(fps=30.0, timestamps_ns=np.arange(5)), 'exactly one of fps'),
    (dict(fps=-1.0), 'positive'),
    (dict(timestamps_ns=np.array([0, 1, 1, 2, 3])), 'strictly increasing'),
    (dict(timestamps_ns=np.arange(5) * 0.5), 'integers'),
    (dict(fps=30.0, layout='kinect'), 'unknown'),
    (dict(fps=30.0, convention='ned'), 'convention'),
])
def test_bad_arguments_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Trajectory.from_array(np.zeros((5, 22, 3)), **kwargs)


def test_millimetres_are_refused():
    with pytest.raises(ValueError, match='millimetres'):
        Trajectory.from_array(np.full((5, 22, 3), 1500.0), fps=30.0)


def test_public_api_imports_from_the_package():
    import p2r_ros

    assert p2r_ros.Trajectory is Trajectory
    from p2r_ros import Predictor
    from p2r_ros.inference.predictor import Predictor as Direct
    assert Predictor is Direct
    with pytest.raises(AttributeError):
        p2r_ros.Nothing  # noqa: B018
