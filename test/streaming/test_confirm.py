"""Confirmation on hand-made layouts: which boxes the windows before hold, and when they count."""

import pytest

from p2r_ros.core.layout import Box, Layout, Prediction
from p2r_ros.streaming.confirm import Confirmation, ConfirmSettings

S = 1_000_000_000


def layout(stamp_s: float, *boxes: tuple[str, float, float], frame_id: str = 'map') -> Layout:
    return Layout(tuple(Box(label, 0.8, (x, y, 0.4), (0.5, 0.5, 0.8), 0.0) for label, x, y in boxes),
                  frame_id, round(stamp_s * S))


def window(confirmation: Confirmation, prediction: Prediction, span_s: float = 10.0) -> Prediction:
    """What confirmation shows of a window of span_s ending at its layout's stamp."""
    last = prediction.ml.stamp_ns
    return confirmation.confirm(prediction, last - round(span_s * S), last)


def labels(found: Layout) -> list[tuple[str, float]]:
    return [(b.label, b.center[0]) for b in found.boxes]


def test_a_box_needs_one_of_its_class_nearby_in_the_window_before():
    confirmation = Confirmation()
    assert window(confirmation, Prediction(layout(1, ('chair', 0, 0), ('desk', 2, 0)))).ml.boxes == ()
    shown = window(confirmation, Prediction(layout(2, ('chair', 0.3, 0.3), ('desk', 2.6, 0), ('lamp', 0, 0))))
    # The chair moved 0.42 m: the same; the desk 0.6 m: another; a lamp where the chair was: not it.
    assert labels(shown.ml) == [('chair', 0.3)]
    assert confirmation.held_back == 2 + 2
    # The model's own layout is what the next window is held against, not what was shown.
    assert labels(window(confirmation, Prediction(layout(3, ('desk', 2.6, 0)))).ml) == [('desk', 2.6)]


def test_the_windows_before_must_share_poses_with_it_and_its_frame():
    confirmation = Confirmation()
    window(confirmation, Prediction(layout(0, ('sofa', 1, 1))))
    # A window begun after that one ended (the stream started afresh after a pause) shares no pose.
    assert window(confirmation, Prediction(layout(12, ('sofa', 1, 1))), span_s=11.5).ml.boxes == ()
    assert len(window(confirmation, Prediction(layout(13, ('sofa', 1, 1))), span_s=12.5).ml) == 1
    assert window(confirmation, Prediction(layout(14, ('sofa', 1, 1), frame_id='odom'))).ml.boxes == ()
    confirmation.clear()
    assert window(confirmation, Prediction(layout(15, ('sofa', 1, 1), frame_id='odom'))).ml.boxes == ()
    # A slow tick rate is no pause: consecutive windows of a stream overlap however far apart.
    slow = Confirmation()
    window(slow, Prediction(layout(100, ('sofa', 1, 1))), span_s=120.0)
    assert len(window(slow, Prediction(layout(160, ('sofa', 1, 1))), span_s=120.0).ml) == 1


def test_one_of_the_windows_before_is_enough_and_none_shows_everything():
    windows = ((1, [('bed', 0, 0), ('lamp', 1, 0)]), (2, [('bed', 0, 0)]),
               (3, [('bed', 0, 0), ('lamp', 1, 0)]), (4, [('bed', 0, 0), ('lamp', 1, 0)]))
    for count, expected in ((1, [[], [('bed', 0)], [('bed', 0)], [('bed', 0), ('lamp', 1)]]),
                            (2, [[], [('bed', 0)], [('bed', 0), ('lamp', 1)], [('bed', 0), ('lamp', 1)]])):
        confirmation = Confirmation(ConfirmSettings(windows=count))
        # With two, the lamp the second window missed is kept on the word of the first.
        assert [labels(window(confirmation, Prediction(layout(t, *boxes))).ml) for t, boxes in windows] \
            == expected
    every = Confirmation(ConfirmSettings(windows=0))
    first = Prediction(layout(1, ('bed', 0, 0)), (layout(1, ('lamp', 0, 0)),))
    assert window(every, first) is first and every.held_back == 0


def test_sampled_layouts_are_held_against_the_earlier_maximum_likelihood_ones():
    confirmation = Confirmation()
    window(confirmation, Prediction(layout(1, ('chair', 0, 0))))
    shown = window(confirmation, Prediction(layout(2, ('chair', 0, 0)), (
        layout(2, ('chair', 0.2, 0), ('cabinet', 0.1, 0)), layout(2, ('bench', 0, 0)))))
    assert [labels(s) for s in shown.samples] == [[('chair', 0.2)], []]
    assert shown.samples[1].stamp_ns == 2 * S and shown.samples[1].frame_id == 'map'


@pytest.mark.parametrize('field, value, match', [
    ('windows', -1, 'non-negative integer'), ('windows', 1.5, 'non-negative integer'),
    ('distance_m', -0.1, 'distance_m'), ('distance_m', float('nan'), 'distance_m')])
def test_settings_that_cannot_work_are_refused(field, value, match):
    with pytest.raises(ValueError, match=match):
        ConfirmSettings(**{field: value})
