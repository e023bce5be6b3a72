"""Takes cut from generated sequences, and their scores, with predictors whose answers are known."""

import numpy as np
import pytest

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.geometry import box_iou
from p2r_ros.core.layout import Layout
from p2r_ros.core.skeleton import JOINT_INDEX, NUM_JOINTS
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.training.takes import cut_takes, degrade, take_scores


class AllTargets:
    """Reports every target of one sample, scored 0.9, whatever the window."""

    def __init__(self, sample):
        self.sample = sample

    def predict(self, traj, floor=None, threshold=None):
        s = self.sample
        return Layout.from_arrays(s.target_boxes, s.target_class_ids, np.full(len(s.target_items), 0.9))


class Nothing:
    def predict(self, traj, floor=None, threshold=None):
        return Layout()


def test_single_takes_hold_one_target_and_free_takes_none(sample_30hz):
    single, free = cut_takes([sample_30hz], seconds=8.0)
    assert single and free
    length = int(8.0 * sample_30hz.fps)
    for take in single:
        used = sample_30hz.active_item[take.first:take.end]
        assert take.end - take.first == length
        assert set(np.intersect1d(used, sample_30hz.target_items)) == {take.item}
        assert take.kind == sample_30hz.target_interactions[list(sample_30hz.target_items).index(take.item)]
    for take in free:
        assert take.item == -1 and take.end - take.first == length
        assert not np.isin(sample_30hz.active_item[take.first:take.end], sample_30hz.target_items).any()


def test_a_predictor_of_every_target_finds_each_take_and_strays_elsewhere(sample_30hz):
    single, free = cut_takes([sample_30hz], seconds=8.0)
    boxes = sample_30hz.target_boxes
    overlap = box_iou(boxes, boxes)
    scores = take_scores(AllTargets(sample_30hz), single, free)
    assert scores['takes'] == len(single) and scores['free_takes'] == len(free)
    assert scores['hit@0.25'] == 1.0 and scores['plausible_class'] == 1.0
    # Each take's other targets are strays unless they overlap its object (none of this room's do).
    assert (overlap[~np.eye(len(boxes), dtype=bool)] < 0.1).all()
    assert scores['strays_per_take'] == pytest.approx(len(boxes) - 1)
    minutes = len(free) * 8.0 / 60
    assert scores['free_boxes_per_minute'] == pytest.approx(len(free) * len(boxes) / minutes)
    # One true box per take ranked among K - 1 strays of the same score: AP of ties, well below 1.
    assert 0.0 < scores['agnostic_ap@0.25'] < 0.5
    chair = CLASS_INDEX['chair']
    assert scores['seated_takes'] == sum(t.kind in ('sit', 'lie', 'type') for t in single)
    if any(sample_30hz.target_class_ids == chair):
        assert scores['seat_under_pelvis'] > 0.0


def test_a_predictor_of_nothing_scores_zero_and_reports_no_phantom(sample_30hz):
    single, free = cut_takes([sample_30hz], seconds=8.0)
    scores = take_scores(Nothing(), single, free)
    assert scores['agnostic_ap@0.25'] == 0.0 and scores['hit@0.25'] == 0.0
    assert scores['strays_per_take'] == 0.0 and scores['free_boxes_per_minute'] == 0.0
    assert scores['plausible_class'] == 0.0


def test_degrade_lowers_the_rate_and_adds_noise(sample_30hz):
    worse = degrade(sample_30hz, noise_m=0.05, rate=7.5, rng=np.random.default_rng(0))
    assert worse.fps == 7.5 and len(worse.joints) == len(sample_30hz.joints[::4])
    np.testing.assert_array_equal(worse.active_item, sample_30hz.active_item[::4])
    error = worse.joints - sample_30hz.joints[::4]
    assert 0.045 < error.std() < 0.055
    with pytest.raises(ValueError, match=r'in \(0, 30\] Hz'):
        degrade(sample_30hz, rate=60.0)


def test_degrade_hides_the_missing_joints_from_every_frame(sample_30hz):
    worse = degrade(sample_30hz, missing=('left_knee', 'neck'))
    hidden = [JOINT_INDEX['left_knee'], JOINT_INDEX['neck']]
    assert np.isnan(worse.joints[:, hidden]).all()
    others = np.delete(np.arange(NUM_JOINTS), hidden)
    np.testing.assert_array_equal(worse.joints[:, others], sample_30hz.joints[:, others])
    traj = Trajectory.from_array(worse.joints, fps=worse.fps)  # as the takes reach the predictor
    assert not traj.mask[:, hidden].any() and traj.mask[:, others].all()
    for bad in (('pelvis',), ('left_kne',)):
        with pytest.raises(ValueError, match='SMPL-22 joints other than the pelvis'):
            degrade(sample_30hz, missing=bad)
