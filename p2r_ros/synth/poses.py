"""Pose controls to SMPL-22 joints, for all frames at once: FK for the trunk, two-bone IK for limbs.

The motion code never writes joint positions. It writes per-frame controls (a pelvis pose, spine and
neck angles, ankle and toe targets, wrist targets) and this module turns them into joints, placing
every joint at its parent plus a bone of the body's length. Bone lengths are therefore constant by
construction, and any noise the motion adds lives in angle or target space.
"""

from dataclasses import dataclass, fields

import numpy as np

from p2r_ros.core.skeleton import JOINT_INDEX, NUM_JOINTS
from p2r_ros.synth.body import Body

J = JOINT_INDEX
# How spine flexion, roll and twist spread over spine1, spine2 and spine3 (lumbar takes most).
SPINE_SHARE = (0.4, 0.35, 0.25)
# Elbow poles in the thorax frame, [left, right]: back and out for a hanging or forward reaching
# arm (plus world down), out and forward for a raised one.
_ELBOW_POLE = np.array([[[-0.3, 0.5, 0.0], [-0.3, -0.5, 0.0]], [[0.3, 0.7, 0.0], [0.3, -0.7, 0.0]]])
_HAND_ARC = 0.15  # how far the hand swings forward on its way to or from a target
_HIPS = [J['left_hip'], J['right_hip']]
_KNEES = [J['left_knee'], J['right_knee']]
_ANKLES = [J['left_ankle'], J['right_ankle']]
_FEET = [J['left_foot'], J['right_foot']]
_SHOULDERS = [J['left_shoulder'], J['right_shoulder']]
_ELBOWS = [J['left_elbow'], J['right_elbow']]
_WRISTS = [J['left_wrist'], J['right_wrist']]
_LEG_SLACK = 0.999  # legs never lock fully straight, so IK has a well-defined knee
_MAX_PELVIS_DROP = 0.15
_TOE_FLOOR = 0.005  # the toe joint stays this far above the floor


@dataclass
class Controls:
    """Per-frame pose targets. Sides are [left, right]; angles in radians.

    root is the pelvis joint; yaw/pitch/roll orient the pelvis as Rz @ Ry @ Rx (pitch > 0 tips the
    trunk forward, roll > 0 raises the left side). spine holds total flexion, roll and twist over
    spine1-3; head the neck's pitch (> 0 looks down) and yaw. Ankles and toes (unit ankle-to-toe
    directions) are world targets. Each wrist goes to a blend of `wrist_rel` (from its shoulder, in
    the heading frame of the thorax) and `wrist_world`, weighted by `wrist_blend` (1 = world).
    """

    root: np.ndarray  # (T, 3)
    yaw: np.ndarray  # (T,)
    pitch: np.ndarray  # (T,)
    roll: np.ndarray  # (T,)
    spine: np.ndarray  # (T, 3)
    head: np.ndarray  # (T, 2)
    ankle: np.ndarray  # (T, 2, 3)
    toe: np.ndarray  # (T, 2, 3)
    wrist_rel: np.ndarray  # (T, 2, 3)
    wrist_world: np.ndarray  # (T, 2, 3)
    wrist_blend: np.ndarray  # (T, 2)

    @property
    def frames(self) -> int:
        """Number of frames."""
        return len(self.root)

    @classmethod
    def concatenate(cls, parts: list['Controls']) -> 'Controls':
        """Join consecutive chunks along time."""
        return cls(**{f.name: np.concatenate([getattr(p, f.name) for p in parts])
                      for f in fields(cls)})

    @classmethod
    def constant(cls, n: int, **values: np.ndarray) -> 'Controls':
        """A chunk of n frames that holds each given value."""
        return cls(**{k: np.repeat(np.asarray(v, dtype=np.float64)[None], n, axis=0)
                      for k, v in values.items()})


def rotations(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """(T, 3, 3) matrices Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
    cz, sz = np.cos(yaw), np.sin(yaw)
    cy, sy = np.cos(pitch), np.sin(pitch)
    cx, sx = np.cos(roll), np.sin(roll)
    out = np.empty(np.shape(yaw) + (3, 3))
    out[..., 0, 0] = cz * cy
    out[..., 0, 1] = cz * sy * sx - sz * cx
    out[..., 0, 2] = cz * sy * cx + sz * sx
    out[..., 1, 0] = sz * cy
    out[..., 1, 1] = sz * sy * sx + cz * cx
    out[..., 1, 2] = sz * sy * cx - cz * sx
    out[..., 2, 0] = -sy
    out[..., 2, 1] = cy * sx
    out[..., 2, 2] = cy * cx
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def two_bone_ik(root: np.ndarray, target: np.ndarray, upper: float | np.ndarray,
                lower: float | np.ndarray, pole: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Middle and end joints of a two-bone chain from `root` toward `target`, bending toward `pole`.

    The end lands on the target when it is within reach and on the line toward it otherwise; the
    two bone lengths hold exactly either way, which is what keeps limb lengths constant.
    """
    upper = np.asarray(upper, dtype=np.float64)[..., None]
    lower = np.asarray(lower, dtype=np.float64)[..., None]
    offset = target - root
    dist = np.linalg.norm(offset, axis=-1, keepdims=True)
    axis = offset / np.maximum(dist, 1e-12)
    reach = np.clip(dist, np.abs(upper - lower) + 1e-4, (upper + lower) * _LEG_SLACK)
    cos_a = np.clip((upper ** 2 + reach ** 2 - lower ** 2) / (2 * upper * reach), -1.0, 1.0)
    bend = pole - np.sum(pole * axis, axis=-1, keepdims=True) * axis
    # A pole along the limb gives no bend plane: fall back to any direction normal to the limb.
    fallback = np.cross(axis, np.array([0.0, 0.0, 1.0]))
    fallback = np.where(np.linalg.norm(fallback, axis=-1, keepdims=True) < 1e-6,
                        np.cross(axis, np.array([1.0, 0.0, 0.0])), fallback)
    bend = np.where(np.linalg.norm(bend, axis=-1, keepdims=True) < 1e-6, fallback, bend)
    middle = root + upper * (cos_a * axis + np.sqrt(1.0 - cos_a ** 2) * _unit(bend))
    end = middle + lower * _unit(root + reach * axis - middle)
    return middle, end


def trunk(body: Body, root: np.ndarray, yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray,
          spine: np.ndarray, head: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Trunk joints by FK, and the (T, 3, 3) thorax (spine3) frames the arms hang from.

    Returns (T, 22, 3) joints with the pelvis, hips, spine, neck, head, collars and shoulders
    filled; the limbs are left for IK.
    """
    off = body.offsets
    n = len(root)
    zero = np.zeros(n)
    joints = np.zeros((n, NUM_JOINTS, 3))
    frame = rotations(yaw, pitch, roll)
    joints[:, 0] = root
    for hip in _HIPS:
        joints[:, hip] = root + frame @ off[hip]
    position, parent = root, 0
    for share, child in zip(SPINE_SHARE, ('spine1', 'spine2', 'spine3'), strict=True):
        position = position + frame @ off[J[child]]
        joints[:, J[child]] = position
        frame = frame @ rotations(share * spine[:, 2], share * spine[:, 0], share * spine[:, 1])
        parent = J[child]
    thorax = frame
    joints[:, J['neck']] = joints[:, parent] + thorax @ off[J['neck']]
    neck = thorax @ rotations(head[:, 1], head[:, 0], zero)
    joints[:, J['head']] = joints[:, J['neck']] + neck @ off[J['head']]
    for collar, shoulder in ((J['left_collar'], J['left_shoulder']),
                             (J['right_collar'], J['right_shoulder'])):
        joints[:, collar] = joints[:, parent] + thorax @ off[collar]
        joints[:, shoulder] = joints[:, collar] + thorax @ off[shoulder]
    return joints, thorax


def skeleton(body: Body, c: Controls) -> np.ndarray:
    """(T, 22, 3) float64 joints solved from the controls.

    If an ankle target is out of the leg's reach the pelvis drops (up to 0.15 m) until it is in
    reach, so planted feet stay planted; beyond that the foot follows the straightened leg.
    """
    joints, thorax = trunk(body, c.root, c.yaw, c.pitch, c.roll, c.spine, c.head)
    legs, arms = body.legs, body.arms
    ankle = c.ankle.copy()
    ankle[..., 2] = np.maximum(ankle[..., 2], body.ankle_height * 0.5)
    hips = joints[:, _HIPS]
    reach = (legs[:, 0] + legs[:, 1]) * _LEG_SLACK * 0.998
    horizontal = np.sum((hips[..., :2] - ankle[..., :2]) ** 2, axis=-1)
    height = np.sqrt(np.maximum(reach ** 2 - horizontal, 0.0))
    drop = np.clip(hips[..., 2] - ankle[..., 2] - height, 0.0, _MAX_PELVIS_DROP).max(axis=1)
    joints[..., 2] -= drop[:, None]
    hips[..., 2] -= drop[:, None]
    # knees point where the foot points (seen from above), tipped up: never parallel to the leg,
    # even when raised heels make the toe direction run along the shank
    toe = c.toe
    pole = _unit(toe * np.array([1.0, 1.0, 0.0])) + np.array([0.0, 0.0, 0.3])
    knees, ankles = two_bone_ik(hips, ankle, legs[:, 0], legs[:, 1], pole)
    joints[:, _KNEES], joints[:, _ANKLES] = knees, ankles
    # keep the toe joint above the floor: raise the direction's z, keep it a unit vector
    lowest = np.clip((_TOE_FLOOR - ankles[..., 2]) / legs[:, 2], -1.0, 1.0)
    z = np.maximum(toe[..., 2], lowest)
    flat = np.sqrt(toe[..., 0] ** 2 + toe[..., 1] ** 2)
    scale = np.sqrt(np.maximum(1.0 - z ** 2, 0.0)) / np.maximum(flat, 1e-9)
    direction = np.concatenate([toe[..., :2] * scale[..., None], z[..., None]], axis=-1)
    joints[:, _FEET] = ankles + legs[:, 2, None] * direction
    # wrists: relative targets turn with the thorax's heading only (arms hang with gravity)
    heading = c.yaw + c.spine[:, 2]
    cos, sin = np.cos(heading)[:, None], np.sin(heading)[:, None]
    rel = c.wrist_rel
    shoulders = joints[:, _SHOULDERS]
    relative = shoulders + np.stack([cos * rel[..., 0] - sin * rel[..., 1],
                                     sin * rel[..., 0] + cos * rel[..., 1], rel[..., 2]], -1)
    # between a relaxed pose and a world target the hand travels in front of the body, not past
    # the shoulder
    w = c.wrist_blend[..., None]
    forward = np.stack([cos, sin, np.zeros_like(cos)], axis=-1)
    target = (1.0 - w) * relative + w * c.wrist_world + _HAND_ARC * 4 * w * (1 - w) * forward
    # elbows hang down (in the world), a little out and back; reaching up they swing out and
    # forward instead, so the pole never runs along the arm
    up = np.clip(_unit(target - shoulders)[..., 2:], 0.0, 1.0)
    down = np.einsum('tij,sj->tsi', thorax, _ELBOW_POLE[0]) + np.array([0.0, 0.0, -1.0])
    raised = np.einsum('tij,sj->tsi', thorax, _ELBOW_POLE[1])
    pole = down * (1.0 - up) + raised * up
    joints[:, _ELBOWS], joints[:, _WRISTS] = two_bone_ik(shoulders, target, arms[:, 0],
                                                         arms[:, 1], pole)
    return joints
