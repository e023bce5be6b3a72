"""Counting what the node's windows give and publish over a recording: every window, once each."""

import numpy as np
import pytest

from p2r_ros.bags.map_replay import record_windows
from p2r_ros.bags.window_phantoms import count_window_phantoms
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.streaming.params import defaults


@pytest.fixture(scope='module')
def recording(sample_30hz):
    """40 s of a generated sequence that uses furniture, so that its windows hold boxes."""
    return Trajectory.from_array(sample_30hz.joints[:30 * 40], fps=30.0)


def test_every_window_counts_its_boxes_as_given_and_as_published(recording, shipped_predictor):
    values = {**defaults(), 'num_samples': 0}
    count = count_window_phantoms(shipped_predictor, [recording, recording], values)
    windows, _ = record_windows(recording, shipped_predictor, values)
    given = [w.prediction.ml.boxes for w in windows]
    # Published: a box whose class one of the two windows before had within 0.5 m on the floor.
    published = [[b for b in boxes if any(
        e.label == b.label and np.hypot(e.center[0] - b.center[0], e.center[1] - b.center[1]) <= 0.5
        for earlier in given[max(i - 2, 0):i] for e in earlier)] for i, boxes in enumerate(given)]
    assert sum(map(len, published)) >= 1  # a chair sat on for a while: something to confirm
    spans = [(w.end - 1 - w.first) / 30.0 for w in windows]
    assert (count.recordings, count.windows) == (2, 2 * len(windows))
    assert count.seconds == pytest.approx(2 * recording.duration_s)
    assert count.window_seconds == pytest.approx(2 * sum(spans))
    assert (count.given, count.published) == (2 * sum(map(len, given)), 2 * sum(map(len, published)))
    assert count.windows_published == 2 * sum(bool(p) for p in published)
    assert sum(count.classes.values()) == count.published
    assert count.per_minute() == pytest.approx(count.published / (count.window_seconds / 60))
    assert count.per_minute(published=False) >= count.per_minute()
    assert count.share_published == pytest.approx(count.windows_published / count.windows)
    # Counts of two sets of recordings add up to the count of both.
    one = count_window_phantoms(shipped_predictor, [recording], values)
    assert one + one == count and one.windows == len(windows)
    # Without confirmation every box given is published.
    every = count_window_phantoms(shipped_predictor, [recording], {**values, 'confirm_windows': 0})
    assert every.published == every.given == sum(map(len, given))
