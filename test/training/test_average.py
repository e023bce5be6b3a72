"""`p2r average`: the mean of fine-tunes' weights, uncalibrated, with a record of its sources."""

import json

import pytest
import torch

from p2r_ros.cli import main
from p2r_ros.inference.checkpoint import load_checkpoint, save_checkpoint
from p2r_ros.inference.predictor import DEFAULT_WEIGHTS, Predictor
from p2r_ros.training.average import average_checkpoints


def _shifted(tmp_path, shift: float, **meta_changes) -> str:
    """The shipped checkpoint with `shift` added to every floating tensor, saved as a new one."""
    tensors, meta = load_checkpoint(DEFAULT_WEIGHTS)
    moved = {k: v + shift if v.is_floating_point() else v for k, v in tensors.items()}
    path = str(tmp_path / f'shifted_{shift:g}')
    save_checkpoint(path, moved, {**meta, **meta_changes})
    return path


def test_the_mean_of_two_checkpoints_is_their_weights_halfway(tmp_path, capsys):
    source = _shifted(tmp_path, 1.0)
    out = tmp_path / 'soup'
    assert main(['average', '--checkpoint', str(DEFAULT_WEIGHTS), '--checkpoint', source,
                 '--out', str(out)]) == 0
    assert f'written to {out}' in capsys.readouterr().out
    shipped, _ = load_checkpoint(DEFAULT_WEIGHTS)
    mean, meta = load_checkpoint(out)
    for key, tensor in shipped.items():
        expected = tensor.double() + 0.5 if tensor.is_floating_point() else tensor
        torch.testing.assert_close(mean[key].double(), expected.double(), rtol=0, atol=1e-6)
        assert mean[key].dtype == tensor.dtype
    # The first checkpoint's JSON, but its calibration does not hold for other weights.
    assert (meta['decode']['objectness_scale'], meta['decode']['objectness_shift']) == (1.0, 0.0)
    assert 'calibration' not in meta
    first = json.loads(DEFAULT_WEIGHTS.with_suffix('.json').read_text())
    assert meta['data']['class_sizes'] == first['data']['class_sizes']
    second = json.loads((tmp_path / 'shifted_1.json').read_text())
    assert [s['tensors_sha256'] for s in meta['averaged_from']] == [first['tensors_sha256'],
                                                                    second['tensors_sha256']]
    assert Predictor.load(out).num_frames == Predictor.load().num_frames


def test_a_checkpoint_averaged_with_itself_keeps_its_tensors_bit_for_bit(tmp_path):
    average_checkpoints([DEFAULT_WEIGHTS, DEFAULT_WEIGHTS], tmp_path / 'same')
    shipped, _ = load_checkpoint(DEFAULT_WEIGHTS)
    same, _ = load_checkpoint(tmp_path / 'same')
    assert all(torch.equal(same[k], shipped[k]) for k in shipped)


def test_one_checkpoint_another_network_or_an_output_over_a_source_is_refused(tmp_path, capsys):
    with pytest.raises(ValueError, match='at least two checkpoints, got 1'):
        average_checkpoints([DEFAULT_WEIGHTS], tmp_path / 'one')
    other = _shifted(tmp_path, 0.0, preset='paper')
    with pytest.raises(ValueError, match="another network than .*'preset' differs"):
        average_checkpoints([DEFAULT_WEIGHTS, other], tmp_path / 'mixed')
    assert not (tmp_path / 'mixed.json').exists() and not (tmp_path / 'mixed.safetensors').exists()
    source = _shifted(tmp_path, 1.0)
    assert main(['average', '--checkpoint', str(DEFAULT_WEIGHTS), '--checkpoint', source,
                 '--out', source]) == 2
    assert 'would overwrite the input' in capsys.readouterr().err
