"""`p2r average`: one checkpoint whose weights are the mean of several fine-tunes' weights.

Fine-tunes of one network from one starting point tend to lie in one basin of the loss, where
the mean of their weights scores at least as well as each of them (a "model soup"). The mean is
taken in float64 over every floating tensor; integer tensors (batch-norm step counters, not
weights) are the first checkpoint's. Everything else of the JSON (preset, decode settings, class
sizes, history) is the first checkpoint's too, with an `averaged_from` record of each source's
path and tensor hash; a calibration is no longer valid for the new weights, so the result is
meant to be calibrated again (`p2r calibrate`) and carries no `calibration` record.
"""

from collections.abc import Sequence
from pathlib import Path

from p2r_ros.core.files import check_outputs
from p2r_ros.inference.checkpoint import checkpoint_paths, load_checkpoint, model_tensors, save_checkpoint

# JSON sections that must agree for weights to be averaged: the same network, trained for the
# same input.
_SAME = ('preset', 'model')


def average_checkpoints(sources: Sequence[str | Path], out: str | Path) -> dict:
    """Write checkpoint `out` with the mean weights of `sources` (at least two) and return its
    JSON record. A ValueError names the first source that is another network, and an `out`
    that would overwrite a source is refused before any work.
    """
    if len(sources) < 2:
        raise ValueError(f'averaging needs at least two checkpoints, got {len(sources)}')
    check_outputs([p for source in sources for p in checkpoint_paths(source)],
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
    meta = {k: v for k, v in first_meta.items() if k != 'calibration'}
    if isinstance(meta.get('decode'), dict):  # the sources' calibration does not hold for the mean
        meta['decode'] = {**meta['decode'], 'objectness_scale': 1.0, 'objectness_shift': 0.0}
    meta['averaged_from'] = [{'checkpoint': str(source), 'tensors_sha256': m['tensors_sha256']}
                             for source, (_, m) in zip(sources, loaded, strict=True)]
    save_checkpoint(out, mean, meta)
    return meta
