"""Real motion-capture clips of one body joined into recordings, for the node's view of them.

The furniture-free real clips (examples/real_motion, ../shared/data/real_motion) are mostly cuts
of 1-8 s: shorter than the 10 s window that p2r_node and `p2r predict` infer on at the least, so
neither ever runs on one of them alone. Joined end to end, one body's clips become what a user
records: a minute or so of motion with no furniture, which the node's sliding windows (10 s at
start-up, growing to 120 s) run over. Each next clip is turned about the vertical and moved so
that it starts where, and facing the way, the body was when a cross-fade begins; over the fade the
pelvis is interpolated and each bone's direction blended with its length kept, so no joint jumps.

Clips are one body when their bone lengths agree (BODY_TOLERANCE_M): a recording never changes
people halfway. A clip that ends lying on the floor can only be a recording's last (nobody in the
set gets up again), so a body's clips are dealt into as many recordings as it has such clips.
"""

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from p2r_ros.core.skeleton import BONES, JOINT_INDEX, PARENTS, ROOT, bone_lengths
from p2r_ros.model.seats import lying_frames

FADE_S = 0.5             # the cross-fade between two clips
LYING_END_S = 0.5        # a clip ends lying when most frames of its last this long lie
BODY_TOLERANCE_M = 0.01  # clips whose median bone lengths all agree this closely are one body
_LEFT_HIP, _RIGHT_HIP = JOINT_INDEX['left_hip'], JOINT_INDEX['right_hip']
_BONE_OF_CHILD = {child: k for k, (_, child) in enumerate(BONES)}


@dataclass(frozen=True)
class JoinedRecording:
    """Clips of one body joined in order: joints (T, 22, 3) at fps, the clips' file names and the
    frame where each begins (its fade-in's first frame).
    """

    name: str
    joints: np.ndarray
    fps: float
    clips: tuple[str, ...]
    starts: tuple[int, ...]

    @property
    def duration_s(self) -> float:
        return (len(self.joints) - 1) / self.fps


def heading(frame: np.ndarray) -> float:
    """The yaw (REP 103) the hips of one frame (22, 3) face: the left hip's side turned by -90 deg."""
    left = frame[_LEFT_HIP, :2] - frame[_RIGHT_HIP, :2]
    return float(np.arctan2(-left[0], left[1]))


def _turned(joints: np.ndarray, yaw: float, about: np.ndarray, to: np.ndarray) -> np.ndarray:
    """Joints (T, 22, 3) turned by yaw about the vertical through `about` (2,), then moved so
    that `about` lands on `to` (2,); heights unchanged.
    """
    cos, sin = np.cos(yaw), np.sin(yaw)
    out = joints.copy()
    xy = joints[..., :2] - about
    out[..., 0] = cos * xy[..., 0] - sin * xy[..., 1] + to[0]
    out[..., 1] = sin * xy[..., 0] + cos * xy[..., 1] + to[1]
    return out


def _blend(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    """One frame (22, 3) between frames a (w = 0) and b (w = 1): the pelvis interpolated, every
    bone's direction blended and its length interpolated, the skeleton rebuilt from the pelvis out.
    """
    lengths = (1.0 - w) * bone_lengths(a) + w * bone_lengths(b)
    out = np.empty_like(a)
    out[ROOT] = (1.0 - w) * a[ROOT] + w * b[ROOT]
    for joint in range(1, len(PARENTS)):  # every parent comes before its children
        parent = PARENTS[joint]
        da, db = a[joint] - a[parent], b[joint] - b[parent]
        direction = ((1.0 - w) * da / max(np.linalg.norm(da), 1e-9)
                     + w * db / max(np.linalg.norm(db), 1e-9))
        norm = np.linalg.norm(direction)
        direction = direction / norm if norm > 1e-6 else db / max(np.linalg.norm(db), 1e-9)
        out[joint] = out[parent] + lengths[_BONE_OF_CHILD[joint]] * direction
    return out


def join_clips(clips: Sequence[np.ndarray], fps: float,
               fade_s: float = FADE_S) -> tuple[np.ndarray, tuple[int, ...]]:
    """One motion (T, 22, 3) from clips (each (T_i, 22, 3), all at fps, every joint present) in
    order, and the frame where each clip begins in it; see the module docstring. Each join
    overlaps the two clips by fade_s (less where a clip is shorter), so the result is shorter than
    the clips together by that much per join.
    """
    if not clips:
        raise ValueError('no clips to join')
    for i, clip in enumerate(clips):
        if clip.ndim != 3 or clip.shape[1:] != (len(PARENTS), 3) or len(clip) < 2:
            raise ValueError(f'clip {i}: expected joints of shape (T >= 2, {len(PARENTS)}, 3), '
                             f'got {clip.shape}')
        if not np.isfinite(clip).all():
            raise ValueError(f'clip {i}: every joint must be present (finite) to be joined')
    out = np.asarray(clips[0], np.float64)
    starts = [0]
    for clip in clips[1:]:
        clip = np.asarray(clip, np.float64)
        overlap = max(min(round(fade_s * fps), len(out) - 1, len(clip) - 1), 0)
        start = len(out) - overlap
        anchor = out[start - 1] if overlap == 0 else out[start]
        moved = _turned(clip, heading(anchor) - heading(clip[0]), clip[0, ROOT, :2], anchor[ROOT, :2])
        faded = [_blend(out[start + k], moved[k], (k + 1) / (overlap + 1)) for k in range(overlap)]
        out = np.concatenate([out[:start], np.array(faded).reshape(-1, len(PARENTS), 3), moved[overlap:]])
        starts.append(start)
    return out, tuple(starts)


def _ends_lying(joints: np.ndarray, fps: float) -> bool:
    """Whether the clip's last LYING_END_S lie (the trunk far from upright in most frames)."""
    return bool(lying_frames(joints[-max(round(LYING_END_S * fps), 1):]).mean() > 0.5)


def _bodies(lengths: list[np.ndarray]) -> list[list[int]]:
    """The clips (by index) grouped into bodies: each joins the first body whose first clip's
    median bone lengths all lie within BODY_TOLERANCE_M of its own.
    """
    bodies: list[list[int]] = []
    for i, length in enumerate(lengths):
        for body in bodies:
            if np.abs(lengths[body[0]] - length).max() <= BODY_TOLERANCE_M:
                body.append(i)
                break
        else:
            bodies.append([i])
    return bodies


def joined_recordings(paths: Sequence[Path], seed: int = 0) -> list[JoinedRecording]:
    """The clips (.npz: joints (T, 22, 3), fps) joined into recordings, one body each, named after
    the body's first clip: a body with k clips that end lying makes k recordings, each ending in
    one of them, its other clips dealt among them in an order `seed` shuffles; a body with none
    makes one. Clips at another frame rate than the first are a ValueError.
    """
    clips, names, fps = [], [], None
    for path in sorted(paths):
        with np.load(path, allow_pickle=False) as archive:
            rate = float(archive['fps'])
            if fps is not None and rate != fps:
                raise ValueError(f'{path.name}: {rate:g} fps, but the first clip has {fps:g}')
            fps = rate
            clips.append(archive['joints'].astype(np.float64))
            names.append(path.name)
    if fps is None:
        return []
    rng = np.random.default_rng(seed)
    recordings = []
    for body in _bodies([np.median(bone_lengths(c), axis=0) for c in clips]):
        last = [i for i in body if _ends_lying(clips[i], fps)]
        rest = [i for i in (body[k] for k in rng.permutation(len(body))) if i not in last]
        groups = [rest[k::len(last)] + [end] for k, end in enumerate(last)] if last else [rest]
        for n, group in enumerate(groups):
            joints, starts = join_clips([clips[i] for i in group], fps)
            recordings.append(JoinedRecording(f'{Path(names[body[0]]).stem}+{n}', joints, fps,
                                              tuple(names[i] for i in group), starts))
    return recordings
