import dataclasses

import numpy as np
import pytest

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.geometry import box_corners
from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.training.augment import MAX_GT_BOXES, AugmentConfig, make_example, pad_ground_truth
from p2r_ros.training.data import Sample

FRAMES = 100


def walking_sample() -> Sample:
    """A person walking 4 m along x past a chair (first half) and a fridge (second half)."""
    rng = np.random.default_rng(3)
    joints = rng.normal(0, 0.15, (FRAMES, 22, 3))
    joints[..., 2] = np.abs(joints[..., 2]) + 0.5
    joints[:, :, 0] += np.linspace(0, 4, FRAMES)[:, None]
    joints[:, JOINT_INDEX['pelvis'], 2] = 0.9
    for name in ('left_ankle', 'right_ankle', 'left_foot', 'right_foot'):
        joints[:, JOINT_INDEX[name], 2] = 0.05
    active = np.full(FRAMES, -1, dtype=np.int16)
    active[20:30], active[70:80] = 2, 0
    boxes = np.array([[3.5, 0.8, 0.9, 0.7, 0.7, 1.8, 0.3],
                      [9.0, 9.0, 0.5, 1.0, 1.0, 1.0, 0.0],
                      [1.0, -0.7, 0.45, 0.5, 0.5, 0.9, -1.2]])
    return Sample(sequence_id=0, room_id='room_00000', room_kind='kitchen', fps=5.0,
                  joints=joints.astype(np.float32), action=np.zeros(FRAMES, np.int8),
                  active_item=active, room_outline=np.zeros((4, 2)), furniture_boxes=boxes,
                  furniture_labels=['fridge', 'plant', 'chair'], target_items=np.array([2, 0]),
                  target_interactions=['sit', 'open_close'], body_height=1.7)


def joint_to_corner_distances(joints, boxes):
    corners = box_corners(boxes).reshape(-1, 3)
    return np.linalg.norm(joints.reshape(-1, 1, 3) - corners[None], axis=-1)


def test_without_augmentation_the_geometry_is_only_translated():
    sample = walking_sample()
    example = make_example(sample, FRAMES, AugmentConfig.none(), np.random.default_rng(0))
    assert example['joints'].shape == (FRAMES, 22, 3) and example['mask'].all()
    assert example['box_mask'].tolist() == [True, True] + [False] * (MAX_GT_BOXES - 2)
    assert example['labels'][:2].tolist() == [CLASS_INDEX['chair'], CLASS_INDEX['fridge']]
    before = joint_to_corner_distances(sample.joints.astype(np.float64), sample.target_boxes)
    after = joint_to_corner_distances(example['joints'].astype(np.float64), example['boxes'][:2])
    np.testing.assert_allclose(after, before, atol=1e-4)


def test_rotation_mirroring_and_shift_keep_the_person_box_geometry():
    sample = walking_sample()
    config = AugmentConfig(body_scale=(1.0, 1.0), noise_m=(0.0, 0.0), time_jitter=0.0,
                           rate_range=(1.0, 1.0), drop_joint_p=0.0, window_s=None, mirror_p=1.0,
                           floor_error_m=0.0)
    before = joint_to_corner_distances(sample.joints.astype(np.float64), sample.target_boxes)
    # Mirroring swaps left and right joints, so compare against the mirrored joint order.
    swap = [JOINT_INDEX[n.replace('left', 'tmp').replace('right', 'left').replace('tmp', 'right')]
            for n in JOINT_INDEX]
    for seed in range(5):
        example = make_example(sample, FRAMES, config, np.random.default_rng(seed))
        after = joint_to_corner_distances(example['joints'][:, swap].astype(np.float64),
                                          example['boxes'][:2])
        # Corners permute under a reflection, so compare each joint's sorted corner distances.
        np.testing.assert_allclose(np.sort(after.reshape(-1, 2, 8), -1),
                                   np.sort(before.reshape(-1, 2, 8), -1), atol=1e-4)


def test_interaction_names_the_gt_row_of_each_frames_active_target():
    example = make_example(walking_sample(), FRAMES, AugmentConfig.none(), np.random.default_rng(0))
    expected = np.full(FRAMES, -1)
    expected[20:30], expected[70:80] = 0, 1  # furniture item 2 is GT row 0 (the chair), 0 row 1
    assert example['interaction'].dtype == np.int64
    np.testing.assert_array_equal(example['interaction'], expected)


def test_interaction_follows_crops_and_lower_rates():
    sample = walking_sample()
    config = AugmentConfig(window_s=(2.0, 20.0), full_window_p=0.0, rate_range=(0.3, 1.0))
    for seed in range(30):
        example = make_example(sample, 40, config, np.random.default_rng(seed))
        rows = example['interaction']
        assert rows.shape == (40,)
        named = np.unique(rows[rows >= 0])
        # Every named row is a real GT box, and every GT box of the window is named somewhere
        # unless the resampling fell between its frames.
        assert example['box_mask'][named].all()
        assert set(named.tolist()) <= set(range(int(example['box_mask'].sum())))
        for row in named:
            frames = np.flatnonzero(rows == row)
            assert frames.max() - frames.min() + 1 == len(frames)  # one unbroken interaction


def test_a_crop_keeps_only_the_targets_used_inside_it():
    sample = walking_sample()
    config = AugmentConfig(window_s=(2.0, 20.0), full_window_p=0.0)
    seen = set()
    for seed in range(40):
        example = make_example(sample, 64, config, np.random.default_rng(seed))
        assert example['joints'].shape == (64, 22, 3)
        assert np.isfinite(example['joints']).all()
        seen.add(int(example['box_mask'].sum()))
    assert seen == {0, 1, 2}


def test_dropped_joints_are_masked_and_filled_from_ancestors():
    config = AugmentConfig(drop_joint_p=1.0, max_dropped=4)
    example = make_example(walking_sample(), 50, config, np.random.default_rng(7))
    dropped = ~example['mask'].all(axis=0)
    assert 1 <= dropped.sum() <= 4 and example['mask'][:, 0].all()
    assert np.isfinite(example['joints']).all()


def test_more_than_ten_targets_is_an_error():
    with pytest.raises(ValueError, match='at most 10'):
        pad_ground_truth(np.zeros((11, 7)), np.zeros(11, dtype=np.int64))


def test_windows_are_cut_as_the_node_cuts_them():
    sample = walking_sample()  # 20 s walking 4 m along x
    pelvis = JOINT_INDEX['pelvis']
    sample.joints[:, pelvis, :2] = np.column_stack([np.linspace(0, 4, FRAMES), np.zeros(FRAMES)])

    def extent(config, seed):
        example = make_example(sample, 50, config, np.random.default_rng(seed))
        x = example['joints'][:, pelvis, 0]
        return x.max() - x.min()

    node = AugmentConfig.node_window(8.0)  # 8 s of the 20: 1.6 m of the walk, nothing else varied
    assert node.window_s == (8.0, 8.0) and node.full_window_p == 1.0 and not node.rotate
    assert extent(node, 0) == pytest.approx(4.0 * 39 / 99, abs=0.05)
    assert extent(AugmentConfig.node_window(120.0), 0) == pytest.approx(4.0, abs=0.1)  # all of it
    # Training windows run from the shortest to the longest, half of them the longest.
    train = dataclasses.replace(AugmentConfig.node_window(), window_s=(4.0, 16.0), full_window_p=0.5)
    spans = np.array([extent(train, seed) for seed in range(60)])
    assert (spans < 1.0).any() and np.isclose(spans, 4.0 * 79 / 99, atol=0.05).mean() > 0.3
