"""Checkpoints: NAME.safetensors (tensors only, never pickle) beside NAME.json (everything else).

The JSON records the preset and every hyperparameter, the class list and skeleton the weights were
trained for, the hash of the training data's manifest, the metrics at save time, and the SHA-256
of its tensor file, so a JSON can never be paired with the wrong tensors unnoticed.

FORMAT_VERSION changes only when the layout of the files does. A field added to a section since
(a new network size, a new decoding setting) is missing from the checkpoints saved before it, so
load_checkpoint completes their JSON with UPGRADES, each of which fills one such field with the
value that means "as that checkpoint was trained"; the files on disk stay as they were written,
and everything that reads a checkpoint sees one complete for the current code.
"""

import copy
import json
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file

from p2r_ros.core.classes import CLASSES
from p2r_ros.core.files import atomic_output, read_versioned_json, sha256_file
from p2r_ros.inference.errors import CheckpointError
from p2r_ros.model import DecodeConfig

FORMAT = 'p2r_ros.checkpoint'
FORMAT_VERSION = 1
SKELETON = 'smpl22'
# Training checkpoints (`last`) carry the optimiser state under this prefix beside the weights.
OPTIMIZER_PREFIX = 'optimizer.'


def checkpoint_paths(path: str | Path) -> tuple[Path, Path]:
    """(tensors, metadata) paths for NAME, NAME.json or NAME.safetensors."""
    path = Path(path)
    stem = path.with_suffix('') if path.suffix in ('.json', '.safetensors') else path
    return stem.with_name(stem.name + '.safetensors'), stem.with_name(stem.name + '.json')


def save_checkpoint(path: str | Path, tensors: dict[str, torch.Tensor], meta: dict) -> None:
    """Write both files atomically (tensors first, so a JSON always has its tensors). The format
    fields, the class list, the skeleton and the tensors' hash are this function's to write: a
    loaded checkpoint's metadata can be passed back as it is, and its own values of them are
    replaced.
    """
    tensor_path, meta_path = checkpoint_paths(path)
    with atomic_output(tensor_path) as tmp:
        save_file({k: v.detach().cpu().contiguous() for k, v in tensors.items()}, str(tmp))
    record = {**meta, 'format': FORMAT, 'format_version': FORMAT_VERSION, 'classes': list(CLASSES),
              'skeleton': SKELETON, 'tensors_sha256': sha256_file(tensor_path)}
    with atomic_output(meta_path) as tmp:
        tmp.write_text(json.dumps(record, indent=1, sort_keys=True) + '\n')


def _scene_context(meta: dict) -> None:
    """model.scene_context, absent from checkpoints trained before the scene context: False,
    the network they were trained as (their tensors hold no scene.* layers).
    """
    if isinstance(meta.get('model'), dict):
        meta['model'].setdefault('scene_context', False)


def _interaction_head(meta: dict) -> None:
    """model.interaction_head, absent from checkpoints trained before the evidence head: False,
    and with it no interaction loss and no gate (there is no evidence to gate by).
    """
    if isinstance(meta.get('model'), dict) and 'interaction_head' not in meta['model']:
        meta['model']['interaction_head'] = False
        for section, key in (('loss', 'interaction_weight'), ('decode', 'interaction_gate')):
            if isinstance(meta.get(section), dict):
                meta[section].setdefault(key, 0.0 if section == 'loss' else False)


def _decode_settings(meta: dict) -> None:
    """decode.*, a decoding setting newer than the checkpoint (floor_gap, for one): the value of
    the checkpoint's preset. Decoding is post-processing, not learned, so the preset's value is
    what that checkpoint would be decoded with had it been saved today; a checkpoint without a
    preset has none to take and stays incomplete (Predictor.load then names the missing keys).
    """
    if isinstance(meta.get('decode'), dict) and 'preset' in meta:
        meta['decode'] = {**asdict(DecodeConfig.from_preset(meta['preset'])), **meta['decode']}


# In the order the fields were added; each fills only what a checkpoint lacks, so an upgraded or
# current checkpoint passes through unchanged.
UPGRADES: tuple[Callable[[dict], None], ...] = (_scene_context, _interaction_head, _decode_settings)


def upgrade_meta(meta: dict) -> dict:
    """A checkpoint's JSON as read, completed for the current code (UPGRADES); meta is not changed."""
    upgraded = copy.deepcopy(meta)
    for step in UPGRADES:
        step(upgraded)
    return upgraded


def load_checkpoint(path: str | Path) -> tuple[dict[str, torch.Tensor], dict]:
    """(tensors, metadata upgraded for the current code); a CheckpointError says why the pair
    cannot be used.
    """
    tensor_path, meta_path = checkpoint_paths(path)
    for p in (tensor_path, meta_path):
        if not p.is_file():
            raise CheckpointError(f'checkpoint file {p} not found')
    try:
        meta = read_versioned_json(meta_path, FORMAT, FORMAT_VERSION)
    except ValueError as error:
        raise CheckpointError(str(error)) from None
    if meta.get('tensors_sha256') != sha256_file(tensor_path):
        raise CheckpointError(f'{tensor_path.name} does not belong to {meta_path.name}: the tensor file '
                              'was changed or replaced (SHA-256 mismatch)')
    if meta.get('classes') != list(CLASSES):
        raise CheckpointError(f'{meta_path.name} was trained for other classes: {meta.get("classes")}')
    if meta.get('skeleton') != SKELETON:
        raise CheckpointError(f'{meta_path.name} was trained for skeleton {meta.get("skeleton")!r}, '
                              f'not {SKELETON!r}')
    try:
        tensors = load_file(str(tensor_path))
    except SafetensorError as error:  # a hash that matches a file which is no safetensors file
        raise CheckpointError(f'{tensor_path.name} is not a readable safetensors file: {error}') from None
    return tensors, upgrade_meta(meta)


def model_tensors(tensors: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The network weights of a checkpoint, without any optimiser state."""
    return {k: v for k, v in tensors.items() if not k.startswith(OPTIMIZER_PREFIX)}
