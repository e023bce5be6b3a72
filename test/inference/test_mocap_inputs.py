"""p2r predict and p2r to-bag read BVH and MVNX recordings as they read arrays."""

from pathlib import Path

import numpy as np
import pytest
from mocap_files import write_bvh, write_mvnx

from p2r_ros.bags.bag import read_messages
from p2r_ros.cli import main
from p2r_ros.inference.errors import InputError
from p2r_ros.inference.inputs import load_trajectory
from p2r_ros.messages.poses import joints_from_pose_array
from p2r_ros.messages.topics import RECORDED_POSES_TOPIC

CLIP = Path(__file__).resolve().parents[2] / 'examples' / 'real_motion' / 'long_hdm05_bd.npz'


@pytest.fixture(scope='module')
def joints():
    with np.load(CLIP) as archive:
        return archive['joints'][:450].astype(np.float64)  # 15 s at 30 Hz


def test_load_trajectory_dispatches_on_the_suffix_and_reports_what_it_found(tmp_path, joints):
    notes = []
    bvh = write_bvh(tmp_path / 'take.BVH', joints, scheme='rokoko', units='cm')
    traj = load_trajectory(bvh, notes=notes.append)
    np.testing.assert_allclose(traj.joints, joints, atol=1e-3)
    assert notes == ['take.BVH: 450 frames at 30 Hz (15.0 s), 22 joints used, units cm, y up, '
                     "right-handed, floor at the file's zero"]
    mvnx = load_trajectory(write_mvnx(tmp_path / 'take.mvnx', joints, fps=30.0), units='auto')
    np.testing.assert_allclose(mvnx.joints, joints, atol=1e-3)
    with pytest.raises(InputError, match='expected .npy, .npz, .bvh or .mvnx'):
        (tmp_path / 'take.c3d').write_bytes(b'x')
        load_trajectory(tmp_path / 'take.c3d')


def test_predict_and_to_bag_take_a_bvh_with_its_flags(tmp_path, joints, capsys):
    bvh = write_bvh(tmp_path / 'take.bvh', joints, scheme='bip01')
    assert main(['predict', str(bvh), '--out', str(tmp_path / 'o.json'), '--samples', '0',
                 '--units', 'inch', '--up-axis', 'z', '--handedness', 'right', '--quiet']) == 0
    out = capsys.readouterr().out
    assert 'take.bvh: 450 frames at 30 Hz' in out and 'units inch, z up' in out
    assert main(['to-bag', str(bvh), '--out', str(tmp_path / 'b.mcap'), '--rate', '30']) == 0
    poses = [joints_from_pose_array(m.decode())
             for m in read_messages(tmp_path / 'b.mcap', [RECORDED_POSES_TOPIC])]
    np.testing.assert_allclose(np.stack(poses), joints, atol=1e-3)
