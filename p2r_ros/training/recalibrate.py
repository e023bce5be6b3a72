"""`p2r calibrate`: fit a checkpoint's objectness calibration on validation windows, write it.

The network's objectness is trained as a classifier and comes out over-confident on windows
unlike its training batches; the node thresholds it, so a score that overstates itself publishes
boxes the threshold was meant to keep back. The calibration is a logistic map of the (gated)
objectness, fitted by maximum likelihood to whether each kept proposal matches a true object at
IoU 0.1, the overlap below which a box is a stray (training.takes), so that the score says
whether something is there rather than how well the box fits it (training.calibration). It is
fitted on validation sequences cut into windows as a running node cuts them (120 s). The new
checkpoint has the same tensors; its decode settings carry the map, and its JSON a
`calibration` record of what it was fitted on and the ECE before and after.
"""

import dataclasses
from pathlib import Path

from p2r_ros.core.files import check_outputs
from p2r_ros.inference.checkpoint import checkpoint_paths, load_checkpoint, save_checkpoint
from p2r_ros.inference.predictor import Predictor
from p2r_ros.model.decode import calibrate
from p2r_ros.training.augment import AugmentConfig
from p2r_ros.training.calibration import Reliability, fit_calibration, mean_log_loss, reliability, slot_hits
from p2r_ros.training.evaluation import detect, evaluation_examples, ground_truth
from p2r_ros.training.validation import load_part

IOU = 0.1  # a box "is at an object" when it overlaps one by 0.1: not a stray (training.takes)
MIN_OBJECTNESS = 0.1  # proposals below it are the thousands nobody sees; they would swamp the fit


def calibrate_checkpoint(checkpoint: str | Path, data: str | Path, out: str | Path,
                         split: str = 's1/val', every: int = 1,
                         window_s: float = 120.0) -> tuple[Reliability, Reliability, dict]:
    """Fit, write `out`, and return the reliability before and after and the record written.
    An `out` that would overwrite the checkpoint or the data is refused before any work.
    """
    check_outputs([*checkpoint_paths(checkpoint), data],
                  dict(zip(('--out (.safetensors)', '--out (.json)'), checkpoint_paths(out), strict=True)))
    predictor = Predictor.load(checkpoint)
    identity = dataclasses.replace(predictor.decode_config, objectness_scale=1.0,
                                   objectness_shift=0.0)
    samples = load_part(str(data), split, every)
    examples = evaluation_examples(samples, predictor.num_frames, AugmentConfig.node_window(window_s))
    found, _, _ = detect(predictor.network, examples, identity, predictor.class_sizes)
    p, hits = slot_hits(found, ground_truth(examples), IOU)
    kept = p >= MIN_OBJECTNESS
    scale, shift = fit_calibration(p[kept], hits[kept])
    before = reliability(p[kept], hits[kept])
    calibrated = dataclasses.replace(identity, objectness_scale=scale, objectness_shift=shift)
    after = reliability(calibrate(p[kept], scale, shift), hits[kept])
    record = {'data': str(data), 'split': split, 'every': every, 'window_s': window_s,
              'sequences': len(samples), 'proposals': int(kept.sum()), 'iou': IOU,
              'min_objectness': MIN_OBJECTNESS, 'scale': scale, 'shift': shift,
              'ece_before': before.ece, 'ece_after': after.ece,
              'log_loss_before': mean_log_loss(p[kept], hits[kept]),
              'log_loss_after': mean_log_loss(p[kept], hits[kept], scale, shift)}
    tensors, meta = load_checkpoint(checkpoint)
    meta['decode'] = dataclasses.asdict(calibrated)
    meta['calibration'] = record
    save_checkpoint(out, tensors, meta)
    return before, after, record

