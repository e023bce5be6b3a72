"""A recording's windows recorded once: replaying them builds the map offline processing built."""

import numpy as np
import pytest

from p2r_ros.bags.bag import read_messages
from p2r_ros.bags.map_replay import object_arrays, record_windows, replay, snapshot
from p2r_ros.core.resources import share_path
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.messages.poses import joints_from_pose_array
from p2r_ros.messages.topics import RECORDED_POSES_TOPIC
from p2r_ros.streaming.params import defaults, make_map_settings


@pytest.fixture(scope='module')
def house_minute():
    messages = read_messages(share_path('examples', 'house_30hz.mcap'), [RECORDED_POSES_TOPIC])
    joints = np.stack([joints_from_pose_array(m.decode()) for m in messages])[:30 * 40]
    return Trajectory.from_array(joints, fps=30.0)


def test_replaying_recorded_windows_builds_the_map_offline_processing_built(house_minute):
    values = {**defaults(), 'num_samples': 3}
    windows, offline_map = record_windows(house_minute, Predictor.load(None), values)
    assert len(windows) == 31  # 10 s to 40 s at 1 Hz
    assert windows[0].first == 0 and windows[-1].end == len(house_minute)
    replayed = [scene.to_dict() for scene, _ in replay(house_minute, windows, make_map_settings(values))]
    assert len(offline_map) > 0
    assert replayed[-1] == offline_map.to_dict()


def test_a_snapshot_holds_every_object_of_the_map(house_minute):
    values = {**defaults(), 'num_samples': 0}
    windows, offline_map = record_windows(house_minute, Predictor.load(None), values)
    shot = snapshot(offline_map, windows[-1].end)
    boxes, labels, beliefs, ids = object_arrays(offline_map.objects())
    assert shot.end == len(house_minute) and len(shot.ids) == len(offline_map) > 0
    assert np.array_equal(shot.ids, ids) and np.array_equal(shot.boxes, boxes)
    assert np.array_equal(shot.labels, labels) and np.array_equal(shot.beliefs, beliefs)
    assert object_arrays(())[0].shape == (0, 7)
