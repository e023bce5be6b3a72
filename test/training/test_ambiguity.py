import numpy as np
import pytest

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.model import Detections
from p2r_ros.training.ambiguity import (
    AXES,
    TRUE_AXES_ROWS,
    centre_errors,
    nearest_truth,
    score_with_true_axes,
    touch_offsets,
    with_true_axes,
)
from p2r_ros.training.data import Sample
from p2r_ros.training.metrics import GroundTruth

SOFA, CHAIR = CLASS_INDEX['sofa'], CLASS_INDEX['chair']


def detections(boxes: list[list[float]], labels: list[int]) -> Detections:
    count = len(boxes)
    return Detections(boxes=np.array(boxes, dtype=float).reshape(-1, 7), labels=np.array(labels),
                      scores=np.linspace(0.9, 0.5, count), objectness=np.full(count, 0.9),
                      slots=np.arange(count))


def test_nearest_truth_goes_by_horizontal_centre_distance():
    truth = np.array([[0.0, 0.0, 0.5, 1, 1, 1, 0], [3.0, 0.0, 2.0, 1, 1, 1, 0]])
    boxes = np.array([[0.4, 0.3, 2.0, 1, 1, 1, 0], [2.0, 0.1, 0.5, 1, 1, 1, 0], [1.6, 0.0, 0.0, 1, 1, 1, 0]])
    # The third is 1.6 from the first and 1.4 from the second; heights do not count.
    assert nearest_truth(boxes, truth).tolist() == [0, 1, 1]


def test_true_axes_replace_the_chosen_coordinates_in_the_true_boxs_frame():
    # A box turned a quarter turn: its front (+x, depth) points along world +y, its width
    # (lateral, +y) along world -x.
    truth = np.array([[1.0, 2.0, 0.4, 2.0, 0.9, 0.8, np.pi / 2]])
    box = np.array([[1.0 - 0.2, 2.0 + 0.3, 0.6, 1.8, 1.0, 0.7, 0.1]])  # 0.3 deep, 0.2 lateral off
    np.testing.assert_allclose(with_true_axes(box, truth, (AXES['lateral'],))[0],
                               [1.0, 2.3, 0.6, 1.8, 1.0, 0.7, 0.1], atol=1e-12)
    np.testing.assert_allclose(with_true_axes(box, truth, (AXES['depth'],))[0],
                               [0.8, 2.0, 0.6, 1.8, 1.0, 0.7, 0.1], atol=1e-12)
    np.testing.assert_allclose(with_true_axes(box, truth, (0, 1))[0], [1.0, 2.0, 0.6, 1.8, 1.0, 0.7, 0.1],
                               atol=1e-12)
    unchanged = with_true_axes(box, truth, ())
    np.testing.assert_array_equal(unchanged, box)
    assert unchanged is not box
    assert with_true_axes(box, truth[:0], (0, 1)).tolist() == box.tolist()


def test_touch_offsets_measure_the_hand_across_the_used_objects_front():
    frames = 6
    joints = np.full((frames, 22, 3), [5.0, 5.0, 1.0])
    # In frames 1-2 the sofa (2 m wide, along y) is used and a hand reaches it 0.6 m off its centre;
    # in frame 3 a joint comes nearer the sofa, but the sofa is not in use then.
    joints[1, 7], joints[2, 7] = [1.0, 0.2, 0.5], [0.7, 0.6, 0.45]
    joints[3, 9] = [0.0, 0.0, 0.4]
    active = np.array([-1, 0, 0, -1, -1, -1], dtype=np.int16)
    boxes = np.array([[0.0, 0.0, 0.4, 1.0, 2.0, 0.8, 0.0], [3.0, 3.0, 0.45, 0.5, 0.5, 0.9, 0.0]])
    sample = Sample(sequence_id=0, room_id='room_00000', room_kind='living', fps=5.0,
                    joints=joints.astype(np.float32), action=np.zeros(frames, np.int8), active_item=active,
                    room_outline=np.zeros((4, 2)), furniture_boxes=boxes, furniture_labels=['sofa', 'chair'],
                    target_items=np.array([0, 1]), target_interactions=['sit', 'sit'], body_height=1.7)
    labels, offsets = touch_offsets([sample])
    # The chair is never used: no touch. The sofa's nearest joint is frame 2's (0.2 m from its
    # front face against frame 1's 0.5).
    assert labels.tolist() == [SOFA]
    assert offsets == pytest.approx([0.6], abs=1e-6)


def test_centre_errors_split_the_nearest_box_along_the_true_axes():
    truth = [GroundTruth(np.array([[0.0, 0.0, 0.4, 1.0, 2.0, 0.8, np.pi / 2],
                                   [5.0, 0.0, 0.4, 1.0, 1.0, 0.8, 0.0]]), np.array([SOFA, CHAIR])),
             GroundTruth(np.array([[0.0, 0.0, 0.4, 1.0, 1.0, 0.8, 0.0]]), np.array([CHAIR]))]
    found = [detections([[0.3, 0.1, 0.9, 1, 1, 1, 0], [1.0, 1.0, 0.4, 1, 1, 1, 0]], [SOFA, SOFA]),
             detections([], [])]
    labels, errors = centre_errors(found, truth)
    # The sofa's front points along world +y: world x is its lateral axis, world y its depth. The
    # chair at x = 5 has no box within 1 m, and the second sequence has no boxes at all.
    assert labels.tolist() == [SOFA]
    np.testing.assert_allclose(errors, [[0.1, 0.3]], atol=1e-12)
    assert centre_errors(found, truth, reach=0.2)[1].shape == (0, 2)


def test_true_lateral_position_turns_a_sideways_miss_into_a_hit():
    # A 1 m cube found 0.5 m to its side: IoU 1/3, a hit at 0.25 but not at 0.5.
    truth = [GroundTruth(np.array([[0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]]), np.array([CHAIR]))]
    found = [detections([[0.0, 0.5, 0.5, 1.0, 1.0, 1.0, 0.0]], [CHAIR])]
    maps = {name: score_with_true_axes(found, truth, axes) for name, axes in TRUE_AXES_ROWS}
    assert [(maps[name]['map@0.25'], maps[name]['map@0.5']) for name, _ in TRUE_AXES_ROWS] == [
        (1.0, 0.0), (1.0, 0.0), (1.0, 1.0), (1.0, 1.0)]
    np.testing.assert_array_equal(found[0].boxes[0, :2], [0.0, 0.5])  # the detections are not touched
