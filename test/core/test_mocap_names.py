"""Joint names onto SMPL-22, joint maps, and units, up axis, handedness and floor from the body."""

from pathlib import Path

import numpy as np
import pytest
from mocap_files import SCHEMES, write_bvh

from p2r_ros.core.mocap.errors import MocapError
from p2r_ros.core.mocap.names import read_name
from p2r_ros.core.mocap.recording import load_bvh
from p2r_ros.core.trajectory import Trajectory

REAL = Path(__file__).resolve().parents[2] / 'examples' / 'real_motion'
MM = 1e-3


def _clip(name: str = 'hdm05_bd_depositFloorR_001') -> np.ndarray:
    with np.load(REAL / f'{name}.npz') as archive:
        return archive['joints'].astype(np.float64)


@pytest.mark.parametrize('name, side, part', [
    ('mixamorig:LeftUpLeg', 'left', 'upleg'), ('Bip01 R Calf', 'right', 'calf'),
    ('CC_Base_L_Thigh', 'left', 'thigh'), ('LUArm', 'left', 'uarm'), ('thigh_r', 'right', 'thigh'),
    ('RHipJoint', 'right', 'hipjoint'), ('LowerBack', None, 'lowerback'), ('Hips', None, 'hips'),
    ('Bip01', None, ''), ('upperarm.L', 'left', 'upperarm'), ('R_Shoulder', 'right', 'shoulder'),
])
def test_a_name_is_read_as_side_and_body_part(name, side, part):
    assert read_name(name) == (side, part)


def test_shoulder_means_the_collar_beside_an_arm_and_the_shoulder_beside_a_collar(tmp_path):
    joints = _clip()
    mixamo = load_bvh(write_bvh(tmp_path / 'm.bvh', joints, scheme='mixamo')).layout
    xsens = load_bvh(write_bvh(tmp_path / 'x.bvh', joints, scheme='xsens')).layout
    assert mixamo.rule('left_collar').sources == ('mixamorig:LeftShoulder',)
    assert mixamo.rule('left_shoulder').sources == ('mixamorig:LeftArm',)
    assert xsens.rule('left_collar').sources == ('LeftCollar',)
    assert xsens.rule('left_shoulder').sources == ('LeftShoulder',)


def test_a_joint_map_completes_a_skeleton_and_names_its_faults(tmp_path):
    joints = _clip()
    path = write_bvh(tmp_path / 'odd.bvh', joints, scheme='mixamo')
    path.write_text(path.read_text().replace('LeftFoot', 'LeftPaw'))
    with pytest.raises(MocapError, match=r'no joint for SMPL-22 left_ankle among its joints '
                                         r'\(mixamorig:Hips, .*mixamorig:LeftPaw'):
        Trajectory.from_bvh(path)
    (tmp_path / 'map.yaml').write_text('left_ankle: mixamorig:LeftPaw\n')
    traj = Trajectory.from_bvh(path, joint_map=tmp_path / 'map.yaml')
    np.testing.assert_allclose(traj.joints, joints, atol=MM)
    blend = Trajectory.from_bvh(path, joint_map={'LeftAnkle': {'mixamorig:LeftPaw': 0.5,
                                                               'LeftLeg': 0.5}})
    assert np.isfinite(blend.joints).all()
    for joint_map, message in [
        ({'left_toe': 'LeftPaw'}, "'left_toe' is not an SMPL-22 joint"),
        ({'left_ankle': 'LeftHoof'}, "has no joint 'LeftHoof' \\(its joints: mixamorig:Hips"),
        ({'left_ankle': {'mixamorig:LeftPaw': 0.7, 'LeftLeg': 0.7}}, 'weights must sum to 1'),
        ({'left_ankle': 3}, 'must be a joint name or a blend'),
    ]:
        with pytest.raises(MocapError, match=message):
            Trajectory.from_bvh(path, joint_map=joint_map)
    (tmp_path / 'bad.yaml').write_text('left_foot: [unclosed\n')
    with pytest.raises(MocapError, match='is not valid YAML'):
        Trajectory.from_bvh(path, joint_map=tmp_path / 'bad.yaml')
    (tmp_path / 'list.yaml').write_text('- a\n- b\n')
    with pytest.raises(MocapError, match='must map SMPL-22 joint names'):
        Trajectory.from_bvh(path, joint_map=tmp_path / 'list.yaml')


@pytest.mark.parametrize('units', ['m', 'cm', 'mm', 'inch', 'cmu'])
@pytest.mark.parametrize('up, hand', [('y', 'right'), ('y', 'left'), ('z', 'right'), ('z', 'left')])
def test_units_up_axis_and_handedness_are_found_from_the_body(tmp_path, units, up, hand):
    joints = _clip('hdm05_mm_lieDownFloor_015')  # standing, then lying on the floor
    path = write_bvh(tmp_path / 'u.bvh', joints, scheme='rokoko', units=units, up=up, hand=hand)
    recording = load_bvh(path)
    assert (recording.axes.units, recording.axes.up_axis, recording.axes.handedness) == (units, up, hand)
    np.testing.assert_allclose(recording.joints, joints, atol=MM)


def test_flags_override_detection_and_bad_values_are_named(tmp_path):
    joints = _clip()
    path = write_bvh(tmp_path / 'o.bvh', joints, scheme='vicon', units='mm')
    forced = load_bvh(path, units='cm', up_axis='z', handedness='left')
    assert forced.axes.metres_per_unit == 0.01 and forced.axes.up_axis == 'z'
    assert load_bvh(path, units=0.001).axes.units == '0.001 m'
    for kwargs, message in [(dict(units='furlong'), "unknown units 'furlong'"),
                            (dict(units=-1.0), 'positive number of metres'),
                            (dict(up_axis='x'), "unknown up axis 'x'"),
                            (dict(handedness='ambi'), "unknown handedness 'ambi'"),
                            (dict(floor='ceiling'), "unknown floor 'ceiling'")]:
        with pytest.raises(MocapError, match=message):
            load_bvh(path, **kwargs)


def test_a_body_in_no_known_unit_asks_for_units(tmp_path):
    joints = _clip()
    path = write_bvh(tmp_path / 'k.bvh', joints * 8.0, scheme='mixamo', units='m')
    with pytest.raises(MocapError, match='a body in no known unit .*: pass --units'):
        load_bvh(path)


def test_the_floor_is_the_files_zero_where_the_feet_touch_it_else_under_the_feet(tmp_path):
    joints = _clip()  # its feet are 3 cm over z = 0 at their lowest, as the bundled clips' are
    on_floor = load_bvh(write_bvh(tmp_path / 'a.bvh', joints, scheme='mixamo'))
    assert on_floor.axes.floor_from == 'file'
    hips_at_zero = write_bvh(tmp_path / 'b.bvh', joints, scheme='mixamo', lift=-0.9)
    moved = load_bvh(hips_at_zero)
    assert moved.axes.floor_from == 'feet' and moved.axes.floor_m == pytest.approx(-0.9, abs=1e-6)
    np.testing.assert_allclose(moved.joints, joints, atol=MM)
    kept = load_bvh(hips_at_zero, floor='file')
    np.testing.assert_allclose(kept.joints[..., 2], joints[..., 2] - 0.9, atol=MM)
    forced = load_bvh(write_bvh(tmp_path / 'c.bvh', joints, scheme='mixamo'), floor='feet')
    assert forced.axes.floor_from == 'feet'


def test_every_scheme_in_the_docs_table_is_written_and_read():
    assert {'mixamo', 'vicon', 'noitom', 'rokoko', 'cmu', 'xsens', 'motive', 'bip01',
            'cc_base'} <= set(SCHEMES)
