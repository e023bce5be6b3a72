"""From network outputs to boxes: parse, drop implausible proposals, NMS, threshold, score.

Per sample: size = exp(log size), yaw = atan2(sin, cos); a proposal is dropped when a side is
outside [min_size, max_size] or when no root position of the input window lies within the box
grown by root_margin (the person never came near it: official remove_far_box, with an analytic
box test instead of a Delaunay hull); then class-agnostic NMS on the boxes' axis-aligned hulls
(official, IoU 0.1) over the survivors whose objectness passes the threshold. Then each emitted box
is fitted to its class: its log size moves by the weight size_prior towards the nearest of the
class's typical training sizes (with_class_sizes), and a box of a floor-standing class
(p2r_ros.core.classes.FLOOR_CLASSES) whose bottom is within floor_gap of the floor (z = 0, where
preprocessing put it) is set down on it, keeping its height (set_on_floor). Last, with free_path,
a box of a class nobody sits or lies on (p2r_ros.core.classes.SEAT_CLASSES are the others) is
dropped when the root path at standing height passes over its footprint shrunk by
free_path_margin, and a box of a class nobody rests on or puts their feet under (not
RESTED_ON_CLASSES nor KNEE_SPACE_CLASSES) when a foot joint is inside it, the footprint shrunk
the same (off_the_path): where the upright pelvis went or a foot stood, no cabinet or stove
stands, whereas a seat has the pelvis over it by its nature. And with seat_evidence, before the class fit,
a box labelled with a class that is sat or lain on (p2r_ros.core.classes.RESTED_ON_CLASSES) that
no resting frame of the window (p2r_ros.model.posture) has the pelvis over, within
seat_evidence_margin, cannot be of any seat class (unseated): its class probabilities are those
of the other classes, renormalised, and its label the likeliest of them. A chair is where
somebody sat; a low thing a bag was put down on, with nobody sitting, is more likely a cabinet.

Thresholding before NMS instead of after (the official order) gives the same survivors and is
cheaper: greedy NMS visits boxes by falling objectness, so a box is only ever suppressed by
higher-scoring boxes, which pass the threshold whenever it does.

Two modes: 'publish' emits each survivor once, labelled by the output's label (argmax, or the
sampled class of a hypothesis), thresholded at publish_threshold (0.5), and, since the class fit
can grow two boxes that were apart as proposals into one desk twice, drops a box that overlaps a
better one of its class by more than nms_iou after the fit (once_per_object); 'evaluate' thresholds at
eval_threshold (0.05) and emits one copy per class scored p_obj * p_cls, as the official
per_class_proposal evaluation. Either way score = objectness x class probability and the rows come
sorted by score, highest first.
"""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from p2r_ros.core.checks import require_count
from p2r_ros.core.classes import (
    CLASS_INDEX,
    CLASSES,
    FLOOR_CLASSES,
    KNEE_SPACE_CLASSES,
    NUM_CLASSES,
    RESTED_ON_CLASSES,
    SEAT_CLASSES,
)
from p2r_ros.core.geometry import (
    boxes_near_points,
    check_iou_threshold,
    nms,
    path_crosses_footprints,
    points_in_boxes,
    wrap_angle,
)
from p2r_ros.core.skeleton import UPRIGHT_PELVIS_HEIGHT
from p2r_ros.model.config import PresetSection
from p2r_ros.model.p2rnet import BoxOutputs
from p2r_ros.model.posture import RESTING_PELVIS_HEIGHT

MODES: tuple[str, ...] = ('publish', 'evaluate')
_ON_FLOOR = np.array([name in FLOOR_CLASSES for name in CLASSES])
_SEATS = np.array([name in SEAT_CLASSES for name in CLASSES])
_RESTED_ON = np.array([name in RESTED_ON_CLASSES for name in CLASSES])
_FOOTLESS = np.array([name not in RESTED_ON_CLASSES | KNEE_SPACE_CLASSES for name in CLASSES])


@dataclass(frozen=True)
class DecodeConfig(PresetSection):
    """Post-processing of a preset: plausibility limits, NMS, thresholds on objectness."""

    SECTION: ClassVar[str] = 'decode'

    min_size: float
    max_size: float
    root_margin: float
    nms_iou: float
    size_templates: int  # typical sizes per class that training records (class_sizes)
    size_prior: float  # weight of the nearest of them in a box's log size, in [0, 1]
    floor_gap: float  # m, set_on_floor's reach; 0 leaves every box where the network put it
    free_path: bool  # drop a non-seat box the upright root path crosses or a foot is in (off_the_path)
    free_path_margin: float  # m the footprint shrinks by on every side for that test
    seat_evidence: bool  # a box needs a resting body over it to be of a seat class (unseated)
    seat_evidence_margin: float  # m the box grows by on every side for that test
    seat_completion: bool  # published layouts get a seat under a resting body with none (seats.py)
    interaction_gate: bool  # objectness times the proposal's interaction evidence (evidence.py)
    objectness_scale: float  # calibration of the (gated) objectness: sigmoid(scale * logit + shift)
    objectness_shift: float
    publish_threshold: float
    eval_threshold: float

    def __post_init__(self) -> None:
        """Reject limits out of order and thresholds outside [0, 1], naming the field."""
        if not 0.0 < self.min_size < self.max_size:
            raise ValueError(f'need 0 < min_size < max_size, got {self.min_size} and '
                             f'{self.max_size}')
        if self.size_templates < 1:
            raise ValueError(f'size_templates must be >= 1, got {self.size_templates}')
        for name in ('root_margin', 'floor_gap', 'free_path_margin', 'seat_evidence_margin'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        check_iou_threshold(self.nms_iou, 'nms_iou')
        if not self.objectness_scale > 0.0 or not np.isfinite(self.objectness_shift):
            raise ValueError(f'objectness calibration needs a positive scale and a finite shift, '
                             f'got {self.objectness_scale} and {self.objectness_shift}')
        _check_probability(self.size_prior, 'size_prior')
        _check_probability(self.publish_threshold, 'publish_threshold')
        _check_probability(self.eval_threshold, 'eval_threshold')


def _check_probability(value: float, name: str) -> float:
    if not isinstance(value, int | float) or isinstance(value, bool) or not 0.0 <= value <= 1.0:
        raise ValueError(f'{name} must be a number in [0, 1], got {value!r}')
    return float(value)


@dataclass(eq=False)
class Detections:
    """The boxes of one sample, sorted by score (highest first)."""

    boxes: np.ndarray  # (N, 7) float64 p2r_ros.core.geometry rows
    labels: np.ndarray  # (N,) int64 into p2r_ros.core.classes
    scores: np.ndarray  # (N,) float64 objectness x class probability
    objectness: np.ndarray  # (N,) float64
    slots: np.ndarray  # (N,) int64 proposal slot each box came from (stable across hypotheses)

    def __len__(self) -> int:
        """Number of boxes."""
        return len(self.boxes)

    def rows(self, keep: np.ndarray) -> 'Detections':
        """The boxes where the mask keep (N,) is True, in their order."""
        return Detections(boxes=self.boxes[keep], labels=self.labels[keep], scores=self.scores[keep],
                          objectness=self.objectness[keep], slots=self.slots[keep])

    @property
    def label_names(self) -> list[str]:
        """Class name of each box."""
        return [CLASSES[i] for i in self.labels]


def _softmax(logits: np.ndarray) -> np.ndarray:
    e = np.exp(logits - logits.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def _numpy(t: torch.Tensor) -> np.ndarray:
    return t.detach().to('cpu', torch.float64).numpy()


def objectness_threshold(config: DecodeConfig, mode: str, threshold: float | None) -> float:
    """The objectness threshold of a decode call: the override, else the mode's own."""
    if mode not in MODES:
        raise ValueError(f'unknown decode mode {mode!r}; known: {", ".join(MODES)}')
    if threshold is None:
        threshold = config.publish_threshold if mode == 'publish' else config.eval_threshold
    return _check_probability(threshold, 'threshold')


def _objectness(logits: torch.Tensor) -> np.ndarray:
    return _softmax(_numpy(logits))[..., 1]


def _log_kmeans(logs: np.ndarray, k: int, iterations: int = 30) -> np.ndarray:
    """(k, 3) centres of Lloyd's k-means on log sizes (N, 3), started at k quantiles along their
    first principal axis: deterministic, and spread over the class's range from the start.
    """
    centred = logs - logs.mean(axis=0)
    axis = np.linalg.svd(centred, full_matrices=False)[2][0]
    order = np.argsort(centred @ axis, kind='stable')
    centres = logs[order[((np.arange(k) + 0.5) / k * len(logs)).astype(int)]]
    for _ in range(iterations):
        nearest = ((logs[:, None] - centres[None]) ** 2).sum(-1).argmin(axis=1)
        centres = np.array([logs[nearest == j].mean(axis=0) if (nearest == j).any() else centres[j]
                            for j in range(k)])
    return centres


def class_sizes(boxes: np.ndarray, labels: np.ndarray, templates: int) -> np.ndarray:
    """(NUM_CLASSES, templates, 3) typical (length, width, height) of each class, in metres: the
    k-means centres of the log sizes of its boxes (N, 7) (labels (N,)); NaN for the classes
    without a box.

    Training computes these from its targets and keeps them in the checkpoint, so the sizes
    decoding fits boxes to (with_class_sizes) are those of the data the weights learnt from.
    Several per class because a class can have several kinds: a floor lamp and a desk lamp.
    """
    require_count(templates, 'templates')
    sizes = np.full((NUM_CLASSES, templates, 3), np.nan)
    for label in np.unique(labels):
        sizes[label] = np.exp(_log_kmeans(np.log(boxes[labels == label, 3:6]), templates))
    return sizes


def sizes_to_json(sizes: np.ndarray) -> dict[str, list[list[float]]]:
    """class_sizes as the checkpoint JSON keeps them: class name -> [[l, w, h], ...], known
    classes only.
    """
    return {name: [[float(v) for v in row] for row in rows]
            for name, rows in zip(CLASSES, sizes, strict=True) if np.isfinite(rows).all()}


def sizes_from_json(mapping: dict[str, list[list[float]]]) -> np.ndarray:
    """The inverse of sizes_to_json; a ValueError names an unknown class or a bad size."""
    counts = {len(rows) if isinstance(rows, list) else 0 for rows in mapping.values()}
    if len(counts) > 1 or 0 in counts:
        raise ValueError('class_sizes must give every class the same positive number of sizes')
    sizes = np.full((NUM_CLASSES, counts.pop() if counts else 1, 3), np.nan)
    for name, rows in mapping.items():
        if name not in CLASSES:
            raise ValueError(f'class_sizes names an unknown class {name!r}')
        if not all(np.shape(row) == (3,) and all(isinstance(v, int | float) and v > 0 for v in row)
                   for row in rows):
            raise ValueError(f'class_sizes[{name!r}] must be triples of positive sizes, got {rows!r}')
        sizes[CLASS_INDEX[name]] = rows
    return sizes


def with_class_sizes(boxes: np.ndarray, labels: np.ndarray, sizes: np.ndarray | None,
                     weight: float) -> np.ndarray:
    """Boxes (N, 7) whose log sizes are (1 - weight) their own plus weight the log of the nearest
    (in log size) of their class's sizes (class_sizes; unknown classes and sizes None leave a
    box as it is); a copy.

    The mixture decoders' sizes are shared by all classes, and blend a cabinet's size into a
    microwave's; the class head knows the class better than they know the size. Their size still
    tells a floor lamp from a desk lamp, so it picks which of the class's sizes to take.
    """
    out = boxes.copy()
    if sizes is None or weight == 0.0 or not len(out):
        return out
    own = np.log(out[:, 3:6])
    candidates = np.log(sizes[labels])  # (N, templates, 3)
    nearest = np.nan_to_num(((candidates - own[:, None]) ** 2).sum(-1), nan=np.inf).argmin(axis=1)
    prior = candidates[np.arange(len(out)), nearest]
    known = np.isfinite(prior).all(axis=1)
    out[known, 3:6] = np.exp((1.0 - weight) * own[known] + weight * prior[known])
    return out


def set_on_floor(boxes: np.ndarray, labels: np.ndarray, gap: float) -> np.ndarray:
    """Boxes (N, 7) with those of a floor class (labels (N,)) whose bottom is within `gap` of
    z = 0 moved to stand on it, their height kept; a copy, the input untouched.

    The network places a cabinet's or a bookshelf's box ~10 cm too high or low (its centre and
    height come from separate decoders), which alone keeps many such boxes under IoU 0.5. Boxes
    whose bottom is further off are left alone: a wall cabinet, or the model's honest guess that
    this one does not stand on the floor.
    """
    out = boxes.copy()
    bottom = out[:, 2] - out[:, 5] / 2.0
    down = _ON_FLOOR[labels] & (np.abs(bottom) <= gap)
    out[down, 2] = out[down, 5] / 2.0
    return out


def box_objectness(objectness_logits: torch.Tensor, evidence_logits: torch.Tensor,
                   config: DecodeConfig) -> np.ndarray:
    """(B, S) the objectness decoding scores boxes by: the network's, times the proposal's
    interaction evidence when config.interaction_gate (a box needs a frame that uses it), then
    calibrated (objectness_scale, objectness_shift; `p2r calibrate` fits them on validation).
    """
    p_obj = _objectness(objectness_logits)
    if config.interaction_gate:
        p_obj = p_obj * torch.sigmoid(evidence_logits.detach().float()).cpu().numpy()
    return calibrate(p_obj, config.objectness_scale, config.objectness_shift)


def calibrate(p: np.ndarray, scale: float, shift: float) -> np.ndarray:
    """sigmoid(scale * logit(p) + shift), elementwise; scale 1 and shift 0 return p itself."""
    if scale == 1.0 and shift == 0.0:
        return p
    with np.errstate(divide='ignore'):
        logit = np.log(p) - np.log1p(-p)
    return 0.5 * (1.0 + np.tanh(0.5 * (scale * logit + shift)))  # the sigmoid, overflow-free


def passing_objectness(objectness_logits: torch.Tensor, evidence_logits: torch.Tensor,
                       config: DecodeConfig, mode: str = 'publish',
                       threshold: float | None = None) -> torch.Tensor:
    """(B, S) bool: the proposals whose objectness passes decode_boxes' threshold for the same
    arguments (the same computation, so the same decision): the only ones whose boxes it can emit.
    """
    passing = box_objectness(objectness_logits, evidence_logits, config) \
        > objectness_threshold(config, mode, threshold)
    return torch.from_numpy(passing).to(objectness_logits.device)


def decode_boxes(out: BoxOutputs, root: torch.Tensor, config: DecodeConfig,
                 mode: str = 'publish', threshold: float | None = None,
                 sizes: np.ndarray | None = None,
                 resting: torch.Tensor | None = None,
                 feet: torch.Tensor | None = None) -> list[Detections]:
    """Per-sample Detections of one hypothesis (or the ML layout) of a batch.

    root: (B, T, 3) the root trajectory the network saw (Encoding.root). threshold overrides the
    mode's objectness threshold (a box passes when its objectness is strictly greater). Boxes of
    proposals that fail it may be NaN (decode_samples' skipped proposals). sizes: the training
    targets' class_sizes, towards which boxes move by config.size_prior (None: they do not).
    resting: (B, T) bool, the frames of root that sit or lie (Encoding.resting), for
    config.seat_evidence and the boxes sat on that the free path lets hold feet (None: the
    posture is not known, no box is unseated and none was sat on). feet: (B, T, F, 3) the foot
    joints of those frames, NaN where not seen (Encoding.feet), for config.free_path (None: where
    the feet were is not known, and only the root path counts).
    """
    if sizes is not None and (np.ndim(sizes) != 3 or np.shape(sizes)[::2] != (NUM_CLASSES, 3)):
        raise ValueError(f'sizes must have shape ({NUM_CLASSES}, templates, 3), got {np.shape(sizes)}')
    threshold = objectness_threshold(config, mode, threshold)
    b, s = out.labels.shape
    if not isinstance(root, torch.Tensor) or root.ndim != 3 or root.shape[0] != b \
            or root.shape[2] != 3:
        raise ValueError(f'root must be a tensor of shape ({b}, T, 3), got '
                         f'{tuple(getattr(root, "shape", ()))}')
    center, log_size, heading = _numpy(out.center), _numpy(out.log_size), _numpy(out.heading)
    p_obj = box_objectness(out.objectness_logits, out.evidence_logits, config)
    class_logits = _numpy(out.class_logits)  # softmaxed below for the few kept proposals only
    labels = out.labels.detach().cpu().numpy().astype(np.int64)
    roots = _numpy(root)
    if resting is not None and tuple(resting.shape) != tuple(root.shape[:2]):
        raise ValueError(f'resting must have shape {tuple(root.shape[:2])}, got {tuple(resting.shape)}')
    rests = None if resting is None else resting.detach().cpu().numpy().astype(bool)
    if feet is not None and (feet.ndim != 4 or tuple(feet.shape[:2]) != tuple(root.shape[:2])
                             or feet.shape[3] != 3):
        raise ValueError(f'feet must have shape {tuple(root.shape[:2])} + (F, 3), got '
                         f'{tuple(feet.shape)}')
    steps = None if feet is None else _numpy(feet).reshape(b, -1, 3)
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
        probs, kept_labels = _softmax(class_logits[i, kept_slots]), labels[i, kept_slots]
        if rests is not None and config.seat_evidence:
            kept_labels = unseated(boxes, kept_labels, probs, roots[i][rests[i]],
                                   config.seat_evidence_margin)
        if mode == 'publish':
            cls = kept_labels
            copies = np.arange(len(kept_slots))
        else:  # a copy per class the box can be (an unseated box: none of the seats)
            cls = np.tile(np.arange(NUM_CLASSES), len(kept_slots))
            copies = np.repeat(np.arange(len(kept_slots)), NUM_CLASSES)
            possible = probs[copies, cls] > 0.0
            cls, copies = cls[possible], copies[possible]
        slot = kept_slots[copies]
        score = p_obj[i, slot] * probs[copies, cls]
        order = np.argsort(-score, kind='stable')
        result.append(Detections(boxes=boxes[copies][order], labels=cls[order],
                                 scores=score[order], objectness=p_obj[i, slot][order],
                                 slots=slot[order]))
    if not result:
        return result
    # The class fit of every row at once (a window's hypotheses are rows of one batch).
    labels_all = np.concatenate([d.labels for d in result])
    fitted = set_on_floor(with_class_sizes(np.concatenate([d.boxes for d in result]), labels_all,
                                           sizes, config.size_prior), labels_all, config.floor_gap)
    splits = np.cumsum([len(d) for d in result])[:-1]
    for d, boxes in zip(result, np.split(fitted, splits), strict=True):
        d.boxes = boxes
    if config.free_path:
        def path_test(i: int, boxes: np.ndarray, labels: np.ndarray) -> np.ndarray:
            seated = roots[i][rests[i]] if rests is not None else roots[i][:0]
            sat_on = (boxes_near_points(seated, boxes, config.seat_evidence_margin) if len(seated)
                      else None)
            return off_the_path(boxes, labels, roots[i], config.free_path_margin,
                                None if steps is None else steps[i], sat_on)

        # Rows that share a root (a window's hypotheses) take one path test together.
        keep = (np.split(path_test(0, fitted, labels_all), splits) if shared_root
                else [path_test(i, d.boxes, d.labels) for i, d in enumerate(result)])
        result = [d.rows(k) for d, k in zip(result, keep, strict=True)]
    if mode == 'publish':
        result = [d.rows(once_per_object(d.boxes, d.labels, d.scores, config.nms_iou)) for d in result]
    return result


def once_per_object(boxes: np.ndarray, labels: np.ndarray, scores: np.ndarray,
                    iou_threshold: float) -> np.ndarray:
    """(N,) bool: the boxes (N, 7) that overlap no better-scored box of their label by more than
    iou_threshold (axis-aligned, as the proposals' NMS): greedy NMS within each class.
    """
    keep = np.ones(len(boxes), dtype=bool)
    classes = labels.tolist()
    if len(set(classes)) == len(classes):  # mostly: a layout rarely holds two boxes of a class
        return keep
    for label in set(classes):
        mine = np.flatnonzero(labels == label)
        if len(mine) > 1:
            keep[mine] = False
            keep[mine[nms(boxes[mine], scores[mine], iou_threshold, oriented=False)]] = True
    return keep


def unseated(boxes: np.ndarray, labels: np.ndarray, probs: np.ndarray, resting_root: np.ndarray,
             margin: float) -> np.ndarray:
    """The labels (N,) of boxes (N, 7) once those of a RESTED_ON_CLASSES label that no resting
    root position (R, 3) lies in, grown by `margin`, are unseated: their rows of probs (N, C) are
    set, in place, to the other classes' probabilities renormalised, and their label to the
    likeliest of those.

    Nobody sits on a chair without the body saying so: the thighs flat and the pelvis over the
    seat (p2r_ros.model.posture). Real motion with no furniture gets chairs where the person put
    something on the floor or walked past, and the model's chairs, benches and sofas where
    something was only put down are the objects' locations with a guessed class. A box unseated
    is kept where it is, as the likeliest other class: the free path (off_the_path) then judges
    it as one. The margin forgives a box drawn a little off the seat and the window's resampled
    frames that average the moments of sitting down.
    """
    vacant = _RESTED_ON[labels]
    if vacant.any() and len(resting_root):
        vacant[vacant] = ~boxes_near_points(resting_root, boxes[vacant], margin=margin)
    if not vacant.any():
        return labels
    others = probs[vacant] * ~_SEATS
    probs[vacant] = others / np.maximum(others.sum(axis=1, keepdims=True), 1e-12)
    labels = labels.copy()
    labels[vacant] = probs[vacant].argmax(axis=1)
    return labels


def off_the_path(boxes: np.ndarray, labels: np.ndarray, root: np.ndarray, margin: float,
                 feet: np.ndarray | None = None, sat_on: np.ndarray | None = None) -> np.ndarray:
    """(N,) mask of the boxes (N, 7) of labels (N,) that the root path (T, 3, floor at z = 0)
    and the feet (P, 3, NaN where not seen; None: not known) leave possible: every seat-class
    box, and the others whose footprint, shrunk by `margin` on every side, the path does not cross
    while the pelvis is at least UPRIGHT_PELVIS_HEIGHT up (p2r_ros.core.skeleton; stooping to a
    cabinet or kneeling at an oven it drops below, closer to the object than a standing person
    comes) or below RESTING_PELVIS_HEIGHT (p2r_ros.model.posture: sitting or lying on the floor
    itself, where no cabinet stands either), and, unless the class is rested on or has knee
    space or the box is one sat on (sat_on (N,): a resting pelvis was over it; None: none is),
    whose volume, the footprint shrunk the same, holds no foot.

    A standing or walking person's pelvis never passes over a cabinet, a desk or a stove: the
    space it went through is free. Nor do feet stand in a cabinet, a dishwasher or a toilet,
    whatever the pelvis does: a crouch to put something on the floor, a sneak or a lie on the
    floor puts the feet or the legs where the model sees a low cabinet (on the furniture-free
    real motion of examples/real_motion most such phantoms hold a foot 5-25 cm deep), while the
    generator's bodies keep out of its furniture. Phantoms on real motion that uses no furniture
    are often of such a class and on the person's own path; the generator's true boxes are not on
    it (the navigation walks round them). The margin forgives a box drawn a little large or off,
    a toe under a plinth, and a path whose samples (up to a second apart in a long window) cut a
    corner. Seats are exempt from the path: sitting or lying puts the pelvis over them, and so do
    the moments of sitting down and standing up, over their edge; the feet of someone sitting go
    under the front of what they sit on (a chair, a bed's edge, a toilet) or under a desk
    (p2r_ros.core.classes.KNEE_SPACE_CLASSES).
    """
    keep = _SEATS[labels].copy()
    core = boxes.copy()
    core[:, 3:5] = np.maximum(core[:, 3:5] - 2.0 * margin, 0.0)
    if not keep.all():
        occupied = (root[:, 2] >= UPRIGHT_PELVIS_HEIGHT) | (root[:, 2] < RESTING_PELVIS_HEIGHT)
        keep[~keep] = ~path_crosses_footprints(root, core[~keep], walked=occupied)
    stood = keep & _FOOTLESS[labels]
    if sat_on is not None:
        stood &= ~sat_on
    if feet is not None and stood.any():
        seen = feet[np.isfinite(feet).all(axis=1)]
        if len(seen):
            keep[stood] = ~points_in_boxes(seen, core[stood]).any(axis=0)
    return keep
