"""Turning a pose window into what the model sees, the same way in training and at inference.

The model sees T frames spaced uniformly in time over the window (each the mean of the source
frames around its time), every joint present, the floor at z = 0 and the trajectory centred
horizontally on the origin. The offset taken out here is put back on the predicted boxes, so
callers never see the model's frame.
"""

import numpy as np

from p2r_ros.core.skeleton import (
    FOOT_JOINT_FLOOR_HEIGHT,
    KNEE_JOINT_FLOOR_HEIGHT,
    NUM_JOINTS,
    PARENTS,
    ROOT,
    lowest_feet_height,
    median_knee_height,
)
from p2r_ros.inference.errors import WindowError


def check_window(joints: np.ndarray, mask: np.ndarray, times_s: np.ndarray) -> None:
    """Raise a WindowError naming what is wrong with a (T, 22, 3) window, mask and times."""
    if joints.ndim != 3 or joints.shape[1:] != (NUM_JOINTS, 3):
        raise WindowError(f'joints must have shape (T, {NUM_JOINTS}, 3), got {joints.shape}')
    if mask.shape != joints.shape[:2]:
        raise WindowError(f'mask must have shape {joints.shape[:2]}, got {mask.shape}')
    if times_s.shape != (len(joints),):
        raise WindowError(f'times must have shape ({len(joints)},), got {times_s.shape}')
    if len(joints) < 2:
        raise WindowError(f'a window needs at least 2 frames, got {len(joints)}')
    if not np.isfinite(times_s).all() or (np.diff(times_s) <= 0).any():
        raise WindowError('frame times must be finite and strictly increasing')
    if not mask[:, ROOT].any():
        raise WindowError('the pelvis is missing in every frame')


def fill_missing(joints: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Joints with every missing entry filled: from the nearest present ancestor in the same frame,
    or, for a missing pelvis, by interpolating the pelvis over time and moving the frame with it.

    Filled joints collapse onto their ancestor, which is what the model is trained to see for
    joints a source lacks; they never become zeros.
    """
    if mask.all():  # what most sources send: nothing to fill, and 1 ms saved on a 2-minute window
        return joints.astype(np.float64)
    out = np.where(mask[..., None], joints, np.nan).astype(np.float64)
    present = mask[:, ROOT]
    if not present.all():
        frames = np.arange(len(out))
        for axis in range(3):
            out[~present, ROOT, axis] = np.interp(frames[~present], frames[present],
                                                  out[present, ROOT, axis])
    for joint in range(1, NUM_JOINTS):  # SMPL order lists every parent before its children
        missing = np.isnan(out[:, joint, 0])
        out[missing, joint] = out[missing, PARENTS[joint]]
    return out


def resample_uniform(joints: np.ndarray, times_s: np.ndarray, num_frames: int) -> np.ndarray:
    """(num_frames, 22, 3) positions linearly interpolated at uniform times over the window."""
    uniform = np.linspace(times_s[0], times_s[-1], num_frames)
    right = np.clip(np.searchsorted(times_s, uniform, side='right'), 1, len(times_s) - 1)
    left = right - 1
    w = ((uniform - times_s[left]) / (times_s[right] - times_s[left]))[:, None, None]
    return (1.0 - w) * joints[left] + w * joints[right]


def resample_average(joints: np.ndarray, times_s: np.ndarray, num_frames: int) -> np.ndarray:
    """(num_frames, 22, 3): at each uniform time, the mean of the source frames within half a model
    frame period of it (the window shrinks at the two ends to stay centred), or the linear
    interpolation where fewer than two frames fall that close (a source slower than the model).

    A 2-minute window becomes 128 model frames, about one a second, so a 30-120 Hz tracker puts
    30-120 frames into each. Interpolating two of them would pass their per-frame jitter on in
    full; their mean cuts white noise by the square root of their number (bench/tracker_noise.py
    measures what that is worth: docs/MODEL.md).
    """
    uniform = np.linspace(times_s[0], times_s[-1], num_frames)
    period = (times_s[-1] - times_s[0]) / (num_frames - 1)
    half = np.minimum(np.minimum(uniform - times_s[0], times_s[-1] - uniform), period / 2.0)
    lo = np.searchsorted(times_s, uniform - half, side='left')
    hi = np.searchsorted(times_s, uniform + half, side='right')
    count = hi - lo
    # Sums over [lo, hi) by one reduceat over the window's frames (every other segment is the gap
    # to the next window): a quarter of the time of a cumulative sum at 30-120 Hz. The extra last
    # row only makes hi = len a valid index.
    flat = joints.reshape(len(joints), -1)
    edges = np.stack([lo, hi], axis=1).ravel()
    sums = np.add.reduceat(np.vstack([flat, flat[-1:]]), edges, axis=0, dtype=np.float64)[::2]
    mean = (sums / np.maximum(count, 1)[:, None]).reshape(num_frames, *joints.shape[1:])
    return np.where((count >= 2)[:, None, None], mean, resample_uniform(joints, times_s, num_frames))


def estimate_floor(joints: np.ndarray, seen: np.ndarray | None = None) -> float:
    """Floor height from where the feet are lowest (core/skeleton.py's floor rule), reading only
    the joints that `seen` (T, 22) marks (None: all). A window that shows no foot joint takes the
    floor KNEE_JOINT_FLOOR_HEIGHT below its knees: its feet filled in at the knees would put the
    floor half a metre up, every pelvis that much lower, and no seat under anyone (generated
    takes with no ankle or foot in any frame get a seat under 27 % of the sitting pelvises that
    way, 95 % this way: bench/takes.py --missing). One that shows neither takes its filled-in
    feet, the lowest joints it has.
    """
    shown = joints if seen is None else np.where(seen[..., None], joints, np.nan)
    feet = lowest_feet_height(shown)
    if np.isfinite(feet):
        return feet - FOOT_JOINT_FLOOR_HEIGHT
    knees = median_knee_height(shown)
    if np.isfinite(knees):
        return knees - KNEE_JOINT_FLOOR_HEIGHT
    return lowest_feet_height(joints) - FOOT_JOINT_FLOOR_HEIGHT


def window_offset(joints: np.ndarray, floor: float | None = None,
                  seen: np.ndarray | None = None) -> np.ndarray:
    """(3,) offset to subtract so the window is centred horizontally with the floor at z = 0;
    seen (T, 22): the joints estimate_floor may read (None: all).
    """
    pelvis = joints[:, ROOT, :2]
    centre = (pelvis.min(axis=0) + pelvis.max(axis=0)) / 2.0
    return np.array([centre[0], centre[1], estimate_floor(joints, seen) if floor is None else floor])


def frame_picks(times_s: np.ndarray, num_frames: int) -> np.ndarray:
    """(num_frames,) index of the stored frame each resampled frame takes its per-frame labels from
    (its joint mask, or in training the object being interacted with): the nearest in time, the
    earlier on a tie, so that resampling at the stored rate gives every frame its own labels.
    """
    uniform = np.linspace(times_s[0], times_s[-1], num_frames)
    after = np.clip(np.searchsorted(times_s, uniform), 1, len(times_s) - 1)  # >= 2 frames
    before = after - 1
    return np.where(uniform - times_s[before] <= times_s[after] - uniform, before, after)


def resting_model_frames(joints: np.ndarray, mask: np.ndarray, times_s: np.ndarray,
                         num_frames: int, floor_z: float) -> np.ndarray:
    """(num_frames,) bool: the model frames whose source frame (frame_picks) rests on something
    for at least RESTING_S (p2r_ros.model.posture), judged on the source's own frames and stamps,
    with the floor at floor_z (model_input's offset). Missing joints are NaN and do not rest.
    """
    # Imported here: the picture and bag tools resample windows with this module and never load
    # torch (test/test_layers.py).
    import torch

    from p2r_ros.model.posture import resting_frames, rests_that_last
    shifted = np.asarray(joints, dtype=np.float64) - np.array([0.0, 0.0, floor_z])
    rests = resting_frames(torch.from_numpy(shifted), torch.from_numpy(np.asarray(mask, dtype=bool)))
    return rests_that_last(rests.numpy(), np.asarray(times_s, dtype=np.float64))[
        frame_picks(times_s, num_frames)]


def model_input(
    joints: np.ndarray, mask: np.ndarray, times_s: np.ndarray, num_frames: int,
    floor: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(num_frames, 22, 3) float32 joints in the model frame, the resampled mask, and the offset."""
    check_window(joints, mask, times_s)
    # A complete window is resampled as it is: the same float64 result without a float64 copy of
    # every stored frame (a 2-minute window's 0.3 ms).
    filled = joints if mask.all() else fill_missing(joints, mask)
    resampled = resample_average(filled, times_s, num_frames)
    seen = mask[frame_picks(times_s, num_frames)]
    offset = window_offset(resampled, floor, None if mask.all() else seen)
    return (resampled - offset).astype(np.float32), seen, offset
