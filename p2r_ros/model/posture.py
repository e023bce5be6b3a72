"""What the body's posture says about where it rests: sitting or lying on something.

A frame sits when both thighs are within 35 degrees of horizontal and the trunk within 35 degrees
of vertical (a crouched reach has its trunk bent forward 40 degrees and more; standing has the
thighs near vertical). It lies when the thighs are as flat and the trunk within 30 degrees of
horizontal (a bend forward from standing has a flat trunk too, but its thighs are near vertical).
Either rests on something only with the pelvis at least RESTING_PELVIS_HEIGHT up: sitting or
lying on the floor is not on furniture, and the lowest benches seat the pelvis at 0.3 m. And only
for RESTING_S at a stretch, when the frames' duration is known: the bottom of a squat or a crouch
to put something on the floor has the same thighs and trunk for a moment (on the long
furniture-free real recordings of examples/real_motion at most 0.9 s: squat bottoms 0.7 s, crouches 0.9 s,
the way down to lie on the floor 0.6 s), whereas sitting down on something lasts seconds.

Decoding uses the frames that rest (DecodeConfig.seat_evidence): a box of a class that is sat or
lain on needs a resting body over it. Joints marked missing make a frame not rest, whatever their
filled-in positions say (a knee filled in at its hip would look like a flat thigh).
"""

import math

import torch

from p2r_ros.core.skeleton import JOINT_INDEX, ROOT

SITTING_THIGH = math.radians(35.0)  # thighs at most this far from horizontal
SITTING_TRUNK = math.radians(35.0)  # trunk at most this far from vertical to sit
LYING_TRUNK = math.radians(30.0)  # trunk at most this far from horizontal to lie
RESTING_PELVIS_HEIGHT = 0.25  # m above the floor: lower, the body is on the floor itself
RESTING_S = 1.0  # s a run of resting frames lasts at the least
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


def resting_frames(joints: torch.Tensor, mask: torch.Tensor | None = None,
                   frame_s: torch.Tensor | float | None = None) -> torch.Tensor:
    """(..., T) bool: the frames of joints (..., T, 22, 3), floor at z = 0, that sit or lie on
    something above the floor; mask (..., T, 22) marks the joints that were seen (None: all).
    frame_s: the seconds each frame stands for, one per window (...) or one for all; with it,
    only runs of resting frames that last RESTING_S, to the nearest frame, count (None: every
    resting frame does).
    """
    trunk = _trunk_elevation(joints)
    posture = (trunk >= math.pi / 2 - SITTING_TRUNK) | (trunk.abs() <= LYING_TRUNK)
    rests = _thighs_flat(joints) & posture & (joints[..., ROOT, 2] >= RESTING_PELVIS_HEIGHT)
    if mask is not None:
        rests = rests & mask[..., _USED].all(dim=-1)
    return rests if frame_s is None else _lasting(rests, frame_s, RESTING_S)


def _lasting(flags: torch.Tensor, frame_s: torch.Tensor | float, seconds: float) -> torch.Tensor:
    """The flags (..., T) that lie in a run of True along the last axis lasting `seconds` or more,
    to the nearest frame of frame_s seconds.
    """
    runs = flags.reshape(-1, flags.shape[-1])
    starts = torch.ones_like(runs)
    starts[:, 1:] = runs[:, 1:] != runs[:, :-1]  # every row starts a run of its own
    run = torch.cumsum(starts.flatten().long(), 0) - 1
    frames = torch.bincount(run)[run].view(runs.shape)
    spacing = torch.as_tensor(frame_s, dtype=torch.float64, device=flags.device)
    spacing = spacing.expand(flags.shape[:-1]).reshape(-1, 1)
    # To the nearest frame: a frame is the mean of the poses of its span, so one resting frame
    # of a 120 s window (0.94 s) stands for about a second of rest.
    return (runs & ((frames + 0.5) * spacing >= seconds)).view(flags.shape)
