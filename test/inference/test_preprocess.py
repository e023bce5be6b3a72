import numpy as np
import pytest

from p2r_ros.core.skeleton import FOOT_JOINTS, JOINT_INDEX, KNEE_JOINT_FLOOR_HEIGHT, PARENTS
from p2r_ros.inference.preprocess import (
    FOOT_JOINT_FLOOR_HEIGHT,
    estimate_floor,
    fill_missing,
    frame_picks,
    model_input,
    resample_average,
    resample_uniform,
)


def standing_person(frames: int, floor: float = 0.0) -> np.ndarray:
    rng = np.random.default_rng(0)
    joints = rng.uniform(-0.3, 0.3, (frames, 22, 3))
    joints[..., 2] = rng.uniform(0.3, 1.6, (frames, 22)) + floor
    for name in ('left_ankle', 'right_ankle', 'left_foot', 'right_foot'):
        joints[:, JOINT_INDEX[name], 2] = floor + FOOT_JOINT_FLOOR_HEIGHT + 0.05
    joints[:, JOINT_INDEX['left_foot'], 2] = floor + FOOT_JOINT_FLOOR_HEIGHT
    return joints


def test_missing_joints_take_their_nearest_present_ancestor():
    joints = standing_person(4)
    mask = np.ones((4, 22), dtype=bool)
    wrist, elbow, shoulder = (JOINT_INDEX[n] for n in ('left_wrist', 'left_elbow', 'left_shoulder'))
    mask[1, [wrist, elbow]] = False
    filled = fill_missing(joints, mask)
    np.testing.assert_array_equal(filled[1, wrist], joints[1, shoulder])
    np.testing.assert_array_equal(filled[1, elbow], joints[1, shoulder])
    assert PARENTS[elbow] == shoulder
    np.testing.assert_array_equal(filled[0], joints[0])


def test_a_complete_window_comes_back_as_a_float64_copy():
    joints = standing_person(3).astype(np.float32)
    filled = fill_missing(joints, np.ones((3, 22), dtype=bool))
    assert filled.dtype == np.float64 and not np.shares_memory(filled, joints)
    np.testing.assert_array_equal(filled, joints)


def test_missing_pelvis_is_interpolated_over_time():
    joints = standing_person(3)
    joints[:, 0] = [[0.0, 0.0, 0.9], [9.0, 9.0, 9.0], [2.0, 4.0, 0.9]]
    mask = np.ones((3, 22), dtype=bool)
    mask[1, 0] = False
    np.testing.assert_allclose(fill_missing(joints, mask)[1, 0], [1.0, 2.0, 0.9])


def test_uniform_resampling_is_exact_on_linear_motion():
    times = np.array([0.0, 0.1, 0.35, 1.0])
    joints = np.zeros((4, 22, 3))
    joints[..., 0] = 2.0 * times[:, None]  # 2 m/s along x
    out = resample_uniform(joints, times, 11)
    np.testing.assert_allclose(out[:, 0, 0], 2.0 * np.linspace(0, 1, 11), atol=1e-12)


def test_averaged_resampling_follows_linear_motion_and_cuts_per_frame_noise():
    times = np.arange(1800) / 30.0  # a minute at 30 Hz
    joints = np.zeros((1800, 22, 3))
    joints[..., 0] = 2.0 * times[:, None]
    out = resample_average(joints, times, 16)
    uniform = np.linspace(0, times[-1], 16)
    # A window's frames are symmetric about its time to within one source period.
    np.testing.assert_allclose(out[:, 0, 0], 2.0 * uniform, atol=2.0 / 30.0)
    np.testing.assert_array_equal(out[[0, -1]], joints[[0, -1]])  # the ends are not pulled inwards
    noise = np.random.default_rng(0).normal(0.0, 0.03, joints.shape)
    averaged = resample_average(joints + noise, times, 16) - out
    interpolated = resample_uniform(joints + noise, times, 16) - resample_uniform(joints, times, 16)
    # About 120 frames per model frame: the noise falls about 11-fold, except at the two ends.
    assert averaged[1:-1].std() < 0.03 / 5 < 0.03 / 2 < interpolated.std()


def test_averaged_resampling_interpolates_a_source_slower_than_the_model():
    times = np.array([0.0, 0.1, 0.35, 1.0])
    joints = np.random.default_rng(1).normal(size=(4, 22, 3))
    np.testing.assert_array_equal(resample_average(joints, times, 11), resample_uniform(joints, times, 11))


def test_floor_is_found_from_the_feet():
    assert estimate_floor(standing_person(50, floor=0.37)) == pytest.approx(0.37, abs=1e-9)


def test_a_window_that_shows_no_foot_takes_the_floor_below_its_knees():
    joints = standing_person(50, floor=0.37)
    knees = [JOINT_INDEX['left_knee'], JOINT_INDEX['right_knee']]
    joints[:, knees, 2] = 0.37 + KNEE_JOINT_FLOOR_HEIGHT + np.linspace(-0.05, 0.05, 50)[:, None]
    seen = np.ones((50, 22), dtype=bool)
    seen[:, list(FOOT_JOINTS)] = False
    filled = fill_missing(joints, seen)  # the feet at the knees, as the model's input holds them
    lifted = 0.37 + KNEE_JOINT_FLOOR_HEIGHT - 0.05 - FOOT_JOINT_FLOOR_HEIGHT
    assert estimate_floor(filled) == pytest.approx(lifted, abs=0.01)  # read, they would lift the floor
    assert estimate_floor(filled, seen) == pytest.approx(0.37, abs=1e-9)
    mask = np.ones((50, 22), dtype=bool)
    mask[:, list(FOOT_JOINTS)] = False
    _, _, offset = model_input(np.where(mask[..., None], joints, np.nan), mask, np.arange(50) / 5.0, 16)
    assert offset[2] == pytest.approx(0.37, abs=0.01)
    seen[:, knees] = False  # neither: the filled-in feet, the lowest joints left, never NaN
    hips_low = 0.37 + 0.3 - FOOT_JOINT_FLOOR_HEIGHT  # the hips' lowest, where the feet are filled in
    assert estimate_floor(fill_missing(joints, seen), seen) == pytest.approx(hips_low, abs=0.05)


def test_model_input_centres_the_window_and_puts_the_floor_at_zero():
    joints = standing_person(30, floor=-1.2)
    joints[:, 0, :2] = np.column_stack([np.linspace(5, 9, 30), np.linspace(-3, -1, 30)])
    mask = np.ones((30, 22), dtype=bool)
    out, out_mask, offset = model_input(joints, mask, np.arange(30) / 30.0, 16)
    assert out.shape == (16, 22, 3) and out.dtype == np.float32 and out_mask.all()
    np.testing.assert_allclose(offset, [7.0, -2.0, -1.2], atol=1e-9)
    np.testing.assert_allclose(out[:, 0, :2].min(0) + out[:, 0, :2].max(0), 0.0, atol=1e-5)
    assert out[:, JOINT_INDEX['left_foot'], 2].min() == pytest.approx(FOOT_JOINT_FLOOR_HEIGHT, abs=1e-5)


def test_a_complete_float32_window_gives_what_its_float64_fill_gives():
    rng = np.random.default_rng(3)
    joints = (standing_person(40) + rng.normal(0.0, 0.05, (40, 22, 3))).astype(np.float32)
    mask, times = np.ones((40, 22), dtype=bool), np.sort(rng.uniform(0, 10, 40))
    fast = model_input(joints, mask, times, 16)
    filled = model_input(fill_missing(joints, mask), mask, times, 16)
    for got, want in zip(fast, filled, strict=True):
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize('bad, message', [
    (dict(joints=np.zeros((5, 21, 3))), 'joints must have shape'),
    (dict(times=np.array([0.0, 1.0, 1.0, 2.0, 3.0])), 'strictly increasing'),
    (dict(times=np.array([0.0, 1.0, np.nan, 2.0, 3.0])), 'finite'),
    (dict(mask=np.zeros((5, 22), dtype=bool)), 'pelvis is missing'),
    (dict(joints=np.zeros((1, 22, 3)), mask=np.ones((1, 22), bool), times=np.zeros(1)), 'at least 2'),
])
def test_bad_windows_are_named(bad, message):
    args = dict(joints=standing_person(5), mask=np.ones((5, 22), dtype=bool), times=np.arange(5.0))
    args.update(bad)
    with pytest.raises(ValueError, match=message):
        model_input(args['joints'], args['mask'], args['times'], 8)


def test_frame_picks_take_the_nearest_stored_frame():
    times = np.array([0.0, 0.1, 0.15, 0.9, 1.0])
    # Uniform times 0, 0.25, 0.5, 0.75, 1.0: 0.5 is nearer 0.15 than 0.9; 0.75 nearer 0.9.
    np.testing.assert_array_equal(frame_picks(times, 5), [0, 2, 2, 3, 4])
    stored = np.arange(100) / 30.0  # resampled at the stored rate: every frame its own
    np.testing.assert_array_equal(frame_picks(stored, 100), np.arange(100))
