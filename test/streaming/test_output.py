"""LayoutOutput: the marker updates the node publishes and offline processing writes, in order."""

import numpy as np
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import Marker, MarkerArray

from p2r_ros.core.layout import Box, Layout, Prediction
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.messages.markers import (
    ML_BOX_NS,
    SCENE_NS_PREFIX,
    MarkerStyle,
    layout_from_markers,
    scene_from_markers,
)
from p2r_ros.messages.topics import LAYOUT_TOPIC, SAMPLES_TOPIC, SCENE_TOPIC
from p2r_ros.streaming.confirm import ConfirmSettings
from p2r_ros.streaming.output import LayoutOutput, SceneOutput
from p2r_ros.streaming.scene_map import MapSettings, SceneMap

EVERY_BOX = ConfirmSettings(windows=0)  # the slot logic on its own: every box shown at once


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
    output = LayoutOutput(sent, MarkerStyle(), confirm=EVERY_BOX)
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
    output = LayoutOutput(sent, MarkerStyle(), output_frame='map', confirm=EVERY_BOX)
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
    output = LayoutOutput(sent, MarkerStyle(), confirm=EVERY_BOX)
    output.style = MarkerStyle(box_alpha=0.9)
    output.output_frame = 'base_link'
    output.publish(_prediction('chair'), _window(), with_samples=False)
    (_, msg), = sent.sent
    cube = next(m for m in msg.markers if m.ns == ML_BOX_NS)
    assert cube.color.a == np.float32(0.9) and cube.header.frame_id == 'base_link'


def test_a_box_is_shown_once_the_window_before_gave_it_and_a_silence_starts_afresh():
    sent = Recorder()
    output = LayoutOutput(sent, MarkerStyle())  # the node's default: one window before
    shown = [output.publish(_prediction(*labels), _window(last_stamp_ns=s * 1_000_000_000), False)
             for labels, s in ((('chair', 'desk'), 7), (('chair', 'lamp'), 8), (('chair', 'lamp'), 9))]
    assert [[b.label for b in p.ml.boxes] for p in shown] == [[], ['chair'], ['chair', 'lamp']]
    assert [[b.label for b in layout_from_markers(m).boxes] for _, m in sent.sent] == \
        [[], ['chair'], ['chair', 'lamp']]
    assert output.confirmation.held_back == 3
    output.clear_stale()  # the input went silent: the windows before say nothing of the next
    again = output.publish(_prediction('chair', 'lamp'), _window(last_stamp_ns=10_000_000_000), False)
    assert again.ml.boxes == ()


def _standing_by(x: float, y: float, last_stamp_ns: int, frame_id: str = 'odom') -> Trajectory:
    """Twelve seconds standing still at (x, y), feet on the floor, up to last_stamp_ns."""
    joints = np.zeros((121, 22, 3), np.float32)
    joints[:, :, :2] = (x, y)
    joints[:, :, 2] = 0.95
    joints[:, [10, 11], 2] = 0.05
    stamps = last_stamp_ns - np.arange(120, -1, -1, dtype=np.int64) * 100_000_000
    return Trajectory(joints, np.ones((121, 22), bool), stamps, frame_id)


def test_the_scene_shows_each_object_in_its_own_namespace_and_deletes_the_refuted():
    sent = Recorder()
    # One window's box is support and a miss refutes at once here, so that one window shows an
    # object and one without a box removes it.
    output = SceneOutput(SceneMap(MapSettings(miss=0.01, dwell_s=0.0, revisit_s=1.0, support_s=0.0)), sent,
                         MarkerStyle())
    output.show()
    assert sent.sent == []  # no frame yet: nothing to show, nothing sent
    update = output.take(_prediction('chair', 'desk'), _standing_by(0.5, -0.8, 20_000_000_000))
    assert update.added == (0, 1)
    topic, msg = sent.sent[-1]
    shown = scene_from_markers(msg)
    assert topic == SCENE_TOPIC and {i: b.label for i, b in shown.items()} == {0: 'chair', 1: 'desk'}
    assert shown[0].score == 0.7 and msg.markers[0].header.frame_id == 'odom'
    assert {m.ns for m in msg.markers} == {f'{SCENE_NS_PREFIX}0', f'{SCENE_NS_PREFIX}1'}
    # Back by the chair (x 0) for 12 s, out of the desk's reach, no box, then gone for 12 s.
    output.scene.settings = MapSettings(miss=0.01, dwell_s=0.0, revisit_s=1.0, reach_m=0.3, support_s=0.0)
    near = _standing_by(0.0, -0.4, 35_000_000_000)
    away = _standing_by(-5.0, -0.8, 47_100_000_000)
    window = Trajectory(np.concatenate([near.joints, away.joints]), np.ones((242, 22), bool),
                        np.concatenate([near.timestamps_ns, away.timestamps_ns]), 'odom')
    update = output.take(_prediction(), window)
    assert update.refuted == (0,)
    _, msg = sent.sent[-1]
    assert set(scene_from_markers(msg)) == {1}
    assert sorted(m.id for m in msg.markers if m.ns == f'{SCENE_NS_PREFIX}0' and m.action == Marker.DELETE) \
        == [0, 1, 2]


def test_a_window_in_another_frame_is_counted_not_fused():
    output = SceneOutput(SceneMap(), Recorder(), MarkerStyle())
    assert output.take(_prediction('chair'), _standing_by(0.5, -0.8, 20_000_000_000)) is not None
    assert output.take(_prediction('chair'), _standing_by(0.5, -0.8, 21_000_000_000, 'map')) is None
    assert output.errors == 1 and 'clear the map' in str(output.last_error) and len(output.scene) == 1
