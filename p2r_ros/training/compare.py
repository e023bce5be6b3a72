"""Scoring anything with the Predictor's interface on whole sequences, the way a user runs it.

`p2r evaluate` scores the network's raw detections; a baseline such as the seat rule has no
network, only layouts. Here both go through the same door: each sequence becomes a Trajectory,
`predict` gives its layout in the room's frame, and the layouts are scored against the sequence's
targets, class by class and class-agnostically (is anything there, whatever it is called).
"""

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from p2r_ros.core.layout import Layout
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.training import metrics
from p2r_ros.training.data import Sample


class LayoutPredictor(Protocol):
    """What is scored here: Predictor, SeatRule, or any other with this method."""

    def predict(self, traj: Trajectory, floor: float | None = None,
                threshold: float | None = None) -> Layout: ...


def sequence_layouts(predictor: LayoutPredictor, samples: Sequence[Sample],
                     threshold: float = 0.0) -> tuple[list[metrics.ScoredBoxes], list[metrics.GroundTruth]]:
    """Each whole sequence's layout (boxes scored at least `threshold`) and its targets."""
    found = []
    for sample in samples:
        layout = predictor.predict(Trajectory.from_array(sample.joints, fps=sample.fps), threshold=threshold)
        found.append(metrics.ScoredBoxes(*layout.arrays()))
    truth = [metrics.GroundTruth(s.target_boxes.astype(np.float64), s.target_class_ids) for s in samples]
    return found, truth


def layout_scores(found: Sequence[metrics.ScoredBoxes], truth: Sequence[metrics.GroundTruth]) -> dict:
    """mAP@0.25 and mAP@0.5 over the classes, and class-agnostic AP@0.25."""
    results = metrics.evaluate(found, truth)
    agnostic = metrics.evaluate(*metrics.class_agnostic(found, truth), iou_thresholds=(0.25,))
    return {'map@0.25': results[0.25].mean_ap, 'map@0.5': results[0.5].mean_ap,
            'agnostic_ap@0.25': agnostic[0.25].mean_ap}
