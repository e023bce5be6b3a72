"""`p2r average`: the mean of fine-tunes' weights, uncalibrated, with a record of its sources."""

import json
from dataclasses import replace

import pytest
import torch

from p2r_ros.cli import main
from p2r_ros.core.files import sha256_file
from p2r_ros.inference.checkpoint import load_checkpoint, save_checkpoint
from p2r_ros.inference.predictor import DEFAULT_WEIGHTS, Predictor
from p2r_ros.training.average import average_checkpoints
from p2r_ros.training.data import open_dataset
from p2r_ros.training.train import validation_examples
from p2r_ros.training.validation import score_ml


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
    # Nor do the first one's training run and its validation describe the mean.
    assert not {'epoch', 'best_map', 'history', 'metrics', 'validation'} & set(meta)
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


def test_with_data_the_mean_and_each_source_record_their_validation(tiny_data, tmp_path, capsys):
    """Validated as p2r train validates: the figures of shipped weights averaged with themselves
    are the shipped weights' own on the same windows, for the mean and for both sources."""
    out = tmp_path / 'validated'
    assert main(['average', '--checkpoint', str(DEFAULT_WEIGHTS), '--checkpoint', str(DEFAULT_WEIGHTS),
                 '--data', str(tiny_data), '--max-val', '5', '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    _, meta = load_checkpoint(out)
    shipped = Predictor.load()
    uncalibrated = Predictor(shipped.model, replace(shipped.decode_config, objectness_scale=1.0,
                                                    objectness_shift=0.0), shipped.meta)
    samples = list(open_dataset(tiny_data, 's1/val'))  # 2: fewer than --max-val
    expected = score_ml(uncalibrated, validation_examples(samples, shipped.num_frames))
    assert expected['map@0.25'] > 0.0
    assert meta['metrics']['val_map@0.5'] == pytest.approx(expected['map@0.5'], abs=1e-9)
    assert meta['metrics']['val_map@0.25'] == pytest.approx(expected['map@0.25'], abs=1e-9)
    assert meta['metrics']['val_ap@0.5'] == pytest.approx(expected['ap@0.5'], abs=1e-9)
    assert [s['metrics'] for s in meta['averaged_from']] == [meta['metrics']] * 2
    assert meta['validation'] == {'split': 's1/val', 'val_sequences': len(samples), 'datasets': [
        {'path': str(tiny_data), 'manifest_sha256': sha256_file(tiny_data / 'manifest.json'),
         'val_sequences': len(samples)}]}
    assert f'the mean: {expected["map@0.25"]:.3f} / {expected["map@0.5"]:.3f}' in printed
    # A dataset without the split's validation part is refused, and nothing is written.
    empty = tmp_path / 'empty'
    with pytest.raises(ValueError):
        average_checkpoints([DEFAULT_WEIGHTS, DEFAULT_WEIGHTS], tmp_path / 'none', data=[empty])
    assert not (tmp_path / 'none.json').exists() and not (tmp_path / 'none.safetensors').exists()
