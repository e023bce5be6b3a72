"""A motion-capture skeleton mapped onto SMPL-22 by its joint names, and user joint maps.

Mocap tools name the same joints differently: Mixamo, Vicon, Noitom, Rokoko and the CMU BVH
conversions say `LeftUpLeg`, `LeftLeg`, `LeftFoot`, `LeftToeBase`, `LeftShoulder` (the clavicle)
and `LeftArm`; Xsens MVN's BVH says `LeftHip`, `LeftKnee`, `LeftAnkle`, `LeftToe`, `LeftCollar` and
`LeftShoulder` (the shoulder itself); OptiTrack Motive `LThigh`, `LShin`, `LUArm`, `LFArm`;
3ds Max Biped `Bip01 L Thigh`, `Bip01 L Calf`, `Bip01 L UpperArm`; Character Creator / iClone
`CC_Base_L_Thigh`; Unreal `thigh_l`, `calf_l`, `ball_l`; MVN segments `LeftUpperLeg`. A name is
read as (side, body part): namespace and rig prefixes are dropped (`mixamorig:`, `CC_Base_`,
`Bip01`, a prefix every joint shares such as `Skeleton001_`), the side is found at either end in
any spelling (`Left`, `L_`, `l`, `_r`, ...), and the part is compared ignoring case and separators
(skeleton._spelling_key). Each SMPL joint takes the first part of its list that the file has and
no other SMPL joint took, so `LeftShoulder` is the collar where a `LeftArm` is the shoulder and the
shoulder where a `LeftCollar` is the collar.

The three SMPL spine joints come from the file's own chain of joints between the pelvis and the
neck: copied one to one when it has exactly three (the counterpart of SMPL's), otherwise placed at
SMPL's fractions of the pelvis-to-neck height by blends of the two chain joints bracketing each
(skeleton._spine_rules, as the named layouts do), with the chain's fractions measured on the
file's own skeleton. The result is an ordinary skeleton.JointLayout.

A joint map (YAML) names the file's joint, or a blend of its joints, for any SMPL joint:

    left_foot: LeftFoot_end              # the file's joint (an End Site: its joint + '_end')
    spine2: {Spine1: 0.5, Spine2: 0.5}   # a blend: positive weights summing to 1
"""

import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import yaml

from p2r_ros.core.mocap.errors import MocapError
from p2r_ros.core.skeleton import (
    JOINT_NAMES,
    JointLayout,
    JointRule,
    _spelling_key,
    _spine_rules,
    layout_from_names,
)

# Body parts in the order they are tried for each SMPL joint, as _spelling_key spells them. A
# joint is processed after the joints listed before it here, so that a part two SMPL joints may
# name ('shoulder', 'foot', 'hand') goes to the one it means in this file.
TRUNK_PARTS: dict[str, tuple[str, ...]] = {
    'pelvis': ('hips', 'hip', 'pelvis'),
    'neck': ('neck', 'neck01', 'necktwist01', 'lowerneck'),
    'head': ('head',),
}
LIMB_PARTS: dict[str, tuple[str, ...]] = {
    'shoulder': ('upperarm', 'uparm', 'uarm', 'arm', 'humerus', 'shoulder'),
    'collar': ('collar', 'clavicle', 'shoulder'),
    'elbow': ('forearm', 'lowerarm', 'lowarm', 'farm', 'elbow'),
    'wrist': ('wrist', 'hand'),
    'hip': ('upleg', 'upperleg', 'thigh', 'femur', 'hip'),
    'knee': ('knee', 'leg', 'lowerleg', 'lowleg', 'shin', 'calf', 'tibia'),
    'ankle': ('ankle', 'foot'),
    'foot': ('toebase', 'toe', 'toes', 'ball', 'toe0', 'foot'),
}
SCHEMES = ('Mixamo', 'Vicon', 'Noitom Axis / Perception Neuron', 'Rokoko', 'CMU BVH',
           'Xsens MVN BVH', 'OptiTrack Motive', '3ds Max Biped (Bip01)',
           'Character Creator (CC_Base_)', 'Unreal', 'SMPL', 'Xsens MVNX segments')

_NAMESPACE = re.compile(r'^.*:')
_RIG_PREFIX = re.compile(r'^(?:cc_base_|bip0*1(?:[\s_]+|$))', re.IGNORECASE)
_SIDE_PATTERNS = (
    re.compile(r'^(?P<side>left|right)[\s_\-.]*(?P<part>.+)$', re.IGNORECASE),
    re.compile(r'^(?P<side>[lr])[\s_\-.]+(?P<part>.+)$', re.IGNORECASE),
    re.compile(r'^(?P<side>[LR])(?P<part>[A-Z].*)$'),
    re.compile(r'^(?P<part>.+?)[\s_\-.]*(?P<side>left|right)$', re.IGNORECASE),
    re.compile(r'^(?P<part>.+?)[\s_\-.]+(?P<side>[lr])$', re.IGNORECASE),
)
# A chain joint this close to the one below it (as a share of pelvis -> neck) is the same point:
# CMU's LowerBack sits on its Hips.
_SAME_POINT = 0.02


def read_name(name: str, prefix: str = '') -> tuple[str | None, str]:
    """(side 'left' / 'right' / None, body part key) of a joint name; `prefix` is dropped first."""
    rest = _RIG_PREFIX.sub('', _NAMESPACE.sub('', name).removeprefix(prefix))
    for pattern in _SIDE_PATTERNS:
        match = pattern.match(rest)
        if match:
            side = match['side'].lower()
            return ('left' if side.startswith('l') else 'right'), _spelling_key(match['part'])
    return None, _spelling_key(rest)


def _shared_prefix(names: Sequence[str]) -> str:
    """The prefix ending in '_' or a space that every name has beyond (`Skeleton001_`), or ''."""
    stripped = [_RIG_PREFIX.sub('', _NAMESPACE.sub('', n)) for n in names]
    if len(stripped) < 2:
        return ''
    first, last = min(stripped), max(stripped)
    k = 0
    while k < min(len(first), len(last)) and first[k] == last[k]:
        k += 1
    cut = max(first.rfind('_', 0, k), first.rfind(' ', 0, k))
    return first[:cut + 1] if cut >= 0 else ''


def skeleton_layout(
    names: Sequence[str],
    parents: Sequence[int],
    sample: np.ndarray,
    joint_map: Mapping[str, str | Mapping[str, float]] | None = None,
    source: str = 'the file',
) -> JointLayout:
    """A JointLayout over the file's joints `names` (with `parents`, -1 for roots), from
    `sample` (S, J, 3) positions of every joint on a few frames (for the spine chain).

    Joints named in `joint_map` take its rules; the rest are found by name. A MocapError names
    the SMPL joints that could not be mapped and the file's joints.
    """
    names = tuple(names)
    prefix = _shared_prefix([n for n in names])
    read = [read_name(n, prefix) for n in names]
    taken: set[int] = set()
    copies: dict[str, int] = {}
    for joint, parts in TRUNK_PARTS.items():
        _take(copies, taken, joint, None, parts, read)
    for side in ('left', 'right'):
        for limb, parts in LIMB_PARTS.items():
            _take(copies, taken, f'{side}_{limb}', side, parts, read)
        ankle = copies.get(f'{side}_ankle')
        children = [k for k, p in enumerate(parents) if p == ankle]
        if f'{side}_foot' not in copies and ankle is not None and len(children) == 1:
            copies[f'{side}_foot'] = children[0]  # a foot that ends in its End Site or one toe
    rules: dict[str, JointRule] = {j: JointRule((names[k],), (1.0,)) for j, k in copies.items()}
    rules.update(_resolve_map(joint_map or {}, names, source))
    if not all(f'spine{k}' in rules for k in (1, 2, 3)) and 'pelvis' in rules and 'neck' in rules:
        chain = _spine_chain(names, parents, sample, _main(rules['pelvis']), _main(rules['neck']))
        for joint, rule in chain.items():
            rules.setdefault(joint, rule)
    missing = [j for j in JOINT_NAMES if j not in rules]
    if missing:
        raise MocapError(f'{source}: no joint for SMPL-22 {", ".join(missing)} among its joints '
                         f'({", ".join(names)}); name them in a --joint-map YAML file')
    used = {s for rule in rules.values() for s in rule.sources}
    return JointLayout('mocap', tuple(n for n in names if n in used),
                       tuple(rules[j] for j in JOINT_NAMES))


def _take(copies: dict[str, int], taken: set[int], joint: str, side: str | None,
          parts: tuple[str, ...], read: list[tuple[str | None, str]]) -> None:
    """Give `joint` the file's first joint, in `parts` order, of that side and part not taken."""
    for part in parts:
        for k, (s, key) in enumerate(read):
            if s == side and key == part and k not in taken:
                copies[joint] = k
                taken.add(k)
                return


def _main(rule: JointRule) -> str:
    """The source with the largest weight: a blended pelvis or neck anchors the chain there."""
    return rule.sources[int(np.argmax(rule.weights))]


def _spine_chain(names: tuple[str, ...], parents: Sequence[int], sample: np.ndarray,
                 pelvis: str, neck: str) -> dict[str, JointRule]:
    """SMPL spine1..3 from the joints on the hierarchy path from the pelvis up to the neck."""
    index = {n: k for k, n in enumerate(names)}
    below_neck = []
    k = parents[index[neck]]
    while k >= 0:
        below_neck.append(k)
        k = parents[k]
    pelvis_line = set()
    k = index[pelvis]
    while k >= 0:
        pelvis_line.add(k)
        k = parents[k]
    # The chain: the neck's ancestors below the first one the pelvis shares (its own or the
    # pelvis itself), lowest first.
    between = []
    for k in below_neck:
        if k in pelvis_line:
            break
        between.append(k)
    between.reverse()
    base, top = sample[:, index[pelvis]], sample[:, index[neck]]
    axis = top - base
    height = np.linalg.norm(axis, axis=-1)
    if not (height > 0).all():
        return {}
    chain = [(pelvis, 0.0)]
    for k in between:
        fraction = float(np.median(np.einsum('si,si->s', sample[:, k] - base, axis) / height ** 2))
        if chain[-1][1] + _SAME_POINT < fraction < 1.0 - _SAME_POINT:
            chain.append((names[k], fraction))
    if len(chain) == 4:
        return {f'spine{k}': JointRule((chain[k][0],), (1.0,)) for k in (1, 2, 3)}
    return _spine_rules([*chain, (neck, 1.0)])


def segment_layout(labels: Sequence[str],
                   joint_map: Mapping[str, str | Mapping[str, float]] | None = None,
                   source: str = 'the file') -> JointLayout:
    """The layout of MVN segments (skeleton's xsens23, matched by name), `joint_map` over it."""
    labels = tuple(labels)
    try:
        base = layout_from_names(labels)
    except ValueError:
        base = None
    overrides = _resolve_map(joint_map or {}, labels, source)
    if base is None and len(overrides) < len(JOINT_NAMES):
        raise MocapError(f'{source}: its segments ({", ".join(labels)}) are not the MVN body '
                         f'segments; name a segment for every SMPL-22 joint in a --joint-map YAML '
                         f'file')
    rules = [overrides.get(j, base.rules[i] if base else None) for i, j in enumerate(JOINT_NAMES)]
    return JointLayout('mvnx', labels, tuple(rules))


def load_joint_map(path: str | Path) -> dict[str, str | dict[str, float]]:
    """A joint map YAML file: SMPL-22 joint -> the file's joint name, or {joint: weight, ...}."""
    path = Path(path)
    if not path.is_file():
        raise MocapError(f'joint map {path} not found')
    try:
        loaded = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise MocapError(f'joint map {path} is not valid YAML: {" ".join(str(error).split())}'
                         ) from None
    if not isinstance(loaded, dict) or not loaded:
        raise MocapError(f'joint map {path} must map SMPL-22 joint names to the file\'s joints, '
                         f'e.g. "left_foot: LeftToe"')
    return loaded


def _resolve_map(joint_map: Mapping[str, object], names: tuple[str, ...], source: str
                 ) -> dict[str, JointRule]:
    """The joint map's rules over the file's `names`: exact, else ignoring case, separators and
    a namespace ('LeftLeg' is 'mixamorig:LeftLeg').
    """
    canonical = {_spelling_key(j): j for j in JOINT_NAMES}
    spelled = {_spelling_key(_NAMESPACE.sub('', n)): n for n in names}
    spelled.update({_spelling_key(n): n for n in names})
    rules = {}
    for key, value in joint_map.items():
        joint = canonical.get(_spelling_key(str(key)))
        if joint is None:
            raise MocapError(f'joint map: {key!r} is not an SMPL-22 joint (they are: '
                             f'{", ".join(JOINT_NAMES)})')
        if isinstance(value, str):
            value = {value: 1.0}
        if not isinstance(value, Mapping) or not value:
            raise MocapError(f'joint map: {key} must be a joint name or a blend '
                             f'{{joint: weight, ...}}, got {value!r}')
        sources = []
        for name in value:
            found = str(name) if str(name) in names else spelled.get(_spelling_key(str(name)))
            if found is None:
                raise MocapError(f'joint map: {key}: {source} has no joint {name!r} (its joints: '
                                 f'{", ".join(names)})')
            sources.append(found)
        try:
            rules[joint] = JointRule(tuple(sources), tuple(float(w) for w in value.values()))
        except (TypeError, ValueError) as error:
            raise MocapError(f'joint map: {key}: {error}') from None
    return rules
