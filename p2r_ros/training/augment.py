"""Training examples from dataset samples, varied so the model works on real people's recordings.

Real recordings differ from generated ones in every way a generator can get wrong: the room's
orientation and origin, the person's proportions and handedness, sensor noise, the source frame rate
and its timing jitter, missing joints, and how much of an activity a window holds. Each of these is
varied here, and the result goes through the same `preprocess.model_input` the Predictor uses.
Windows are cut as a running node cuts them: half of them the node's full window (or the whole of
a shorter sequence), the rest anything from 10 s up, as at start-up and in short recordings, each
holding whatever falls in it, interactions or none.
"""

import dataclasses
from dataclasses import dataclass

import numpy as np

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.geometry import CENTER, YAW, wrap_angle
from p2r_ros.core.skeleton import JOINT_NAMES, NUM_JOINTS, ROOT
from p2r_ros.inference.preprocess import frame_picks, model_input, resting_model_frames
from p2r_ros.training.data import Sample

MAX_GT_BOXES = 10

# Joint permutation that swaps left and right: mirroring a person turns their left hand into a
# right hand.
_MIRROR = np.array([JOINT_NAMES.index(n.replace('left_', '#').replace('right_', 'left_')
                                      .replace('#', 'right_')) for n in JOINT_NAMES])


@dataclass(frozen=True)
class AugmentConfig:
    """Ranges of the random variations; `none()` gives the deterministic evaluation view."""

    rotate: bool = True  # any yaw about the vertical
    shift_m: float = 0.3  # horizontal offset left after centring (centring is never exact on real data)
    mirror_p: float = 0.5
    body_scale: tuple[float, float] = (0.9, 1.1)  # person-relative pose scaled about the pelvis
    noise_m: tuple[float, float] = (0.0, 0.02)  # per-joint position noise, std
    floor_error_m: float = 0.03  # error of a floor height given by the caller
    time_jitter: float = 0.25  # std of each frame's timing error, in frame periods
    rate_range: tuple[float, float] = (0.5, 1.0)  # fraction of the stored frames kept (lower source rates)
    drop_joint_p: float = 0.3  # probability that a sequence misses some joints
    max_dropped: int = 4
    # Shortest and longest window, seconds (the longest: the node's window_s); None: the whole
    # sequence, uncut.
    window_s: tuple[float, float] | None = (10.0, 120.0)
    full_window_p: float = 0.5  # share of windows at the longest length, as a running node's

    @staticmethod
    def none() -> 'AugmentConfig':
        """No variation at all: the view used for validation and tests."""
        return AugmentConfig(rotate=False, shift_m=0.0, mirror_p=0.0, body_scale=(1.0, 1.0),
                             noise_m=(0.0, 0.0), floor_error_m=0.0, time_jitter=0.0,
                             rate_range=(1.0, 1.0), drop_joint_p=0.0, window_s=None)

    @staticmethod
    def node_window(seconds: float = 120.0) -> 'AugmentConfig':
        """No variation, but cut as a running node cuts: one window of `seconds` (the node's
        window_s) at a start the example's seed draws, or the whole of a shorter sequence.
        """
        return dataclasses.replace(AugmentConfig.none(), window_s=(seconds, seconds),
                                   full_window_p=1.0)


def _rotate_z(points: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    out = points.copy()
    out[..., 0] = c * points[..., 0] - s * points[..., 1]
    out[..., 1] = s * points[..., 0] + c * points[..., 1]
    return out


def make_example(sample: Sample, num_frames: int, config: AugmentConfig,
                 rng: np.random.Generator, with_resting: bool = False) -> dict[str, np.ndarray]:
    """One training example: model-frame joints (T, 22, 3), mask (T, 22), padded GT boxes and,
    per model frame, the GT row of the target being interacted with (T,), -1 for none. With
    with_resting, also 'resting' (T,), the frames whose body rests long enough
    (preprocess.resting_model_frames), which decoding's seat evidence needs and training does not
    (it costs a third of an example's preparation).
    """
    joints = sample.joints.astype(np.float64)
    times = np.arange(len(joints)) / sample.fps
    active = sample.active_item
    if config.window_s is not None:
        longest = min(config.window_s[1] * sample.fps, len(joints))
        shortest = min(config.window_s[0] * sample.fps, longest)
        full = rng.random() < config.full_window_p
        length = max(2, int(round(longest if full else rng.uniform(shortest, longest))))
        start = int(rng.integers(0, len(joints) - length + 1))
        joints, times, active = (a[start:start + length] for a in (joints, times, active))
    # Ground truth: the targets the person interacts with inside this window.
    items = np.array([item for item in sample.target_items if (active == item).any()], dtype=np.int64)
    boxes = sample.furniture_boxes[items].copy()
    labels = np.array([CLASS_INDEX[sample.furniture_labels[item]] for item in items], dtype=np.int64)

    fraction = rng.uniform(*config.rate_range)
    if fraction < 1.0:  # a slower source: keep an evenly spaced subset of frames
        count = max(2, int(round(len(joints) * fraction)))
        picked = np.unique(np.round(np.linspace(0, len(joints) - 1, count)).astype(int))
        joints, times, active = joints[picked], times[picked], active[picked]
    if config.time_jitter > 0:  # stamps carry jitter: the poses were taken at other times
        period = np.median(np.diff(times))
        jittered = times + rng.normal(0, config.time_jitter * period, len(times))
        times = np.sort(jittered)
        times += np.arange(len(times)) * 1e-6  # strictly increasing

    scale = rng.uniform(*config.body_scale)
    pelvis = joints[:, ROOT:ROOT + 1]
    joints = pelvis + (joints - pelvis) * scale
    joints[:, :, 2] += pelvis[..., 2] * (scale - 1.0)  # legs scale too: the feet stay on the floor
    joints += rng.normal(0, rng.uniform(*config.noise_m), joints.shape)

    if rng.random() < config.mirror_p:
        joints = joints[:, _MIRROR] * np.array([1.0, -1.0, 1.0])
        boxes[:, 1] *= -1.0
        boxes[:, YAW] = -boxes[:, YAW]
    if config.rotate:
        angle = rng.uniform(-np.pi, np.pi)
        joints = _rotate_z(joints, angle)
        boxes[:, CENTER] = _rotate_z(boxes[:, CENTER], angle)
        boxes[:, YAW] += angle
    boxes[:, YAW] = wrap_angle(boxes[:, YAW])

    mask = np.ones(joints.shape[:2], dtype=bool)
    if rng.random() < config.drop_joint_p:
        dropped = rng.choice(np.arange(1, NUM_JOINTS), size=rng.integers(1, config.max_dropped + 1),
                             replace=False)
        mask[:, dropped] = False
    # Half the time the floor comes from the feet, as with most live input; otherwise a caller
    # gives it, with an error.
    given = config.floor_error_m > 0 and rng.random() < 0.5
    floor = rng.normal(0.0, config.floor_error_m) if given else None
    model_joints, model_mask, offset = model_input(joints, mask, times, num_frames, floor=floor)
    # The generator knows which target each frame interacts with; training votes use it.
    rows = np.full(len(sample.furniture_boxes) + 1, -1, dtype=np.int64)  # index -1: no item
    rows[items] = np.arange(len(items))
    interaction = rows[active[frame_picks(times, num_frames)]]
    shift = np.zeros(3)
    shift[:2] = rng.uniform(-config.shift_m, config.shift_m, 2)
    boxes[:, CENTER] += shift - offset
    example = {
        'joints': (model_joints + shift).astype(np.float32),
        'mask': model_mask,
        'interaction': interaction,
        **pad_ground_truth(boxes, labels),
    }
    if with_resting:
        example['resting'] = resting_model_frames(joints, mask, times, num_frames, offset[2])
    return example


def pad_ground_truth(boxes: np.ndarray, labels: np.ndarray) -> dict[str, np.ndarray]:
    """GT boxes (10, 7), labels (10,) and a validity mask (10,): padded to a fixed count."""
    if len(boxes) > MAX_GT_BOXES:
        raise ValueError(f'at most {MAX_GT_BOXES} ground-truth boxes, got {len(boxes)}')
    padded = np.zeros((MAX_GT_BOXES, 7), dtype=np.float32)
    padded[:, 3:6] = 1.0  # a harmless unit size keeps log-size targets finite in padded rows
    padded[:len(boxes)] = boxes
    padded_labels = np.zeros(MAX_GT_BOXES, dtype=np.int64)
    padded_labels[:len(labels)] = labels
    valid = np.zeros(MAX_GT_BOXES, dtype=bool)
    valid[:len(boxes)] = True
    return {'boxes': padded, 'labels': padded_labels, 'box_mask': valid}
