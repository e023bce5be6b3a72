"""rosbag2 IO, pose recordings and `p2r to-bag`: round trips in both storages, atomic output, every
way a recording can be unreadable, and resampling checked against hand-worked motion."""

import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from geometry_msgs.msg import Pose, PoseArray
from std_msgs.msg import String
from visualization_msgs.msg import Marker

from p2r_ros.bags.bag import (
    STORAGES,
    BagMessage,
    BagWriter,
    bag_topics,
    message_class,
    read_messages,
    require_topic,
)
from p2r_ros.bags.errors import BagError
from p2r_ros.bags.recording import resample_to_rate, write_recording
from p2r_ros.cli import main
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.messages.markers import MarkerStyle, ground_truth_markers, marker_array
from p2r_ros.messages.poses import joints_from_pose_array, pose_array
from p2r_ros.messages.topics import GROUND_TRUTH_TOPIC, RECORDED_POSES_TOPIC
from p2r_ros.synth.dataset import default_options, generate_dataset
from p2r_ros.training.data import open_dataset

START_NS = 1_700_000_000_000_000_000
SUFFIX = {'mcap': '.mcap', 'sqlite3': '.db3'}
POSE_ARRAY = 'geometry_msgs/msg/PoseArray'
MARKER_ARRAY = 'visualization_msgs/msg/MarkerArray'
BOXES = np.array([[1.0, 2.0, 0.4, 0.8, 0.6, 0.8, 0.3], [-1.5, 0.5, 0.45, 2.0, 0.9, 0.9, -1.2]])
LABELS = ['chair', 'sofa']


def _joints(frame: int) -> np.ndarray:
    """A distinct (22, 3) frame with joint 5 missing on odd frames."""
    joints = np.arange(66, dtype=np.float64).reshape(22, 3) * 0.01 + frame
    if frame % 2:
        joints[5] = np.nan
    return joints


def _write_mixed(path: Path, storage: str, frames: int = 6) -> list[tuple[str, int, object]]:
    """PoseArrays at 10 Hz and a MarkerArray every 0.25 s; returns (topic, log time, message)."""
    written = []
    for k in range(frames):
        stamp = START_NS + k * 100_000_000
        written.append((RECORDED_POSES_TOPIC, stamp, pose_array(_joints(k), stamp, 'world')))
    for k in range(3):
        stamp = START_NS + k * 250_000_000
        written.append((GROUND_TRUTH_TOPIC, stamp,
                        marker_array(ground_truth_markers(BOXES, LABELS, MarkerStyle()), 'world', stamp)))
    with BagWriter(path, storage=storage) as bag:
        for topic, stamp, message in written:  # all poses first: the reader must interleave them
            bag.write(topic, message, stamp)
    return sorted(written, key=lambda item: item[1])


@pytest.mark.parametrize('storage', STORAGES)
def test_round_trip_keeps_topics_types_times_and_fields(tmp_path, storage):
    out = tmp_path / 'rec'
    written = _write_mixed(out, storage)
    assert sorted(os.listdir(out)) == sorted(['metadata.yaml', 'rec' + SUFFIX[storage]])
    assert os.listdir(tmp_path) == ['rec']  # the temporary sibling is gone
    for source in (out, out / ('rec' + SUFFIX[storage])):  # the directory and the bare storage file
        read = list(read_messages(source))
        assert [(m.topic, m.log_time_ns) for m in read] == [(t, s) for t, s, _ in written]
        for message, (topic, stamp, original) in zip(read, written, strict=True):
            assert message.msgtype == (POSE_ARRAY if topic == RECORDED_POSES_TOPIC else MARKER_ARRAY)
            decoded = message.decode()
            if topic == RECORDED_POSES_TOPIC:  # NaN != NaN, so compare PoseArrays field by field
                frame = (stamp - START_NS) // 100_000_000
                np.testing.assert_array_equal(joints_from_pose_array(decoded), _joints(frame))
                assert decoded.header.stamp.sec * 10**9 + decoded.header.stamp.nanosec == stamp
                assert decoded.header.frame_id == 'world'
                assert all(p.orientation.w == 1.0 for p in decoded.poses)
            else:
                assert decoded == original
    assert bag_topics(out) == {GROUND_TRUTH_TOPIC: MARKER_ARRAY, RECORDED_POSES_TOPIC: POSE_ARRAY}
    only = list(read_messages(out, [GROUND_TRUTH_TOPIC]))
    assert [m.log_time_ns for m in only] == [START_NS, START_NS + 250_000_000, START_NS + 500_000_000]


@pytest.mark.parametrize('storage', STORAGES)
def test_read_order_merges_topics_written_out_of_order(tmp_path, storage):
    with BagWriter(tmp_path / 'b', storage=storage) as bag:
        for t in (0, 20, 40):
            bag.write('/a', PoseArray(), t)
        for t in (10, 30, 50):
            bag.write('/b', String(data=str(t)), t)
        bag.write('/a', PoseArray(), 5)
    read = list(read_messages(tmp_path / 'b'))
    assert [(m.topic, m.log_time_ns) for m in read] == [
        ('/a', 0), ('/a', 5), ('/b', 10), ('/a', 20), ('/b', 30), ('/a', 40), ('/b', 50)]
    assert [m.decode().data for m in read if m.topic == '/b'] == ['10', '30', '50']


def test_write_raw_copies_bytes_through(tmp_path):
    _write_mixed(tmp_path / 'in', 'mcap')
    with BagWriter(tmp_path / 'copy', storage='sqlite3') as bag:
        for message in read_messages(tmp_path / 'in'):
            bag.write_raw(message.topic, message.msgtype, message.raw, message.log_time_ns)
    assert list(read_messages(tmp_path / 'copy')) == list(read_messages(tmp_path / 'in'))


def test_writer_leaves_nothing_on_error_and_refuses_existing_output(tmp_path):
    out = tmp_path / 'bag'
    with pytest.raises(RuntimeError, match='boom'), BagWriter(out) as bag:
        bag.write(RECORDED_POSES_TOPIC, pose_array(_joints(0), START_NS, 'world'), START_NS)
        raise RuntimeError('boom')
    assert os.listdir(tmp_path) == []
    _write_mixed(out, 'mcap', frames=2)
    with pytest.raises(BagError, match='already exists'):
        BagWriter(out)
    with pytest.raises(RuntimeError), BagWriter(out, force=True) as bag:  # a failed replace keeps the old
        raise RuntimeError
    assert len(list(read_messages(out))) == 2 + 3
    with BagWriter(out, storage='sqlite3', force=True) as bag:
        bag.write('/chatter', String(data='new'), 7)
    assert [m.decode().data for m in read_messages(out)] == ['new']
    assert sorted(os.listdir(tmp_path)) == ['bag'] and sorted(os.listdir(out)) == ['bag.db3', 'metadata.yaml']


def test_writer_rejects_bad_arguments(tmp_path):
    with pytest.raises(BagError, match='unknown storage'):
        BagWriter(tmp_path / 'x', storage='rosbag1')
    with pytest.raises(BagError, match='does not exist'):
        BagWriter(tmp_path / 'missing' / 'x')
    writer = BagWriter(tmp_path / 'x')
    with pytest.raises(BagError, match='not open'):
        writer.write('/a', String(), 0)
    with pytest.raises(BagError, match='already carries'), writer as bag:
        bag.write('/a', String(), 0)
        bag.write('/a', PoseArray(), 1)
    with BagWriter(tmp_path / 'y') as bag:
        with pytest.raises(BagError, match='not a ROS 2 message'):
            bag.write('/a', {'data': 1}, 0)
        with pytest.raises(BagError, match='not a ROS 2 Jazzy type'):
            bag.write_raw('/a', 'my_msgs/msg/Thing', b'\x00\x01\x00\x00', 0)
        with pytest.raises(BagError, match='log time'):
            bag.write('/a', String(), -1)
        with pytest.raises(BagError, match='absolute name'):
            bag.write('chatter', String(), 0)
    assert sorted(os.listdir(tmp_path)) == ['y']


def test_message_class_resolves_names_and_rejects_others():
    assert message_class(POSE_ARRAY) is PoseArray
    assert message_class('visualization_msgs/msg/Marker') is Marker
    for bad, reason in [('geometry_msgs/PoseArray', 'package/msg/Name'),
                        ('nonexistent_msgs/msg/Thing', 'unknown'), ('geometry_msgs/msg/Nope', 'unknown')]:
        with pytest.raises(BagError, match=reason):
            message_class(bad)
    corrupt = BagMessage(RECORDED_POSES_TOPIC, POSE_ARRAY, 0, b'\x00\x01\x00\x00' + b'\xff' * 40)
    with pytest.raises(BagError, match='corrupt geometry_msgs/msg/PoseArray message'):
        corrupt.decode()


@pytest.fixture(scope='module')
def good_bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    for storage in STORAGES:
        _write_mixed(root / storage, storage)
    return root


def _damaged(good_bags: Path, tmp_path: Path, case: str) -> Path:
    """A copy of a good bag, broken in one way."""
    mcap = (good_bags / 'mcap' / 'mcap.mcap').read_bytes()
    db3 = (good_bags / 'sqlite3' / 'sqlite3.db3').read_bytes()
    if case == 'missing':
        return tmp_path / 'nothing_here'
    if case == 'no metadata':
        (tmp_path / 'dir').mkdir()
        return tmp_path / 'dir'
    if case == 'not a bag file':
        (tmp_path / 'poses.csv').write_text('1,2,3\n')
        return tmp_path / 'poses.csv'
    if case == 'half mcap':
        return _write(tmp_path / 'half.mcap', mcap[:len(mcap) // 2])
    if case in ('half mcap in dir', 'unknown storage', 'count mismatch'):
        bag = tmp_path / 'b'
        bag.mkdir()
        _write(bag / 'b.mcap', mcap[:len(mcap) // 2] if case == 'half mcap in dir' else mcap)
        meta = yaml.safe_load((good_bags / 'mcap' / 'metadata.yaml').read_text())
        info = meta['rosbag2_bagfile_information']
        info['relative_file_paths'] = ['b.mcap']
        if case == 'unknown storage':
            info['storage_identifier'] = 'rosbag_v2'
        if case == 'count mismatch':  # the index promises more than the file holds
            info['topics_with_message_count'][0]['message_count'] += 4
        (bag / 'metadata.yaml').write_text(yaml.safe_dump(meta))
        return bag
    if case == 'overwritten db3':
        damaged = bytearray(db3)
        damaged[:4096] = b'\xab' * 4096  # the header page, which holds the schema
        return _write(tmp_path / 'bad.db3', bytes(damaged))
    if case == 'truncated db3':
        return _write(tmp_path / 'cut.db3', db3[:len(db3) // 2])
    if case == 'empty':
        with BagWriter(tmp_path / 'empty'):
            pass
        return tmp_path / 'empty'
    raise AssertionError(case)


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


@pytest.mark.parametrize('case, reason', [
    ('missing', 'not found'),
    ('no metadata', 'no metadata.yaml'),
    ('not a bag file', 'expected a rosbag2 directory, a .mcap or a .db3'),
    ('unknown storage', "storage 'rosbag_v2'; readable storages: mcap, sqlite3"),
    ('half mcap', 'truncated or corrupt'),
    ('half mcap in dir', 'truncated or corrupt'),
    ('overwritten db3', 'truncated or corrupt'),
    ('truncated db3', 'truncated or corrupt'),
    ('count mismatch', 'index lists 13 messages, 9 could be read'),
    ('empty', 'holds no messages'),
])
def test_unreadable_bags_raise_bag_error(good_bags, tmp_path, case, reason):
    path = _damaged(good_bags, tmp_path, case)
    with pytest.raises(BagError, match=reason):
        list(read_messages(path))


def test_absent_topic_names_the_topics_there(good_bags):
    with pytest.raises(BagError, match='no topic /camera.*topics there: /p2r/ground_truth, /skeleton/poses'):
        list(read_messages(good_bags / 'mcap', ['/camera']))
    with pytest.raises(BagError, match='not the string'):
        list(read_messages(good_bags / 'mcap', RECORDED_POSES_TOPIC))
    require_topic(good_bags / 'sqlite3', RECORDED_POSES_TOPIC, POSE_ARRAY)
    with pytest.raises(BagError, match='no topic /camera'):
        require_topic(good_bags / 'sqlite3', '/camera', POSE_ARRAY)
    with pytest.raises(BagError, match='carries visualization_msgs/msg/MarkerArray, expected'):
        require_topic(good_bags / 'sqlite3', GROUND_TRUTH_TOPIC, POSE_ARRAY)


def test_pose_array_by_hand():
    joints = np.array([[1.0, -2.0, 0.5], [np.nan, np.nan, np.nan], [0.25, 0.0, 1e-3]])
    msg = pose_array(joints, 3_000_000_042, 'odom')
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == (3, 42, 'odom')
    assert (msg.poses[0].position.x, msg.poses[0].position.y, msg.poses[0].position.z) == (1.0, -2.0, 0.5)
    assert np.isnan(msg.poses[1].position.x) and msg.poses[2].orientation.w == 1.0
    np.testing.assert_array_equal(joints_from_pose_array(msg), joints)
    assert joints_from_pose_array(PoseArray(poses=[Pose()])).shape == (1, 3)
    assert joints_from_pose_array(PoseArray()).shape == (0, 3)
    for bad, reason in [(np.zeros((22, 2)), 'shape'), (np.full((2, 3), np.inf), 'infinite')]:
        with pytest.raises(ValueError, match=reason):
            pose_array(bad, 0, 'world')
    with pytest.raises(ValueError, match='frame_id'):
        pose_array(joints, 0, '')
    with pytest.raises(ValueError, match='PoseArray'):
        joints_from_pose_array(String())


def _linear(times_s: np.ndarray) -> np.ndarray:
    """Joint j moves at velocity (j, -0.5 j, 0.1) m/s from (0.1 j, 0, 1)."""
    j = np.arange(22)[:, None]
    start = np.concatenate([0.1 * j, 0 * j, 1 + 0 * j], axis=1)
    velocity = np.concatenate([j, -0.5 * j, 0.1 + 0 * j], axis=1)
    return start + times_s[:, None, None] * velocity


def test_resample_linear_motion_5_to_30_hz_is_exact_and_masks_gaps():
    coarse = _linear(np.arange(6) / 5.0)  # t = 0 .. 1 s
    coarse[2, 3] = np.nan  # joint 3 lost at t = 0.4 s
    traj = Trajectory.from_array(coarse, fps=5.0)
    fine = resample_to_rate(traj, 30.0)
    assert len(fine) == 31
    np.testing.assert_array_equal(fine.timestamps_ns, np.round(np.arange(31) * 1e9 / 30).astype(np.int64))
    times = fine.timestamps_ns / 1e9
    expected_missing = (times > 0.2 + 1e-9) & (times < 0.6 - 1e-9)  # needs a seen neighbour on each side
    assert expected_missing.sum() == 11  # k = 7 .. 17
    np.testing.assert_array_equal(~fine.mask[:, 3], expected_missing)
    assert fine.mask[:, np.arange(22) != 3].all()
    assert np.isnan(fine.joints[~fine.mask]).all()
    np.testing.assert_allclose(fine.joints[fine.mask], _linear(times)[fine.mask], atol=2e-6)
    back = resample_to_rate(fine, 5.0)  # 30 -> 5 Hz lands on the original frames
    np.testing.assert_array_equal(back.timestamps_ns, traj.timestamps_ns)
    np.testing.assert_allclose(back.joints[back.mask], traj.joints[traj.mask], atol=2e-6)
    np.testing.assert_array_equal(back.mask, traj.mask)


def test_resample_irregular_stamps_and_bad_rates():
    stamps = np.array([0, 100_000_000, 350_000_000, 1_000_000_000])
    traj = Trajectory.from_array(_linear(stamps / 1e9), timestamps_ns=stamps)
    fine = resample_to_rate(traj, 10.0)
    assert len(fine) == 11 and fine.mask.all()
    np.testing.assert_allclose(fine.joints, _linear(fine.timestamps_ns / 1e9), atol=2e-6)
    one = resample_to_rate(Trajectory.from_array(_linear(np.zeros(1)), fps=30.0), 30.0)
    assert len(one) == 1
    for rate in (0, -5.0, float('nan'), float('inf')):
        with pytest.raises(ValueError, match='rate must be a positive number'):
            resample_to_rate(traj, rate)


@pytest.fixture(scope='module')
def dataset_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp('gen') / 'data'
    # Profile 1: a sequence that uses several targets, the ground truth the bag carries.
    generate_dataset(out, default_options(1, rooms=1, seed=4, behaviour_version=1), workers=1,
                     progress=False)
    return out


@pytest.mark.parametrize('storage', STORAGES)
def test_write_recording_of_a_generated_sample(tmp_path, dataset_dir, storage):
    sample = open_dataset(dataset_dir)[0]
    traj = Trajectory.from_array(sample.joints, fps=sample.fps)
    duration_ns = (len(sample.joints) - 1) * 200_000_000  # stored at 5 Hz
    stats = write_recording(tmp_path / 'rec', traj, 30.0, storage=storage, start_ns=START_NS,
                            ground_truth=(sample.target_boxes, sample.target_labels))
    poses = duration_ns * 30 // 10**9 + 1
    truths = duration_ns // 2_000_000_000 + 1
    assert stats['messages'] == poses + truths
    assert stats['duration_s'] == pytest.approx((poses - 1) / 30.0)
    assert stats['bytes'] == sum(f.stat().st_size for f in (tmp_path / 'rec').iterdir())
    read = list(read_messages(tmp_path / 'rec'))
    pose_msgs = [m for m in read if m.topic == RECORDED_POSES_TOPIC]
    truth_msgs = [m for m in read if m.topic == GROUND_TRUTH_TOPIC]
    assert (len(pose_msgs), len(truth_msgs)) == (poses, truths)
    assert [m.log_time_ns for m in truth_msgs] == [START_NS + k * 2_000_000_000 for k in range(truths)]
    for k in (0, 6, 6 * 37):  # every sixth 30 Hz frame is a stored 5 Hz frame
        msg = pose_msgs[k].decode()
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == pose_msgs[k].log_time_ns
        assert pose_msgs[k].log_time_ns == START_NS + k * 100_000_000 // 3
        np.testing.assert_allclose(joints_from_pose_array(msg), sample.joints[k // 6], atol=1e-6)
    last = truth_msgs[-1].decode()
    labels = [m.text for m in last.markers if m.type == Marker.TEXT_VIEW_FACING]
    assert labels == sample.target_labels
    assert last.markers[0].header.stamp.sec * 10**9 + last.markers[0].header.stamp.nanosec == \
        truth_msgs[-1].log_time_ns


def test_cli_to_bag(tmp_path, dataset_dir, capsys):
    out = tmp_path / 'seq0'
    assert main(['to-bag', str(dataset_dir), '--index', '0', '--out', str(out), '--rate', '10']) == 0
    line = capsys.readouterr().out.strip().splitlines()
    assert len(line) == 1 and 'messages over' in line[0] and str(out) in line[0]
    assert bag_topics(out) == {GROUND_TRUTH_TOPIC: MARKER_ARRAY, RECORDED_POSES_TOPIC: POSE_ARRAY}

    npy = tmp_path / 'walk.npy'
    np.save(npy, open_dataset(dataset_dir)[0].joints[:50])
    walk = ['to-bag', str(npy), '--fps', '5', '--out', str(tmp_path / 'walk'), '--storage', 'sqlite3']
    assert main(walk) == 0
    capsys.readouterr()
    assert bag_topics(tmp_path / 'walk') == {RECORDED_POSES_TOPIC: POSE_ARRAY}
    assert len(list(read_messages(tmp_path / 'walk'))) == 49 * 6 + 1

    for argv, reason in [
        ([str(dataset_dir), '--out', str(tmp_path / 'a')], 'pass --index'),
        ([str(npy), '--out', str(tmp_path / 'b')], 'pass --fps'),
        ([str(dataset_dir), '--index', '5', '--out', str(tmp_path / 'c')], 'out of range'),
        ([str(npy), '--fps', '5', '--out', str(out)], 'already exists'),
    ]:
        assert main(['to-bag', *argv]) == 2
        err = capsys.readouterr().err
        assert err.startswith('p2r: error: ') and reason in err and err.count('\n') == 1
    assert sorted(os.listdir(tmp_path)) == ['seq0', 'walk', 'walk.npy']


@pytest.mark.parametrize('frame_id', ['w', 'map', 'world', 'camera_link_with_a_long_name'])
def test_parse_pose_array_reads_what_rclpy_serialises(frame_id):
    from rclpy.serialization import serialize_message

    from p2r_ros.messages.poses import joints_from_pose_array, parse_pose_array

    rng = np.random.default_rng(len(frame_id))
    joints = rng.normal(size=(22, 3))
    joints[4] = np.nan
    msg = pose_array(joints, 1_700_000_000_987_654_321, frame_id)
    stamp, frame, points = parse_pose_array(serialize_message(msg))
    # Every frame_id length exercises a different alignment padding before the poses.
    assert stamp == 1_700_000_000_987_654_321 and frame == frame_id
    np.testing.assert_array_equal(points, joints_from_pose_array(msg))
    raw = serialize_message(msg)
    with pytest.raises(ValueError, match='truncated or malformed'):
        parse_pose_array(raw[:len(raw) // 2])
    with pytest.raises(ValueError, match='not a CDR'):
        parse_pose_array(b'\x07' * 40)
