"""LayoutStream's jobs: the floor a window in which nobody stands is inferred on."""

import numpy as np
import pytest

from p2r_ros.core.skeleton import FOOT_JOINT_FLOOR_HEIGHT, FOOT_JOINTS, JOINT_INDEX, ROOT
from p2r_ros.inference.predictor import Predictor
from p2r_ros.inference.preprocess import estimate_floor
from p2r_ros.streaming.params import defaults, make_settings, make_source, make_window
from p2r_ros.streaming.stream import LayoutStream, run_jobs, standing_floor

HZ = 10
FLOOR = 0.3  # the room's floor in the world frame
BED = 0.55  # the bed's surface above the floor


def _pose(x: float, lying: bool) -> np.ndarray:
    """(22, 3) a body at x: standing on the floor, or lying on the bed with its feet up on it."""
    joints = np.zeros((22, 3))
    joints[:, 0] = x
    if lying:
        joints[:, 2] = FLOOR + BED + 0.1
        joints[:, 0] += np.linspace(-0.8, 0.8, 22)  # along the bed
        joints[list(FOOT_JOINTS), 2] = FLOOR + BED + 0.05
    else:
        joints[:, 2] = FLOOR + np.linspace(0.9, 1.6, 22)
        joints[ROOT, 2] = FLOOR + 0.95
        joints[list(FOOT_JOINTS), 2] = FLOOR + FOOT_JOINT_FLOOR_HEIGHT
        joints[JOINT_INDEX['left_knee'], 2] = joints[JOINT_INDEX['right_knee'], 2] = FLOOR + 0.5
    return joints


class FloorSpy:
    """The predictor offline processing and the node call, remembering the floors it is given."""

    def __init__(self) -> None:
        self.predictor = Predictor.untrained()
        self.floors: list = []

    def predict_many(self, trajs, floors=None, **kwargs):
        self.floors.append(list(floors))
        return self.predictor.predict_many(trajs, floors, **kwargs)


def _stream() -> LayoutStream:
    values = defaults()
    return LayoutStream(Predictor.untrained(), make_source(values), make_window(values),
                        make_settings(values))


def _feed(stream: LayoutStream, poses: list[np.ndarray], start_s: float, frame_id: str = 'world') -> float:
    for k, pose in enumerate(poses):
        stamp = int((start_s + k / HZ) * 1e9)
        stream.add(stamp, frame_id, pose.astype(np.float32), arrival_ns=stamp)
    return start_s + len(poses) / HZ


def test_a_window_nobody_stands_in_is_inferred_on_the_floor_they_last_stood_on():
    stream = _stream()
    now = _feed(stream, [_pose(0.02 * k, lying=False) for k in range(20 * HZ)], 0.0)
    job = stream.take_job(want_samples=False, now_ns=int(now * 1e9))
    assert job.floor is None  # standing: the window's own feet say where the floor is
    assert standing_floor(job.window) == pytest.approx(FLOOR, abs=0.01)
    assert standing_floor(job.window) == estimate_floor(job.window.joints, job.window.mask)  # the one rule
    now = _feed(stream, [_pose(4.0, lying=True)] * (150 * HZ), now)  # longer than a window
    job = stream.take_job(want_samples=False, now_ns=int(now * 1e9))
    assert standing_floor(job.window) is None  # the feet are up on the bed all the window
    assert job.floor == pytest.approx(FLOOR, abs=0.01)
    spy = FloorSpy()
    run_jobs(spy, [job, job])
    assert spy.floors == [[job.floor, job.floor]]  # one batch, each window on that floor


def test_without_a_standing_window_before_or_in_another_frame_a_window_keeps_its_own_floor():
    stream = _stream()
    now = _feed(stream, [_pose(4.0, lying=True)] * (30 * HZ), 0.0)
    assert stream.take_job(want_samples=False, now_ns=int(now * 1e9)).floor is None
    now = _feed(stream, [_pose(0.02 * k, lying=False) for k in range(20 * HZ)], now)
    assert stream.take_job(want_samples=False, now_ns=int(now * 1e9)).floor is None
    now = _feed(stream, [_pose(4.0, lying=True)] * (150 * HZ), now, frame_id='map')
    job = stream.take_job(want_samples=False, now_ns=int(now * 1e9))
    assert job.window.frame_id == 'map' and job.floor is None  # the floor was in 'world'
