"""Datasets on disk: the sample record, the shard format, and reading them back.

A dataset directory holds `manifest.json` (what was generated, its statistics and its splits) and
`shards/shard_NNNNN.npz`, each holding a run of whole sequences with their frames, furniture and
targets concatenated and indexed by offset arrays. Shards load one at a time on demand, so a dataset
of any size is read with the memory of one shard.
"""

import io
import zipfile
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.files import read_versioned_json

FORMAT = 'p2r_ros.dataset'
FORMAT_VERSION = 1
MANIFEST = 'manifest.json'
SHARD_DIR = 'shards'
SPLIT_NAMES = ('s1/train', 's1/val', 's1/test', 's2/train', 's2/val', 's2/test')
_CACHED_SHARDS = 2
# A fixed zip timestamp keeps shards byte-identical for the same seed.
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)


@dataclass
class Sample:
    """One stored sequence, in REP 103 metres with the floor at z = 0."""

    sequence_id: int
    room_id: str
    room_kind: str
    fps: float
    joints: np.ndarray  # (T, 22, 3) float32
    action: np.ndarray  # (T,) int8 into p2r_ros.core.actions.ACTIONS
    active_item: np.ndarray  # (T,) int16 into the furniture, -1 when none
    room_outline: np.ndarray  # (P, 2) floor polygon, counter-clockwise
    furniture_boxes: np.ndarray  # (M, 7) every object in the room, targets included
    furniture_labels: list[str]  # (M,) class names, or clutter kinds that are never ground truth
    target_items: np.ndarray  # (K,) indices into the furniture, in interaction order
    target_interactions: list[str]  # (K,) the interaction performed with each target
    body_height: float

    @property
    def target_boxes(self) -> np.ndarray:
        """(K, 7) boxes of the objects the person interacted with: the ground truth."""
        return self.furniture_boxes[self.target_items]

    @property
    def target_labels(self) -> list[str]:
        """(K,) class names of the targets."""
        return [self.furniture_labels[i] for i in self.target_items]

    @property
    def target_class_ids(self) -> np.ndarray:
        """(K,) int64 ids of the targets' classes into p2r_ros.core.classes.CLASSES."""
        return np.array([CLASS_INDEX[name] for name in self.target_labels], dtype=np.int64)


def _concat(parts: list[np.ndarray], dtype: type, tail: tuple[int, ...]) -> np.ndarray:
    return np.concatenate(parts).astype(dtype) if parts else np.zeros((0, *tail), dtype)


def _offsets(lengths: list[int]) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)


def encode_shard(samples: list[Sample]) -> dict[str, np.ndarray]:
    """The arrays of one shard (no pickled objects: strings are fixed-width unicode arrays)."""
    return {
        'sequence_id': np.array([s.sequence_id for s in samples], dtype=np.int64),
        'room_id': np.array([s.room_id for s in samples], dtype=np.str_),
        'room_kind': np.array([s.room_kind for s in samples], dtype=np.str_),
        'fps': np.array([s.fps for s in samples], dtype=np.float64),
        'body_height': np.array([s.body_height for s in samples], dtype=np.float64),
        'frame_offsets': _offsets([len(s.joints) for s in samples]),
        'joints': _concat([s.joints for s in samples], np.float32, (22, 3)),
        'action': _concat([s.action for s in samples], np.int8, ()),
        'active_item': _concat([s.active_item for s in samples], np.int16, ()),
        'outline_offsets': _offsets([len(s.room_outline) for s in samples]),
        'room_outline': _concat([s.room_outline for s in samples], np.float64, (2,)),
        'item_offsets': _offsets([len(s.furniture_boxes) for s in samples]),
        'furniture_boxes': _concat([s.furniture_boxes for s in samples], np.float64, (7,)),
        'furniture_labels': np.array(
            [label for s in samples for label in s.furniture_labels], dtype=np.str_),
        'target_offsets': _offsets([len(s.target_items) for s in samples]),
        'target_items': _concat([s.target_items for s in samples], np.int64, ()),
        'target_interactions': np.array(
            [kind for s in samples for kind in s.target_interactions], dtype=np.str_),
    }


def decode_shard(arrays: dict[str, np.ndarray]) -> list[Sample]:
    """Inverse of encode_shard."""
    frames, outline = arrays['frame_offsets'], arrays['outline_offsets']
    items, targets = arrays['item_offsets'], arrays['target_offsets']
    samples = []
    for i in range(len(arrays['sequence_id'])):
        f, o = slice(frames[i], frames[i + 1]), slice(outline[i], outline[i + 1])
        m, k = slice(items[i], items[i + 1]), slice(targets[i], targets[i + 1])
        samples.append(Sample(
            sequence_id=int(arrays['sequence_id'][i]),
            room_id=str(arrays['room_id'][i]),
            room_kind=str(arrays['room_kind'][i]),
            fps=float(arrays['fps'][i]),
            joints=arrays['joints'][f],
            action=arrays['action'][f],
            active_item=arrays['active_item'][f],
            room_outline=arrays['room_outline'][o],
            furniture_boxes=arrays['furniture_boxes'][m],
            furniture_labels=[str(x) for x in arrays['furniture_labels'][m]],
            target_items=arrays['target_items'][k],
            target_interactions=[str(x) for x in arrays['target_interactions'][k]],
            body_height=float(arrays['body_height'][i]),
        ))
    return samples


def write_shard(path: Path, samples: list[Sample]) -> None:
    """Write an uncompressed .npz whose bytes depend only on the samples."""
    with zipfile.ZipFile(path, 'w', compression=zipfile.ZIP_STORED) as archive:
        for name, array in encode_shard(samples).items():
            buffer = io.BytesIO()
            np.lib.format.write_array(buffer, np.ascontiguousarray(array), allow_pickle=False)
            archive.writestr(zipfile.ZipInfo(name + '.npy', date_time=_ZIP_DATE), buffer.getvalue())


def read_shard(path: Path) -> list[Sample]:
    """Samples of one shard file."""
    with np.load(path, allow_pickle=False) as archive:
        return decode_shard({name: archive[name] for name in archive.files})


class Dataset(Sequence):
    """An indexable view of a dataset directory, optionally restricted to one split."""

    def __init__(self, root: Path, manifest: dict, sequence_ids: list[int]) -> None:
        self.root = root
        self.manifest = manifest
        self.sequence_ids = sequence_ids
        self._where = {}
        for shard_index, shard in enumerate(manifest['shards']):
            for local, sequence_id in enumerate(shard['sequence_ids']):
                self._where[sequence_id] = (shard_index, local)
        missing = [i for i in sequence_ids if i not in self._where]
        if missing:
            raise ValueError(f'{root}: split lists {len(missing)} sequences that no shard holds')
        self._cache: OrderedDict[int, list[Sample]] = OrderedDict()

    def __len__(self) -> int:
        return len(self.sequence_ids)

    def __getitem__(self, index: int) -> Sample:
        if not -len(self) <= index < len(self):
            raise IndexError(f'index {index} out of range for {len(self)} samples')
        shard_index, local = self._where[self.sequence_ids[index]]
        return self._shard(shard_index)[local]

    def _shard(self, shard_index: int) -> list[Sample]:
        if shard_index in self._cache:
            self._cache.move_to_end(shard_index)
        else:
            path = self.root / SHARD_DIR / self.manifest['shards'][shard_index]['file']
            self._cache[shard_index] = read_shard(path)
            if len(self._cache) > _CACHED_SHARDS:
                self._cache.popitem(last=False)
        return self._cache[shard_index]


def read_manifest(path: str | Path) -> dict:
    """The manifest of a dataset directory; a ValueError says why a directory is not one."""
    root = Path(path)
    manifest_path = root / MANIFEST
    if not manifest_path.is_file():
        raise ValueError(f'{root} is not a p2r_ros dataset (no {MANIFEST})')
    return read_versioned_json(manifest_path, FORMAT, FORMAT_VERSION)


def open_dataset(path: str | Path, split: str | None = None) -> Dataset:
    """Samples of a dataset directory: all of them, or one split such as 's1/train' or 's2/test'."""
    root = Path(path)
    manifest = read_manifest(root)
    if split is None:
        ids = [i for shard in manifest['shards'] for i in shard['sequence_ids']]
    elif split in SPLIT_NAMES:
        level, part = split.split('/')
        ids = manifest['splits'][level][part]
    else:
        raise ValueError(f'unknown split {split!r}; known: {", ".join(SPLIT_NAMES)}')
    return Dataset(root, manifest, ids)
