"""Who moves: the proportions, handedness and walking style of one sampled person.

The model trained on generated data is judged on recordings of real people, so every person differs:
stature, segment ratios (around Winter's anthropometric table blended with the HumanML3D SMPL
template), a few millimetres of left/right asymmetry, handedness, and a walking style. All lengths
are metres, angles radians, in the body frame of REP 103 (x forward, y left, z up).
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from p2r_ros.core.skeleton import BONES, JOINT_INDEX, NUM_JOINTS

# Bone length / stature, keyed by the bone's child joint. Where Winter's table gives a segment
# (thigh 0.245, shank 0.246, upper arm 0.186, forearm 0.146) it is averaged with the HumanML3D
# template at 1.70 m, because real recordings are fitted with SMPL, whose joints sit inside
# Winter's landmarks; the other bones are the template's alone.
_RATIOS: dict[str, float] = {
    'left_hip': 0.0624, 'right_hip': 0.0624, 'spine1': 0.0776, 'left_knee': 0.238,
    'right_knee': 0.238, 'spine2': 0.0841, 'left_ankle': 0.249, 'right_ankle': 0.249,
    'spine3': 0.0335, 'left_foot': 0.0859, 'right_foot': 0.0859, 'neck': 0.1288,
    'left_collar': 0.0824, 'right_collar': 0.0824, 'head': 0.0606, 'left_shoulder': 0.075,
    'right_shoulder': 0.075, 'left_elbow': 0.169, 'right_elbow': 0.169, 'left_wrist': 0.152,
    'right_wrist': 0.152,
}
# Bones that scale together from person to person (a long-legged person has long thighs and shanks).
_GROUPS: dict[str, tuple[str, ...]] = {
    'leg': ('knee', 'ankle'),
    'trunk': ('spine1', 'spine2', 'spine3', 'neck', 'head'),
    'arm': ('elbow', 'wrist'),
    'width': ('hip', 'collar', 'shoulder'),
}
# Rest directions, in the parent's frame, of the bones whose direction FK keeps fixed: the SMPL
# template's lumbar curve (spine1 tilts back, spine2/3 forward), collars rising from spine3 and
# shoulders a little below them.
# The legs, feet and arms have no rest direction: they are solved by IK toward targets.
_REST_DIRECTIONS: dict[str, tuple[float, float, float]] = {
    'left_hip': (-0.10, 0.68, -0.72), 'right_hip': (-0.10, -0.68, -0.72),
    'spine1': (-0.45, 0.0, 0.89), 'spine2': (0.30, 0.0, 0.95), 'spine3': (0.20, 0.0, 0.98),
    'neck': (-0.05, 0.0, 1.0), 'head': (0.35, 0.0, 0.94),
    'left_collar': (-0.10, 0.55, 0.83), 'right_collar': (-0.10, -0.55, 0.83),
    'left_shoulder': (-0.10, 0.85, -0.52), 'right_shoulder': (-0.10, -0.85, -0.52),
}
SIDES = ('left', 'right')


def _bone_index(child: str) -> int:
    return JOINT_INDEX[child] - 1  # BONES is ordered by child joint, pelvis excluded


@dataclass(frozen=True, eq=False)
class Body:
    """One person: skeleton proportions and the motion style that the generator keeps for them.

    `bone_lengths` follows p2r_ros.core.skeleton.BONES. The style fields are per-person means; each
    walk or interaction jitters around them. Bodies compare by identity (they hold arrays).
    """

    stature: float
    bone_lengths: np.ndarray  # (21,)
    ankle_height: float  # ankle joint above the floor, foot flat
    toe_height: float  # foot (toe-base) joint above the floor, foot flat
    handedness: str  # 'left' or 'right'
    walk_speed: float  # preferred, m/s
    cadence: float  # steps per minute at walk_speed
    swing: float  # swing time per step, as a fraction of one step (0.8 = 40 % of a stride)
    stance_width: float  # ankle centres apart when standing
    step_width: float  # ankle centres apart when walking
    toe_out: float  # each foot's yaw away from the walking direction
    arm_swing: float  # shoulder swing amplitude while walking
    arm_abduction: float  # arms held away from the trunk
    elbow_bend: float  # resting elbow flexion
    trunk_lean: float  # forward trunk lean while walking
    head_pitch: float  # resting head nod (positive looks down)
    fidget: float  # scale of idle motion and posture noise, about 1
    stoop: float  # 0 = crouches for low reaches, 1 = bends at the hips
    stand_knee: float = 0.1  # rad of knee flexion standing and walking: 0.1 nearly straight

    def __post_init__(self) -> None:
        """Reject lengths that would make FK meaningless."""
        lengths = np.asarray(self.bone_lengths, dtype=np.float64)
        if lengths.shape != (len(BONES),) or not np.isfinite(lengths).all() or (lengths <= 0).any():
            raise ValueError(f'bone_lengths must be {len(BONES)} positive finite lengths')
        if self.handedness not in SIDES:
            raise ValueError(f"handedness must be 'left' or 'right', got {self.handedness!r}")
        if not 0.5 < self.stature < 2.5 or self.ankle_height <= self.toe_height:
            raise ValueError('stature must be plausible and the ankle above the toe joint')
        lengths.setflags(write=False)
        object.__setattr__(self, 'bone_lengths', lengths)

    def length(self, child: str) -> float:
        """Length of the bone that ends at joint `child`."""
        return float(self.bone_lengths[_bone_index(child)])

    @property
    def dominant(self) -> int:
        """0 for a left-handed person, 1 for a right-handed one (the side index used everywhere)."""
        return SIDES.index(self.handedness)

    @property
    def step_length(self) -> float:
        """Step length at the preferred speed and cadence."""
        return self.walk_speed * 60.0 / self.cadence

    @cached_property
    def offsets(self) -> np.ndarray:
        """(22, 3) rest offsets from each fixed-direction bone's parent; zero for IK bones."""
        out = np.zeros((NUM_JOINTS, 3))
        for child, direction in _REST_DIRECTIONS.items():
            unit = np.asarray(direction) / np.linalg.norm(direction)
            out[JOINT_INDEX[child]] = unit * self.length(child)
        return out

    @cached_property
    def legs(self) -> np.ndarray:
        """(2, 3) thigh, shank and foot lengths, left then right."""
        return np.array([[self.length(f'{s}_{b}') for b in ('knee', 'ankle', 'foot')]
                         for s in SIDES])

    @cached_property
    def arms(self) -> np.ndarray:
        """(2, 2) upper arm and forearm lengths, left then right."""
        return np.array([[self.length(f'{s}_{b}') for b in ('elbow', 'wrist')] for s in SIDES])

    @cached_property
    def foot_pitch(self) -> np.ndarray:
        """(2,) downward pitch of the ankle-to-toe bone with the foot flat on the floor."""
        return np.arcsin((self.ankle_height - self.toe_height) / self.legs[:, 2])

    @cached_property
    def pelvis_height(self) -> float:
        """Standing pelvis height, the knees flexed by stand_knee (6 degrees: nearly straight;
        soft-kneed people stand at 20-30, as the HDM05 recordings do).
        """
        thigh, shank = self.legs[:, 0], self.legs[:, 1]
        reach = np.sqrt(thigh ** 2 + shank ** 2 + 2 * thigh * shank * np.cos(self.stand_knee))
        hip = self.offsets[[JOINT_INDEX['left_hip'], JOINT_INDEX['right_hip']]]
        lateral = np.abs(np.abs(hip[:, 1]) - self.stance_width / 2)
        drop = np.sqrt(reach ** 2 - lateral ** 2) - hip[:, 2]
        return float(self.ankle_height + drop.min())


def _jitter(rng: np.random.Generator, sigma: float) -> float:
    return float(np.exp(rng.normal(0.0, sigma)))


def sample_body(rng: np.random.Generator) -> Body:
    """Draw one adult: statures 1.50-1.95 m, proportions, asymmetry, handedness and walking style.

    Speed and cadence are drawn together through step length, which grows with speed less than
    linearly (about v^0.7): cadence stays near 100-120 steps/min over indoor speeds 0.8-1.5 m/s.
    """
    if not isinstance(rng, np.random.Generator):
        raise ValueError('rng must be a numpy.random.Generator')
    female = rng.random() < 0.5
    stature = float(np.clip(rng.normal(1.63 if female else 1.76, 0.07), 1.50, 1.95))
    group = {name: rng.normal(0.0, 0.025) for name in _GROUPS}
    group['trunk'] = -0.6 * group['leg'] + rng.normal(0.0, 0.015)  # stature is fixed
    group['width'] = rng.normal(-0.03 if female else 0.03, 0.04)
    shared = {}
    for child, ratio in _RATIOS.items():
        base = child.split('_')[-1]
        if base in shared:
            continue
        factor = sum(g for name, g in group.items() if base in _GROUPS[name])
        shared[base] = ratio * stature * float(np.exp(factor + rng.normal(0.0, 0.015)))
    lengths = np.zeros(len(BONES))
    for child in _RATIOS:
        base = child.split('_')[-1]
        asymmetry = np.clip(rng.normal(0.0, 0.002), -0.006, 0.006) if '_' in child else 0.0
        lengths[_bone_index(child)] = shared[base] + asymmetry

    speed = float(np.clip(rng.normal(1.18, 0.13) * np.sqrt(stature / 1.7), 0.8, 1.5))
    step = stature * float(np.clip(0.43 * (speed / 1.25) ** 0.7 * _jitter(rng, 0.04), 0.36, 0.46))
    cadence = float(np.clip(60.0 * speed / step, 95.0, 125.0))
    speed = float(np.clip(cadence * step / 60.0, 0.8, 1.5))  # where the cadence clip bound
    ankle = 0.042 * stature * _jitter(rng, 0.05)
    return Body(
        stature=stature,
        bone_lengths=lengths,
        ankle_height=ankle,
        toe_height=0.016 * stature * _jitter(rng, 0.1),
        handedness='left' if rng.random() < 0.1 else 'right',
        walk_speed=speed,
        cadence=cadence,
        swing=float(np.clip(rng.normal(0.8, 0.02), 0.74, 0.86)),
        stance_width=float(np.clip(rng.normal(0.17, 0.03) * stature / 1.7, 0.10, 0.26)),
        step_width=float(np.clip(rng.normal(0.10, 0.02), 0.05, 0.16)),
        toe_out=float(np.clip(rng.normal(0.12, 0.05), 0.0, 0.3)),
        arm_swing=float(np.clip(rng.normal(0.36, 0.07), 0.22, 0.5)),
        arm_abduction=float(np.clip(rng.normal(0.09, 0.03), 0.03, 0.16)),
        elbow_bend=float(np.clip(rng.normal(0.25, 0.08), 0.08, 0.45)),
        trunk_lean=float(np.clip(rng.normal(0.05, 0.03), -0.02, 0.12)),
        head_pitch=float(np.clip(rng.normal(0.05, 0.06), -0.08, 0.2)),
        fidget=float(np.clip(_jitter(rng, 0.3), 0.5, 1.8)),
        stoop=float(rng.random()),
    )
