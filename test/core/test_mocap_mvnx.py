"""Xsens MVNX: segment positions come back as the SMPL-22 joints they were written from (1 mm),
dropped frames stay gaps, and each malformed file gets one clear line."""

from pathlib import Path

import numpy as np
import pytest
from mocap_files import write_mvnx

from p2r_ros.core.mocap.errors import MocapError
from p2r_ros.core.mocap.recording import load_mvnx
from p2r_ros.core.trajectory import Trajectory

REAL = Path(__file__).resolve().parents[2] / 'examples' / 'real_motion'


def _clip(name: str = 'hdm05_tr_grabHighR_023') -> np.ndarray:
    with np.load(REAL / f'{name}.npz') as archive:
        return archive['joints'].astype(np.float64)


def test_an_mvnx_file_becomes_the_joints_it_was_written_from(tmp_path):
    joints = _clip()
    traj = Trajectory.from_mvnx(write_mvnx(tmp_path / 'a.mvnx', joints, fps=60.0))
    assert traj.mask.all() and len(traj) == len(joints)  # calibration frames skipped
    np.testing.assert_allclose(traj.joints, joints, atol=1e-3)
    assert traj.timestamps_ns[1] == 16_666_667


def test_a_dropped_frame_stays_a_gap_and_auto_detects_as_for_bvh(tmp_path):
    joints = _clip()
    path = write_mvnx(tmp_path / 'g.mvnx', joints, fps=100.0, gap_after=4)
    traj = Trajectory.from_mvnx(path)
    assert np.diff(traj.timestamps_ns)[3:6].tolist() == [10_000_000, 20_000_000, 10_000_000]
    detected = load_mvnx(path, units='auto', up_axis='auto', handedness='auto')
    assert (detected.axes.units, detected.axes.up_axis, detected.axes.handedness) == ('m', 'z', 'right')


def _edit(tmp_path, old, new, count=1):
    text = write_mvnx(tmp_path / 'good.mvnx', _clip()[:10]).read_text()
    assert old in text
    (tmp_path / 'bad.mvnx').write_text(text.replace(old, new, count))
    return tmp_path / 'bad.mvnx'


@pytest.mark.parametrize('old, new, reason', [
    ('</frame>\n</frames>', '</frame>\n</frames>\n</frames>', 'not valid XML (mismatched tag'),
    ('<position>0.', '<position>nan 0.', 'frame 0: <position> has 70 values, expected 3 for each of '
                                          'the 23 segments'),
    ('index="3" tc="" ms="" type="normal"><orientation>', 'index="3" type="normal"><orientation>'
     '</orientation><position>nan</position><x>', 'not valid XML'),
    ('frameRate="60"', 'frameRate="fast"', "frameRate 'fast' is not a positive number"),
    ('type="normal"', 'type="tpose"', 'no motion frames'),
    ('<segment label="LeftToe"', '<segment label="LeftPaw"', 'its segments (Pelvis, L5'),
    ('index="2"', 'index="1"', 'frame index 1 follows 1'),
])
def test_a_malformed_mvnx_gets_one_clear_line(tmp_path, old, new, reason):
    path = _edit(tmp_path, old, new, -1 if reason == 'no motion frames' else 1)
    with pytest.raises(MocapError) as error:
        Trajectory.from_mvnx(path)
    message = str(error.value)
    assert reason in message and '\n' not in message and str(path) in message, message


def test_a_truncated_mvnx_says_so(tmp_path):
    data = write_mvnx(tmp_path / 't.mvnx', _clip()[:10]).read_bytes()
    (tmp_path / 't.mvnx').write_bytes(data[:len(data) // 2])
    with pytest.raises(MocapError, match=r't.mvnx: not valid XML \(.*\): truncated\?'):
        Trajectory.from_mvnx(tmp_path / 't.mvnx')


def test_a_nan_position_is_named_by_frame_and_segment(tmp_path):
    text = write_mvnx(tmp_path / 'n.mvnx', _clip()[:5]).read_text()
    start = text.index('index="2"')
    at = text.index('<position>', start) + len('<position>')
    first = text[at:].split(' ', 1)[0]
    (tmp_path / 'n.mvnx').write_text(text[:at] + 'nan' + text[at + len(first):])
    with pytest.raises(MocapError, match='frame 2: the position of Pelvis is not a number'):
        Trajectory.from_mvnx(tmp_path / 'n.mvnx')
