"""Layouts as visualization_msgs/MarkerArray, the way RViz shows them and downstream nodes parse them.

docs/ARCHITECTURE.md §4.4: the maximum-likelihood boxes go out as a translucent CUBE, a LINE_LIST wireframe
and a TEXT label per box slot (namespaces p2r/ml/box, p2r/ml/edges, p2r/ml/label); sampled layouts
as faint wireframes in p2r/sample/<k>. Slot ids are stable (slot i is the i-th best box), markers
live forever by default, and MarkerSlots DELETEs exactly the slots that vanished since the last
update: clearing and redrawing every cycle flickers in RViz, and leaving lifetimes to clean up
leaves stale boxes behind whenever fewer come back. The markers carry enough (pose, scale, text) to
be parsed back into a Layout, so tests and bag consumers read our output without a side channel.

Markers are built as light MarkerRecords and serialised straight to CDR bytes (p2r_ros.messages.cdr), which
rclpy publishes and bags record as they are: making rclpy Marker objects for a tick's hundred
markers cost 40 times as much. `marker_array` gives message objects where code wants them. Nothing
here needs rclpy.init or a node.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message
from visualization_msgs.msg import Marker, MarkerArray

from p2r_ros.core.checks import require_count
from p2r_ros.core.classes import CLASS_COLORS, class_index
from p2r_ros.core.geometry import box_corners, check_boxes, wrap_angle
from p2r_ros.core.layout import Box, Layout
from p2r_ros.messages.cdr import MarkerRecord, encode_marker_array

MARKER_ARRAY_TYPE = 'visualization_msgs/msg/MarkerArray'  # the rosbag2 name of the type we write
ML_BOX_NS = 'p2r/ml/box'
ML_EDGES_NS = 'p2r/ml/edges'
ML_LABEL_NS = 'p2r/ml/label'
SAMPLE_NS_PREFIX = 'p2r/sample/'
# The scene map: one namespace per object id, so an object keeps its markers for its whole life.
SCENE_NS_PREFIX = 'p2r/scene/'
SCENE_BOX_ID, SCENE_EDGES_ID, SCENE_LABEL_ID = 0, 1, 2
GROUND_TRUTH_NS = 'p2r/ground_truth'
GROUND_TRUTH_LABEL_NS = GROUND_TRUTH_NS + '/label'
# A nearly invisible CUBE per reference box carries its exact geometry for programs reading a bag.
GROUND_TRUTH_BOX_NS = GROUND_TRUTH_NS + '/box'
_GROUND_TRUTH_BOX_ALPHA = 0.06

# Labels outside CLASSES (ground truth from other datasets): darker than the two greys of the palette
# (stove 0.498, toilet 0.78), so that an unknown object is not mistaken for one of those.
UNKNOWN_CLASS_COLOR = (0.3, 0.3, 0.3)

_NS_PER_S = 1_000_000_000
_MAX_SEC = 2**31 - 1  # builtin_interfaces/Time.sec is an int32
# The 12 edges of a box as corner pairs of geometry.box_corners: bottom ring, top ring, uprights.
_EDGES = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4],
                   [0, 4], [1, 5], [2, 6], [3, 7]])
# How far a parsed quaternion may be from a unit rotation about z before it is not one of ours.
_QUATERNION_TOL = 1e-6


@dataclass(frozen=True)
class MarkerStyle:
    """How markers look; the node maps its marker parameters onto this."""

    box_alpha: float = 0.4
    sample_alpha: float = 0.2
    line_width: float = 0.02
    text_height: float = 0.15
    lifetime_s: float = 0.0     # 0 = forever (vanished slots are DELETEd explicitly)
    dash_length: float = 0.1    # ground-truth wireframes: length of one dash (and of one gap)

    def __post_init__(self) -> None:
        """Reject values RViz would draw as nothing, or as garbage."""
        for name in ('box_alpha', 'sample_alpha', 'line_width', 'text_height', 'lifetime_s', 'dash_length'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
                raise ValueError(f'{name} must be a finite number, got {value!r}')
        for name in ('box_alpha', 'sample_alpha'):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f'{name} must be in [0, 1], got {getattr(self, name)!r}')
        for name in ('line_width', 'text_height', 'dash_length'):
            if getattr(self, name) <= 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)!r}')
        if self.lifetime_s < 0:
            raise ValueError(f'lifetime_s must be >= 0, got {self.lifetime_s!r}')


def _stamp_parts(stamp_ns: int) -> tuple[int, int]:
    if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, int | np.integer):
        raise ValueError(f'stamp_ns must be an integer number of nanoseconds, got {stamp_ns!r}')
    sec, nanosec = divmod(int(stamp_ns), _NS_PER_S)
    if not 0 <= sec <= _MAX_SEC:
        raise ValueError(f'stamp_ns {stamp_ns} is outside what builtin_interfaces/Time holds '
                         f'(0 to {_MAX_SEC} s)')
    return sec, nanosec


def stamp_to_msg(stamp_ns: int) -> Time:
    """builtin_interfaces/Time of a stamp in integer nanoseconds, exact to the nanosecond."""
    sec, nanosec = _stamp_parts(stamp_ns)
    return Time(sec=sec, nanosec=nanosec)


def stamp_from_msg(stamp: Time) -> int:
    """Integer nanoseconds of any message with sec and nanosec (rclpy's Time, or rosbags')."""
    try:
        sec, nanosec = stamp.sec, stamp.nanosec
    except AttributeError:
        raise ValueError(f'a stamp needs sec and nanosec, got {type(stamp).__name__}') from None
    if not isinstance(sec, int | np.integer) or not isinstance(nanosec, int | np.integer):
        raise ValueError(f'stamp sec and nanosec must be integers, got {sec!r} and {nanosec!r}')
    if sec < 0 or not 0 <= nanosec < _NS_PER_S:
        raise ValueError(f'stamp out of range: sec={sec}, nanosec={nanosec}')
    return int(sec) * _NS_PER_S + int(nanosec)


def serialize_markers(records: Sequence[MarkerRecord], frame_id: str, stamp_ns: int) -> bytes:
    """The MarkerArray of the records as CDR bytes, every marker in frame_id at stamp_ns: what
    `Publisher.publish` and `BagWriter.write_raw` take (see p2r_ros.messages.cdr).
    """
    if not isinstance(frame_id, str) or not frame_id:
        raise ValueError(f'frame_id must be a non-empty string, got {frame_id!r}')
    sec, nanosec = _stamp_parts(stamp_ns)
    for record in records:
        if not isinstance(record, MarkerRecord):
            raise ValueError(f'markers must be MarkerRecords, got {type(record).__name__}')
    return encode_marker_array(list(records), sec, nanosec, frame_id)


def marker_array(records: Sequence[MarkerRecord], frame_id: str, stamp_ns: int) -> MarkerArray:
    """The records as an rclpy MarkerArray, for code that wants message objects."""
    return deserialize_message(serialize_markers(records, frame_id, stamp_ns), MarkerArray)


def _check_style(style: MarkerStyle) -> MarkerStyle:
    if not isinstance(style, MarkerStyle):
        raise ValueError(f'style must be a MarkerStyle, got {type(style).__name__}')
    return style


def _color(rgb: tuple[float, float, float], alpha: float) -> tuple[float, float, float, float]:
    """RGBA; the wire format rounds it to float32."""
    return (*rgb, alpha)


def _line_list(ns: str, slot: int, segments: np.ndarray, color: tuple, style: MarkerStyle) -> MarkerRecord:
    """A LINE_LIST of (P, 3) points, consecutive pairs being segments, in world coordinates."""
    return MarkerRecord(ns, slot, Marker.LINE_LIST, scale=(float(style.line_width), 0.0, 0.0), color=color,
                        lifetime_ns=_lifetime_ns(style), points=np.asarray(segments, dtype=np.float64))


def _text(ns: str, slot: int, text: str, position: np.ndarray, color: tuple,
          style: MarkerStyle) -> MarkerRecord:
    return MarkerRecord(ns, slot, Marker.TEXT_VIEW_FACING, position=tuple(float(v) for v in position),
                        scale=(0.0, 0.0, float(style.text_height)), color=color,
                        lifetime_ns=_lifetime_ns(style), text=text)


def _lifetime_ns(style: MarkerStyle) -> int:
    return round(style.lifetime_s * _NS_PER_S)


def _label_position(row: np.ndarray, style: MarkerStyle) -> np.ndarray:
    """Above the box top by one text height, so the text never sits inside the box."""
    return np.array([row[0], row[1], row[2] + row[5] / 2.0 + style.text_height])


def _layout_rows(layout: Layout, name: str) -> np.ndarray:
    if not isinstance(layout, Layout):
        raise ValueError(f'{name} must be a Layout, got {type(layout).__name__}')
    for box in layout.boxes:
        class_index(box.label)
    return layout.arrays()[0]


def _edge_segments(rows: np.ndarray) -> np.ndarray:
    """(N, 24, 3) wireframe points: the 12 edges of each box as consecutive corner pairs."""
    return box_corners(rows)[:, _EDGES.ravel()]


def _cube(ns: str, slot: int, row: np.ndarray, color: tuple, style: MarkerStyle) -> MarkerRecord:
    x, y, z, length, width, height, yaw = (float(v) for v in row)
    return MarkerRecord(ns, slot, Marker.CUBE, position=(x, y, z),
                        orientation=(0.0, 0.0, float(np.sin(yaw / 2.0)), float(np.cos(yaw / 2.0))),
                        scale=(length, width, height), color=color, lifetime_ns=_lifetime_ns(style))


def _cube_row(cube: Marker) -> np.ndarray:
    p, s = cube.pose.position, cube.scale
    return np.array([p.x, p.y, p.z, s.x, s.y, s.z, _yaw_of(cube)], dtype=float)


def _box_markers(box: Box, row: np.ndarray, edges: np.ndarray, places: tuple[tuple[str, int], ...],
                 style: MarkerStyle) -> list[MarkerRecord]:
    """A box's CUBE, LINE_LIST and TEXT ("<class> <score>", which _label_and_score reads back),
    at the (namespace, id) of each in `places`.
    """
    (box_ns, box_id), (edges_ns, edges_id), (label_ns, label_id) = places
    rgb = CLASS_COLORS[box.label]
    return [_cube(box_ns, box_id, row, _color(rgb, style.box_alpha), style),
            _line_list(edges_ns, edges_id, edges, _color(rgb, 1.0), style),
            _text(label_ns, label_id, f'{box.label} {box.score:.2f}', _label_position(row, style),
                  _color(rgb, 1.0), style)]


def layout_markers(layout: Layout, style: MarkerStyle) -> list[MarkerRecord]:
    """CUBE, LINE_LIST and TEXT markers per box slot (docs/ARCHITECTURE.md §4.4)."""
    _check_style(style)
    rows = _layout_rows(layout, 'layout')
    if not len(rows):
        return []
    edges = _edge_segments(rows)
    markers = []
    for slot, (box, row) in enumerate(zip(layout.boxes, rows, strict=True)):
        markers += _box_markers(box, row, edges[slot],
                                ((ML_BOX_NS, slot), (ML_EDGES_NS, slot), (ML_LABEL_NS, slot)), style)
    return markers


def scene_markers(objects: Mapping[int, Box], style: MarkerStyle) -> list[MarkerRecord]:
    """A CUBE, a LINE_LIST and a TEXT per scene-map object in namespace p2r/scene/<object id>, with
    marker ids SCENE_BOX_ID, SCENE_EDGES_ID and SCENE_LABEL_ID; each Box's score is the object's
    belief, and the label reads "<class> <belief>". MarkerSlots then DELETEs exactly the
    namespaces of objects no longer shown.
    """
    _check_style(style)
    ids = sorted(objects)
    layout = Layout(tuple(objects[i] for i in ids))
    rows = _layout_rows(layout, 'objects')
    if not len(rows):
        return []
    edges = _edge_segments(rows)
    markers = []
    for k, (object_id, box, row) in enumerate(zip(ids, layout.boxes, rows, strict=True)):
        require_count(object_id, 'an object id', minimum=0)
        ns = f'{SCENE_NS_PREFIX}{object_id}'
        markers += _box_markers(box, row, edges[k],
                                ((ns, SCENE_BOX_ID), (ns, SCENE_EDGES_ID), (ns, SCENE_LABEL_ID)), style)
    return markers


def sample_markers(samples: Sequence[Layout], style: MarkerStyle) -> list[MarkerRecord]:
    """One faint LINE_LIST wireframe per box of sampled layout k, in namespace p2r/sample/<k>."""
    _check_style(style)
    if isinstance(samples, Layout):
        raise ValueError('samples must be a sequence of Layouts, got a single Layout')
    markers = []
    for k, sample in enumerate(samples):
        rows = _layout_rows(sample, f'samples[{k}]')
        if not len(rows):
            continue
        edges = _edge_segments(rows)
        for slot, box in enumerate(sample.boxes):
            color = _color(CLASS_COLORS[box.label], style.sample_alpha)
            markers.append(_line_list(f'{SAMPLE_NS_PREFIX}{k}', slot, edges[slot], color, style))
    return markers


def _dashed_edges(rows: np.ndarray, dash_length: float) -> list[np.ndarray]:
    """Per box, (2D, 3) LINE_LIST points of its 12 edges cut into D dashes.

    An edge of length L gets n dashes and n - 1 gaps of L / (2n - 1) each, with n chosen so that a
    piece is about dash_length long: both ends of every edge are drawn, so the corners stay visible
    however short the edge.
    """
    corners = box_corners(rows)
    start = corners[:, _EDGES[:, 0]].reshape(-1, 3)
    step = corners[:, _EDGES[:, 1]].reshape(-1, 3) - start
    dashes = np.maximum(1, np.round((np.linalg.norm(step, axis=1) / dash_length + 1.0) / 2.0)).astype(int)
    edge = np.repeat(np.arange(len(start)), dashes)
    first = np.repeat(np.cumsum(dashes) - dashes, dashes)
    piece = 1.0 / (2 * dashes[edge] - 1)
    begin = 2 * (np.arange(len(edge)) - first) * piece
    points = np.stack([start[edge] + begin[:, None] * step[edge],
                       start[edge] + (begin + piece)[:, None] * step[edge]], axis=1).reshape(-1, 3)
    per_box = 2 * dashes.reshape(len(rows), len(_EDGES)).sum(axis=1)
    return np.split(points, np.cumsum(per_box)[:-1])


def ground_truth_markers(boxes: np.ndarray, labels: Sequence[str], style: MarkerStyle) -> list[MarkerRecord]:
    """Dashed wireframes and TEXT labels of reference boxes, told apart from predictions at a glance."""
    _check_style(style)
    rows = check_boxes(boxes) if len(boxes) else np.zeros((0, 7))
    if isinstance(labels, str) or len(labels) != len(rows):
        raise ValueError(f'{len(rows)} boxes need as many labels, got {labels!r}')
    if not all(isinstance(label, str) for label in labels):
        raise ValueError(f'labels must be strings, got {labels!r}')
    if not len(rows):
        return []
    markers = []
    for slot, (row, label, dashes) in enumerate(zip(rows, labels, _dashed_edges(rows, style.dash_length),
                                                    strict=True)):
        rgb = CLASS_COLORS.get(label, UNKNOWN_CLASS_COLOR)
        color = _color(rgb, 1.0)
        markers.append(_line_list(GROUND_TRUTH_NS, slot, dashes, color, style))
        markers.append(_cube(GROUND_TRUTH_BOX_NS, slot, row, _color(rgb, _GROUND_TRUTH_BOX_ALPHA), style))
        markers.append(_text(GROUND_TRUTH_LABEL_NS, slot, label, _label_position(row, style), color, style))
    return markers


class MarkerSlots:
    """Remembers the (ns, id) pairs published on one topic, so each update DELETEs exactly the vanished."""

    def __init__(self) -> None:
        self._published: set[tuple[str, int]] = set()

    def update(self, markers: Sequence[MarkerRecord]) -> list[MarkerRecord]:
        """The markers, then a DELETE for each slot gone since last time."""
        current = []
        for marker in markers:
            if not isinstance(marker, MarkerRecord):
                raise ValueError(f'markers must be MarkerRecords, got {type(marker).__name__}')
            if marker.action == Marker.ADD:
                current.append((marker.ns, marker.id))
        if len(set(current)) != len(current):
            twice = sorted({slot for slot in current if current.count(slot) > 1})
            raise ValueError(f'markers repeat (ns, id) slots: {twice}')
        vanished = sorted(self._published.difference(current))
        self._published = set(current)
        return list(markers) + [_delete(ns, slot) for ns, slot in vanished]

    def clear(self) -> list[MarkerRecord]:
        """DELETE every slot published so far, and forget them."""
        deletes = [_delete(ns, slot) for ns, slot in sorted(self._published)]
        self._published = set()
        return deletes


def _delete(ns: str, slot: int) -> MarkerRecord:
    return MarkerRecord(ns, slot, Marker.CUBE, action=Marker.DELETE)


def _yaw_of(marker: Marker) -> float:
    q = marker.pose.orientation
    norm = np.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if abs(q.x) > _QUATERNION_TOL or abs(q.y) > _QUATERNION_TOL or abs(norm - 1.0) > _QUATERNION_TOL:
        raise ValueError(f'CUBE {marker.ns}/{marker.id} is not a unit rotation about z: '
                         f'({q.x}, {q.y}, {q.z}, {q.w})')
    return float(wrap_angle(2.0 * np.arctan2(q.z, q.w)))


def _label_and_score(marker: Marker) -> tuple[str, float]:
    label, _, score = marker.text.rpartition(' ')
    try:
        value = float(score)
        class_index(label)
    except ValueError:
        raise ValueError(f'TEXT {marker.ns}/{marker.id} is not "<class> <score>": {marker.text!r}') from None
    return label, value


def layout_from_markers(msg: MarkerArray, ns_box: str = ML_BOX_NS, ns_label: str = ML_LABEL_NS) -> Layout:
    """The Layout our markers show: geometry from the CUBEs, label and score from the TEXT of each id.

    Works on rosbags' deserialised messages too (it only reads fields). An empty array carries no
    header, so it gives an empty Layout with Layout's default frame and stamp.
    """
    try:
        markers = list(msg.markers)
    except (AttributeError, TypeError):
        raise ValueError(f'expected a MarkerArray, got {type(msg).__name__}') from None
    if not markers:
        return Layout()
    frame_id, stamp_ns = markers[0].header.frame_id, stamp_from_msg(markers[0].header.stamp)
    cubes: dict[int, Marker] = {}
    texts: dict[int, Marker] = {}
    others = []
    for marker in markers:
        if (marker.header.frame_id, stamp_from_msg(marker.header.stamp)) != (frame_id, stamp_ns):
            raise ValueError('markers of one layout share one header; this array mixes headers')
        if marker.action != Marker.ADD:
            continue
        if marker.ns not in (ns_box, ns_label):
            others.append(marker.ns)
            continue
        table, kind = (cubes, Marker.CUBE) if marker.ns == ns_box else (texts, Marker.TEXT_VIEW_FACING)
        if marker.type != kind:
            raise ValueError(f'{marker.ns}/{marker.id} has marker type {marker.type}, expected {kind}')
        if marker.id in table:
            raise ValueError(f'{marker.ns}/{marker.id} appears twice')
        table[marker.id] = marker
    if others and not cubes:
        raise ValueError(f'no ADD markers in {ns_box!r}, only in {sorted(set(others))}: not a layout array')
    if cubes.keys() != texts.keys():
        raise ValueError(f'ids in {ns_box!r} ({sorted(cubes)}) and {ns_label!r} ({sorted(texts)}) differ')
    boxes = []
    for slot in sorted(cubes):
        cube = cubes[slot]
        label, score = _label_and_score(texts[slot])
        boxes.append(Box.from_row(label, score, _cube_row(cube)))
    return Layout(tuple(boxes), frame_id=frame_id, stamp_ns=stamp_ns)


def scene_from_markers(msg: MarkerArray) -> dict[int, Box]:
    """The scene-map objects a p2r/scene array shows, by object id (each Box's score: its belief,
    to the label's two decimals); DELETEs and other namespaces are passed over.
    """
    cubes: dict[int, Marker] = {}
    texts: dict[int, Marker] = {}
    for marker in msg.markers:
        if marker.action != Marker.ADD or not marker.ns.startswith(SCENE_NS_PREFIX):
            continue
        suffix = marker.ns.removeprefix(SCENE_NS_PREFIX)
        if not suffix.isdigit():
            raise ValueError(f'{marker.ns} is not p2r/scene/<object id>')
        if marker.id == SCENE_BOX_ID:
            cubes[int(suffix)] = marker
        elif marker.id == SCENE_LABEL_ID:
            texts[int(suffix)] = marker
    if cubes.keys() != texts.keys():
        raise ValueError(f'scene objects with a box ({sorted(cubes)}) and with a label ({sorted(texts)}) '
                         'differ')
    objects = {}
    for object_id in sorted(cubes):
        objects[object_id] = Box.from_row(*_label_and_score(texts[object_id]), _cube_row(cubes[object_id]))
    return objects


def ground_truth_from_markers(msg: MarkerArray) -> tuple[np.ndarray, list[str]]:
    """(N, 7) boxes and labels of a ground-truth MarkerArray written by ground_truth_markers."""
    cubes = {m.id: m for m in msg.markers if m.ns == GROUND_TRUTH_BOX_NS and m.action == Marker.ADD}
    texts = {m.id: m.text for m in msg.markers if m.ns == GROUND_TRUTH_LABEL_NS and m.action == Marker.ADD}
    if cubes.keys() != texts.keys():
        raise ValueError(f'ground truth ids differ between boxes ({sorted(cubes)}) and labels '
                         f'({sorted(texts)})')
    slots = sorted(cubes)
    boxes = np.array([_cube_row(cubes[i]) for i in slots]).reshape(-1, 7)
    return boxes, [texts[i] for i in slots]
