"""From network outputs to boxes: parse, drop implausible proposals, NMS, threshold, score.

Per sample: size = exp(log size), yaw = atan2(sin, cos); a proposal is dropped when a side is
outside [min_size, max_size] or when no root position of the input window lies within the box
grown by root_margin (the person never came near it: official remove_far_box, with an analytic
box test instead of a Delaunay hull); then class-agnostic NMS on the boxes' axis-aligned hulls
(official, IoU 0.1) over the survivors whose objectness passes the threshold.

Thresholding before NMS instead of after (the official order) gives the same survivors and is
cheaper: greedy NMS visits boxes by falling objectness, so a box is only ever suppressed by
higher-scoring boxes, which pass the threshold whenever it does.

Two modes: 'publish' emits each survivor once, labelled by the output's label (argmax, or the
sampled class of a hypothesis), thresholded at publish_threshold (0.5); 'evaluate' thresholds at
eval_threshold (0.05) and emits one copy per class scored p_obj * p_cls, as the official
per_class_proposal evaluation. Either way score = objectness x class probability and the rows come
sorted by score, highest first.
"""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from p2r_ros.classes import CLASSES, NUM_CLASSES
from p2r_ros.geometry import boxes_near_points, check_iou_threshold, nms, wrap_angle
from p2r_ros.model.p2rnet import BoxOutputs, PresetSection

MODES: tuple[str, ...] = ('publish', 'evaluate')


@dataclass(frozen=True)
class DecodeConfig(PresetSection):
    """Post-processing of a preset: plausibility limits, NMS, thresholds on objectness."""

    SECTION: ClassVar[str] = 'decode'

    min_size: float
    max_size: float
    root_margin: float
    nms_iou: float
    publish_threshold: float
    eval_threshold: float

    def __post_init__(self) -> None:
        """Reject limits out of order and thresholds outside [0, 1], naming the field."""
        if not 0.0 < self.min_size < self.max_size:
            raise ValueError(f'need 0 < min_size < max_size, got {self.min_size} and '
                             f'{self.max_size}')
        if self.root_margin < 0.0:
            raise ValueError(f'root_margin must be >= 0, got {self.root_margin}')
        check_iou_threshold(self.nms_iou, 'nms_iou')
        _check_probability(self.publish_threshold, 'publish_threshold')
        _check_probability(self.eval_threshold, 'eval_threshold')


def _check_probability(value: float, name: str) -> float:
    if not isinstance(value, int | float) or isinstance(value, bool) or not 0.0 <= value <= 1.0:
        raise ValueError(f'{name} must be a number in [0, 1], got {value!r}')
    return float(value)


@dataclass(eq=False)
class Detections:
    """The boxes of one sample, sorted by score (highest first)."""

    boxes: np.ndarray  # (N, 7) float64 p2r_ros.geometry rows
    labels: np.ndarray  # (N,) int64 into p2r_ros.classes
    scores: np.ndarray  # (N,) float64 objectness x class probability
    objectness: np.ndarray  # (N,) float64
    slots: np.ndarray  # (N,) int64 proposal slot each box came from (stable across hypotheses)

    def __len__(self) -> int:
        """Number of boxes."""
        return len(self.boxes)

    @property
    def label_names(self) -> list[str]:
        """Class name of each box."""
        return [CLASSES[i] for i in self.labels]


def _softmax(logits: np.ndarray) -> np.ndarray:
    e = np.exp(logits - logits.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def _numpy(t: torch.Tensor) -> np.ndarray:
    return t.detach().to('cpu', torch.float64).numpy()


def _threshold(config: DecodeConfig, mode: str, threshold: float | None) -> float:
    """The objectness threshold of a decode call: the override, else the mode's own."""
    if mode not in MODES:
        raise ValueError(f'unknown decode mode {mode!r}; known: {", ".join(MODES)}')
    if threshold is None:
        threshold = config.publish_threshold if mode == 'publish' else config.eval_threshold
    return _check_probability(threshold, 'threshold')


def _objectness(logits: torch.Tensor) -> np.ndarray:
    return _softmax(_numpy(logits))[..., 1]


def passing_objectness(objectness_logits: torch.Tensor, config: DecodeConfig,
                       mode: str = 'publish', threshold: float | None = None) -> torch.Tensor:
    """(B, S) bool: the proposals whose objectness passes decode_boxes' threshold for the same
    arguments (the same computation, so the same decision): the only ones whose boxes it can emit.
    """
    passing = _objectness(objectness_logits) > _threshold(config, mode, threshold)
    return torch.from_numpy(passing).to(objectness_logits.device)


def decode_boxes(out: BoxOutputs, root: torch.Tensor, config: DecodeConfig,
                 mode: str = 'publish', threshold: float | None = None) -> list[Detections]:
    """Per-sample Detections of one hypothesis (or the ML layout) of a batch.

    root: (B, T, 3) the root trajectory the network saw (Encoding.root). threshold overrides the
    mode's objectness threshold (a box passes when its objectness is strictly greater). Boxes of
    proposals that fail it may be NaN (decode_samples' skipped proposals).
    """
    threshold = _threshold(config, mode, threshold)
    b, s = out.labels.shape
    if not isinstance(root, torch.Tensor) or root.ndim != 3 or root.shape[0] != b \
            or root.shape[2] != 3:
        raise ValueError(f'root must be a tensor of shape ({b}, T, 3), got '
                         f'{tuple(getattr(root, "shape", ()))}')
    center, log_size, heading = _numpy(out.center), _numpy(out.log_size), _numpy(out.heading)
    p_obj = _objectness(out.objectness_logits)
    p_cls = _softmax(_numpy(out.class_logits))
    labels = out.labels.detach().cpu().numpy().astype(np.int64)
    roots = _numpy(root)
    with np.errstate(over='ignore'):
        size = np.exp(log_size)
    in_range = ((size >= config.min_size) & (size <= config.max_size)).all(-1)
    plausible = in_range & (p_obj > threshold)
    yaw = wrap_angle(np.arctan2(heading[..., 0], heading[..., 1]))
    rows, slots = np.nonzero(plausible)
    candidates = np.concatenate([center[rows, slots], size[rows, slots], yaw[rows, slots, None]], axis=1)
    # The hypotheses of one window share its root (expanded, stride 0 over the batch): their
    # candidates then take one far-box test together instead of one per row.
    shared_root = root.stride(0) == 0
    near = np.zeros(len(rows), dtype=bool)
    for i in ([0] if shared_root else range(b)):
        tested = slice(None) if shared_root else rows == i
        near[tested] = boxes_near_points(roots[i], candidates[tested], margin=config.root_margin)
    result = []
    for i in range(b):
        mine = np.flatnonzero((rows == i) & near)
        keep = mine[nms(candidates[mine], p_obj[i, slots[mine]], config.nms_iou, oriented=False)]
        kept_slots, boxes = slots[keep], candidates[keep]
        if mode == 'publish':
            cls = labels[i, kept_slots]
            copies = np.arange(len(kept_slots))
        else:
            cls = np.tile(np.arange(NUM_CLASSES), len(kept_slots))
            copies = np.repeat(np.arange(len(kept_slots)), NUM_CLASSES)
        slot = kept_slots[copies]
        score = p_obj[i, slot] * p_cls[i, slot, cls]
        order = np.argsort(-score, kind='stable')
        result.append(Detections(boxes=boxes[copies][order], labels=cls[order],
                                 scores=score[order], objectness=p_obj[i, slot][order],
                                 slots=slot[order]))
    return result
