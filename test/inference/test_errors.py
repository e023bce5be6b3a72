"""Named failures: callers tell a bad input, window, parameter or bag apart, and all are ValueErrors."""

import hashlib
import json

import numpy as np
import pytest

from p2r_ros.bags.bag import read_messages
from p2r_ros.bags.errors import BagError
from p2r_ros.inference.errors import CheckpointError, InputError, WindowError
from p2r_ros.inference.inputs import load_trajectory
from p2r_ros.inference.predictor import WEIGHTS_DIR, Predictor
from p2r_ros.inference.preprocess import check_window
from p2r_ros.streaming.errors import ParameterError, RejectedFrameError
from p2r_ros.streaming.params import load_params_file
from p2r_ros.streaming.stream import PoseSource


def test_a_pose_file_that_cannot_be_read_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match='not found'):
        load_trajectory(tmp_path / 'absent.npy', fps=30.0)
    np.savez(tmp_path / 'rate.npz', joints=np.zeros((4, 22, 3)))
    with pytest.raises(InputError, match='neither "fps" nor "timestamps_ns"'):
        load_trajectory(tmp_path / 'rate.npz')


def test_a_window_the_model_cannot_run_on_is_a_window_error():
    joints, mask = np.zeros((1, 22, 3)), np.ones((1, 22), bool)
    with pytest.raises(WindowError, match='at least 2 frames'):
        check_window(joints, mask, np.zeros(1))
    with pytest.raises(WindowError, match='pelvis is missing'):
        check_window(np.zeros((2, 22, 3)), np.zeros((2, 22), bool), np.array([0.0, 1.0]))


def test_streaming_and_bag_failures_have_their_own_types(tmp_path):
    with pytest.raises(RejectedFrameError) as rejected:
        PoseSource().convert(np.zeros((5, 3)))
    assert rejected.value.reason == 'joint_count'
    (tmp_path / 'params.yaml').write_text('p2r_node:\n  ros__parameters:\n    layout: smpl99x\n    x: 1\n')
    with pytest.raises(ParameterError, match='unknown p2r_node parameters'):
        load_params_file(tmp_path / 'params.yaml')
    with pytest.raises(BagError, match='not found'):
        list(read_messages(tmp_path / 'no_bag'))


@pytest.mark.parametrize('error', [CheckpointError, InputError, WindowError, ParameterError, BagError])
def test_every_named_failure_is_a_value_error(error):
    assert issubclass(error, ValueError)


def _copy_with_tensors(tmp_path, data: bytes, **meta_changes) -> str:
    """The shipped checkpoint's JSON beside other tensor bytes, its hash made to match them."""
    meta = json.loads((WEIGHTS_DIR / 'p2r_small.json').read_text())
    (tmp_path / 'ckpt.safetensors').write_bytes(data)
    meta.update(tensors_sha256=hashlib.sha256(data).hexdigest(), **meta_changes)
    (tmp_path / 'ckpt.json').write_text(json.dumps(meta))
    return str(tmp_path / 'ckpt')


def test_a_checkpoint_that_cannot_be_used_is_a_checkpoint_error(tmp_path):
    shipped = (WEIGHTS_DIR / 'p2r_small.safetensors').read_bytes()
    with pytest.raises(CheckpointError, match='not found'):
        Predictor.load(tmp_path / 'absent')
    with pytest.raises(CheckpointError, match='not a readable safetensors file'):
        Predictor.load(_copy_with_tensors(tmp_path, shipped[:len(shipped) // 2]))
    with pytest.raises(CheckpointError, match='checkpoint model'):
        Predictor.load(_copy_with_tensors(tmp_path, shipped, model='small'))
    (tmp_path / 'ckpt.json').write_text('{"format": "p2r_ros.checkpoint"')
    with pytest.raises(CheckpointError, match='not valid JSON'):
        Predictor.load(tmp_path / 'ckpt')
