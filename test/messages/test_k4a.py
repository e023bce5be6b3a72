"""The Azure Kinect adapter: which body is followed and where its joints land in the world."""

import numpy as np
import pytest
from k4a_driver import body_at, driver_message

from p2r_ros.messages.k4a import K4ABodySelector, quaternion_matrix


def test_quaternion_matrix_matches_hand_worked_rotations():
    np.testing.assert_allclose(quaternion_matrix([0, 0, 0, 1]), np.eye(3))
    s = np.sqrt(0.5)
    # 90 degrees about z takes x to y.
    np.testing.assert_allclose(quaternion_matrix([0, 0, s, s]) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    # Unnormalised input is normalised: 180 degrees about x flips y and z.
    np.testing.assert_allclose(quaternion_matrix([2, 0, 0, 0]) @ [0, 1, 1], [0, -1, -1], atol=1e-12)


def test_nearest_body_is_chosen_then_followed_while_tracked():
    selector = K4ABodySelector([0, 0, 0, 0, 0, 0, 1])
    stamp, joints = selector.select(driver_message({3: body_at(4.0), 7: body_at(2.0)}))
    assert selector.following == 7 and stamp.sec == 5 and stamp.nanosec == 123
    np.testing.assert_allclose(joints, body_at(2.0))
    # Body 3 comes closer, but the followed person is still tracked: stay with them.
    selector.select(driver_message({3: body_at(1.0), 7: body_at(2.5)}))
    assert selector.following == 7
    # When body 7 is lost the nearest remaining one is taken.
    selector.select(driver_message({3: body_at(1.0)}))
    assert selector.following == 3


def test_fixed_body_id_and_missing_joints():
    selector = K4ABodySelector([0, 0, 0, 0, 0, 0, 1], body_id=3)
    assert selector.select(driver_message({7: body_at(2.0)})) is None
    msg = driver_message({3: body_at(2.0)})
    del msg.markers[5]  # joint 5 not reported
    _, joints = selector.select(msg)
    assert np.isnan(joints[5]).all() and np.isfinite(np.delete(joints, 5, axis=0)).all()


def test_sensor_to_world_transform_is_applied():
    # Camera 1.5 m up, optical axis (z) along world x, image x (right) along world -y, image y (down)
    # along world -z: the usual optical-to-REP 103 rotation.
    rotation = np.array([[0, 0, 1], [-1, 0, 0], [0, -1, 0]], dtype=float)
    w = np.sqrt(1 + np.trace(rotation)) / 2
    q = [(rotation[2, 1] - rotation[1, 2]) / (4 * w), (rotation[0, 2] - rotation[2, 0]) / (4 * w),
         (rotation[1, 0] - rotation[0, 1]) / (4 * w), w]
    selector = K4ABodySelector([0.0, 0.0, 1.5, *q])
    sensor = body_at(3.0)
    sensor[0] = (0.2, -0.5, 3.0)  # pelvis 3 m in front, 0.5 m up in the image, 0.2 m right
    _, joints = selector.select(driver_message({1: sensor}))
    np.testing.assert_allclose(joints[0], [3.0, -0.2, 2.0], atol=1e-9)


def test_bad_transforms_are_refused():
    with pytest.raises(ValueError, match='sensor_to_world'):
        K4ABodySelector([0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match='sensor_to_world'):
        K4ABodySelector([0, 0, 0, 1])
