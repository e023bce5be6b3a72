"""LayoutOutput: the marker updates the node publishes and offline processing writes, in order."""

import numpy as np
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import Marker, MarkerArray

from p2r_ros.core.layout import Box, Layout, Prediction
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.messages.markers import ML_BOX_NS, MarkerStyle, layout_from_markers
from p2r_ros.messages.topics import LAYOUT_TOPIC, SAMPLES_TOPIC
from p2r_ros.streaming.output import LayoutOutput


def _window(frame_id: str = 'odom', last_stamp_ns: int = 7_000_000_000) -> Trajectory:
    stamps = np.array([last_stamp_ns - 1_000_000_000, last_stamp_ns], dtype=np.int64)
    return Trajectory(np.zeros((2, 22, 3), np.float32), np.ones((2, 22), bool), stamps, frame_id)


def _prediction(*labels: str) -> Prediction:
    boxes = tuple(Box(label, 0.9 - 0.1 * i, (float(i), 0.0, 0.4), (0.5, 0.5, 0.8), 0.0)
                  for i, label in enumerate(labels))
    return Prediction(Layout(boxes), (Layout(boxes[:1]),))


class Recorder:
    def __init__(self) -> None:
        self.sent: list[tuple[str, MarkerArray]] = []

    def __call__(self, topic: str, data: bytes) -> None:
        self.sent.append((topic, deserialize_message(data, MarkerArray)))


def _deleted_ids(msg: MarkerArray, ns: str) -> list[int]:
    return sorted(m.id for m in msg.markers if m.ns == ns and m.action == Marker.DELETE)


def test_each_prediction_replaces_the_last_slot_by_slot():
    sent = Recorder()
    output = LayoutOutput(sent, MarkerStyle())
    output.publish(_prediction('chair', 'desk', 'lamp'), _window(), with_samples=True)
    output.publish(_prediction('bed'), _window(last_stamp_ns=8_000_000_000), with_samples=False)
    assert [topic for topic, _ in sent.sent] == [LAYOUT_TOPIC, SAMPLES_TOPIC, LAYOUT_TOPIC]
    first, second = sent.sent[0][1], sent.sent[2][1]
    assert [b.label for b in layout_from_markers(first).boxes] == ['chair', 'desk', 'lamp']
    shown = layout_from_markers(second)
    assert [b.label for b in shown.boxes] == ['bed']
    assert (shown.frame_id, shown.stamp_ns) == ('odom', 8_000_000_000)  # the window's, not a clock's
    assert _deleted_ids(second, ML_BOX_NS) == [1, 2]  # the two boxes that vanished, and only those
    assert output.published == 2 and output.showing


def test_a_stale_input_clears_the_display_once():
    sent = Recorder()
    output = LayoutOutput(sent, MarkerStyle(), output_frame='map')
    assert not output.clear_stale()  # nothing shown yet: nothing sent
    assert sent.sent == []
    output.publish(_prediction('sofa', 'lamp'), _window(), with_samples=True)
    assert output.clear_stale()
    assert not output.clear_stale()
    cleared = sent.sent[2:]
    assert [topic for topic, _ in cleared] == [LAYOUT_TOPIC, SAMPLES_TOPIC]
    assert _deleted_ids(cleared[0][1], ML_BOX_NS) == [0, 1]
    assert {m.header.frame_id for m in cleared[0][1].markers} == {'map'}
    assert all(m.action == Marker.DELETE for _, msg in cleared for m in msg.markers)
    assert output.stale_clears == 1 and not output.showing


def test_style_and_frame_changes_apply_to_the_next_update():
    sent = Recorder()
    output = LayoutOutput(sent, MarkerStyle())
    output.style = MarkerStyle(box_alpha=0.9)
    output.output_frame = 'base_link'
    output.publish(_prediction('chair'), _window(), with_samples=False)
    (_, msg), = sent.sent
    cube = next(m for m in msg.markers if m.ns == ML_BOX_NS)
    assert cube.color.a == np.float32(0.9) and cube.header.frame_id == 'base_link'
