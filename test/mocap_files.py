"""Mocap files written from SMPL-22 joints, as the tools the readers serve would name them.

`write_bvh` turns (T, 22, 3) REP 103 joints into a BVH file whose forward kinematics give the same
joints back: the SMPL tree under a tool's joint names, frame 0 as the rest pose, each joint's
rotation turning its bone from frame 0's direction to the current one. A joint with several
children orients its first one; each other child hangs from a zero-offset helper joint of its own
(as CMU's LHipJoint does), so every bone is reproduced exactly (the bundled HDM05 and CMU 02 clips
keep their bone lengths to 0.002 mm). `mode='positions'` also writes position channels on every
joint (each joint's translation in its parent's frame), as some exporters do. Units, up axis,
handedness, floor and channel order are chosen per file. `write_mvnx` writes MVN segment
positions whose xsens23 blends give the SMPL spine back.
"""

from pathlib import Path

import numpy as np

from p2r_ros.core.skeleton import JOINT_NAMES, PARENTS, get_layout

AXES = {('y', 'right'): ((0, 0, 1), (1, 0, 0), (0, 1, 0)),
        ('y', 'left'): ((0, 0, 1), (-1, 0, 0), (0, 1, 0)),
        ('z', 'right'): ((1, 0, 0), (0, 1, 0), (0, 0, 1)),
        ('z', 'left'): ((1, 0, 0), (0, -1, 0), (0, 0, 1))}
UNITS = {'m': 1.0, 'cm': 0.01, 'mm': 0.001, 'inch': 0.0254, 'cmu': 0.0254 / 0.45}


def _names(pelvis, spine, neck, head, limbs, side_words=('Left', 'Right')):
    """A scheme's 22 names: limbs are '{S}' templates (the side word) in SMPL limb order."""
    out = {'pelvis': pelvis, 'spine1': spine[0], 'spine2': spine[1], 'spine3': spine[2],
           'neck': neck, 'head': head}
    for side, word in zip(('left', 'right'), side_words, strict=True):
        for limb, template in limbs.items():
            out[f'{side}_{limb}'] = template and template.format(S=word)
    return out


_MIXAMO_LIMBS = dict(hip='{S}UpLeg', knee='{S}Leg', ankle='{S}Foot', foot='{S}ToeBase',
                     collar='{S}Shoulder', shoulder='{S}Arm', elbow='{S}ForeArm', wrist='{S}Hand')
# name table, units, up axis, handedness, rotation order, helper names {child: helper}
SCHEMES = {
    'mixamo': dict(names={k: f'mixamorig:{v}' for k, v in _names(
        'Hips', ('Spine', 'Spine1', 'Spine2'), 'Neck', 'Head', _MIXAMO_LIMBS).items()},
        units='cm', up='y', hand='right', order='ZXY'),
    'vicon': dict(names=_names('Hips', ('Spine', 'Spine1', 'Spine2'), 'Neck', 'Head', _MIXAMO_LIMBS),
                  units='mm', up='y', hand='right', order='ZYX'),
    'noitom': dict(names=_names('Hips', ('Spine', 'Spine1', 'Spine2'), 'Neck', 'Head',
                                {**_MIXAMO_LIMBS, 'foot': None}),
                   units='cm', up='y', hand='right', order='YXZ'),
    'rokoko': dict(names=_names('Hips', ('Spine1', 'Spine2', 'Spine3'), 'Neck', 'Head', dict(
        hip='{S}Thigh', knee='{S}Shin', ankle='{S}Foot', foot='{S}Toe', collar='{S}Shoulder',
        shoulder='{S}Arm', elbow='{S}ForeArm', wrist='{S}Hand')), units='cm', up='y', hand='right',
        order='XYZ'),
    'cmu': dict(names=_names('Hips', ('LowerBack', 'Spine', 'Spine1'), 'Neck', 'Head', _MIXAMO_LIMBS),
                units='cmu', up='y', hand='right', order='ZYX',
                helpers={'left_hip': 'LHipJoint', 'right_hip': 'RHipJoint'}),
    'xsens': dict(names=_names('Hips', ('Chest', 'Chest2', 'Chest3'), 'Neck', 'Head', dict(
        hip='{S}Hip', knee='{S}Knee', ankle='{S}Ankle', foot='{S}Toe', collar='{S}Collar',
        shoulder='{S}Shoulder', elbow='{S}Elbow', wrist='{S}Wrist')), units='cm', up='y',
        hand='right', order='YZX'),
    'motive': dict(names={k: f'Skeleton001_{v}' for k, v in _names(
        'Hip', ('Ab', 'Chest', 'Chest2'), 'Neck', 'Head', dict(
            hip='{S}Thigh', knee='{S}Shin', ankle='{S}Foot', foot='{S}Toe', collar='{S}Shoulder',
            shoulder='{S}UArm', elbow='{S}FArm', wrist='{S}Hand'), side_words=('L', 'R')).items()},
        units='m', up='y', hand='right', order='ZXY'),
    'bip01': dict(names={k: f'Bip01 {v}' for k, v in _names(
        'Pelvis', ('Spine', 'Spine1', 'Spine2'), 'Neck', 'Head', dict(
            hip='{S} Thigh', knee='{S} Calf', ankle='{S} Foot', foot='{S} Toe0',
            collar='{S} Clavicle', shoulder='{S} UpperArm', elbow='{S} Forearm',
            wrist='{S} Hand'), side_words=('L', 'R')).items()},
        units='inch', up='z', hand='right', order='XZY', root='Bip01'),
    'cc_base': dict(names={k: f'CC_Base_{v}' for k, v in _names(
        'Hip', ('Waist', 'Spine01', 'Spine02'), 'NeckTwist01', 'Head', dict(
            hip='{S}_Thigh', knee='{S}_Calf', ankle='{S}_Foot', foot='{S}_ToeBase',
            collar='{S}_Clavicle', shoulder='{S}_Upperarm', elbow='{S}_Forearm',
            wrist='{S}_Hand'), side_words=('L', 'R')).items()},
        units='cm', up='y', hand='right', order='ZXY'),
    'unreal': dict(names=_names('pelvis', ('spine_01', 'spine_02', 'spine_03'), 'neck_01', 'head', dict(
        hip='thigh_{S}', knee='calf_{S}', ankle='foot_{S}', foot='ball_{S}', collar='clavicle_{S}',
        shoulder='upperarm_{S}', elbow='lowerarm_{S}', wrist='hand_{S}'), side_words=('l', 'r')),
        units='cm', up='z', hand='left', order='XYZ'),
    'smpl': dict(names=_names('Pelvis', ('Spine1', 'Spine2', 'Spine3'), 'Neck', 'Head', dict(
        hip='{S}_Hip', knee='{S}_Knee', ankle='{S}_Ankle', foot='{S}_Foot', collar='{S}_Collar',
        shoulder='{S}_Shoulder', elbow='{S}_Elbow', wrist='{S}_Wrist'), side_words=('L', 'R')),
        units='m', up='y', hand='right', order='ZYX'),
}


def to_file_axes(joints, units='m', up='z', hand='right', lift=0.0):
    """REP 103 metres -> a file's axes and units; `lift` (m) moves the file's zero down."""
    matrix = np.array(AXES[up, hand], dtype=np.float64)
    shifted = np.asarray(joints, dtype=np.float64) + np.array([0.0, 0.0, lift])
    return np.einsum('ji,tkj->tki', matrix, shifted) / UNITS[units]


def _matrix(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros(angle.shape + (3, 3))
    i, j = {0: (1, 2), 1: (2, 0), 2: (0, 1)}[axis]
    m[..., axis, axis] = 1.0
    m[..., i, i], m[..., i, j], m[..., j, i], m[..., j, j] = c, -s, s, c
    return m


def euler(rotation, order):
    """(T, 3) angles (rad) a, b, c with rotation = R_order[0](a) R_order[1](b) R_order[2](c)."""
    i, j, k = ('XYZ'.index(a) for a in order)
    sign = 1.0 if (j - i) % 3 == 1 else -1.0  # cyclic orders (XYZ, YZX, ZXY) or not
    r = rotation
    b = np.arcsin(np.clip(sign * r[:, i, k], -1.0, 1.0))
    a = np.arctan2(-sign * r[:, j, k], r[:, k, k])
    c = np.arctan2(-sign * r[:, i, j], r[:, i, i])
    angles = np.stack([a, b, c], axis=1)
    rebuilt = _matrix(i, a) @ _matrix(j, b) @ _matrix(k, c)
    assert np.allclose(rebuilt, rotation, atol=1e-9), 'Euler decomposition does not rebuild'
    return angles


def _frame(u):
    """(T, 3, 3) rotations whose first column is the unit vectors u (T, 3)."""
    ref = np.eye(3)[np.argmin(np.abs(u), axis=1)]
    v = np.cross(u, ref)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return np.stack([u, v, np.cross(u, v)], axis=2)


def write_bvh(path, joints, fps=30.0, scheme='mixamo', units=None, up=None, hand=None, order=None,
              lift=0.0, mode='rotations', extra_spine=0):
    """Write SMPL-22 REP 103 joints (T, 22, 3) as a BVH in a tool's names; returns the path.

    `extra_spine` adds that many joints on the spine3 -> neck bone (a longer spine chain).
    """
    spec = SCHEMES[scheme]
    units, up = units or spec['units'], up or spec['up']
    hand, order = hand or spec['hand'], order or spec['order']
    names = spec['names']
    positions = to_file_axes(joints, units, up, hand, lift)
    # Nodes: (name, parent node, position (T, 3), is_end); SMPL joints first, as their tree.
    nodes = []
    node_of = {}
    # Each joint's children, the one on the trunk (spine, neck) first: it is the one the joint's
    # rotation orients, as in the tools' rigs; the legs and collars hang from helpers.
    children = {k: sorted((c for c, p in enumerate(PARENTS) if p == k),
                          key=lambda c: not JOINT_NAMES[c].startswith(('spine', 'neck')))
                for k in range(len(JOINT_NAMES))}
    root = spec.get('root')
    if root:
        nodes.append((root, -1, positions[:, 0], False))

    def add(k, parent):
        joint = JOINT_NAMES[k]
        name = names[joint]
        if name is None:  # a tool without this joint: its position is the parent's End Site
            nodes.append((None, parent, positions[:, k], True))
            return
        if k == JOINT_NAMES.index('neck') and extra_spine:
            below, above = positions[:, PARENTS[k]], positions[:, k]
            for e in range(extra_spine):
                share = (e + 1) / (extra_spine + 1)
                nodes.append((f'Chest{e + 4}', parent, below + share * (above - below), False))
                parent = len(nodes) - 1
        nodes.append((name, parent, positions[:, k], False))
        node_of[k] = len(nodes) - 1
        mine = node_of[k]
        for n, child in enumerate(children[k]):
            if n == 0:
                add(child, mine)
            else:
                helper = spec.get('helpers', {}).get(JOINT_NAMES[child], f'{names[JOINT_NAMES[child]]}Root')
                nodes.append((helper, mine, positions[:, k], False))
                add(child, len(nodes) - 1)
        if not children[k]:
            tip = positions[:, k] - positions[:, PARENTS[k]]
            nodes.append((None, mine, positions[:, k] + 0.3 * tip, True))

    add(0, 0 if root else -1)
    _write(path, nodes, fps, order, mode)
    return Path(path)


def _write(path, nodes, fps, order, mode):
    count = len(nodes[0][2])
    kids = {k: [c for c, node in enumerate(nodes) if node[1] == k] for k in range(len(nodes))}
    rest = {}
    rotation = {}
    for k, (_, parent, position, _) in enumerate(nodes):
        rest[k] = position[0] - (nodes[parent][2][0] if parent >= 0 else 0.0)
    motion = []  # per node: its (T, C) channel values
    for k, (_, parent, position, end) in enumerate(nodes):
        if end:
            continue
        parent_rotation = rotation[parent] if parent >= 0 else np.broadcast_to(np.eye(3), (count, 3, 3))
        movers = [c for c in kids[k] if np.linalg.norm(rest[c]) > 1e-9]
        if not movers:
            rotation[k] = parent_rotation
        else:
            child = movers[0]
            bone = nodes[child][2] - position
            start = _frame(np.broadcast_to(rest[child] / np.linalg.norm(rest[child]), (count, 3)))
            now = _frame(bone / np.linalg.norm(bone, axis=1, keepdims=True))
            rotation[k] = now @ np.swapaxes(start, 1, 2)
        local = np.swapaxes(parent_rotation, 1, 2) @ rotation[k]
        angles = np.degrees(euler(local, order))
        if parent < 0:
            motion.append(np.concatenate([position, angles], axis=1))
        elif mode == 'positions':
            moved = np.einsum('tji,tj->ti', parent_rotation, position - nodes[parent][2])
            motion.append(np.concatenate([moved, angles], axis=1))
        else:
            motion.append(angles)
    lines = ['HIERARCHY']
    rot = ' '.join(f'{a}rotation' for a in order)

    def block(k, depth):
        name, parent, _, end = nodes[k]
        pad = '  ' * depth
        head = 'End Site' if end else (f'ROOT {name}' if parent < 0 else f'JOINT {name}')
        lines.append(f'{pad}{head}')
        lines.append(f'{pad}{{')
        lines.append(f'{pad}  OFFSET ' + ' '.join(f'{v:.6f}' for v in rest[k]))
        if not end:
            moves = parent < 0 or mode == 'positions'
            channels = f'6 Xposition Yposition Zposition {rot}' if moves else f'3 {rot}'
            lines.append(f'{pad}  CHANNELS {channels}')
        for child in kids[k]:
            block(child, depth + 1)
        lines.append(f'{pad}}}')

    block(0, 0)
    lines += ['MOTION', f'Frames: {count}', f'Frame Time: {1.0 / fps:.7f}']
    values = np.concatenate(motion, axis=1)
    lines += [' '.join(f'{v:.6f}' for v in row) for row in values]
    Path(path).write_text('\n'.join(lines) + '\n')


def mvn_segments(joints):
    """(T, 23, 3) MVN segment positions (xsens23 order) whose xsens23 rules give `joints` back."""
    layout = get_layout('xsens23')
    w = layout.weight_matrix
    names = layout.joint_names
    start = np.zeros(joints.shape[:1] + (len(names), 3))
    pelvis, neck = joints[:, JOINT_NAMES.index('pelvis')], joints[:, JOINT_NAMES.index('neck')]
    for s, fraction in (('l5', 0.12), ('l3', 0.25), ('t12', 0.46), ('t8', 0.64)):
        start[:, names.index(s)] = pelvis + fraction * (neck - pelvis)
    correction = np.linalg.pinv(w) @ (joints - w @ start)
    return start + correction


def write_mvnx(path, joints, fps=60.0, frame_types=('identity', 'tpose'), gap_after=None):
    """An MVNX (version 4) with the segments of `joints` (T, 22, 3), metres, z up, floor z = 0;
    a few calibration frames first, and optionally a dropped frame after index `gap_after`.
    """
    labels = ('Pelvis', 'L5', 'L3', 'T12', 'T8', 'Neck', 'Head', 'RightShoulder', 'RightUpperArm',
              'RightForeArm', 'RightHand', 'LeftShoulder', 'LeftUpperArm', 'LeftForeArm',
              'LeftHand', 'RightUpperLeg', 'RightLowerLeg', 'RightFoot', 'RightToe',
              'LeftUpperLeg', 'LeftLowerLeg', 'LeftFoot', 'LeftToe')
    segments = mvn_segments(np.asarray(joints, dtype=np.float64))
    out = ['<?xml version="1.0" encoding="UTF-8" standalone="yes"?>',
           '<mvnx version="4" xmlns="http://www.xsens.com/mvn/mvnx">',
           '<mvn version="2022.0.0" build="test"/>', '<comment></comment>',
           f'<subject label="test" frameRate="{fps:g}" segmentCount="23" configuration="FullBody">',
           '<segments>']
    out += [f'<segment label="{label}" id="{k + 1}"><points><point label="p"><pos_b>0 0 0</pos_b>'
            f'</point></points></segment>' for k, label in enumerate(labels)]
    out += ['</segments>', '<frames segmentCount="23">']
    for kind in frame_types:
        out.append(f'<frame time="0" tc="" ms="" type="{kind}"><orientation>'
                   + ' '.join(['1 0 0 0'] * 23) + '</orientation><position>'
                   + ' '.join(['0 0 0'] * 23) + '</position></frame>')
    index = 0
    for frame in segments:
        out.append(f'<frame time="{round(index * 1000 / fps)}" index="{index}" tc="" ms="" '
                   f'type="normal"><orientation>' + ' '.join(['1 0 0 0'] * 23)
                   + '</orientation><position>' + ' '.join(f'{v:.6f}' for v in frame.ravel())
                   + '</position><velocity>' + ' '.join(['0 0 0'] * 23) + '</velocity></frame>')
        index += 2 if gap_after is not None and index == gap_after else 1
    out += ['</frames>', '</subject>', '</mvnx>']
    Path(path).write_text('\n'.join(out) + '\n')
    return Path(path)
