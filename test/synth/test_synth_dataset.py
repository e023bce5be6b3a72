"""The generator end to end: dataset files, splits, determinism, and the physical checks on every
stored sequence, re-measured here from the stored data alone."""

import json

import numpy as np
import pytest

from p2r_ros.cli import main
from p2r_ros.core.actions import ACTION_INDEX
from p2r_ros.core.classes import CLASSES
from p2r_ros.core.geometry import distance_to_boxes, points_to_box_frames
from p2r_ros.core.skeleton import JOINT_INDEX, bone_lengths
from p2r_ros.synth.dataset import default_options, generate_dataset
from p2r_ros.training.data import open_dataset, read_manifest

SEQUENCES, ROOMS = 15, 5
# Profile 1 (every stop an interaction), whose contract these tests state; profile 2 has its own.
OPTIONS = {'rooms': ROOMS, 'seed': 7, 'behaviour_version': 1}
FEET = [JOINT_INDEX[n] for n in ('left_ankle', 'right_ankle', 'left_foot', 'right_foot')]


@pytest.fixture(scope='module')
def dataset_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp('gen') / 'data'
    generate_dataset(out, default_options(SEQUENCES, **OPTIONS), workers=1, progress=False)
    return out


def test_manifest_counts_and_histograms(dataset_dir):
    manifest = read_manifest(dataset_dir)
    counts = manifest['counts']
    assert counts['sequences'] + counts['failed_sequences'] == SEQUENCES
    assert counts['sequences'] >= SEQUENCES - 1 and counts['rooms'] == ROOMS
    dataset = open_dataset(dataset_dir)
    assert len(dataset) == counts['sequences']
    assert counts['frames'] == sum(len(s.joints) for s in dataset)
    labels = [label for s in dataset for label in s.target_labels]
    assert manifest['class_histogram'] == {c: labels.count(c) for c in sorted(set(labels))}
    assert set(labels) <= set(CLASSES)
    assert manifest['generator_version'] and manifest['seed'] == 7 and manifest['fps'] == 5.0


def test_samples_carry_the_contract_fields(dataset_dir):
    for sample in open_dataset(dataset_dir):
        assert sample.joints.dtype == np.float32 and sample.joints.shape[1:] == (22, 3)
        assert sample.fps == 5.0
        assert 1 <= len(sample.target_labels) <= 10
        assert sample.target_boxes.shape == (len(sample.target_labels), 7)
        assert sample.furniture_boxes.shape[0] > len(sample.target_labels)  # clutter and unvisited too
        assert sample.room_id.startswith('room_') and len(sample.room_outline) >= 4
        assert len(sample.action) == len(sample.active_item) == len(sample.joints)


def test_splits_are_disjoint_and_room_level_holds_out_rooms(dataset_dir):
    manifest = read_manifest(dataset_dir)
    every = sorted(i for shard in manifest['shards'] for i in shard['sequence_ids'])
    for level in ('s1', 's2'):
        parts = manifest['splits'][level]
        joined = sorted(parts['train'] + parts['val'] + parts['test'])
        assert joined == every
        assert parts['train']
    rooms = dict(zip(every, manifest['sequence_rooms'], strict=True))
    s2 = manifest['splits']['s2']
    train_rooms = {rooms[i] for i in s2['train']}
    assert train_rooms.isdisjoint(rooms[i] for i in s2['test'] + s2['val'])
    assert s2['test'] and s2['val']


def test_every_stored_sequence_is_physically_valid(dataset_dir):
    for sample in open_dataset(dataset_dir):
        joints = sample.joints.astype(np.float64)
        lengths = bone_lengths(joints)
        assert (lengths.max(0) - lengths.min(0)).max() < 1e-4
        assert joints[:, FEET, 2].min() >= -0.02
        assert np.linalg.norm(np.diff(joints, axis=0), axis=-1).max() * sample.fps <= 5.0
        walking = sample.action == ACTION_INDEX['walk']
        local = points_to_box_frames(joints[walking, 0], sample.furniture_boxes)[..., :2]
        inside = (np.abs(local) <= sample.furniture_boxes[None, :, 3:5] / 2).all(-1)
        assert not inside.any(), f'sequence {sample.sequence_id}: walking pelvis inside furniture'
        for item, box in zip(sample.target_items, sample.target_boxes, strict=True):
            during = sample.active_item == item
            assert during.any()
            nearest = distance_to_boxes(joints[during].reshape(-1, 3), box[None]).min()
            assert nearest <= 0.15, f'sequence {sample.sequence_id}: target {item} untouched'


def test_same_seed_same_bytes_whatever_the_worker_count(dataset_dir, tmp_path):
    again = tmp_path / 'again'
    generate_dataset(again, default_options(SEQUENCES, **OPTIONS), workers=2, progress=False)
    files = sorted(p.relative_to(dataset_dir) for p in dataset_dir.rglob('*') if p.is_file()
                   and p.name not in ('card.md', 'card.png'))
    assert files == sorted(p.relative_to(again) for p in again.rglob('*') if p.is_file())
    for name in files:
        assert (dataset_dir / name).read_bytes() == (again / name).read_bytes(), name


def test_generate_refuses_a_non_empty_directory_and_leaves_nothing_half_written(tmp_path, capsys):
    out = tmp_path / 'data'
    out.mkdir()
    (out / 'precious.txt').write_text('keep me')
    assert main(['generate', '--out', str(out), '--sequences', '2', '--quiet']) == 2
    assert 'not empty' in capsys.readouterr().err
    assert (out / 'precious.txt').read_text() == 'keep me'
    assert main(['generate', '--out', str(tmp_path / 'x'), '--sequences', '2', '--fps', '7',
                 '--quiet']) == 2
    assert 'divide' in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ['data']


def test_cli_card_and_render(dataset_dir, tmp_path, capsys):
    assert main(['dataset-card', str(dataset_dir)]) == 0
    printed = capsys.readouterr().out
    assert '| targets per sequence, mean |' in printed and '7.86' in printed
    assert (dataset_dir / 'card.md').read_text().count('|') > 50
    assert (dataset_dir / 'card.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    png = tmp_path / 'sample.png'
    assert main(['render', str(dataset_dir), '0', '--out', str(png)]) == 0
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' and png.stat().st_size > 20_000
    assert main(['render', str(dataset_dir), '999', '--out', str(png)]) == 2
    assert 'out of range' in capsys.readouterr().err


def test_manifest_is_plain_json_without_timestamps(dataset_dir):
    text = (dataset_dir / 'manifest.json').read_text()
    data = json.loads(text)
    assert 'time' not in ' '.join(data) and str(dataset_dir) not in text
