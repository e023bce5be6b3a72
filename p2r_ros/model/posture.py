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
network gave none (DecodeConfig.seat_completion, p2r_ros.model.seats).

Joints marked missing are never read, whatever their filled-in positions say (a knee filled in at
its hip would look like a flat thigh), but a frame is judged on what was seen: one thigh when the
other knee is missing, the pelvis for a missing hip (the thigh from it slopes within a few degrees
of the hip's own), and the trunk up to the spine's top or the head for a missing neck. Only a
frame with no knee, no trunk joint or no pelvis seen cannot rest. Without the fallbacks a tracker
that loses a knee or the neck for a whole recording leaves no seat standing (the seat evidence
unseats them all): 4 random joints missing from every frame of the v1_seed2029 validation
windows take mAP@0.25 from 46.8 to 34.5 so, and to 42.7 with them (bench/robustness.py).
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
TRUNK_TOPS = [JOINT_INDEX['neck'], JOINT_INDEX['spine3'], JOINT_INDEX['head']]  # the first seen counts
_READ = [ROOT, *_HIPS, *_KNEES, TRUNK_TOPS[0]]  # what a frame is judged on when all are seen


def _elevation(vectors: torch.Tensor) -> torch.Tensor:
    """Angle of each vector (..., 3) above the horizontal plane, in radians (-pi/2 to pi/2)."""
    return torch.atan2(vectors[..., 2], torch.linalg.vector_norm(vectors[..., :2], dim=-1))


def _thighs_flat(joints: torch.Tensor, seen: torch.Tensor | None) -> torch.Tensor:
    """(...,) every seen thigh within SITTING_THIGH of horizontal, and at least one seen
    (seen None: every joint was).
    """
    hips = joints[..., _HIPS, :] if seen is None else torch.where(
        seen[..., _HIPS, None], joints[..., _HIPS, :], joints[..., ROOT:ROOT + 1, :])
    flat = _elevation(joints[..., _KNEES, :] - hips).abs() <= SITTING_THIGH
    if seen is None:
        return flat.all(dim=-1)
    knees = seen[..., _KNEES]
    return (flat | ~knees).all(dim=-1) & knees.any(dim=-1)


def _trunk_elevation(joints: torch.Tensor,
                     seen: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor | bool]:
    """(...,) the trunk's elevation from the pelvis to its first seen top joint, and whether one
    was seen (where none was, the elevation is that of the filled-in neck and means nothing;
    seen None: every joint was).
    """
    if seen is None:
        return _elevation(joints[..., TRUNK_TOPS[0], :] - joints[..., ROOT, :]), True
    tops = seen[..., TRUNK_TOPS]
    first = torch.tensor(TRUNK_TOPS, device=joints.device)[tops.to(torch.int8).argmax(dim=-1)]
    top = torch.take_along_dim(joints, first[..., None, None], dim=-2)[..., 0, :]
    return _elevation(top - joints[..., ROOT, :]), tops.any(dim=-1)


def _partial_mask(mask: torch.Tensor | None) -> torch.Tensor | None:
    """The mask where it marks a joint posture reads as missing; None where every one was seen,
    as with most sources, which then take the direct path (a third of the time of the fallbacks').
    """
    return None if mask is None or bool(mask[..., _READ].all()) else mask


def sitting_frames(joints: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """(...,) bool: the frames of joints (..., 22, 3), z up, that sit (module docstring); mask
    (..., 22) marks the joints that were seen (None: all).
    """
    seen = _partial_mask(mask)
    trunk, trunk_seen = _trunk_elevation(joints, seen)
    return _thighs_flat(joints, seen) & trunk_seen & (trunk >= math.pi / 2 - SITTING_TRUNK)


def resting_frames(joints: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
    """(...,) bool: the frames of joints (..., 22, 3), floor at z = 0, whose body sits or lies on
    something above the floor; mask (..., 22) marks the joints that were seen (None: all). How
    long it rests is not looked at here (rests_that_last).
    """
    seen = _partial_mask(mask)
    trunk, trunk_seen = _trunk_elevation(joints, seen)
    posture = trunk_seen & ((trunk >= math.pi / 2 - SITTING_TRUNK) | (trunk.abs() <= LYING_TRUNK))
    rests = _thighs_flat(joints, seen) & posture & (joints[..., ROOT, 2] >= RESTING_PELVIS_HEIGHT)
    return rests if seen is None else rests & seen[..., ROOT]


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
