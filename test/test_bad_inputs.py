"""Bad input, row by row: each gets one clean line (or a count), and no input is ever destroyed.

Rows are input -> expected exit code and one-line reason (files, command lines, checkpoints and
p2r_node start-up), or input -> the counter that takes it (live messages, against a real rclpy
p2r_node on DDS). Every command row also checks that the directory it ran in holds exactly what it
held before: nothing overwritten, nothing half-written.
"""

import hashlib
import io
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
import torch
from geometry_msgs.msg import PoseArray
from mocap_files import write_bvh, write_mvnx
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_graph import spin_until
from std_msgs.msg import String

from p2r_ros.bags.bag import BagWriter, read_messages
from p2r_ros.bags.recording import write_recording
from p2r_ros.cli import main
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.checkpoint import checkpoint_paths
from p2r_ros.inference.predictor import DEFAULT_WEIGHTS
from p2r_ros.messages.poses import joints_from_pose_array, pose_array
from p2r_ros.messages.topics import POSES_TOPIC, RECORDED_POSES_TOPIC
from p2r_ros.ros.node import P2RNode

ROOT = Path(__file__).resolve().parents[1]
CLIP = ROOT / 'examples' / 'real_motion' / 'long_hdm05_bd.npz'  # 61 s of real motion capture
BIN = Path(sys.executable).parent
POSE_TYPE = 'geometry_msgs/msg/PoseArray'
START_NS = 1_700_000_000_000_000_000


def _clip_joints() -> np.ndarray:
    with np.load(CLIP) as archive:
        return archive['joints']


@pytest.fixture(scope='module')
def library(tmp_path_factory):
    """The inputs the rows copy from: pose files good and bad, bags, damaged checkpoints."""
    root = tmp_path_factory.mktemp('library')
    joints = _clip_joints()
    np.save(root / 'clip.npy', joints)
    shutil.copy(CLIP, root / 'clip.npz')
    np.savez(root / 'short.npz', joints=joints[:90], fps=30.0)
    (root / 'empty.npy').write_bytes(b'')
    (root / 'empty.npz').write_bytes(b'')
    np.savez(root / 'fps_array.npz', joints=joints, fps=np.array([30.0, 30.0]))
    np.save(root / 'complex.npy', joints.astype(np.complex64))
    infinite = joints.copy()
    infinite[5, 3, 0] = np.inf
    np.save(root / 'inf.npy', infinite)
    traj = Trajectory.from_array(joints[:600], fps=30.0)  # 20 s
    write_recording(root / 'rec.mcap', traj, 30.0)
    write_recording(root / 'rec_db3', traj, 30.0, storage='sqlite3')
    with BagWriter(root / 'dirty.mcap') as writer:  # one garbled and one frame-less pose message
        for i, frame in enumerate(traj.joints):
            stamp = START_NS + i * 33_333_333
            message = pose_array(frame, stamp, 'world')
            if i == 40:
                message.header.frame_id = ''
            raw = b'\x00\x01\x00\x00garbage' if i == 20 else _serialise(message)
            writer.write_raw(RECORDED_POSES_TOPIC, POSE_TYPE, raw, stamp)
    _mocap_files(root, joints[:600])
    (root / 'rate0.yaml').write_text('p2r_node:\n  ros__parameters:\n    inference_rate_hz: 0.0\n')
    _damaged_checkpoints(root / 'ckpt')
    return root


def _mocap_files(root: Path, joints: np.ndarray) -> None:
    """A good 20 s BVH and MVNX of the clip, and BVH / MVNX files broken in one way each."""
    lines = write_bvh(root / 'rec.bvh', joints, scheme='mixamo').read_text().split('\n')
    motion = lines.index('MOTION')
    (root / 'truncated.bvh').write_text('\n'.join(lines[:motion + 3 + 400]))
    (root / 'channels.bvh').write_text('\n'.join(lines[:motion + 10] + [lines[motion + 10] + ' 1.5']
                                                 + lines[motion + 11:]))
    nan = lines[motion + 20].split()
    nan[7] = 'nan'
    (root / 'nan.bvh').write_text('\n'.join(lines[:motion + 20] + [' '.join(nan)] + lines[motion + 21:]))
    (root / 'unknown.bvh').write_text('\n'.join(lines).replace('Hips', 'Base'))
    (root / 'map.yaml').write_text('left_foot: LeftPaw\n')
    text = write_mvnx(root / 'rec.mvnx', joints).read_text()
    (root / 'truncated.mvnx').write_text(text[:len(text) // 2])


def _serialise(message: PoseArray) -> bytes:
    from rclpy.serialization import serialize_message

    return serialize_message(message)


def _damaged_checkpoints(root: Path) -> None:
    """Checkpoints whose JSON hash matches their tensor file, each broken in one way."""
    root.mkdir()
    tensors_path, meta_path = checkpoint_paths(DEFAULT_WEIGHTS)
    good = tensors_path.read_bytes()
    buffer = io.BytesIO()
    torch.save({'weights': torch.zeros(3)}, buffer)

    def write(name, tensors=good, edit=lambda meta: None):
        meta = json.loads(meta_path.read_text())
        meta['tensors_sha256'] = hashlib.sha256(tensors).hexdigest()
        edit(meta)
        (root / f'{name}.safetensors').write_bytes(tensors)
        (root / f'{name}.json').write_text(json.dumps(meta))

    write('truncated', good[:len(good) // 2])
    write('pickle', pickle.dumps({'weights': [0.0] * 3}))
    write('torch_zip', buffer.getvalue())
    write('no_model', edit=lambda meta: meta.pop('model'))
    write('no_decode', edit=lambda meta: meta.pop('decode'))
    write('model_list', edit=lambda meta: meta.update(model=[1, 2]))
    write('decode_text', edit=lambda meta: meta.update(decode='fast'))
    write('sizes_list', edit=lambda meta: meta['data'].update(class_sizes=[1, 2]))
    write('sizes_text', edit=lambda meta: meta['data'].update(class_sizes={'chair': 'big'}))
    write('data_text', edit=lambda meta: meta.update(data='somewhere'))


def _snapshot(directory: Path) -> dict[str, str]:
    """Every file under a directory (hidden ones included) by its content hash."""
    return {str(p.relative_to(directory)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(directory.rglob('*')) if p.is_file()}


def _stage(library: Path, tmp_path: Path, *names: str) -> None:
    for name in names:
        source = library / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, tmp_path / name)


# (row id, inputs copied into the run directory, argv with {d} for it and {ck} for the damaged
# checkpoints, the reason the one line must give). Exit code 2 for all of them.
COMMAND_ROWS = [
    ('empty npy', ['empty.npy'], 'predict {d}/empty.npy --fps 30 --out {d}/o.json',
     'is not a readable .npy array'),
    ('empty npz', ['empty.npz'], 'predict {d}/empty.npz --out {d}/o.json',
     'is not a readable .npz archive'),
    ('fps array', ['fps_array.npz'], 'predict {d}/fps_array.npz --out {d}/o.json',
     '"fps" must be one number, got an array of shape (2,)'),
    ('complex joints', ['complex.npy'], 'predict {d}/complex.npy --fps 30 --out {d}/o.json',
     'joints must be real numbers, got an array of complex64'),
    ('shorter than min_window_s', ['short.npz'], 'predict {d}/short.npz --out {d}/o.json',
     'spans 3.0 s, less than the 10 s p2r_node needs'),
    ('--out a directory', ['clip.npz'], 'predict {d}/clip.npz --out {d}', 'is a directory'),
    ('--out the npy input', ['clip.npy'], 'predict {d}/clip.npy --fps 30 --out {d}/clip.npy',
     'would overwrite the input'),
    ('--out the npz input', ['clip.npz'], 'predict {d}/clip.npz --out {d}/clip.npz',
     'would overwrite the input'),
    ('--render the input', ['clip.npy'], 'predict {d}/clip.npy --fps 30 --out {d}/o.json '
     '--render {d}/clip.npy', 'would overwrite the input'),
    ('--out the mcap input', ['rec.mcap'], 'predict {d}/rec.mcap --out {d}/rec.mcap',
     'would overwrite the input'),
    ('--out inside the db3 bag', ['rec_db3'], 'predict {d}/rec_db3 --out {d}/rec_db3/rec_db3.db3',
     'would overwrite the input'),
    ('--out-bag the input', ['rec.mcap'], 'predict {d}/rec.mcap --out-bag {d}/rec.mcap --force',
     'would overwrite the input'),
    ('--out and --out-bag one file', ['rec.mcap'], 'predict {d}/rec.mcap --out {d}/x.mcap '
     '--out-bag {d}/x.mcap', 'both name'),
    ('--out and --render one file', ['clip.npz'], 'predict {d}/clip.npz --out {d}/o.json '
     '--render {d}/o.json', 'both name'),
    ('--out-bag of a pose file', ['clip.npz'], 'predict {d}/clip.npz --out {d}/o.json '
     '--out-bag {d}/o.mcap', '--out-bag needs a bag input'),
    ('--floor with a bag', ['rec.mcap'], 'predict {d}/rec.mcap --out {d}/o.json --floor 0',
     '--floor applies to a pose file of one window'),
    ('a rate of 0 in a params file', ['rec.mcap', 'rate0.yaml'], 'predict {d}/rec.mcap --out '
     '{d}/o.json --params-file {d}/rate0.yaml', 'inference_rate_hz must be within [0.01, 100]'),
    ('bvh: truncated MOTION block', ['truncated.bvh'], 'predict {d}/truncated.bvh --out {d}/o.json',
     'MOTION says 600 frames, the file holds 400: truncated?'),
    ('bvh: wrong channel count', ['channels.bvh'], 'predict {d}/channels.bvh --out {d}/o.json',
     'frame 7 has 82 values, the hierarchy has 81 channels'),
    ('bvh: a NaN', ['nan.bvh'], 'predict {d}/nan.bvh --out {d}/o.json',
     'frame 17: mixamorig:Spine Xrotation is nan, not a number'),
    ('bvh: an unknown skeleton', ['unknown.bvh'], 'predict {d}/unknown.bvh --out {d}/o.json',
     'no joint for SMPL-22 pelvis, spine1, spine2, spine3 among its joints (mixamorig:Base,'),
    ('bvh: a joint map naming an unknown joint', ['rec.bvh', 'map.yaml'], 'predict {d}/rec.bvh --out '
     '{d}/o.json --joint-map {d}/map.yaml', "left_foot: {d}/rec.bvh has no joint 'LeftPaw'"),
    ('bvh: to-bag of a truncated file', ['truncated.bvh'], 'to-bag {d}/truncated.bvh --out {d}/o.mcap',
     'MOTION says 600 frames, the file holds 400: truncated?'),
    ('bvh: --layout', ['rec.bvh'], 'predict {d}/rec.bvh --out {d}/o.json --layout unity53',
     '--layout and --convention describe .npy / .npz arrays'),
    ('bvh: unknown units', ['rec.bvh'], 'predict {d}/rec.bvh --out {d}/o.json --units furlong',
     "unknown units 'furlong'"),
    ('npz: --units', ['clip.npz'], 'predict {d}/clip.npz --out {d}/o.json --units cm',
     'units describe .bvh / .mvnx files, not arrays'),
    ('mvnx: truncated', ['truncated.mvnx'], 'predict {d}/truncated.mvnx --out {d}/o.json',
     'not valid XML'),
    ('to-bag over its input', ['clip.npz'], 'to-bag {d}/clip.npz --out {d}/clip.npz --force',
     'would overwrite the input'),
    ('evaluate over its checkpoint', [], 'evaluate --checkpoint {ck}/truncated --data {d} '
     '--out {ck}/truncated', 'would overwrite the input'),
    *[(f'checkpoint: {name}', ['clip.npz'], f'predict {{d}}/clip.npz --out {{d}}/o.json '
       f'--checkpoint {{ck}}/{name}', reason) for name, reason in [
        ('truncated', 'is not a readable safetensors file'),
        ('pickle', 'is not a readable safetensors file'),
        ('torch_zip', 'is not a readable safetensors file'),
        ('no_model', 'checkpoint model must be a mapping, got NoneType'),
        ('no_decode', 'checkpoint decode must be a mapping, got NoneType'),
        ('model_list', 'checkpoint model must be a mapping, got list'),
        ('decode_text', 'checkpoint decode must be a mapping, got str'),
        ('sizes_list', 'data.class_sizes is not a table of sizes per class'),
        ('sizes_text', 'data.class_sizes is not a table of sizes per class'),
        ('data_text', 'checkpoint data must be a mapping, got str'),
    ]],
]


@pytest.mark.parametrize('inputs, argv, reason', [row[1:] for row in COMMAND_ROWS],
                         ids=[row[0] for row in COMMAND_ROWS])
def test_a_bad_command_gets_one_line_and_changes_nothing(library, tmp_path, capsys, inputs, argv,
                                                         reason):
    _stage(library, tmp_path, *inputs)
    checkpoints = _snapshot(library / 'ckpt')
    before = _snapshot(tmp_path)
    code = main(argv.format(d=tmp_path, ck=library / 'ckpt').split())
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith('p2r: error: '), err
    assert reason.format(d=tmp_path) in err[0], err
    assert _snapshot(tmp_path) == before and _snapshot(library / 'ckpt') == checkpoints


def test_a_hard_link_to_the_input_is_the_input(library, tmp_path, capsys):
    _stage(library, tmp_path, 'clip.npz')
    os.link(tmp_path / 'clip.npz', tmp_path / 'alias.json')
    before = _snapshot(tmp_path)
    assert main(['predict', str(tmp_path / 'clip.npz'), '--out', str(tmp_path / 'alias.json')]) == 2
    assert 'would overwrite the input' in capsys.readouterr().err
    assert _snapshot(tmp_path) == before


def test_an_infinite_joint_is_a_missing_joint_for_predict_and_to_bag_alike(library, tmp_path):
    """One documented behaviour: NaN or an infinity marks a joint the source lost."""
    _stage(library, tmp_path, 'inf.npy')
    missing = np.load(tmp_path / 'inf.npy')
    missing[np.isinf(missing)] = np.nan
    np.save(tmp_path / 'nan.npy', missing)
    for name in ('inf', 'nan'):
        assert main(['predict', str(tmp_path / f'{name}.npy'), '--out', str(tmp_path / f'{name}.json'),
                     '--fps', '30', '--quiet']) == 0
    assert (tmp_path / 'inf.json').read_text() == (tmp_path / 'nan.json').read_text()
    assert main(['to-bag', str(tmp_path / 'inf.npy'), '--fps', '30', '--out', str(tmp_path / 'b')]) == 0
    messages = read_messages(tmp_path / 'b', [RECORDED_POSES_TOPIC])
    poses = [joints_from_pose_array(m.decode()) for m in messages]
    assert len(poses) == len(_clip_joints())  # every frame, the last one too
    assert np.isnan(poses[5][3]).all() and np.isfinite(poses[4]).all()


def test_a_bag_with_unusable_messages_says_how_many_it_skipped(library, tmp_path, capsys):
    _stage(library, tmp_path, 'dirty.mcap')
    assert main(['predict', str(tmp_path / 'dirty.mcap'), '--out', str(tmp_path / 'o.json'),
                 '--samples', '0', '--quiet']) == 0
    assert 'skipped 2 unusable (malformed 1, no_frame_id 1)' in capsys.readouterr().out


def test_a_full_disk_is_a_failure_in_one_line_with_nothing_left(library, tmp_path):
    """A file-size limit makes the write fail as a full disk does (EFBIG instead of ENOSPC)."""
    _stage(library, tmp_path, 'clip.npz')
    before = _snapshot(tmp_path)
    script = ('import resource, signal, sys; signal.signal(signal.SIGXFSZ, signal.SIG_IGN); '
              'resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096)); '
              'from p2r_ros.cli import main; sys.exit(main(sys.argv[1:]))')
    run = subprocess.run([sys.executable, '-c', script, 'predict', str(tmp_path / 'clip.npz'), '--out',
                          str(tmp_path / 'o.json'), '--render', str(tmp_path / 'o.png'), '--quiet'],
                         capture_output=True, text=True, timeout=120)
    err = run.stderr.strip().splitlines()
    assert run.returncode == 1 and len(err) == 1 and err[0].startswith('p2r: error: '), err
    assert 'File too large' in err[0]
    assert set(_snapshot(tmp_path)) - set(before) <= {'o.json'}  # the JSON fits; the PNG does not
    assert not [p for p in tmp_path.iterdir() if p.name.startswith('.')]


def test_debug_shows_the_traceback(library, tmp_path):
    _stage(library, tmp_path, 'empty.npy')
    argv = [str(BIN / 'p2r'), 'predict', str(tmp_path / 'empty.npy'), '--fps', '30', '--out',
            str(tmp_path / 'o.json')]
    quiet = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    loud = subprocess.run([*argv, '--debug'], capture_output=True, text=True, timeout=120)
    env = subprocess.run(argv, capture_output=True, text=True, timeout=120,
                         env={**os.environ, 'P2R_DEBUG': '1'})
    assert quiet.returncode == loud.returncode == env.returncode == 2
    assert 'Traceback' not in quiet.stderr and len(quiet.stderr.splitlines()) == 1
    assert 'Traceback' in loud.stderr and 'Traceback' in env.stderr
    assert loud.stderr.splitlines()[-1] == quiet.stderr.splitlines()[-1]


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_a_signal_during_a_bag_run_leaves_no_partial_bag(library, tmp_path, signum):
    _stage(library, tmp_path, 'rec.mcap')
    before = _snapshot(tmp_path)
    proc = subprocess.Popen([str(BIN / 'p2r'), 'predict', str(tmp_path / 'rec.mcap'), '--out-bag',
                             str(tmp_path / 'o.mcap'), '--quiet'], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not [p for p in tmp_path.iterdir() if 'partial' in p.name] and time.monotonic() < deadline:
        time.sleep(0.02)  # until the output bag is being written
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, err
    assert err.strip().splitlines()[-1].startswith('p2r: interrupted'), err
    assert _snapshot(tmp_path) == before and sorted(p.name for p in tmp_path.iterdir()) == ['rec.mcap']


# p2r_node start-up: --ros-args, exit code 2 and the reason.
START_ROWS = [
    ('missing params file', ['--params-file', '{d}/none.yaml'], 'none.yaml not found'),
    ('malformed params file', ['--params-file', '{d}/bad.yaml'], 'bad.yaml is not valid YAML'),
    ('cuda without CUDA', ['-p', 'device:=cuda'], "device 'cuda': CUDA is not available"),
    ('nonsense device', ['-p', 'device:=nonsense'], "device 'nonsense' is not a torch device"),
    ('missing model', ['-p', 'model_path:={d}/none'], 'none.safetensors not found'),
    ('model a directory', ['-p', 'model_path:={d}'], '.safetensors not found'),
    ('model a pose file', ['-p', 'model_path:={d}/bad.yaml'], 'bad.yaml.safetensors not found'),
    ('model truncated', ['-p', 'model_path:={ck}/truncated'], 'is not a readable safetensors file'),
    ('empty world_frame', ['-p', "world_frame:=''"], 'world_frame may not be empty'),
    ('rate 0', ['-p', 'inference_rate_hz:=0.0'], 'inference_rate_hz'),
]


@pytest.mark.parametrize('ros_args, reason', [row[1:] for row in START_ROWS],
                         ids=[row[0] for row in START_ROWS])
def test_node_start_up_with_bad_settings_gets_one_line(library, tmp_path, ros_args, reason):
    if reason.startswith("device 'cuda'") and torch.cuda.is_available():
        pytest.skip('this machine has CUDA, so device cuda is not bad input here')
    (tmp_path / 'bad.yaml').write_text('p2r_node: [not, parameters\n')
    args = [a.format(d=tmp_path, ck=library / 'ckpt') for a in ros_args]
    run = subprocess.run([str(BIN / 'p2r_node'), '--ros-args', *args], capture_output=True,
                         text=True, timeout=120)
    err = run.stderr.strip().splitlines()
    assert run.returncode == 2 and len(err) == 1 and err[0].startswith('p2r: error: '), err
    assert reason in err[0], err


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('after_s', [0.8, 2.0])
def test_a_signal_during_node_start_up_exits_0(signum, after_s):
    proc = subprocess.Popen([str(BIN / 'p2r_node')], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    time.sleep(after_s)
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert 'Traceback' not in err + out


# Live messages into a running p2r_node: the counter each lands in, and the node still works.
def test_live_bad_messages_are_counted_and_the_node_keeps_running(ros_context, executor,
                                                                   shipped_predictor):
    node = P2RNode(shipped_predictor, context=ros_context, parameter_overrides=[
        Parameter('input_reliability', value='reliable'), Parameter('input_depth', value=1000),
        Parameter('min_window_s', value=2.0), Parameter('diagnostics_period_s', value=0.2)])
    executor.add_node(node)
    tester = Node('bad_input_probe', context=ros_context)
    executor.add_node(tester)
    reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    poses = tester.create_publisher(PoseArray, POSES_TOPIC, reliable)
    # The wrong type on the topic, from another participant (one refuses two types on a topic).
    other = Context()
    rclpy.init(context=other)
    stranger = Node('text_talker', context=other)
    text = stranger.create_publisher(String, POSES_TOPIC, reliable)
    assert spin_until(executor, lambda: poses.get_subscription_count() > 0)
    joints = _clip_joints()
    frameless = pose_array(joints[0], START_NS, 'world')
    frameless.header.frame_id = ''
    poses.publish(frameless)
    assert spin_until(executor, lambda: node.counters().get('rejected_no_frame_id') == 1)
    assert spin_until(executor, lambda: node.counters()['wrong_type_publishers'] == 1, timeout_s=5.0)
    text.publish(String(data='hello'))
    for i in range(1, 120):  # 4 s of good poses: the node still infers
        poses.publish(pose_array(joints[i], START_NS + i * 33_333_333, 'world'))
    assert spin_until(executor, lambda: node.counters()['inferences'] >= 1, timeout_s=20.0)
    refused = node.set_parameters([Parameter('world_frame', value='')])[0]
    assert not refused.successful and refused.reason == 'world_frame may not be empty'
    assert node.k4a.world_frame == 'world'
    counts = node.counters()
    assert counts['received'] == 120 and counts['accepted'] == 119
    assert counts['inference_errors'] == 0
    stranger.destroy_node()
    rclpy.try_shutdown(context=other)
    assert spin_until(executor, lambda: node.counters()['wrong_type_publishers'] == 0, timeout_s=5.0)
    executor.remove_node(node)
    node.destroy_node()
