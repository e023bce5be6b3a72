"""BVH files: real clips written in each tool's naming come back as the same joints (1 mm); FK of
every channel and rotation order, position channels and End Sites; one clear error per fault."""

from pathlib import Path

import numpy as np
import pytest
from mocap_files import SCHEMES, write_bvh

from p2r_ros.core.mocap.bvh import read_bvh
from p2r_ros.core.mocap.errors import MocapError
from p2r_ros.core.mocap.recording import load_bvh
from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.core.trajectory import Trajectory

REAL = Path(__file__).resolve().parents[2] / 'examples' / 'real_motion'
CLIPS = ('hdm05_bd_squat1Reps_001', 'hdm05_tr_lieDownFloor_019', 'cmu_02_01')
MM = 1e-3


def _clip(name: str) -> np.ndarray:
    with np.load(REAL / f'{name}.npz') as archive:
        return archive['joints'].astype(np.float64)


@pytest.mark.parametrize('mode', ['rotations', 'positions'])
@pytest.mark.parametrize('scheme', sorted(SCHEMES))
def test_a_real_clip_in_each_naming_scheme_comes_back_within_a_millimetre(tmp_path, scheme, mode):
    joints = _clip('hdm05_bk_grabHighR_005')
    path = write_bvh(tmp_path / f'{scheme}.bvh', joints, fps=30.0, scheme=scheme, mode=mode)
    traj = Trajectory.from_bvh(path)
    assert traj.mask.all() and len(traj) == len(joints)
    np.testing.assert_allclose(traj.joints, joints, atol=MM)
    assert traj.timestamps_ns[1] == 33_333_333  # "Frame Time: 0.0333333" is 30 Hz


@pytest.mark.parametrize('clip', CLIPS)
def test_lying_squatting_and_walking_clips_come_back(tmp_path, clip):
    joints = _clip(clip)
    traj = Trajectory.from_bvh(write_bvh(tmp_path / 'c.bvh', joints, scheme='mixamo'))
    np.testing.assert_allclose(traj.joints, joints, atol=MM)


def _euler(order: str, angles_deg) -> np.ndarray:
    """R_order[0] R_order[1] R_order[2], built from explicit matrices."""
    out = np.eye(3)
    for axis, angle in zip(order, np.radians(angles_deg), strict=True):
        c, s = np.cos(angle), np.sin(angle)
        m = {'X': [[1, 0, 0], [0, c, -s], [0, s, c]], 'Y': [[c, 0, s], [0, 1, 0], [-s, 0, c]],
             'Z': [[c, -s, 0], [s, c, 0], [0, 0, 1]]}[axis]
        out = out @ np.array(m)
    return out


ORDERS = ('XYZ', 'XZY', 'YXZ', 'YZX', 'ZXY', 'ZYX')


@pytest.mark.parametrize('order', ORDERS)
def test_every_rotation_order_is_intrinsic_in_the_listed_order(tmp_path, order):
    """Root at (1, 2, 3) turned by the angles; a child 10 up turned again; its End Site 5 along x."""
    channels = ' '.join(f'{a}rotation' for a in order)
    (tmp_path / 'o.bvh').write_text(
        'HIERARCHY\nROOT Hips\n{\n OFFSET 0 0 0\n'
        f' CHANNELS 6 Xposition Yposition Zposition {channels}\n'
        f' JOINT Spine\n {{\n  OFFSET 0 10 0\n  CHANNELS 3 {channels}\n'
        '  End Site\n  {\n   OFFSET 5 0 0\n  }\n }\n}\n'
        'MOTION\nFrames: 1\nFrame Time: 0.01\n1 2 3 30 -45 60 10 20 -70\n')
    clip = read_bvh(tmp_path / 'o.bvh')
    got = clip.positions(clip.names)[0]
    root, child = _euler(order, (30, -45, 60)), _euler(order, (10, 20, -70))
    spine = np.array([1, 2, 3]) + root @ [0, 10, 0]
    np.testing.assert_allclose(got, [[1, 2, 3], spine, spine + root @ child @ [5, 0, 0]], atol=1e-9)
    assert clip.names == ('Hips', 'Spine', 'Spine_end')


def test_position_channels_replace_the_offset_on_their_axes_in_any_order(tmp_path):
    """A non-root joint with Zposition only (after its rotation): y and x keep the offset."""
    (tmp_path / 'p.bvh').write_text(
        'HIERARCHY\nROOT Root\n{\n OFFSET 9 9 9\n CHANNELS 3 Zrotation Yposition Xposition\n'
        ' JOINT Arm\n {\n  OFFSET 1 2 3\n  CHANNELS 2 Xrotation ZPOSITION\n'
        '  End Site { OFFSET 0 1 0 }\n }\n}\nMOTION\nFrames: 2\nFrame Time: 0.5\n'
        '90 5 4 0 7\n0 5 4 90 7\n')
    clip = read_bvh(tmp_path / 'p.bvh')
    got = clip.positions(['Root', 'Arm', 'Arm_end'])
    # Root: x 4, y 5 from its channels, z 9 from its offset; turned 90 degrees about z in frame 0.
    np.testing.assert_allclose(got[0], [[4, 5, 9], [4 - 2, 5 + 1, 9 + 7], [4 - 2 - 1, 5 + 1, 9 + 7]],
                               atol=1e-9)
    np.testing.assert_allclose(got[1], [[4, 5, 9], [5, 7, 16], [5, 7, 17]], atol=1e-9)


def test_several_roots_and_a_repeated_axis_are_read(tmp_path):
    (tmp_path / 'r.bvh').write_text(
        'HIERARCHY\nROOT A\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Xrotation Zrotation\n'
        ' End Site\n {\n OFFSET 1 0 0\n }\n}\nROOT B\n{\n OFFSET 0 0 1\n CHANNELS 0\n}\n'
        'MOTION\nFrames: 1\nFrame Time: 1\n45 0 45\n')
    clip = read_bvh(tmp_path / 'r.bvh')
    np.testing.assert_allclose(clip.positions(['A_end', 'B'])[0], [[0, 1, 0], [0, 0, 1]], atol=1e-9)


def test_a_foot_without_toes_ends_in_its_end_site_and_windows_line_ends_are_read(tmp_path):
    joints = _clip('hdm05_dg_squat1Reps_025')
    path = write_bvh(tmp_path / 'n.bvh', joints, scheme='noitom')
    path.write_bytes(path.read_bytes().replace(b'\n', b'\r\n'))
    recording = load_bvh(path)
    assert recording.layout.rule('left_foot').sources == ('LeftFoot_end',)
    np.testing.assert_allclose(recording.joints, joints, atol=MM)


def test_a_long_spine_is_blended_at_smpl_heights(tmp_path):
    """Five spine joints: SMPL's three are blends along the file's chain, not copies."""
    joints = _clip('hdm05_bd_squat1Reps_001')
    recording = load_bvh(write_bvh(tmp_path / 'x.bvh', joints, scheme='xsens', extra_spine=2))
    spine2 = recording.layout.rule('spine2')
    assert len(spine2.sources) == 2 and not spine2.is_copy
    others = [j for j in JOINT_INDEX if not j.startswith('spine')]
    np.testing.assert_allclose(recording.joints[:, [JOINT_INDEX[j] for j in others]],
                               joints[:, [JOINT_INDEX[j] for j in others]], atol=MM)
    trunk = recording.joints[:, JOINT_INDEX['neck']] - recording.joints[:, JOINT_INDEX['pelvis']]
    height = np.einsum('ti,ti->t', recording.joints[:, JOINT_INDEX['spine2']]
                       - recording.joints[:, JOINT_INDEX['pelvis']], trunk) / (trunk ** 2).sum(1)
    assert np.median(height) == pytest.approx(0.48, abs=0.03)


def test_a_long_file_reads_its_frame_rate_and_fps_overrides_it(tmp_path):
    joints = _clip('hdm05_mm_squat1Reps_037')
    path = write_bvh(tmp_path / 'f.bvh', joints, fps=120.0, scheme='vicon')
    assert load_bvh(path).fps == 120.0
    traj = Trajectory.from_bvh(path, fps=60.0)
    assert traj.timestamps_ns[2] == 33_333_333


def _good(tmp_path: Path) -> Path:
    return write_bvh(tmp_path / 'good.bvh', _clip('hdm05_bd_squat1Reps_001')[:20], scheme='mixamo')


def _edit(tmp_path: Path, edit) -> Path:
    lines = _good(tmp_path).read_text().split('\n')
    bad = tmp_path / 'bad.bvh'
    bad.write_text('\n'.join(edit(lines)))
    return bad


def _motion(lines):
    return lines.index('MOTION')


def _set(lines, k, text):
    lines = list(lines)
    lines[k] = text
    return lines


# (row id, edit of the good file's lines, the reason its one line must give)
MALFORMED = [
    ('empty', lambda ls: [], 'is empty'),
    ('not a bvh', lambda ls: ['<xml>'] + ls, "expected HIERARCHY, found '<xml>'"),
    ('truncated motion block', lambda ls: ls[:_motion(ls) + 3 + 12],
     'MOTION says 20 frames, the file holds 12: truncated?'),
    ('truncated last line', lambda ls: ls[:-2] + [' '.join(ls[-2].split()[:30])],
     'has 30 values, the hierarchy has 81 channels (the last line: truncated?)'),
    ('truncated hierarchy', lambda ls: ls[:20], 'the file ends inside the hierarchy'),
    ('wrong channel count', lambda ls: _set(ls, _motion(ls) + 5, ls[_motion(ls) + 5] + ' 0.5'),
     'frame 2 has 82 values, the hierarchy has 81 channels'),
    ('a NaN', lambda ls: _set(ls, _motion(ls) + 6, ls[_motion(ls) + 6].replace(' ', ' nan ', 1)
                              .rsplit(' ', 1)[0]), 'frame 3: mixamorig:Hips Yposition is nan'),
    ('not a number', lambda ls: _set(ls, _motion(ls) + 4, ls[_motion(ls) + 4].replace(' ', ' x1 ', 1)
                                     .rsplit(' ', 1)[0]), "frame 1: 'x1' is not a number"),
    ('channel count says 2 lists 3', lambda ls: _set(ls, 8, ls[8].replace('CHANNELS 3', 'CHANNELS 2')),
     'says 2 but lists 3'),
    ('unknown channel', lambda ls: [line.replace('Yrotation', 'Wrotation') for line in ls],
     "unknown channel 'Wrotation'"),
    ('frame time 0', lambda ls: _set(ls, _motion(ls) + 2, 'Frame Time: 0'),
     'Frame Time must be a positive number'),
    ('no frames', lambda ls: ls[:_motion(ls) + 1] + ['Frames: 0', 'Frame Time: 0.1'],
     'has no frames'),
    ('an unknown skeleton', lambda ls: [line.replace('Foot', 'Paw').replace('ToeBase', 'Claw')
                                        for line in ls],
     'no joint for SMPL-22 left_ankle, right_ankle'),
    ('repeated joint', lambda ls: [line.replace('JOINT mixamorig:RightUpLeg', 'JOINT mixamorig:LeftUpLeg')
                                   if line.strip() == 'JOINT mixamorig:RightUpLeg' else line for line in ls],
     "joint name 'mixamorig:LeftUpLeg' appears twice"),
    ('missing offset', lambda ls: [line for line in ls if 'OFFSET' not in line or '  ' * 3 not in line[:6]],
     'has no OFFSET'),
]


@pytest.mark.parametrize('edit, reason', [row[1:] for row in MALFORMED], ids=[r[0] for r in MALFORMED])
def test_a_malformed_file_gets_one_clear_line(tmp_path, edit, reason):
    path = _edit(tmp_path, edit)
    with pytest.raises(MocapError) as error:
        Trajectory.from_bvh(path)
    message = str(error.value)
    assert reason in message and '\n' not in message and str(path) in message, message


def test_an_error_names_the_line(tmp_path):
    path = _edit(tmp_path, MALFORMED[5][1])
    lines = path.read_text().split('\n')
    with pytest.raises(MocapError, match=rf'bad.bvh:{_motion(lines) + 6}: frame 2 has 82 values'):
        read_bvh(path)
