import json

import numpy as np
import pytest

from p2r_ros.training.data import FORMAT, FORMAT_VERSION, Sample, open_dataset, read_shard, write_shard


def make_sample(sequence_id: int, frames: int, items: int, rng: np.random.Generator) -> Sample:
    boxes = np.column_stack([rng.uniform(-2, 2, (items, 3)), rng.uniform(0.2, 2, (items, 3)),
                             rng.uniform(-np.pi, np.pi, items)])
    return Sample(
        sequence_id=sequence_id, room_id=f'room_{sequence_id % 2:05d}', room_kind='kitchen',
        fps=5.0, joints=rng.normal(size=(frames, 22, 3)).astype(np.float32),
        action=rng.integers(0, 5, frames).astype(np.int8),
        active_item=rng.integers(-1, items, frames).astype(np.int16),
        room_outline=np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]]),
        furniture_boxes=boxes, furniture_labels=[f'item{i}' for i in range(items)],
        target_items=np.array([items - 1, 0]), target_interactions=['sit', 'switch'],
        body_height=1.7)


def test_shard_round_trip_keeps_every_field(tmp_path):
    rng = np.random.default_rng(0)
    samples = [make_sample(i, frames=10 + 3 * i, items=3 + i, rng=rng) for i in range(4)]
    write_shard(tmp_path / 'a.npz', samples)
    back = read_shard(tmp_path / 'a.npz')
    assert len(back) == 4
    for original, loaded in zip(samples, back, strict=True):
        np.testing.assert_array_equal(loaded.joints, original.joints)
        np.testing.assert_array_equal(loaded.furniture_boxes, original.furniture_boxes)
        np.testing.assert_array_equal(loaded.action, original.action)
        np.testing.assert_array_equal(loaded.active_item, original.active_item)
        assert loaded.furniture_labels == original.furniture_labels
        assert loaded.target_labels == [original.furniture_labels[-1], original.furniture_labels[0]]
        np.testing.assert_array_equal(loaded.target_boxes, original.furniture_boxes[[-1, 0]])
        assert loaded.target_interactions == ['sit', 'switch']
        assert (loaded.sequence_id, loaded.room_id, loaded.fps) == (
            original.sequence_id, original.room_id, 5.0)


def test_shard_bytes_depend_only_on_content(tmp_path):
    rng = np.random.default_rng(1)
    samples = [make_sample(i, 8, 2, rng) for i in range(3)]
    write_shard(tmp_path / 'a.npz', samples)
    write_shard(tmp_path / 'b.npz', samples)
    assert (tmp_path / 'a.npz').read_bytes() == (tmp_path / 'b.npz').read_bytes()


def write_dataset(root, samples_per_shard):
    (root / 'shards').mkdir(parents=True)
    shards = []
    rng = np.random.default_rng(2)
    next_id = 0
    for k, count in enumerate(samples_per_shard):
        samples = [make_sample(next_id + i, 6, 2, rng) for i in range(count)]
        next_id += count
        write_shard(root / 'shards' / f'shard_{k:05d}.npz', samples)
        shards.append({'file': f'shard_{k:05d}.npz', 'sequence_ids': [s.sequence_id for s in samples]})
    splits = {'s1': {'train': [0, 1, 3], 'val': [4], 'test': [2]},
              's2': {'train': [0, 2, 4], 'val': [1], 'test': [3]}}
    manifest = {'format': FORMAT, 'format_version': FORMAT_VERSION, 'shards': shards, 'splits': splits}
    (root / 'manifest.json').write_text(json.dumps(manifest))


def test_open_dataset_reads_splits_across_shards(tmp_path):
    write_dataset(tmp_path, [2, 2, 1])
    everything = open_dataset(tmp_path)
    assert [s.sequence_id for s in everything] == [0, 1, 2, 3, 4]
    train = open_dataset(tmp_path, 's1/train')
    assert [s.sequence_id for s in train] == [0, 1, 3]
    assert train[-1].sequence_id == 3
    assert [s.sequence_id for s in open_dataset(tmp_path, 's2/test')] == [3]
    with pytest.raises(IndexError):
        train[3]


def test_open_dataset_rejects_bad_paths_and_splits(tmp_path):
    with pytest.raises(ValueError, match='not a p2r_ros dataset'):
        open_dataset(tmp_path)
    (tmp_path / 'manifest.json').write_text('{not json')
    with pytest.raises(ValueError, match='not valid JSON'):
        open_dataset(tmp_path)
    (tmp_path / 'manifest.json').write_text('{"format": "something else"}')
    with pytest.raises(ValueError, match='manifest'):
        open_dataset(tmp_path)
    write_dataset(tmp_path / 'ok', [1, 1, 1, 1, 1])
    with pytest.raises(ValueError, match='unknown split'):
        open_dataset(tmp_path / 'ok', 's3/train')
