"""Scoring a scene map over a long recording, on hand-made boxes and visits."""

import numpy as np
import pytest

from p2r_ros.core.classes import class_index
from p2r_ros.training.scene_eval import (
    Score,
    Snapshot,
    Truth,
    duplicates,
    matched_id,
    mean_score,
    score,
    visit_tracks,
)

CHAIR, BED, SOFA = class_index('chair'), class_index('bed'), class_index('sofa')
TRUE_CHAIR = [1.0, 0.0, 0.45, 0.5, 0.5, 0.9, 0.0]
TRUE_BED = [4.0, 0.0, 0.25, 2.0, 1.6, 0.5, 0.0]
# The bed 0.8 m along its length: IoU 1.2 / 2.8 = 0.43, a hit at 0.25 and a miss at 0.5.
SHIFTED_BED = [4.8, 0.0, 0.25, 2.0, 1.6, 0.5, 0.0]


def truth(use_frames=((), ())) -> Truth:
    return Truth(np.array([TRUE_CHAIR, TRUE_BED]), np.array([CHAIR, BED]),
                 tuple(np.array(f, dtype=np.int64) for f in use_frames))


def test_score_counts_ap_per_class_present_and_object_recall():
    boxes = np.array([TRUE_CHAIR, SHIFTED_BED, [8.0, 0.0, 0.4, 1.8, 0.9, 0.8, 0.0]])
    result = score(boxes, np.array([CHAIR, BED, SOFA]), np.array([0.9, 0.8, 0.95]),
                   *(lambda t: (t.boxes, t.labels))(truth()))
    # The sofa has no true object: no class of its own, and it costs neither chair nor bed.
    assert result == Score(ap25=1.0, ap50=0.5, recall25=1.0, detections=3, truth=2)
    missed = score(boxes[:1], np.array([BED]), np.array([0.9]), truth().boxes, truth().labels)
    assert missed == Score(0.0, 0.0, 0.0, 1, 2)  # a bed where the chair is finds nothing
    assert score(np.zeros((0, 7)), np.zeros(0, int), np.zeros(0), truth().boxes,
                 truth().labels).recall25 == 0.0


def test_mean_score_averages_field_by_field():
    mean = mean_score([Score(1.0, 0.5, 1.0, 3, 2), Score(0.0, 0.0, 0.5, 2, 1)])
    assert mean == Score(0.5, 0.25, 0.75, 2, 2)  # counts rounded half to even
    with pytest.raises(ValueError, match='no scores'):
        mean_score([])


def test_duplicates_are_extra_boxes_of_the_class_on_one_true_object():
    near_chair = [1.05, 0.02, 0.45, 0.5, 0.5, 0.9, 0.0]
    boxes = np.array([TRUE_CHAIR, near_chair, near_chair, TRUE_BED, TRUE_CHAIR])
    labels = np.array([CHAIR, CHAIR, CHAIR, BED, BED])  # the last, a bed label on the chair
    assert duplicates(boxes, labels, truth()) == 2
    assert duplicates(boxes[[0, 3]], labels[[0, 3]], truth()) == 0


def test_uses_are_split_into_visits_and_windows_see_the_objects_used_in_them():
    fps = 10.0
    t = truth(([0, 1, 2, 150, 151], [40, 41, 42, 43, 44]))
    assert t.visits(0, fps) == [(0, 2), (150, 151)]  # 14.8 s apart: two visits
    assert t.visits(1, fps) == [(40, 44)]
    assert t.visits(0, fps, gap_s=20.0) == [(0, 151)]
    assert t.used_within(0, 40).tolist() == [0]
    assert t.used_within(3, 150).tolist() == [1]
    assert t.used_within(45, 150).tolist() == []


def snap(end, ids, rows, labels, beliefs):
    return Snapshot(end, np.array(ids), np.array(rows, dtype=float).reshape(-1, 7), np.array(labels),
                    np.array(beliefs))


def test_an_id_switch_is_a_true_object_under_another_id_at_its_next_visit():
    fps = 10.0
    t = truth(([0, 1, 300, 301, 600], [100]))
    # Each visit is read 10 s (100 frames) after it ends: frames 101, 401, 700 for the chair.
    snapshots = [snap(150, [3], [TRUE_CHAIR], [CHAIR], [0.7]),
                 snap(450, [9, 4], [TRUE_CHAIR, TRUE_BED], [CHAIR, BED], [0.7, 0.7]),  # a new id
                 snap(750, [4], [TRUE_BED], [BED], [0.85])]                # the chair is gone
    tracks = visit_tracks(snapshots, t, fps)
    assert tracks[0].after_visits == ((3, 0.7), (9, 0.7), None)
    assert tracks[0].switches == 1
    assert tracks[1].after_visits == ((4, 0.7),) and tracks[1].switches == 0
    assert matched_id(snapshots[0], t, 1) is None  # nothing on the bed yet
