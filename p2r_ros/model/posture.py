"""What the body's posture says about where it rests: sitting or lying on something.

A frame sits when both thighs are within 35 degrees of horizontal and the trunk within 35 degrees
of vertical (a crouched reach has its trunk bent forward 40 degrees and more; standing has the
thighs near vertical). It lies when the thighs are as flat and the trunk within 30 degrees of
horizontal (a bend forward from standing has a flat trunk too, but its thighs are near vertical).
Either rests on something only with the pelvis at least RESTING_PELVIS_HEIGHT up: sitting or
lying on the floor is not on furniture, and the lowest benches seat the pelvis at 0.3 m. And only
for RESTING_S at a stretch (rests_that_last): the bottom of a squat or a crouch
to put something on the floor has the same thighs and trunk for a moment (on the long
furniture-free real recordings of examples/real_motion at most 0.9 s: squat bottoms 0.7 s,
crouches 0.9 s, the way down to lie on the floor 0.6 s), whereas sitting down on something lasts
seconds. The duration is measured on the source's own frames and stamps, before a window is
resampled: a model frame of a long window is up to a second long, too coarse to tell 0.9 s from 1.

Decoding uses the frames that rest (DecodeConfig.seat_evidence): a box of a class that is sat or
lain on needs a resting body over it; and a resting body in an interaction gets a seat where the
network gave none (DecodeConfig.seat_completion, p2r_ros.model.seats). Joints marked missing make
a frame not rest, whatever their filled-in positions say (a knee filled in at its hip would look
like a flat thigh).
"""

import math

import numpy as np
import torch

from p2r_ros.core.skeleton import JOINT_INDEX, ROOT

SITTING_THIGH = math.radians(35.0)  # thighs at most this far from horizontal
SITTING_TRUNK = math.radians(35.0)  # trunk at most this far from vertical to sit
LYING_TRUNK = math.radians(30.0)  # trunk at most this far from horizontal to lie
RESTING_PELVIS_HEIGHT = 0.25  # m above the floor: lower, the body is on the floor itself
RESTING_S = 1.0  # s a run of resting frames lasts at the least
RESTING_GAP_S = 0.12  # s that do not rest, within a run, without ending it (a few tracker frames)
_HIPS = [JOINT_INDEX['left_hip'], JOINT_INDEX['right_hip']]
_KNEES = [JOINT_INDEX['left_knee'], JOINT_INDEX['right_knee']]
_NECK = JOINT_INDEX['neck']
_USED = [ROOT, _NECK, *_HIPS, *_KNEES]


def _elevation(vectors: torch.Tensor) -> torch.Tensor:
    """Angle of each vector (..., 3) above the horizontal plane, in radians (-pi/2 to pi/2)."""
    return torch.atan2(vectors[..., 2], torch.linalg.vector_norm(vectors[..., :2], dim=-1))


def _thighs_flat(joints: torch.Tensor) -> torch.Tensor:
    thighs = joints[..., _KNEES, :] - joints[..., _HIPS, :]
    return (_elevation(thighs).abs() <= SITTING_THIGH).all(dim=-1)


def _trunk_elevation(joints: torch.Tensor) -> torch.Tensor:
    return _elevation(joints[..., _NECK, :] - joints[..., ROOT, :])


def sitting_frames(joints: torch.Tensor) -> torch.Tensor:
    """(...,) bool: the frames of joints (..., 22, 3), z up, that sit (module docstring)."""
    return _thighs_flat(joints) & (_trunk_elevation(joints) >= math.pi / 2 - SITTING_TRUNK)


def resting_frames(joints: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """(...,) bool: the frames of joints (..., 22, 3), floor at z = 0, whose body sits or lies on
    something above the floor; mask (..., 22) marks the joints that were seen (None: all). How
    long it rests is not looked at here (rests_that_last).
    """
    trunk = _trunk_elevation(joints)
    posture = (trunk >= math.pi / 2 - SITTING_TRUNK) | (trunk.abs() <= LYING_TRUNK)
    rests = _thighs_flat(joints) & posture & (joints[..., ROOT, 2] >= RESTING_PELVIS_HEIGHT)
    return rests if mask is None else rests & mask[..., _USED].all(dim=-1)


def rests_that_last(rests: np.ndarray, times_s: np.ndarray) -> np.ndarray:
    """(T,) bool: the resting frames `rests` (T,) of a stream stamped `times_s` (T,) that lie in a
    run lasting at least RESTING_S, each frame counted for the stream's median frame interval.
    A break of at most RESTING_GAP_S, or of one frame of a slower stream, does not end a run: a
    tracker's jitter tips a reclined trunk or a sloping thigh over its limit for a frame or two.
    """
    kept = np.zeros(len(rests), dtype=bool)
    if len(rests) < 2:
        return kept
    interval = float(np.median(np.diff(times_s)))
    gap = max(RESTING_GAP_S, interval)
    edges = np.flatnonzero(np.diff(np.r_[0, np.asarray(rests, dtype=np.int8), 0]))
    runs = [[first, end] for first, end in zip(edges[::2], edges[1::2], strict=True)]
    joined = runs[:1]
    for first, end in runs[1:]:
        if times_s[first] - times_s[joined[-1][1] - 1] - interval <= gap + 1e-9:
            joined[-1][1] = end
        else:
            joined.append([first, end])
    for first, end in joined:
        kept[first:end] = times_s[end - 1] - times_s[first] + interval >= RESTING_S - 1e-9  # rounding
    return kept & np.asarray(rests, dtype=bool)
