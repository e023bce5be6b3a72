import json

import numpy as np
import pytest

from p2r_ros.core.classes import CLASS_INDEX, CLASSES
from p2r_ros.core.layout import Layout, Prediction


def test_layout_sorts_by_score_and_wraps_yaw():
    boxes = np.array([[0, 0, 0.4, 0.5, 0.5, 0.8, 4.0], [1, 2, 0.4, 1, 2, 0.5, 0.1]])
    layout = Layout.from_arrays(boxes, [CLASS_INDEX['chair'], CLASS_INDEX['bed']], [0.2, 0.9])
    assert [b.label for b in layout.boxes] == ['bed', 'chair']
    assert layout.boxes[1].yaw == pytest.approx(4.0 - 2 * np.pi)
    rows, labels, scores = layout.arrays()
    np.testing.assert_allclose(rows[0], boxes[1])
    assert labels.tolist() == [CLASS_INDEX['bed'], CLASS_INDEX['chair']] and scores.tolist() == [0.9, 0.2]


def test_prediction_json_round_trip(tmp_path):
    ml = Layout.from_arrays(np.array([[1, 2, 0.5, 1, 1, 1, 0.0]]), [3], [0.7], 'map', 123)
    sample = Layout.from_arrays(np.zeros((0, 7)), [], [], 'map', 123)
    prediction = Prediction(ml=ml, samples=(ml, sample))
    path = tmp_path / 'pred.json'
    prediction.write_json(path)
    data = json.loads(path.read_text())
    assert data['frame_id'] == 'map' and data['stamp_ns'] == 123 and data['classes'] == list(CLASSES)
    assert data['ml'][0] == {'label': CLASSES[3], 'score': 0.7, 'center': [1, 2, 0.5],
                             'size': [1, 1, 1], 'yaw': 0.0}
    assert Prediction.from_dict(data) == prediction


@pytest.mark.parametrize('data, message', [
    ({}, '"ml"'),
    ({'ml': [{'label': 'table', 'score': 1, 'center': [0, 0, 0], 'size': [1, 1, 1], 'yaw': 0}]},
     'unknown class'),
    ({'ml': [{'label': 'bed', 'score': 1, 'center': [0, 0], 'size': [1, 1, 1], 'yaw': 0}]}, '3 values'),
    ({'ml': [{'label': 'bed'}]}, 'malformed'),
    ({'ml': [], 'classes': ['bed']}, 'class list'),
])
def test_malformed_predictions_are_named(data, message):
    with pytest.raises(ValueError, match=message):
        Prediction.from_dict(data)


def test_mismatched_arrays_are_refused():
    with pytest.raises(ValueError, match='differ'):
        Layout.from_arrays(np.zeros((2, 7)), [1], [0.5, 0.5])
