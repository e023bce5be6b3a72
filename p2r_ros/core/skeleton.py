"""The canonical skeleton (SMPL-22), named source layouts mapped onto it, and frame conventions.

Everything in p2r_ros speaks the 22 SMPL body joints in REP 103 coordinates (x forward, y left, z up,
metres). Source skeletons with other joint sets, and Unity-convention data (y up, left-handed), are
converted here and nowhere else.

A source layout says, for every canonical joint, which source joints give it: a direct copy of one
joint, or an affine blend (positive weights summing to 1) of a few. There is no zero fill: a layout
that cannot produce every canonical joint from its own joints is rejected when it is built, and a
canonical joint whose sources are missing in a frame (NaN) is reported missing in that frame.
"""

import functools
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from p2r_ros.core.geometry import YAW, check_boxes, check_points, wrap_angle

JOINT_NAMES: tuple[str, ...] = (
    'pelvis', 'left_hip', 'right_hip', 'spine1', 'left_knee', 'right_knee', 'spine2',
    'left_ankle', 'right_ankle', 'spine3', 'left_foot', 'right_foot', 'neck', 'left_collar',
    'right_collar', 'head', 'left_shoulder', 'right_shoulder', 'left_elbow', 'right_elbow',
    'left_wrist', 'right_wrist',
)
NUM_JOINTS: int = len(JOINT_NAMES)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}
ROOT: int = 0

# Parent of each joint in the SMPL kinematic tree (-1 for the root).
PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
# Bones as (parent, child) pairs, one per non-root joint.
BONES: tuple[tuple[int, int], ...] = tuple((p, c) for c, p in enumerate(PARENTS) if p >= 0)

# The joints that touch the floor, and the floor rule every reader of poses shares: the feet come
# down to the 5th percentile over frames of the lowest of them (robust to a few glitched frames),
# where the SMPL toe-base joint sits FOOT_JOINT_FLOOR_HEIGHT above the floor.
FOOT_JOINTS: tuple[int, ...] = tuple(JOINT_INDEX[n] for n in ('left_ankle', 'right_ankle', 'left_foot',
                                                              'right_foot'))
FOOT_JOINT_FLOOR_HEIGHT = 0.03
_FEET_LOW_PERCENTILE = 5.0
# m of pelvis above the floor (or the lower foot) that an adult stands or walks at, at the least;
# lower, the person sits, squats, stoops or kneels.
UPRIGHT_PELVIS_HEIGHT = 0.7


# m above the floor that the lower knee joint is at the median over a recording's frames, for a
# source that shows no foot joint: 0.486 over the 168 real motion-capture clips (HDM05, CMU) of
# walking, reaching, squatting and lying of examples/real_motion's source, 4 cm either way for
# half of them; 0.49 in generated sequences; an adult's shank and ankle, 0.285 of stature, stand
# or sit the knee there.
KNEE_JOINT_FLOOR_HEIGHT = 0.49
_KNEE_JOINTS = (JOINT_INDEX['left_knee'], JOINT_INDEX['right_knee'])


def median_knee_height(joints: np.ndarray) -> float:
    """The median over frames of (T, 22, 3) z-up joints of the lower knee's height; frames that show
    no knee are passed over, and NaN means none shows one.
    """
    lower = _lowest_per_frame(joints, _KNEE_JOINTS)
    lower = lower[np.isfinite(lower)]
    return float(np.median(lower)) if lower.size else float('nan')


def _lowest_per_frame(joints: np.ndarray, indices: tuple[int, ...]) -> np.ndarray:
    """(T,) the lowest height of the `indices` joints of each frame that shows one, +inf else."""
    heights = joints[:, indices, 2]
    return np.where(np.isfinite(heights), heights, np.inf).min(axis=1)


def lowest_feet_height(joints: np.ndarray) -> float:
    """How low the feet of (T, 22, 3) z-up joints come (the floor rule above, before the
    toe-base joint's height is taken off); frames that show no foot joint are passed over, and
    NaN means none shows one.
    """
    return lowest_of_frames(_lowest_per_frame(joints, FOOT_JOINTS))


def lowest_of_frames(lowest: np.ndarray) -> float:
    """The floor rule's low of the per-frame lowest foot heights (T,), +inf or NaN where a frame
    shows no foot; NaN when none does.
    """
    lowest = lowest[np.isfinite(lowest)]
    return float(np.percentile(lowest, _FEET_LOW_PERCENTILE)) if lowest.size else float('nan')


# Tolerance on a blend's weight sum: weights written as decimals, or computed as 1 - w and w.
_WEIGHT_SUM_TOL = 1e-9


@dataclass(frozen=True)
class JointRule:
    """How one canonical joint is made from source joints: sum of weight * source position.

    Weights are positive and sum to 1, so a blend interpolates between its sources and never
    extrapolates: it stays inside the body even when the sources are noisy.
    """

    sources: tuple[str, ...]
    weights: tuple[float, ...]

    def __post_init__(self) -> None:
        """Reject rules that are not an interpolation of distinct, named source joints."""
        object.__setattr__(self, 'sources', tuple(self.sources))
        object.__setattr__(self, 'weights', tuple(float(w) for w in self.weights))
        if not self.sources:
            raise ValueError('a joint rule needs at least one source joint')
        if len(self.sources) != len(self.weights):
            raise ValueError(
                f'joint rule has {len(self.sources)} sources but {len(self.weights)} weights')
        if len(set(self.sources)) != len(self.sources):
            raise ValueError(f'joint rule repeats a source joint: {self.sources}')
        w = np.asarray(self.weights)
        if not (np.isfinite(w).all() and (w > 0).all()):
            raise ValueError(f'joint rule weights must be finite and positive, got {self.weights}')
        if abs(w.sum() - 1.0) > _WEIGHT_SUM_TOL:
            raise ValueError(f'joint rule weights must sum to 1, got {w.sum()!r}')

    @property
    def is_copy(self) -> bool:
        """True when the joint is one source joint as it is (its bones keep their lengths)."""
        return len(self.sources) == 1


def _copy(source: str) -> JointRule:
    return JointRule((source,), (1.0,))


@dataclass(frozen=True)
class JointLayout:
    """A source skeleton: its joint names in source order, and one rule per canonical joint."""

    name: str
    joint_names: tuple[str, ...]
    rules: tuple[JointRule, ...]  # in JOINT_NAMES order

    def __post_init__(self) -> None:
        """Reject layouts with repeated names, a wrong rule count or rules naming absent joints."""
        object.__setattr__(self, 'joint_names', tuple(self.joint_names))
        object.__setattr__(self, 'rules', tuple(self.rules))
        if not self.joint_names:
            raise ValueError(f'layout {self.name!r} has no joints')
        repeated = sorted({n for n in self.joint_names if self.joint_names.count(n) > 1})
        if repeated:
            raise ValueError(f'layout {self.name!r} repeats joint names {repeated}')
        if len(self.rules) != NUM_JOINTS:
            raise ValueError(
                f'layout {self.name!r} has {len(self.rules)} rules, expected {NUM_JOINTS}')
        known = set(self.joint_names)
        for joint, rule in zip(JOINT_NAMES, self.rules, strict=True):
            absent = [s for s in rule.sources if s not in known]
            if absent:
                raise ValueError(
                    f'layout {self.name!r}: {joint} uses joints {absent} it does not have')

    @property
    def num_joints(self) -> int:
        """Number of source joints J that arrays in this layout carry."""
        return len(self.joint_names)

    def rule(self, joint: str) -> JointRule:
        """The rule that makes canonical joint `joint`."""
        if joint not in JOINT_INDEX:
            raise ValueError(f'unknown canonical joint {joint!r}; known: {", ".join(JOINT_NAMES)}')
        return self.rules[JOINT_INDEX[joint]]

    @functools.cached_property
    def is_canonical(self) -> bool:
        """Whether canonical = source: W is the identity, so conversion only marks the missing."""
        return self.weight_matrix.shape == (NUM_JOINTS, NUM_JOINTS) and \
            bool((self.weight_matrix == np.eye(NUM_JOINTS)).all())

    @functools.cached_property
    def weight_matrix(self) -> np.ndarray:
        """(22, J) read-only float64 matrix W with canonical = W @ source, one row per canonical
        joint; built once per layout, since a stream converts every frame with it.
        """
        index = {name: j for j, name in enumerate(self.joint_names)}
        w = np.zeros((NUM_JOINTS, self.num_joints))
        for k, rule in enumerate(self.rules):
            for source, weight in zip(rule.sources, rule.weights, strict=True):
                w[k, index[source]] = weight
        w.setflags(write=False)
        return w


# --- Fill rules -------------------------------------------------------------------------------
#
# Limbs. Every layout below has a joint at each limb joint centre, so limbs are direct copies:
#   SMPL hip / knee / ankle         <- the source's hip, knee and ankle centres. A tracker's hip
#                                      may sit a few cm off SMPL's (regressed from the mesh), but a
#                                      copy keeps the thigh and shin lengths the source measured.
#   SMPL foot (the toe base, i.e. the ball of the foot) <- the source's toe/ball joint.
#   SMPL collar    <- the clavicle's inner joint (Unity 'Shoulder', MVN shoulder segment, K4ABT
#                     CLAVICLE). These sit nearer the midline than SMPL's collar (Unity's about
#                     5 cm off it on the demo, SMPL's about 7-8 cm); kept as copies, since the only
#                     source joint further out along the clavicle is the shoulder itself.
#   SMPL shoulder / elbow / wrist   <- the glenohumeral, elbow and wrist centres.
# Unity names a joint after the bone that starts there: 'UpperLeg' is the hip, 'LowerLeg' the
# knee, 'Foot' the ankle, 'Toes' the ball of the foot, 'Shoulder' the clavicle, 'UpperArm' the
# shoulder, 'LowerArm' the elbow and 'Hand' the wrist. MVN names segments the same way (a
# segment's origin is its proximal joint), so 'upper_leg' is the hip and 'toe' the ball of foot.
#
# Trunk. Pelvis, neck and head are copies of the source's root, neck base and head joints (the
# root stays the source's own, so the root trajectory the model sees is the tracker's). The
# three SMPL spine joints are placed along the source's own pelvis -> neck chain, at the fraction
# of the pelvis-to-neck height where SMPL has them, interpolating between the two source spine
# joints that bracket that height. Proportional placement keeps the source's trunk length and
# bends the spine joints with the source's spine.

# Height of each SMPL spine joint above the pelvis, as a fraction of the pelvis-to-neck height,
# from the joint positions of the SMPL neutral template (rounded).
_SMPL_SPINE_FRACTIONS: dict[str, float] = {'spine1': 0.22, 'spine2': 0.48, 'spine3': 0.58}

_LIMBS: tuple[str, ...] = (
    'hip', 'knee', 'ankle', 'foot', 'collar', 'shoulder', 'elbow', 'wrist')


def _spine_rules(chain: Sequence[tuple[str, float]]) -> dict[str, JointRule]:
    """SMPL spine1..3 as blends of the two source chain joints bracketing each SMPL height.

    `chain` runs from the root (fraction 0) to the neck (fraction 1), with each source spine joint
    at its fraction of the root-to-neck height.
    """
    names = [name for name, _ in chain]
    at = np.array([fraction for _, fraction in chain])
    if at[0] != 0.0 or at[-1] != 1.0 or (np.diff(at) <= 0).any():
        raise ValueError(f'spine chain fractions must rise from 0 to 1, got {at.tolist()}')
    rules = {}
    for joint, fraction in _SMPL_SPINE_FRACTIONS.items():
        k = int(np.searchsorted(at, fraction, side='right')) - 1
        upper = (fraction - at[k]) / (at[k + 1] - at[k])
        if upper == 0.0:
            rules[joint] = _copy(names[k])
        else:
            rules[joint] = JointRule((names[k], names[k + 1]), (1.0 - upper, upper))
    return rules


def _build(
    name: str,
    joint_names: Sequence[str],
    limbs: dict[str, str],
    trunk: dict[str, str],
    spine: Sequence[tuple[str, float]] | None,
) -> JointLayout:
    """A layout whose limb joints are copies named by `limbs` templates ('{side}', '{Side}',
    '{SIDE}' stand for the side), trunk joints are copies and spine joints come from `spine`
    (or are copies named in `trunk` when spine is None).
    """
    rules = {joint: _copy(source) for joint, source in trunk.items()}
    if spine is not None:
        rules.update(_spine_rules(spine))
    for side in ('left', 'right'):
        spelled = {'side': side, 'Side': side.capitalize(), 'SIDE': side.upper()}
        for limb in _LIMBS:
            rules[f'{side}_{limb}'] = _copy(limbs[limb].format(**spelled))
    return JointLayout(name, tuple(joint_names), tuple(rules[joint] for joint in JOINT_NAMES))


_SMPL = _build(
    'smpl22', JOINT_NAMES,
    limbs={limb: f'{{side}}_{limb}' for limb in _LIMBS},
    trunk={j: j for j in ('pelvis', 'spine1', 'spine2', 'spine3', 'neck', 'head')},
    spine=None,
)

# SMPL-X: the 22 SMPL body joints in SMPL order, then face and 2 x 15 finger joints (unused).
_SMPLX_FINGERS = tuple(
    f'{finger}{k}' for finger in ('index', 'middle', 'pinky', 'ring', 'thumb') for k in (1, 2, 3))
_SMPLX = JointLayout(
    'smplx55',
    JOINT_NAMES + ('jaw', 'left_eye_smplhf', 'right_eye_smplhf')
    + tuple(f'left_{f}' for f in _SMPLX_FINGERS) + tuple(f'right_{f}' for f in _SMPLX_FINGERS),
    _SMPL.rules,
)

# Unity HumanBodyBones in the official P2R-Net order (VirtualHome's 56 bones without Jaw,
# UpperChest and LastBone). Spine heights measured on the shipped demo trajectory
# (shared/data/pose2room_demo_input_joints.npy): Spine at 0.21 and Chest at 0.44 of Hips -> Neck.
_UNITY_FINGERS = tuple(
    f'{finger}{phalanx}' for finger in ('Thumb', 'Index', 'Middle', 'Ring', 'Little')
    for phalanx in ('Proximal', 'Intermediate', 'Distal'))
_UNITY = _build(
    'unity53',
    ('Hips', 'LeftUpperLeg', 'RightUpperLeg', 'LeftLowerLeg', 'RightLowerLeg', 'LeftFoot',
     'RightFoot', 'Spine', 'Chest', 'Neck', 'Head', 'LeftShoulder', 'RightShoulder',
     'LeftUpperArm', 'RightUpperArm', 'LeftLowerArm', 'RightLowerArm', 'LeftHand', 'RightHand',
     'LeftToes', 'RightToes', 'LeftEye', 'RightEye')
    + tuple(f'Left{f}' for f in _UNITY_FINGERS) + tuple(f'Right{f}' for f in _UNITY_FINGERS),
    limbs={'hip': '{Side}UpperLeg', 'knee': '{Side}LowerLeg', 'ankle': '{Side}Foot',
           'foot': '{Side}Toes', 'collar': '{Side}Shoulder', 'shoulder': '{Side}UpperArm',
           'elbow': '{Side}LowerArm', 'wrist': '{Side}Hand'},
    trunk={'pelvis': 'Hips', 'neck': 'Neck', 'head': 'Head'},
    spine=(('Hips', 0.0), ('Spine', 0.21), ('Chest', 0.44), ('Neck', 1.0)),
)

# Xsens MVN segments; a segment's position is its origin, the proximal joint: pelvis = mid-hip,
# l5 = L5/S1, l3 = L4/L3, t12 = L1/T12, t8 = T9/T8, neck = T1/C7, head = C1/head. The spine
# heights are estimates from typical vertebral heights (lumbar about 3.6 cm, thoracic about
# 2.3 cm per vertebra with its disc, L5/S1 about 6 cm above the hip centres), not measured on MVN
# data: l5 0.12, l3 0.25, t12 0.46, t8 0.64 of pelvis -> neck.
_XSENS = _build(
    'xsens23',
    ('pelvis', 'l5', 'l3', 't12', 't8', 'neck', 'head', 'right_shoulder', 'right_upper_arm',
     'right_forearm', 'right_hand', 'left_shoulder', 'left_upper_arm', 'left_forearm',
     'left_hand', 'right_upper_leg', 'right_lower_leg', 'right_foot', 'right_toe',
     'left_upper_leg', 'left_lower_leg', 'left_foot', 'left_toe'),
    limbs={'hip': '{side}_upper_leg', 'knee': '{side}_lower_leg', 'ankle': '{side}_foot',
           'foot': '{side}_toe', 'collar': '{side}_shoulder', 'shoulder': '{side}_upper_arm',
           'elbow': '{side}_forearm', 'wrist': '{side}_hand'},
    trunk={'pelvis': 'pelvis', 'neck': 'neck', 'head': 'head'},
    spine=(('pelvis', 0.0), ('l5', 0.12), ('l3', 0.25), ('t12', 0.46), ('t8', 0.64),
           ('neck', 1.0)),
)

# Azure Kinect Body Tracking (k4abt_joint_id_t order, without the K4ABT_JOINT_ prefix). The
# spine heights are estimates from the SDK's joint diagram (SPINE_NAVEL at the navel, SPINE_CHEST
# at the lower sternum, where the clavicles attach), not measured on K4ABT data: 0.27 and 0.68 of
# PELVIS -> NECK. HEAD is copied for SMPL's head joint; hands, thumbs, face joints are unused.
_K4ABT = _build(
    'k4abt32',
    ('PELVIS', 'SPINE_NAVEL', 'SPINE_CHEST', 'NECK', 'CLAVICLE_LEFT', 'SHOULDER_LEFT',
     'ELBOW_LEFT', 'WRIST_LEFT', 'HAND_LEFT', 'HANDTIP_LEFT', 'THUMB_LEFT', 'CLAVICLE_RIGHT',
     'SHOULDER_RIGHT', 'ELBOW_RIGHT', 'WRIST_RIGHT', 'HAND_RIGHT', 'HANDTIP_RIGHT',
     'THUMB_RIGHT', 'HIP_LEFT', 'KNEE_LEFT', 'ANKLE_LEFT', 'FOOT_LEFT', 'HIP_RIGHT',
     'KNEE_RIGHT', 'ANKLE_RIGHT', 'FOOT_RIGHT', 'HEAD', 'NOSE', 'EYE_LEFT', 'EAR_LEFT',
     'EYE_RIGHT', 'EAR_RIGHT'),
    limbs={'hip': 'HIP_{SIDE}', 'knee': 'KNEE_{SIDE}', 'ankle': 'ANKLE_{SIDE}',
           'foot': 'FOOT_{SIDE}', 'collar': 'CLAVICLE_{SIDE}', 'shoulder': 'SHOULDER_{SIDE}',
           'elbow': 'ELBOW_{SIDE}', 'wrist': 'WRIST_{SIDE}'},
    trunk={'pelvis': 'PELVIS', 'neck': 'NECK', 'head': 'HEAD'},
    spine=(('PELVIS', 0.0), ('SPINE_NAVEL', 0.27), ('SPINE_CHEST', 0.68), ('NECK', 1.0)),
)

_LAYOUTS: dict[str, JointLayout] = {lay.name: lay for lay in (_SMPL, _SMPLX, _UNITY, _XSENS, _K4ABT)}
LAYOUT_NAMES: tuple[str, ...] = tuple(_LAYOUTS)
# The layouts whose rules layout_from_names tries, in this order (smplx55 has smpl22's rules).
_NAME_MATCH_ORDER: tuple[JointLayout, ...] = (_SMPL, _UNITY, _XSENS, _K4ABT)


def get_layout(name: str) -> JointLayout:
    """The named source layout; a ValueError lists the known names."""
    try:
        return _LAYOUTS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f'unknown skeleton layout {name!r}; known: {", ".join(LAYOUT_NAMES)}') from None


def _spelling_key(name: str) -> str:
    """Joint-name key that ignores case and separators: 'LeftUpperLeg' == 'left_upper_leg'."""
    return re.sub(r'[\s_\-.]', '', name).lower()


def layout_from_names(names: Sequence[str]) -> JointLayout:
    """A layout for joints arriving in a custom order, named by any known layout's joint names.

    The names are matched, ignoring case and separators, against the joints the rules of smpl22,
    unity53, xsens23 and k4abt32 need, in that order; the first layout whose needed joints are all
    present gives the rules. Extra names (fingers, face) are allowed and ignored. The same names
    in a known layout's own order give that layout back.
    """
    if isinstance(names, str) or not all(isinstance(n, str) for n in names):
        raise ValueError('joint names must be a sequence of strings')
    names = tuple(names)
    keys = [_spelling_key(n) for n in names]
    clashes = sorted({n for n, k in zip(names, keys, strict=True) if keys.count(k) > 1})
    if clashes:
        raise ValueError(f'joint names repeat (ignoring case and separators): {clashes}')
    spelled = dict(zip(keys, names, strict=True))
    shortfalls = []
    for base in _NAME_MATCH_ORDER:
        needed = dict.fromkeys(s for rule in base.rules for s in rule.sources)
        missing = [s for s in needed if _spelling_key(s) not in spelled]
        if missing:
            shortfalls.append(f'{base.name} lacks {missing}')
            continue
        if names == base.joint_names:
            return base
        rules = tuple(
            JointRule(tuple(spelled[_spelling_key(s)] for s in rule.sources), rule.weights)
            for rule in base.rules)
        return JointLayout(f'custom:{base.name}', names, rules)
    raise ValueError('joint names match no known layout: ' + '; '.join(shortfalls))


def _as_layout(layout: str | JointLayout) -> JointLayout:
    if isinstance(layout, JointLayout):
        return layout
    if isinstance(layout, str):
        return get_layout(layout)
    raise ValueError(f'layout must be a layout name or a JointLayout, got {type(layout).__name__}')


def _as_float_array(values: np.ndarray, name: str) -> np.ndarray:
    """Real numbers as floats; complex, boolean, text or object arrays are refused, not cast."""
    try:
        arr = np.asarray(values)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a numeric array') from None
    if arr.dtype.kind not in 'iuf':
        raise ValueError(f'{name} must be real numbers, got an array of {arr.dtype}')
    return arr if arr.dtype.kind == 'f' else arr.astype(np.float64)


def to_canonical(joints: np.ndarray, layout: str | JointLayout) -> tuple[np.ndarray, np.ndarray]:
    """Source joints (T, J, 3) in `layout` -> canonical (T, 22, 3) float32 and a (T, 22) mask.

    A source joint with any non-finite coordinate (NaN or an infinity: a tracker that lost it) is
    missing, in files and messages alike; a canonical joint is missing (mask
    False, position NaN) in every frame where one of its rule's sources is missing, because a blend
    with an unknown input is unknown, not a smaller blend. The coordinate frame is left as it is.
    """
    lay = _as_layout(layout)
    src = _as_float_array(joints, 'joints').astype(np.float64, copy=False)
    if src.ndim != 3 or src.shape[-1] != 3:
        raise ValueError(f'joints must have shape (T, J, 3), got {src.shape}')
    if src.shape[0] == 0:
        raise ValueError('joints have no frames (T = 0)')
    if src.shape[1] != lay.num_joints:
        raise ValueError(
            f'layout {lay.name!r} expects {lay.num_joints} joints per frame, got {src.shape[1]}')
    weights = lay.weight_matrix
    missing = ~np.isfinite(src).all(axis=-1)                       # (T, J)
    if lay.is_canonical:  # SMPL-22 itself, what most streams send: PoseSource.convert 54 -> 34 us
        return np.where(missing[..., None], np.nan, src).astype(np.float32), ~missing
    mask = (missing.astype(np.float64) @ (weights > 0).T) == 0     # (T, 22)
    canonical = np.matmul(weights, np.where(missing[..., None], 0.0, src))
    canonical[~mask] = np.nan
    return canonical.astype(np.float32), mask


def bone_lengths(joints: np.ndarray) -> np.ndarray:
    """(..., 21) float64 length of every canonical bone, in BONES order, for (..., 22, 3) joints."""
    arr = _as_float_array(joints, 'joints').astype(np.float64, copy=False)
    if arr.ndim < 2 or arr.shape[-2:] != (NUM_JOINTS, 3):
        raise ValueError(f'joints must have shape (..., {NUM_JOINTS}, 3), got {arr.shape}')
    parents, children = np.array(BONES).T
    return np.linalg.norm(arr[..., children, :] - arr[..., parents, :], axis=-1)


# --- Frame conventions ------------------------------------------------------------------------
#
# Unity (and VirtualHome, SAMP, the P2R-Net data) is x right, y up, z forward: left-handed.
# REP 103 is x forward, y left, z up. p_ros = (z_u, -x_u, y_u): a reflection (det -1), so it is
# exact in floating point (a permutation and one sign) and preserves all distances.

CONVENTIONS: tuple[str, ...] = ('ros', 'unity')


def _check_point_array(points: np.ndarray) -> np.ndarray:
    arr = _as_float_array(points, 'points')
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f'points must have shape (..., 3), got {arr.shape}')
    return arr


def unity_to_ros_points(points: np.ndarray) -> np.ndarray:
    """(..., 3) Unity points (x right, y up, z forward) in REP 103: (z_u, -x_u, y_u).

    NaN (a missing joint) passes through; floating dtypes are kept.
    """
    p = _check_point_array(points)
    return np.stack([p[..., 2], -p[..., 0], p[..., 1]], axis=-1)


def ros_to_unity_points(points: np.ndarray) -> np.ndarray:
    """(..., 3) REP 103 points in Unity axes, (-y_r, z_r, x_r): the inverse of unity_to_ros_points."""
    p = _check_point_array(points)
    return np.stack([-p[..., 1], p[..., 2], p[..., 0]], axis=-1)


def to_ros_frame(points: np.ndarray, convention: str) -> np.ndarray:
    """(..., 3) points given in `convention` (one of CONVENTIONS), expressed in REP 103."""
    if convention == 'unity':
        return unity_to_ros_points(points)
    if convention == 'ros':
        return _check_point_array(points).copy()
    raise ValueError(f'unknown convention {convention!r}; known: {", ".join(CONVENTIONS)}')


def unity_to_ros_boxes(
    center: np.ndarray, size: np.ndarray, heading: np.ndarray,
) -> np.ndarray:
    """P2R-Net Unity boxes -> (N, 7) REP 103 boxes [cx, cy, cz, length, width, height, yaw].

    A Unity box has centre (N, 3), size (N, 3) = (sx, sy up, sz) along its axes, and heading h
    (N,) about +y: its axes are the rows (cos h, 0, -sin h), (0, 1, 0), (sin h, 0, cos h). Its x
    axis maps to the ROS box's x axis at yaw -h - pi/2, Unity z to ROS y, Unity y (up) to ROS z,
    hence size (sx, sz, sy).
    """
    c = check_points(center, 'center')
    s = check_points(size, 'size')
    h = _as_float_array(heading, 'heading').astype(np.float64, copy=False)
    h = h.reshape(1) if h.ndim == 0 else h
    if h.ndim != 1 or not (len(c) == len(s) == len(h)):
        raise ValueError(
            f'center (N, 3), size (N, 3) and heading (N,) must agree on N, got '
            f'{c.shape}, {s.shape}, {h.shape}')
    if not np.isfinite(h).all():
        raise ValueError('heading contains NaN or infinite values')
    if (s < 0).any():
        raise ValueError('size has negative entries')
    yaw = wrap_angle(-h - np.pi / 2.0)
    return np.concatenate(
        [unity_to_ros_points(c), s[:, [0, 2, 1]], yaw[:, None]], axis=1)


def ros_to_unity_boxes(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(N, 7) REP 103 boxes -> Unity (center (N, 3), size (N, 3), heading (N,) in (-pi, pi]).

    The inverse of unity_to_ros_boxes.
    """
    b = check_boxes(boxes)
    heading = wrap_angle(-b[:, YAW] - np.pi / 2.0)
    return ros_to_unity_points(b[:, :3]), b[:, [3, 5, 4]], heading
