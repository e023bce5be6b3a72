"""Scoring a model on a dataset split: the paper's tables (AP per class, mAP, MMD, TMD).

Examples are made without augmentation, so a split scores the same on every run; the boxes stay in
the model frame on both sides (prediction and ground truth), which IoU does not care about.
"""

from collections.abc import Sequence

import numpy as np
import torch
from tqdm import tqdm

from p2r_ros.core.classes import CLASSES
from p2r_ros.model import DecodeConfig, Detections, P2RNet, decode_boxes
from p2r_ros.training import metrics
from p2r_ros.training.augment import AugmentConfig, make_example
from p2r_ros.training.data import Sample


def evaluation_examples(samples: Sequence[Sample], num_frames: int,
                        config: AugmentConfig | None = None) -> list[dict[str, np.ndarray]]:
    """The model view of every sample, un-augmented unless `config` says otherwise (an input
    difference to score under); each sample's draws are seeded by its sequence id, so every run
    scores the same examples.
    """
    config = AugmentConfig.none() if config is None else config
    return [make_example(s, num_frames, config, np.random.default_rng(s.sequence_id), with_resting=True)
            for s in samples]


def _batches(examples: list[dict], batch_size: int, device: torch.device):
    for start in range(0, len(examples), batch_size):
        chunk = examples[start:start + batch_size]
        yield {key: torch.from_numpy(np.stack([e[key] for e in chunk])).to(device)
               for key in ('joints', 'mask', 'resting')}


@torch.no_grad()
def detect(model: P2RNet, examples: list[dict], decode_config: DecodeConfig,
           sizes: np.ndarray | None = None, batch_size: int = 16, hypotheses: int = 0,
           seed: int = 0, progress: bool = False,
           ) -> tuple[list[Detections], list[list[Detections]], list[list[Detections]]]:
    """Evaluation-mode detections of the ML layout; per hypothesis, evaluation-mode and
    published (objectness > t_o) detections of the sampled layouts. sizes: the class_sizes of the
    weights' training data (decode_boxes).
    """
    model.eval()
    device = next(model.parameters()).device
    generator = torch.Generator(device=device).manual_seed(seed)
    ml: list[Detections] = []
    sampled_eval: list[list[Detections]] = [[] for _ in range(hypotheses)]
    sampled_pub: list[list[Detections]] = [[] for _ in range(hypotheses)]
    total = -(-len(examples) // batch_size)
    for batch in tqdm(_batches(examples, batch_size, device), total=total, disable=not progress,
                      desc='evaluate', leave=False):
        enc = model.encode(batch['joints'], batch['mask'], batch['resting'])
        ml.extend(decode_boxes(model.decode_ml(enc), enc.root, decode_config, 'evaluate', sizes=sizes,
                               resting=enc.resting, feet=enc.feet))
        if hypotheses:
            for h, out in enumerate(model.decode_samples(enc, hypotheses, generator)):
                for mode, found in (('evaluate', sampled_eval[h]), ('publish', sampled_pub[h])):
                    found.extend(decode_boxes(out, enc.root, decode_config, mode, sizes=sizes,
                                              resting=enc.resting, feet=enc.feet))
    return ml, sampled_eval, sampled_pub


def _metric_detections(found: Detections) -> metrics.ScoredBoxes:
    return metrics.ScoredBoxes(found.boxes, found.labels, found.scores)


def ground_truth(examples: list[dict]) -> list[metrics.GroundTruth]:
    """Metric ground truth of each example (its real, unpadded boxes)."""
    return [metrics.GroundTruth(e['boxes'][e['box_mask']].astype(np.float64),
                                e['labels'][e['box_mask']]) for e in examples]


def score(ml: list[Detections], truth: list[metrics.GroundTruth],
          sampled_eval: list[list[Detections]] | None = None,
          sampled_pub: list[list[Detections]] | None = None,
          rooms: Sequence[str] | None = None, seed: int = 0, level: float = 0.9) -> dict:
    """The paper's numbers: mAP and per-class AP at 0.25 and 0.5, and MMD and TMD if sampled.
    With each test sequence's room, also the `level` bootstrap interval of each mAP, the
    sequences drawn by room (metrics.map_interval): how far a test set of as many other rooms of
    the same kind could put it.
    """
    found = [_metric_detections(d) for d in ml]
    results = metrics.evaluate(found, truth)
    report = {}
    for threshold, result in results.items():
        key = f'{threshold:g}'
        report[f'map@{key}'] = result.mean_ap
        report[f'recall@{key}'] = result.mean_recall
        report[f'ap@{key}'] = {c: r.ap for c, r in result.per_class.items()}
        if rooms is not None:
            report[f'map@{key}_interval'] = list(metrics.map_interval(
                found, truth, threshold, level=level, seed=seed, groups=rooms))
    if sampled_eval:
        runs = [[_metric_detections(d) for d in run] for run in sampled_eval]
        for threshold in metrics.AP_IOU_THRESHOLDS:
            key = f'{threshold:g}'
            report[f'mmd@{key}'] = metrics.mmd_whole_run(runs, truth, threshold).mean_ap
            report[f'mmd_best_of_n@{key}'] = metrics.mmd_best_of_n(runs, truth, threshold).mean_ap
        per_sample = [[metrics.SlotPrediction(run[s].slots, run[s].boxes, run[s].labels)
                       for run in sampled_pub] for s in range(len(truth))]
        # A model that publishes nothing anywhere (an early epoch) has no diversity to measure.
        survived = any(len(h.slots) for hyps in per_sample for h in hyps)
        report['tmd'] = metrics.total_mutual_diversity(per_sample) if survived else None
    report['classes'] = [c for c in CLASSES if c in report['ap@0.5']]
    return report
