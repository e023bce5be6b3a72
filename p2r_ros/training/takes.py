"""Windows cut like real recordings ("takes") from generated sequences, and take-level scores.

A real take is a person walking up to one object, using it (often sitting or lying), and walking
away, recorded for 18-35 s with that one object measured. Generated sequences are cut the same
way: a window of `seconds` centred on each target interaction whose window holds no other
target, so each take has exactly one ground-truth object; and windows of the same length in
which nothing is used at all (pauses and walks), where every box is a phantom. The scores are
those a user of such takes looks at:

- class-agnostic AP@0.25 of every box over all takes (is something there, whatever it is called);
- the share of takes with a published box of IoU >= 0.25 with the object;
- of the takes whose object is sat or lain on, the share with a published seat-class box under
  the pelvis of the seated frames;
- the share of takes whose best published box on the object (the highest scored with IoU >= 0.1)
  has a plausible class: any seat class for a seat (a sofa called a bench is still a seat), the
  object's own class otherwise;
- published boxes per take that overlap the object by IoU < 0.1;
- published boxes per minute of the windows that use nothing.

A published box is one the node would publish: the model's objectness above the threshold,
whatever its score (objectness times class probability); the seat rule's own score.
"""

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from p2r_ros.core.classes import CLASSES, SEAT_CLASSES
from p2r_ros.core.geometry import box_iou
from p2r_ros.core.layout import Layout
from p2r_ros.core.skeleton import JOINT_INDEX, JOINT_NAMES, ROOT
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.training import metrics
from p2r_ros.training.compare import LayoutPredictor
from p2r_ros.training.data import Sample
from p2r_ros.training.stops import seat_under

SEATED_USES = ('sit', 'lie', 'type')


@dataclass(frozen=True)
class Take:
    """One window of a sample: frames [first, end), its one target (item index, -1: none)."""

    sample: Sample
    first: int
    end: int
    item: int
    kind: str  # the interaction with the item, '' when none

    @property
    def joints(self) -> np.ndarray:
        """(T, 22, 3) the window's joints."""
        return self.sample.joints[self.first:self.end]

    @property
    def box(self) -> np.ndarray:
        """(7,) the target's box."""
        return self.sample.furniture_boxes[self.item]


def cut_takes(samples: Sequence[Sample], seconds: float = 30.0) -> tuple[list[Take], list[Take]]:
    """(single-interaction takes, takes that use nothing), each `seconds` long (or the sequence).

    Free takes are cut from the runs of frames that use nothing, one per `seconds` of such a run.
    """
    single, free = [], []
    for sample in samples:
        n = len(sample.joints)
        length = min(int(round(seconds * sample.fps)), n)
        used = np.isin(sample.active_item, sample.target_items)
        for item, kind in zip(sample.target_items, sample.target_interactions, strict=True):
            frames = np.flatnonzero(sample.active_item == item)
            first = int(np.clip((frames[0] + frames[-1]) // 2 - length // 2, 0, n - length))
            window = sample.active_item[first:first + length]
            others = np.isin(window, sample.target_items[sample.target_items != item])
            if not others.any():
                single.append(Take(sample, first, first + length, int(item), kind))
        edges = np.flatnonzero(np.diff(np.r_[1, used.astype(np.int8), 1]))
        for start, stop in zip(edges[::2], edges[1::2], strict=True):
            for first in range(int(start), int(stop) - length + 1, length):
                free.append(Take(sample, first, first + length, -1, ''))
    return single, free


def degrade(sample: Sample, noise_m: float = 0.0, rate: float | None = None,
            rng: np.random.Generator | None = None, missing: Sequence[str] = ()) -> Sample:
    """The sample as a worse source records it: every `fps / rate`-th frame kept (a lower rate;
    labels follow), then Gaussian joint noise of std noise_m, and the `missing` joints (SMPL-22
    names, never the pelvis, which every window needs) not seen in any frame (NaN, as a source
    marks them).
    """
    if rate is not None and not 0.0 < rate <= sample.fps:
        raise ValueError(f'a source rate must be in (0, {sample.fps:g}] Hz, the stored rate; got {rate}')
    unknown = sorted(set(missing) - set(JOINT_INDEX))
    if unknown or JOINT_NAMES[ROOT] in missing:
        raise ValueError(f'missing joints must be SMPL-22 joints other than the pelvis, got '
                         f'{", ".join(unknown) or JOINT_NAMES[ROOT]}')
    step = 1 if rate is None else max(int(round(sample.fps / rate)), 1)
    joints = sample.joints[::step].astype(np.float64)
    if noise_m > 0.0:
        joints = joints + (rng or np.random.default_rng(0)).normal(0.0, noise_m, joints.shape)
    joints[:, [JOINT_INDEX[name] for name in missing]] = np.nan
    return replace(sample, joints=joints.astype(np.float32), fps=sample.fps / step,
                   action=sample.action[::step], active_item=sample.active_item[::step])


def take_scores(predictor: LayoutPredictor, single: Sequence[Take], free: Sequence[Take],
                threshold: float = 0.5) -> dict[str, float]:
    """The scores of the module docstring, for one predictor. AP ranks every box a take gives;
    the counts are of the boxes published at `threshold` (the model's objectness threshold, the
    seat rule's own score), as a user sees them.
    """
    found, truth, hit, seated, seat_hit, strays, plausible = [], [], 0, 0, 0, 0, 0
    for take in single:
        found.append(metrics.ScoredBoxes(*predict_take(predictor, take, 0.0).arrays()))
        truth.append(metrics.GroundTruth(take.box[None].astype(np.float64),
                                         np.zeros(1, dtype=np.int64)))
        layout = predict_take(predictor, take, threshold)
        boxes, labels, scores = layout.arrays()
        iou = box_iou(boxes, take.box[None])[:, 0] if len(boxes) else np.zeros(0)
        hit += bool((iou >= 0.25).any())
        strays += int((iou < 0.1).sum())
        on_it = np.flatnonzero(iou >= 0.1)
        if len(on_it):
            best = CLASSES[labels[on_it[np.argmax(scores[on_it])]]]
            truth_label = take.sample.furniture_labels[take.item]
            plausible += best == truth_label or (best in SEAT_CLASSES and truth_label in SEAT_CLASSES)
        if take.kind in SEATED_USES:
            seated += 1
            seat_hit += _seat_under_pelvis(take, layout)
    agnostic = metrics.evaluate(*metrics.class_agnostic(found, truth), iou_thresholds=(0.25,))
    free_boxes = sum(len(predict_take(predictor, t, threshold).boxes) for t in free)
    free_minutes = sum((t.end - t.first) / t.sample.fps for t in free) / 60.0
    return {
        'takes': len(single), 'seated_takes': seated, 'free_takes': len(free),
        'agnostic_ap@0.25': agnostic[0.25].mean_ap,
        'hit@0.25': hit / max(len(single), 1),
        'seat_under_pelvis': seat_hit / max(seated, 1),
        'plausible_class': plausible / max(len(single), 1),
        'strays_per_take': strays / max(len(single), 1),
        'free_boxes_per_minute': free_boxes / max(free_minutes, 1e-9),
    }


def predict_take(predictor: LayoutPredictor, take: Take, threshold: float) -> Layout:
    """The layout a predictor gives a take as one window, boxes of objectness above threshold."""
    return predictor.predict(Trajectory.from_array(take.joints, fps=take.sample.fps),
                             threshold=threshold)


def _seat_under_pelvis(take: Take, layout: Layout) -> bool:
    """A published seat-class box under the mean pelvis of the frames using the seat."""
    using = take.sample.active_item[take.first:take.end] == take.item
    return seat_under(take.joints[using, ROOT].astype(np.float64).mean(axis=0), layout) is not None
