"""`p2r average`: one checkpoint whose weights are the mean of several fine-tunes' weights.

Fine-tunes of one network from one starting point tend to lie in one basin of the loss, where
the mean of their weights scores at least as well as each of them (a "model soup"). The mean is
taken in float64 over every floating tensor; integer tensors (batch-norm step counters, not
weights) are the first checkpoint's. The JSON is the first checkpoint's (preset, decode settings,
class sizes, data) with an `averaged_from` record of each source's path and tensor hash, less
what described that checkpoint's own training run (its epoch, history and validation metrics)
and its calibration, which does not hold for other weights: the result is meant to be
calibrated again (`p2r calibrate`).

With validation data, the mean and each source are scored as `p2r train` validates (the ML
layout of one node window of each validation sequence, decoded with the mean's settings and
class sizes, so that only the weights differ), and the mean's figures become its `metrics`:
whether the soup beat its ingredients is then written down, not assumed.
"""

from collections.abc import Sequence
from pathlib import Path

import torch

from p2r_ros.core.files import check_outputs, sha256_file
from p2r_ros.inference.checkpoint import checkpoint_paths, load_checkpoint, model_tensors, save_checkpoint
from p2r_ros.inference.predictor import Predictor
from p2r_ros.training.data import MANIFEST
from p2r_ros.training.train import split_samples, validation_examples
from p2r_ros.training.validation import score_ml

# JSON sections that must agree for weights to be averaged: the same network, trained for the
# same input.
_SAME = ('preset', 'model')
# What the first checkpoint's JSON says of its own training run or its own weights only.
_NOT_THE_MEANS = ('calibration', 'epoch', 'best_map', 'history', 'metrics', 'validation')


def average_checkpoints(sources: Sequence[str | Path], out: str | Path,
                        data: Sequence[str | Path] = (), max_val: int | None = None) -> dict:
    """Write checkpoint `out` with the mean weights of `sources` (at least two) and return its
    JSON record. With `data` (dataset directories), the mean and every source are validated on
    their validation parts at the sources' split level, at most max_val sequences of each.
    A ValueError names the first source that is another network, and an `out` that would
    overwrite a source is refused before any work.
    """
    if len(sources) < 2:
        raise ValueError(f'averaging needs at least two checkpoints, got {len(sources)}')
    check_outputs([*(p for source in sources for p in checkpoint_paths(source)), *data],
                  dict(zip(('--out (.safetensors)', '--out (.json)'), checkpoint_paths(out), strict=True)))
    loaded = [load_checkpoint(source) for source in sources]
    weights = [model_tensors(tensors) for tensors, _ in loaded]
    first_tensors, first_meta = weights[0], loaded[0][1]
    for source, tensors, (_, meta) in zip(sources[1:], weights[1:], loaded[1:], strict=True):
        for key in _SAME:
            if meta.get(key) != first_meta.get(key):
                raise ValueError(f'{source} is another network than {sources[0]}: its {key!r} differs')
        if tensors.keys() != first_tensors.keys() or any(
                tensors[k].shape != first_tensors[k].shape or tensors[k].dtype != first_tensors[k].dtype
                for k in first_tensors):
            raise ValueError(f'{source} has other tensors than {sources[0]}')
    mean = {}
    for key, tensor in first_tensors.items():
        if tensor.is_floating_point():
            total = sum(w[key].double() for w in weights)
            mean[key] = (total / len(weights)).to(tensor.dtype)
        else:
            mean[key] = tensor
    meta = {k: v for k, v in first_meta.items() if k not in _NOT_THE_MEANS}
    if isinstance(meta.get('decode'), dict):  # the sources' calibration does not hold for the mean
        meta['decode'] = {**meta['decode'], 'objectness_scale': 1.0, 'objectness_shift': 0.0}
    meta['averaged_from'] = [{'checkpoint': str(source), 'tensors_sha256': m['tensors_sha256']}
                             for source, (_, m) in zip(sources, loaded, strict=True)]
    if data:
        reports = _validate([mean, *weights], meta, [Path(d) for d in data], max_val)
        meta['metrics'] = reports[0]
        for record, report in zip(meta['averaged_from'], reports[1:], strict=True):
            record['metrics'] = report
    save_checkpoint(out, mean, meta)
    return meta


def _validate(weights: Sequence[dict[str, torch.Tensor]], meta: dict, data: Sequence[Path],
              max_val: int | None) -> list[dict]:
    """The validation metrics of each set of weights, as a training checkpoint records them,
    every one decoded with `meta`'s settings and class sizes; `meta` gains a `validation` record
    of the sequences scored.
    """
    split = meta.get('data', {}).get('split', 's1')
    samples, counts = split_samples(data, f'{split}/val', max_val)
    for root, count in zip(data, counts, strict=True):
        if not count:
            raise ValueError(f'{root}: split {split} has no validation sequences')
    meta['validation'] = {'split': f'{split}/val', 'val_sequences': len(samples), 'datasets': [
        {'path': str(root), 'manifest_sha256': sha256_file(root / MANIFEST), 'val_sequences': count}
        for root, count in zip(data, counts, strict=True)]}
    predictors = [Predictor.from_tensors(tensors, meta) for tensors in weights]
    examples = validation_examples(samples, predictors[0].num_frames)
    reports = []
    for predictor in predictors:
        report = score_ml(predictor, examples)
        reports.append({'val_map@0.25': report['map@0.25'], 'val_map@0.5': report['map@0.5'],
                        'val_ap@0.5': report['ap@0.5']})
    return reports
