"""The training loop, checkpoints, resume and evaluation end to end on a tiny generated dataset."""

import json
import shutil

import numpy as np
import pytest
import torch

from p2r_ros.cli import main
from p2r_ros.core.classes import CLASSES
from p2r_ros.core.files import sha256_file
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.checkpoint import load_checkpoint, save_checkpoint
from p2r_ros.inference.predictor import DEFAULT_WEIGHTS, Predictor
from p2r_ros.model import P2RNetConfig
from p2r_ros.synth.dataset import default_options, generate_dataset
from p2r_ros.training.data import open_dataset
from p2r_ros.training.train import train


def test_train_pools_several_datasets(tiny_data, tmp_path):
    """Two generator versions train as one run, each by its own split; one dataset twice (a copy
    included) is refused before any work."""
    later = tmp_path / 'v3'
    generate_dataset(later, default_options(16, rooms=4, seed=8, behaviour_version=3), workers=1,
                     progress=False)
    run = tmp_path / 'run'
    assert main(['train', '--data', str(tiny_data), '--data', str(later), '--out', str(run),
                 '--epochs', '1', '--max-train', '6', '--max-val', '2', '--quiet']) == 0
    _, meta = load_checkpoint(run / 'last')
    counts = [(d['path'], d['train_sequences'], d['val_sequences']) for d in meta['data']['datasets']]
    assert counts == [(str(tiny_data), 6, min(2, len(open_dataset(tiny_data, 's1/val')))),
                      (str(later), 6, min(2, len(open_dataset(later, 's1/val'))))]
    assert meta['data']['train_sequences'] == 12
    assert meta['data']['val_sequences'] == sum(c[2] for c in counts)
    copy = tmp_path / 'copy'
    shutil.copytree(tiny_data, copy)
    with pytest.raises(ValueError, match='the same dataset is given twice'):
        train([tiny_data, copy], 'small', tmp_path / 'twice', epochs=1, progress=False)
    assert not (tmp_path / 'twice').exists()


def test_train_writes_checkpoints_and_resumes(tiny_data, tmp_path):
    run = tmp_path / 'run'
    first = main(['train', '--data', str(tiny_data), '--out', str(run), '--epochs', '1',
                  '--max-train', '8', '--max-val', '4', '--quiet'])
    assert first == 0
    history = json.loads((run / 'history.json').read_text())
    assert [h['epoch'] for h in history] == [0]
    assert (run / 'curves.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert history[0]['loss']['total'] > 0 and 0.0 <= history[0]['val_map@0.5'] <= 1.0
    _, meta = load_checkpoint(run / 'last')
    assert meta['preset'] == 'small' and meta['epoch'] == 0
    assert meta['classes'][0] == 'bed'
    val_available = len(open_dataset(tiny_data, 's1/val'))
    assert meta['data']['datasets'] == [{
        'path': str(tiny_data), 'manifest_sha256': sha256_file(tiny_data / 'manifest.json'),
        'train_sequences': 8, 'val_sequences': min(4, val_available)}]
    assert meta['data']['train_sequences'] == 8
    assert meta['data']['val_sequences'] == min(4, val_available) >= 1
    # A second run into the same directory needs --resume, and then continues the schedule.
    assert main(['train', '--data', str(tiny_data), '--out', str(run), '--epochs', '2',
                 '--max-train', '8', '--max-val', '4', '--quiet']) == 2
    assert main(['train', '--data', str(tiny_data), '--out', str(run), '--epochs', '2',
                 '--max-train', '8', '--max-val', '4', '--resume', '--quiet']) == 0
    history = json.loads((run / 'history.json').read_text())
    assert [h['epoch'] for h in history] == [0, 1]
    # The two-epoch schedule decays after epoch 0; each entry names the rate it trained at.
    assert [h['lr'] for h in history] == pytest.approx([1e-3, 1e-4])
    best = Predictor.load(run / 'best')
    assert best.meta['epoch'] in (0, 1)
    # The typical target sizes of each class the 8 training sequences hold, which decoding fits to.
    samples = list(open_dataset(tiny_data, 's1/train'))[:8]
    present = {name for s in samples for name in s.target_labels}
    sizes = dict(zip(CLASSES, best.class_sizes, strict=True))
    for wanted in present:
        boxes = np.array([box for s in samples
                          for box, name in zip(s.target_boxes, s.target_labels, strict=True)
                          if name == wanted])
        logs = np.log(sizes[wanted])
        assert sizes[wanted].shape == (best.decode_config.size_templates, 3)
        # Each target lies nearest a template that is the mean log size of those nearest it.
        nearest = ((np.log(boxes[:, None, 3:6]) - logs[None]) ** 2).sum(-1).argmin(axis=1)
        for j in np.unique(nearest):
            np.testing.assert_allclose(logs[j], np.log(boxes[nearest == j, 3:6]).mean(axis=0))
    assert set(meta['data']['class_sizes']) == present
    assert all(np.isnan(sizes[name]).all() for name in set(CLASSES) - present)


def test_evaluate_writes_the_tables(tiny_data, tmp_path, capsys):
    run = tmp_path / 'run'
    assert main(['train', '--data', str(tiny_data), '--out', str(run), '--epochs', '1',
                 '--max-train', '8', '--max-val', '4', '--quiet']) == 0
    assert main(['evaluate', '--checkpoint', str(run / 'best'), '--data', str(tiny_data),
                 '--split', 's1', '--out', str(tmp_path / 'eval'), '--hypotheses', '3',
                 '--quiet']) == 0
    report = json.loads((tmp_path / 'eval.json').read_text())
    assert report['hypotheses'] == 3 and report['sequences'] >= 1
    assert 0.0 <= report['map@0.5'] <= 1.0
    assert set(report['ap@0.5']) == set(report['classes'])
    # One epoch on 8 sequences may publish nothing yet: TMD is then undefined, and says so.
    markdown = (tmp_path / 'eval.md').read_text()
    assert '| mAP@0.5 (ML layout) |' in markdown and '42.2' in markdown
    assert ('undefined: no box published' in markdown) == (report['tmd'] is None)
    # The shipped weights publish boxes, whose hypotheses differ.
    assert main(['evaluate', '--checkpoint', str(DEFAULT_WEIGHTS), '--data', str(tiny_data),
                 '--split', 's1', '--out', str(tmp_path / 'shipped'), '--hypotheses', '3',
                 '--quiet']) == 0
    assert json.loads((tmp_path / 'shipped.json').read_text())['tmd'] >= 1.0
    assert 'TMD' in capsys.readouterr().out


def test_predict_cli_writes_json(tiny_data, tmp_path, demo_joints_path):
    run = tmp_path / 'run'
    assert main(['train', '--data', str(tiny_data), '--out', str(run), '--epochs', '1',
                 '--max-train', '8', '--max-val', '4', '--quiet']) == 0
    out = tmp_path / 'pred.json'
    assert main(['predict', str(demo_joints_path), '--layout', 'unity53', '--convention', 'unity',
                 '--fps', '5', '--samples', '2', '--checkpoint', str(run / 'best'),
                 '--out', str(out), '--render', str(tmp_path / 'pred.png')]) == 0
    assert (tmp_path / 'pred.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    data = json.loads(out.read_text())
    assert data['frame_id'] == 'world' and len(data['samples']) == 2
    assert data['stamp_ns'] == 340 * 200_000_000
    traj = Trajectory.from_array(__import__('numpy').load(demo_joints_path), fps=5.0,
                                 layout='unity53', convention='unity')
    expected = Predictor.load(run / 'best').predict(traj)
    assert [b['label'] for b in data['ml']] == [b.label for b in expected.boxes]
    assert main(['predict', str(demo_joints_path), '--out', str(out)]) == 2  # no --fps


def test_init_starts_from_earlier_weights_of_the_same_preset(tiny_data, tmp_path):
    first, second = tmp_path / 'first', tmp_path / 'second'
    args = ['--data', str(tiny_data), '--epochs', '1', '--max-train', '8', '--max-val', '4',
            '--quiet']
    assert main(['train', '--out', str(first), *args]) == 0
    assert main(['train', '--out', str(second), '--init', str(first / 'best'), *args]) == 0
    _, meta = load_checkpoint(second / 'last')
    assert meta['data']['init'] == str(first / 'best')
    assert main(['train', '--out', str(tmp_path / 'third'), '--init', str(first / 'best'),
                 '--preset', 'paper', *args]) == 2
    # Weights from before the scene context start it at zero; a foreign tensor is refused.
    tensors, meta = load_checkpoint(first / 'best')
    before = {k: v for k, v in tensors.items() if not k.startswith('scene.')}
    save_checkpoint(tmp_path / 'before', before, meta)
    assert main(['train', '--out', str(tmp_path / 'fourth'), '--init', str(tmp_path / 'before'), *args]) == 0
    save_checkpoint(tmp_path / 'foreign', {**tensors, 'extra.weight': torch.zeros(2)}, meta)
    assert main(['train', '--out', str(tmp_path / 'fifth'), '--init', str(tmp_path / 'foreign'), *args]) == 2


def test_lr_replaces_the_presets_starting_rate(tiny_data, tmp_path):
    args = ['--data', str(tiny_data), '--epochs', '2', '--max-train', '8', '--max-val', '4',
            '--quiet']
    assert main(['train', '--out', str(tmp_path / 'run'), '--lr', '2e-4', *args]) == 0
    _, meta = load_checkpoint(tmp_path / 'run' / 'last')
    assert meta['train']['lr'] == 2e-4
    # Two epochs of the small preset's schedule: the second after its decay (gamma 0.1).
    assert [round(entry['lr'], 12) for entry in meta['history']] == [2e-4, 2e-5]
    assert main(['train', '--out', str(tmp_path / 'zero'), '--lr', '0', *args]) == 2
    assert not (tmp_path / 'zero').exists()


def test_class_sizes_from_another_checkpoint_replace_the_runs_own(tiny_data, tmp_path, capsys):
    """A fine-tune on a narrow dataset records (and validates with) the sizes of the checkpoint
    named, not those of its own targets; one with none or with another number per class is refused
    before any training."""
    args = ['--data', str(tiny_data), '--epochs', '1', '--max-train', '4', '--max-val', '2', '--quiet']
    assert main(['train', '--out', str(tmp_path / 'own'), *args]) == 0
    own = load_checkpoint(tmp_path / 'own' / 'best')[1]['data']
    shipped = json.loads(DEFAULT_WEIGHTS.with_suffix('.json').read_text())['data']['class_sizes']
    assert own['class_sizes'] != shipped and 'class_sizes_from' not in own
    run = tmp_path / 'narrow'
    assert main(['train', '--out', str(run), '--class-sizes-from', str(DEFAULT_WEIGHTS), *args]) == 0
    for name in ('best', 'last'):
        data = load_checkpoint(run / name)[1]['data']
        assert data['class_sizes'] == shipped
        assert data['class_sizes_from'] == str(DEFAULT_WEIGHTS)
    assert Predictor.load(run / 'best').class_sizes.tolist() == Predictor.load().class_sizes.tolist()
    tensors, meta = load_checkpoint(DEFAULT_WEIGHTS)
    save_checkpoint(tmp_path / 'sizeless', tensors, {**meta, 'data': {'split': 's1'}})
    one = {name: rows[:1] for name, rows in shipped.items()}
    save_checkpoint(tmp_path / 'one_size', tensors, {**meta, 'data': {**meta['data'], 'class_sizes': one}})
    capsys.readouterr()
    for bad, why in (('sizeless', 'records no data.class_sizes'), ('one_size', 'records 1 sizes per class')):
        assert main(['train', '--out', str(tmp_path / f'run_{bad}'), '--class-sizes-from',
                     str(tmp_path / bad), *args]) == 2
        assert why in capsys.readouterr().err
        assert not (tmp_path / f'run_{bad}').exists()


def test_two_process_ddp_training_under_torchrun(tiny_data, tmp_path):
    """The multi-GPU path on CPU: torchrun, the gloo backend, a DistributedSampler per rank."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    from p2r_ros.inference.predictor import Predictor

    torchrun = Path(sys.executable).parent / 'torchrun'
    run = tmp_path / 'ddp'
    env = {**os.environ, 'OMP_NUM_THREADS': '1'}
    port = str(29400 + os.getpid() % 500)
    done = subprocess.run([str(torchrun), '--nproc_per_node', '2', '--master_port', port, '-m',
                           'p2r_ros.cli', 'train', '--data', str(tiny_data), '--out', str(run),
                           '--epochs', '2', '--max-val', '4'], env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    history = json.loads((run / 'last.json').read_text())['history']
    assert [entry['epoch'] for entry in history] == [0, 1]
    assert history[1]['loss']['total'] < history[0]['loss']['total']
    assert Predictor.load(run / 'last').num_frames == P2RNetConfig.from_preset('small').num_frames


def test_calibrate_writes_a_checkpoint_with_the_fitted_map(tiny_data, tmp_path, capsys):
    out = tmp_path / 'calibrated'
    assert main(['calibrate', '--checkpoint', str(DEFAULT_WEIGHTS), '--data', str(tiny_data),
                 '--split', 's1/train', '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    assert 'expected calibration error' in printed and f'written to {out}' in printed
    meta = json.loads(out.with_suffix('.json').read_text())
    record = meta['calibration']
    assert record['split'] == 's1/train' and record['window_s'] == 120.0 and record['proposals'] > 0
    assert (meta['decode']['objectness_scale'], meta['decode']['objectness_shift']) == (
        record['scale'], record['shift'])
    # The fit maximises the likelihood from the identity map on: its log loss never rises. The
    # binned ECE usually falls too, but on 24 sequences of already well-ranked scores it may not.
    assert record['log_loss_after'] <= record['log_loss_before'] + 1e-12
    assert 0.0 <= record['ece_after'] < 0.3 and 0.0 <= record['ece_before'] < 0.3
    calibrated = Predictor.load(out)
    assert calibrated.decode_config.objectness_scale == record['scale']
    # The same tensors: only what a score means has moved.
    assert out.with_suffix('.safetensors').read_bytes() == \
        DEFAULT_WEIGHTS.with_suffix('.safetensors').read_bytes()
    assert main(['calibrate', '--checkpoint', str(out), '--data', str(tiny_data),
                 '--out', str(out)]) == 2
    assert 'would overwrite the input' in capsys.readouterr().err


def test_validation_sees_each_sequence_as_one_node_window(tiny_data):
    from p2r_ros.training.evaluation import evaluation_examples
    from p2r_ros.training.train import validation_examples

    samples = list(open_dataset(tiny_data))
    cut = validation_examples(samples, 32)
    whole = evaluation_examples(samples, 32)
    for sample, a, b in zip(samples, cut, whole, strict=True):
        seconds = len(sample.joints) / sample.fps
        # A sequence within 120 s is seen whole; a longer one as 120 s of it.
        assert np.array_equal(a['joints'], b['joints']) == (seconds <= 120.0)
    assert any(len(s.joints) / s.fps > 120.0 for s in samples)
