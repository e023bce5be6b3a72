"""What the body's posture says about where it rests: sitting or lying on something.

A frame sits when both thighs are within 35 degrees of horizontal and the trunk within 35 degrees
of vertical (a crouched reach has its trunk bent forward 40 degrees and more; standing has the
thighs near vertical). It lies when the thighs are as flat and the trunk within 30 degrees of
horizontal (a bend forward from standing has a flat trunk too, but its thighs are near vertical).
Either rests on something only with the pelvis at least RESTING_PELVIS_HEIGHT up: sitting or
lying on the floor is not on furniture, and the lowest benches seat the pelvis at 0.3 m.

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
    """(...,) bool: the frames of joints (..., 22, 3), floor at z = 0, that sit or lie on
    something above the floor; mask (..., 22) marks the joints that were seen (None: all).
    """
    trunk = _trunk_elevation(joints)
    posture = (trunk >= math.pi / 2 - SITTING_TRUNK) | (trunk.abs() <= LYING_TRUNK)
    rests = _thighs_flat(joints) & posture & (joints[..., ROOT, 2] >= RESTING_PELVIS_HEIGHT)
    return rests if mask is None else rests & mask[..., _USED].all(dim=-1)
