import itertools

import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from visualization_msgs.msg import Marker, MarkerArray

from p2r_ros.core.classes import CLASS_COLORS, CLASS_INDEX, CLASSES
from p2r_ros.core.layout import Layout
from p2r_ros.messages.markers import (
    GROUND_TRUTH_NS,
    ML_BOX_NS,
    ML_EDGES_NS,
    ML_LABEL_NS,
    SAMPLE_NS_PREFIX,
    UNKNOWN_CLASS_COLOR,
    MarkerSlots,
    MarkerStyle,
    ground_truth_from_markers,
    ground_truth_markers,
    layout_from_markers,
    layout_markers,
    marker_array,
    sample_markers,
    serialize_markers,
    stamp_from_msg,
    stamp_to_msg,
)

STAMP = 1_700_000_000_123_456_789
STYLE = MarkerStyle()


def random_layout(rng, count, frame='map', stamp=STAMP):
    boxes = np.column_stack([rng.uniform(-5, 5, (count, 2)), rng.uniform(0.2, 1.5, count),
                             rng.uniform(0.3, 2.5, (count, 3)), rng.uniform(-4, 4, count)])
    return Layout.from_arrays(boxes, rng.integers(0, len(CLASSES), count), rng.uniform(0, 1, count),
                              frame, stamp)


def by_ns(markers, ns):
    return [m for m in markers if m.ns == ns]


def xyz(points):
    return np.array([[p.x, p.y, p.z] for p in points])


def hand_corners(box):
    """The 8 corners of a box by hand, keyed by their local signs (sx, sy, sz)."""
    cx, cy, cz, length, width, height, yaw = box
    c, s = np.cos(yaw), np.sin(yaw)
    corners = {}
    for sx, sy, sz in itertools.product((-1, 1), repeat=3):
        lx, ly = sx * length / 2, sy * width / 2
        corners[(sx, sy, sz)] = np.array([cx + c * lx - s * ly, cy + s * lx + c * ly, cz + sz * height / 2])
    return corners


def test_round_trip_layout_markers_layout():
    rng = np.random.default_rng(3)
    layout = random_layout(rng, 12)
    markers = layout_markers(layout, STYLE)
    assert len(markers) == 36
    for ns in (ML_BOX_NS, ML_EDGES_NS, ML_LABEL_NS):
        assert [m.id for m in by_ns(markers, ns)] == list(range(12))
    wire = deserialize_message(serialize_markers(markers, 'map', STAMP), MarkerArray)
    for cube in by_ns(wire.markers, ML_BOX_NS):
        q = cube.pose.orientation
        assert q.x == q.y == 0.0 and np.hypot(q.z, q.w) == pytest.approx(1.0, abs=1e-12)
    parsed = layout_from_markers(wire)
    assert parsed.frame_id == 'map' and parsed.stamp_ns == STAMP and len(parsed) == len(layout)
    for got, want in zip(parsed.boxes, layout.boxes, strict=True):
        assert got.label == want.label
        assert got.score == pytest.approx(want.score, abs=0.005)
        np.testing.assert_allclose(got.center, want.center, atol=1e-6)
        np.testing.assert_allclose(got.size, want.size, atol=1e-6)
        assert abs(np.angle(np.exp(1j * (got.yaw - want.yaw)))) < 1e-6


def test_round_trip_through_rosbags_deserialisation():
    layout = random_layout(np.random.default_rng(4), 3, 'odom', 42)
    raw = serialize_markers(layout_markers(layout, STYLE), 'odom', 42)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    message = typestore.deserialize_cdr(bytes(raw), 'visualization_msgs/msg/MarkerArray')
    parsed = layout_from_markers(message)
    assert parsed.frame_id == 'odom' and parsed.stamp_ns == 42
    assert [b.label for b in parsed.boxes] == [b.label for b in layout.boxes]
    np.testing.assert_allclose([b.center for b in parsed.boxes], [b.center for b in layout.boxes], atol=1e-9)


def test_yaw_at_the_wrap_point_round_trips():
    for yaw in (np.pi, -np.pi + 1e-7, 0.0, np.pi / 2):
        layout = Layout.from_arrays(np.array([[0, 0, 0.5, 1, 2, 1, yaw]]), [0], [0.5])
        parsed = layout_from_markers(marker_array(layout_markers(layout, STYLE), 'map', 0))
        assert abs(np.angle(np.exp(1j * (parsed.boxes[0].yaw - yaw)))) < 1e-9


def test_cube_text_and_style_fields():
    layout = Layout.from_arrays(np.array([[1.0, -2.0, 0.4, 0.6, 0.5, 0.8, np.pi / 3]]),
                                [CLASS_INDEX['chair']], [0.834])
    style = MarkerStyle(box_alpha=0.35, line_width=0.03, text_height=0.2, lifetime_s=0.25)
    cube, edges, text = marker_array(layout_markers(layout, style), 'map', STAMP).markers
    assert (cube.type, edges.type, text.type) == (Marker.CUBE, Marker.LINE_LIST, Marker.TEXT_VIEW_FACING)
    assert all(m.action == Marker.ADD and m.header.frame_id == 'map' for m in (cube, edges, text))
    q = cube.pose.orientation
    assert (q.x, q.y) == (0.0, 0.0) and q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 == pytest.approx(1.0)
    assert q.z == pytest.approx(0.5) and q.w == pytest.approx(np.sqrt(3) / 2)  # sin, cos of 30 degrees
    assert (cube.scale.x, cube.scale.y, cube.scale.z) == (0.6, 0.5, 0.8)
    red, green, blue = CLASS_COLORS['chair']
    assert cube.color.a == pytest.approx(0.35) and cube.color.g == pytest.approx(green)
    assert (cube.color.r, cube.color.b) == pytest.approx((red, blue))
    assert edges.color.a == 1.0 and edges.scale.x == pytest.approx(0.03)
    assert text.text == 'chair 0.83' and text.scale.z == pytest.approx(0.2)
    position = text.pose.position
    assert (position.x, position.y, position.z) == pytest.approx((1.0, -2.0, 0.4 + 0.4 + 0.2))
    assert cube.lifetime == Duration(sec=0, nanosec=250_000_000)


def test_edges_are_the_twelve_box_edges():
    for box in ([0.0, 0.0, 0.5, 2.0, 1.0, 0.7, 0.0], [3.0, -1.0, 0.9, 1.2, 0.4, 1.8, 0.6]):
        layout = Layout.from_arrays(np.array([box]), [0], [0.9])
        edges = by_ns(marker_array(layout_markers(layout, STYLE), 'map', 0).markers, ML_EDGES_NS)[0]
        points = xyz(edges.points)
        assert points.shape == (24, 3)
        corners = hand_corners(box)
        signs = []
        for point in points:
            match = [key for key, corner in corners.items() if np.allclose(point, corner, atol=1e-12)]
            assert len(match) == 1
            signs.append(np.array(match[0]))
        segments, axes = set(), []
        for k, (a, b) in enumerate(zip(signs[0::2], signs[1::2], strict=True)):
            axis = np.flatnonzero(a != b)
            assert len(axis) == 1  # an edge: the corners differ along one box axis only
            segments.add(frozenset((tuple(a), tuple(b))))
            axes.append(axis[0])
            length = np.linalg.norm(points[2 * k] - points[2 * k + 1])
            assert length == pytest.approx(box[3 + axis[0]])  # l, w or h
        assert len(segments) == 12 and sorted(axes) == [0] * 4 + [1] * 4 + [2] * 4


def test_sample_markers_namespaces_and_colours():
    rng = np.random.default_rng(5)
    samples = [random_layout(rng, 2), Layout(), random_layout(rng, 3)]
    markers = marker_array(sample_markers(samples, MarkerStyle(sample_alpha=0.15)), 'map', STAMP).markers
    assert [(m.ns, m.id) for m in markers] == [('p2r/sample/0', 0), ('p2r/sample/0', 1),
                                               ('p2r/sample/2', 0), ('p2r/sample/2', 1), ('p2r/sample/2', 2)]
    for marker, box in zip(markers, samples[0].boxes + samples[2].boxes, strict=True):
        assert marker.type == Marker.LINE_LIST and len(marker.points) == 24
        assert marker.color.a == pytest.approx(0.15)
        assert marker.color.r == pytest.approx(CLASS_COLORS[box.label][0])
        corners = hand_corners(box.as_array())
        for point in xyz(marker.points):
            assert min(np.linalg.norm(point - c) for c in corners.values()) < 1e-9


def test_ground_truth_dashes_lie_on_the_edges_and_cover_about_half():
    box = np.array([1.0, 2.0, 0.5, 1.0, 0.6, 1.0, 0.4])
    style = MarkerStyle(dash_length=0.1)
    wire, cube, label = marker_array(ground_truth_markers(box[None], ['desk'], style), 'map', 0).markers
    assert (wire.ns, wire.id, wire.type) == (GROUND_TRUTH_NS, 0, Marker.LINE_LIST)
    assert (cube.ns, cube.id, cube.type) == (GROUND_TRUTH_NS + '/box', 0, Marker.CUBE)
    assert (label.ns, label.id, label.type, label.text) == (GROUND_TRUTH_NS + '/label', 0,
                                                            Marker.TEXT_VIEW_FACING, 'desk')
    assert wire.color.b == pytest.approx(CLASS_COLORS['desk'][2]) and wire.color.a == 1.0
    # In the box's own frame a point on an edge sits at +-half on two axes; a dash keeps those two.
    c, s = np.cos(box[6]), np.sin(box[6])
    d = xyz(wire.points) - box[:3]
    local = np.column_stack([d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c, d[:, 2]])
    half = box[3:6] / 2
    on_face = np.isclose(np.abs(local), half, atol=1e-9)
    drawn = {}
    for a, b, pa, pb in zip(local[0::2], local[1::2], on_face[0::2], on_face[1::2], strict=True):
        moving = np.flatnonzero(~np.isclose(a, b, atol=1e-9))
        assert len(moving) == 1  # a dash runs along one box axis
        free = int(moving[0])
        pinned = np.delete(np.arange(3), free)
        assert pa[pinned].all() and pb[pinned].all()  # and sits on an edge of that axis
        edge = (free, tuple(np.sign(a[pinned]).astype(int)))
        drawn.setdefault(edge, []).append(sorted((a[free], b[free])))
    assert len(drawn) == 12
    for (free, _), dashes in drawn.items():
        dashes.sort()
        assert dashes[0][0] == pytest.approx(-half[free]) and dashes[-1][1] == pytest.approx(half[free])
        assert all(d1[1] < d2[0] for d1, d2 in itertools.pairwise(dashes))  # gaps between dashes
        covered = sum(hi - lo for lo, hi in dashes) / (2 * half[free])
        n = len(dashes)
        assert covered == pytest.approx(n / (2 * n - 1))
        assert abs(2 * half[free] / (2 * n - 1) - 0.1) < 0.05  # a piece is about dash_length
    assert len(drawn[(0, (-1, -1))]) == 5  # 1 m: 5 dashes and 4 gaps of 0.111 m


def test_ground_truth_unknown_label_is_grey_and_empty_input_is_empty():
    markers = marker_array(ground_truth_markers(np.array([[0, 0, 0.5, 1, 1, 1, 0]]), ['window'], STYLE),
                           'map', 0).markers
    assert (markers[0].color.r, markers[0].color.g, markers[0].color.b) == pytest.approx(UNKNOWN_CLASS_COLOR)
    assert ground_truth_markers(np.zeros((0, 7)), [], STYLE) == []
    assert layout_markers(Layout(), STYLE) == []


def test_slots_three_boxes_then_one_deletes_ids_1_and_2_in_each_ml_namespace():
    rng = np.random.default_rng(6)
    slots = MarkerSlots()
    three = marker_array(slots.update(layout_markers(random_layout(rng, 3), STYLE)), 'map', 10)
    assert len(three.markers) == 9 and all(m.action == Marker.ADD for m in three.markers)
    one = marker_array(slots.update(layout_markers(random_layout(rng, 1), STYLE)), 'map', 20)
    adds = [m for m in one.markers if m.action == Marker.ADD]
    deletes = [m for m in one.markers if m.action == Marker.DELETE]
    assert len(adds) == 3 and len(one.markers) == 3 + 6
    assert one.markers[:3] == adds  # the current markers first, then the deletions
    assert sorted((m.ns, m.id) for m in deletes) == sorted(
        (ns, i) for ns in (ML_BOX_NS, ML_EDGES_NS, ML_LABEL_NS) for i in (1, 2))
    assert all(m.header.frame_id == 'map' and m.header.stamp == Time(sec=0, nanosec=20) for m in deletes)
    again = slots.update(layout_markers(random_layout(rng, 1), STYLE))
    assert len(again) == 3  # nothing vanished this time
    # The parsed layout of an update with deletions is the current one only.
    assert len(layout_from_markers(one)) == 1


def test_slots_samples_from_three_hypotheses_to_two():
    rng = np.random.default_rng(8)
    slots = MarkerSlots()
    before = [random_layout(rng, 2), random_layout(rng, 3), random_layout(rng, 4)]
    slots.update(sample_markers(before, STYLE))
    after = [random_layout(rng, 2), random_layout(rng, 1)]
    markers = slots.update(sample_markers(after, STYLE))
    deletes = sorted((m.ns, m.id) for m in markers if m.action == Marker.DELETE)
    assert deletes == [('p2r/sample/1', 1), ('p2r/sample/1', 2)] + [('p2r/sample/2', i) for i in range(4)]
    assert len(markers) == 3 + 6


def test_slots_clear_deletes_everything_and_forgets():
    rng = np.random.default_rng(9)
    slots = MarkerSlots()
    markers = layout_markers(random_layout(rng, 2), STYLE) + sample_markers([random_layout(rng, 2)], STYLE)
    slots.update(markers)
    cleared = marker_array(slots.clear(), 'map', 5)
    assert all(m.action == Marker.DELETE for m in cleared.markers)
    assert sorted((m.ns, m.id) for m in cleared.markers) == sorted(
        [(ns, i) for ns in (ML_BOX_NS, ML_EDGES_NS, ML_LABEL_NS) for i in (0, 1)]
        + [(SAMPLE_NS_PREFIX + '0', 0), (SAMPLE_NS_PREFIX + '0', 1)])
    assert slots.clear() == []
    assert all(m.action == Marker.ADD for m in slots.update(markers))
    assert layout_from_markers(cleared) == Layout(frame_id='map', stamp_ns=5)


def test_slots_reject_repeated_slots_and_foreign_objects():
    marker = layout_markers(random_layout(np.random.default_rng(1), 1), STYLE)[0]
    with pytest.raises(ValueError, match='repeat'):
        MarkerSlots().update([marker, marker])
    with pytest.raises(ValueError, match='MarkerRecords'):
        MarkerSlots().update(['cube'])
    with pytest.raises(ValueError, match='MarkerRecords'):
        serialize_markers([Marker()], 'map', 0)


@pytest.mark.parametrize('stamp_ns', [0, 1, 999_999_999, 1_000_000_000, STAMP,
                                      (2**31 - 1) * 10**9 + 999_999_999])
def test_stamps_round_trip_at_nanosecond_precision(stamp_ns):
    message = stamp_to_msg(stamp_ns)
    assert message.sec * 10**9 + message.nanosec == stamp_ns
    assert stamp_from_msg(message) == stamp_ns
    assert stamp_from_msg(deserialize_message(serialize_message(message), Time)) == stamp_ns


def test_stamp_examples_and_errors():
    assert stamp_to_msg(STAMP) == Time(sec=1_700_000_000, nanosec=123_456_789)
    assert stamp_to_msg(np.int64(5)) == Time(sec=0, nanosec=5)
    for bad in (-1, 2**31 * 10**9, 1.5, True, '5'):
        with pytest.raises(ValueError, match='stamp_ns'):
            stamp_to_msg(bad)
    with pytest.raises(ValueError, match='sec and nanosec'):
        stamp_from_msg(5)


def test_whole_arrays_serialise_and_deserialise_equal():
    rng = np.random.default_rng(10)
    markers = (layout_markers(random_layout(rng, 4), STYLE)
               + sample_markers([random_layout(rng, 3), random_layout(rng, 2)], STYLE)
               + ground_truth_markers(random_layout(rng, 2).arrays()[0], ['bed', 'window'], STYLE))
    slots = MarkerSlots()
    slots.update(markers)
    message = marker_array(slots.update(markers[:5]), 'map', STAMP)
    assert any(m.action == Marker.DELETE for m in message.markers)
    assert deserialize_message(serialize_message(message), MarkerArray) == message


@pytest.mark.parametrize('kwargs, text', [
    ({'box_alpha': 1.5}, 'box_alpha must be in'), ({'sample_alpha': -0.1}, 'sample_alpha must be in'),
    ({'line_width': 0.0}, 'line_width must be > 0'), ({'text_height': -1.0}, 'text_height must be > 0'),
    ({'lifetime_s': -0.5}, 'lifetime_s must be >= 0'), ({'dash_length': 0}, 'dash_length must be > 0'),
    ({'box_alpha': float('nan')}, 'finite number'), ({'line_width': '0.02'}, 'finite number'),
])
def test_bad_style_raises(kwargs, text):
    with pytest.raises(ValueError, match=text):
        MarkerStyle(**kwargs)


def test_bad_builder_input_raises():
    layout = random_layout(np.random.default_rng(2), 2)
    boxes = layout.arrays()[0]
    with pytest.raises(ValueError, match='2 boxes need as many labels'):
        ground_truth_markers(boxes, ['bed'], STYLE)
    with pytest.raises(ValueError, match='as many labels'):
        ground_truth_markers(boxes[:1], 'bed', STYLE)
    with pytest.raises(ValueError, match='shape'):
        ground_truth_markers(boxes[:, :6], ['bed', 'sofa'], STYLE)
    with pytest.raises(ValueError, match='frame_id'):
        serialize_markers(layout_markers(layout, STYLE), '', 0)
    with pytest.raises(ValueError, match='stamp_ns'):
        serialize_markers(layout_markers(layout, STYLE), 'map', -5)
    with pytest.raises(ValueError, match='MarkerStyle'):
        layout_markers(layout, {'box_alpha': 0.4})
    with pytest.raises(ValueError, match='must be a Layout'):
        layout_markers([layout], STYLE)
    with pytest.raises(ValueError, match='single Layout'):
        sample_markers(layout, STYLE)


def foreign(edit):
    message = marker_array(layout_markers(random_layout(np.random.default_rng(11), 2), STYLE), 'map', 0)
    edit(message.markers)
    return message


def set_text(text):
    def edit(markers):
        by_ns(markers, ML_LABEL_NS)[0].text = text
    return edit


def tilt(markers):
    by_ns(markers, ML_BOX_NS)[0].pose.orientation.x = 0.1


def drop_text(markers):
    markers.remove(by_ns(markers, ML_LABEL_NS)[1])


def restamp(markers):
    markers[-1].header.stamp.nanosec = 1


def retype(markers):
    by_ns(markers, ML_BOX_NS)[0].type = Marker.SPHERE


@pytest.mark.parametrize('message, text', [
    (foreign(set_text('chair')), 'is not "<class> <score>"'),
    (foreign(set_text('table 0.50')), 'is not "<class> <score>"'),
    (foreign(tilt), 'not a unit rotation about z'),
    (foreign(drop_text), 'differ'),
    (foreign(restamp), 'mixes headers'),
    (foreign(retype), 'marker type'),
    (marker_array(sample_markers([random_layout(np.random.default_rng(0), 1)], STYLE), 'map', 0),
     'not a layout array'),
    ('markers', 'expected a MarkerArray'),
])
def test_layout_from_markers_rejects_arrays_that_are_not_ours(message, text):
    with pytest.raises(ValueError, match=text):
        layout_from_markers(message)


def test_layout_from_markers_reads_other_namespaces_and_empty_arrays():
    layout = random_layout(np.random.default_rng(12), 2)
    markers = [m._replace(ns=m.ns.replace('p2r/ml', 'robot1/p2r/ml')) for m in layout_markers(layout, STYLE)]
    parsed = layout_from_markers(marker_array(markers, 'map', 0), 'robot1/p2r/ml/box', 'robot1/p2r/ml/label')
    assert [b.label for b in parsed.boxes] == [b.label for b in layout.boxes]
    assert layout_from_markers(MarkerArray()) == Layout()


def test_ground_truth_boxes_and_labels_read_back_exactly():
    rng = np.random.default_rng(3)
    boxes = np.column_stack([rng.uniform(-3, 3, (5, 3)), rng.uniform(0.2, 2, (5, 3)),
                             rng.uniform(-np.pi, np.pi, 5)])
    labels = ['chair', 'desk', 'plant', 'sofa', 'lamp']  # 'plant' is clutter, not a class: kept as is
    markers = ground_truth_markers(boxes, labels, MarkerStyle())
    got, got_labels = ground_truth_from_markers(marker_array(markers, 'map', 7))
    np.testing.assert_allclose(got, boxes, atol=1e-9)
    assert got_labels == labels
