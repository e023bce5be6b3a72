"""Scoring layouts of whole sequences: an exact answer scores 1, a right place with a wrong class
only class-agnostically, and the seat rule runs through the same door as the model.
"""

import numpy as np
import pytest

from p2r_ros.core.classes import CLASS_INDEX, CLASSES
from p2r_ros.core.layout import Layout
from p2r_ros.training import metrics
from p2r_ros.training.compare import layout_scores, sequence_layouts
from p2r_ros.training.seat_rule import SeatRule


class Oracle:
    """Answers each sequence with its true boxes, under one label if `label` is given."""

    def __init__(self, samples, label: str | None = None) -> None:
        self.truth = {len(s.joints): s for s in samples}
        self.label = label

    def predict(self, traj, floor=None, threshold=None) -> Layout:
        sample = self.truth[len(traj)]
        labels = [CLASS_INDEX[self.label or name] for name in sample.target_labels]
        return Layout.from_arrays(sample.target_boxes, labels, np.ones(len(labels)), traj.frame_id)


def test_the_true_boxes_score_one_and_a_wrong_class_only_class_agnostically(sample_30hz):
    samples = [sample_30hz]
    exact = layout_scores(*sequence_layouts(Oracle(samples), samples))
    assert exact == {'map@0.25': 1.0, 'map@0.5': 1.0, 'agnostic_ap@0.25': 1.0}
    wrong = next(c for c in CLASSES if c not in sample_30hz.target_labels)
    renamed = layout_scores(*sequence_layouts(Oracle(samples, wrong), samples))
    assert renamed['map@0.5'] == 0.0 and renamed['agnostic_ap@0.25'] == 1.0


def test_the_seat_rule_is_scored_like_the_model(sample_30hz):
    found, truth = sequence_layouts(SeatRule(), [sample_30hz])
    assert set(found[0].labels) <= {CLASS_INDEX['chair'], CLASS_INDEX['sofa']}
    np.testing.assert_array_equal(truth[0].boxes, sample_30hz.target_boxes)
    # The sequence has the person sit on its one chair among six other targets: the rule's chair
    # box is there, and it finds nothing of the other classes.
    assert 'chair' in sample_30hz.target_labels and len(sample_30hz.target_labels) == 7
    per_class = metrics.evaluate(found, truth)[0.25].per_class
    assert per_class['chair'].ap == 1.0
    assert layout_scores(found, truth)['map@0.25'] == pytest.approx(1.0 / 7.0)
