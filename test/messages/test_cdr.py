import numpy as np
import pytest
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Point
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from p2r_ros.messages.cdr import MarkerRecord, encode_marker_array

TYPE = 'visualization_msgs/msg/MarkerArray'


def records(rng):
    """One of each kind our layouts publish, with awkward values (odd string lengths, non-ASCII)."""
    return [
        MarkerRecord('p2r/ml/box', 3, Marker.CUBE, position=(1.5, -2.25, 0.4),
                     orientation=(0.0, 0.0, 0.5, np.sqrt(0.75)), scale=(0.6, 0.5, 0.8),
                     color=(0.1, 0.2, 0.3, 0.4), lifetime_ns=1_250_000_000),
        MarkerRecord('p2r/ml/edges', 3, Marker.LINE_LIST, scale=(0.02, 0.0, 0.0), color=(1.0, 0.5, 0.0, 1.0),
                     points=rng.uniform(-5, 5, (24, 3))),
        MarkerRecord('p2r/ml/label', 3, Marker.TEXT_VIEW_FACING, position=(1.5, -2.25, 1.15),
                     scale=(0.0, 0.0, 0.15), color=(1.0, 0.5, 0.0, 1.0), text='chaise 0.83 é'),
        MarkerRecord('p2r/sample/12', 7, Marker.LINE_LIST, points=np.zeros((0, 3))),
        MarkerRecord('p2r/ml/box', 9, Marker.CUBE, action=Marker.DELETE),
    ]


def rclpy_marker(record, header):
    """The same marker built field by field with rclpy's message classes."""
    marker = Marker(header=header, ns=record.ns, id=record.id, type=record.type, action=record.action)
    marker.pose.position = Point(x=record.position[0], y=record.position[1], z=record.position[2])
    q = marker.pose.orientation
    q.x, q.y, q.z, q.w = record.orientation
    marker.scale.x, marker.scale.y, marker.scale.z = record.scale
    r, g, b, a = np.array(record.color, dtype=np.float32).tolist()
    marker.color = ColorRGBA(r=r, g=g, b=b, a=a)
    marker.lifetime = Duration(sec=record.lifetime_ns // 10**9, nanosec=record.lifetime_ns % 10**9)
    if record.points is not None:
        marker.points = [Point(x=x, y=y, z=z) for x, y, z in record.points.tolist()]
    marker.text = record.text
    return marker


def test_rclpy_decodes_what_rclpy_objects_would_hold():
    items = records(np.random.default_rng(0))
    raw = encode_marker_array(items, 1_700_000_000, 123_456_789, 'odom')
    header = Header(stamp=Time(sec=1_700_000_000, nanosec=123_456_789), frame_id='odom')
    assert deserialize_message(raw, MarkerArray) == MarkerArray(
        markers=[rclpy_marker(r, header) for r in items])


def test_bytes_equal_rosbags_serialisation_exactly():
    typestore = get_typestore(Stores.ROS2_JAZZY)
    raw = encode_marker_array(records(np.random.default_rng(1)), 5, 6, 'map')
    again = typestore.serialize_cdr(typestore.deserialize_cdr(raw, TYPE), TYPE)
    assert bytes(again) == raw  # rosbags writes zero padding, as we do: every byte is accounted for


def test_rclpy_serialisation_has_the_same_length_and_decodes_equal():
    raw = encode_marker_array(records(np.random.default_rng(2)), 5, 6, 'map')
    message = deserialize_message(raw, MarkerArray)
    theirs = serialize_message(message)
    assert len(theirs) == len(raw)
    assert deserialize_message(theirs, MarkerArray) == message


def test_same_records_same_bytes_and_an_empty_array():
    items = records(np.random.default_rng(3))
    assert encode_marker_array(items, 1, 2, 'map') == encode_marker_array(list(items), 1, 2, 'map')
    empty = encode_marker_array([], 1, 2, 'map')
    assert deserialize_message(empty, MarkerArray) == MarkerArray()


@pytest.mark.parametrize('frame_id', ['m', 'map', 'odom', 'base_link_12345'])
def test_frame_names_of_every_length_modulo_four(frame_id):
    # The string length moves every later field's alignment; all four residues must decode.
    items = records(np.random.default_rng(4))
    message = deserialize_message(encode_marker_array(items, 0, 1, frame_id), MarkerArray)
    assert {m.header.frame_id for m in message.markers} == {frame_id}
    assert message.markers[1].points[23].z == items[1].points[23, 2]
    assert message.markers[2].text == items[2].text
