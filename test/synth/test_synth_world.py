"""The generator's world: rooms, furniture, interaction specs, navigation and scripts.

Invariants are checked over many seeded rooms of every kind with shapely as the independent
geometry (footprint polygons, distances), plus hand-worked cases on rooms built by hand.
"""

from collections import Counter

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, Polygon

from p2r_ros.core.actions import GRAB, INTERACTIONS
from p2r_ros.core.classes import CLASSES
from p2r_ros.core.geometry import bev_corners, distance_to_boxes, points_to_box_frames, wrap_angle
from p2r_ros.synth.furniture import (
    CLUTTER,
    FURNITURE,
    PLACEMENTS,
    REACH,
    SIT_STEP,
    SizePrior,
    chair_at,
    grab_sources,
    interaction_spec,
    is_laptop,
    seat_top,
    shelf_heights,
    supports,
)
from p2r_ros.synth.navigation import APPROACH, CLEARANCE, END_CLEARANCE, Navigator
from p2r_ros.synth.rooms import ROOM_SIDES, generate_room
from p2r_ros.synth.scene import ROOM_KINDS, FurnitureItem, Room
from p2r_ros.synth.script import MEAN_TARGET_SHARE, plan_script, target_count

ROOMS_PER_KIND = 10
SCRIPTS_PER_ROOM = 4
REACH_KINDS = ('open_close', 'switch', 'put_in', 'put_on', 'grab_from', GRAB)
SEAT_RANGES = {'chair': (0.38, 0.48), 'sofa': (0.38, 0.46), 'toilet': (0.38, 0.43),
               'bed': (0.45, 0.65), 'bench': (0.39, 0.51)}


@pytest.fixture(scope='module')
def rooms():
    return [generate_room(f'room_{kind}_{i}', np.random.default_rng([7, k, i]), kind)
            for k, kind in enumerate(ROOM_KINDS) for i in range(ROOMS_PER_KIND)]


@pytest.fixture(scope='module')
def scripted(rooms):
    """(room, navigator, [(path, spec), ...]) for several scripts per room, as the lead walks them."""
    out = []
    for r, room in enumerate(rooms):
        nav = Navigator(room)
        rng = np.random.default_rng([11, r])
        for _ in range(SCRIPTS_PER_ROOM):
            specs = plan_script(room, nav, rng)
            position = nav.random_free_point(rng)
            legs = []
            for spec in specs:
                legs.append((nav.path(position, spec.stand_xy), spec))
                position = spec.stand_xy
            out.append((room, nav, legs))
    return out


def footprints(room):
    return [Polygon(c) for c in bev_corners(room.boxes())]


def bottoms(room):
    boxes = room.boxes()
    return boxes[:, 2] - boxes[:, 5] / 2


def clearances(room, xy):
    """(P,) distance from each point to the nearest footprint or wall, by shapely."""
    points = shapely.points(xy)
    walls = shapely.distance(Polygon(room.outline).exterior, points)
    if not room.items:
        return walls
    boxes = np.array(footprints(room), dtype=object)
    return np.minimum(walls, shapely.distance(points[:, None], boxes[None, :]).min(axis=1))


# ---------------------------------------------------------------------------------- rooms
def test_room_outlines_sizes_and_doors(rooms):
    shapes = Counter()
    for room in rooms:
        outline = room.outline
        x, y = outline[:, 0], outline[:, 1]
        assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0, 'outline not CCW'
        extent = np.ptp(outline, axis=0)
        low, high = ROOM_SIDES[room.kind]
        assert (extent >= 3.0 - 1e-9).all() and (extent <= 8.0 + 1e-9).all()
        assert (extent >= low - 1e-9).all() and (extent <= high + 1e-9).all()
        shapes[len(outline)] += 1
        assert len(outline) in (4, 6)
        assert 1 <= len(room.doors) <= 2
        boundary = Polygon(outline).exterior
        for a, b in room.doors:
            assert 0.8 - 1e-9 <= np.linalg.norm(b - a) <= 0.95 + 1e-9
            assert boundary.distance(Point(a)) < 1e-9 and boundary.distance(Point(b)) < 1e-9
            assert boundary.distance(Point((a + b) / 2)) < 1e-9  # the opening lies along one wall
    assert shapes[4] > 0 and shapes[6] > 0, 'both rectangular and L-shaped rooms must occur'


def test_furniture_inside_and_not_overlapping(rooms):
    for room in rooms:
        inside = Polygon(room.outline).buffer(1e-6)
        polys = footprints(room)
        floor = np.abs(bottoms(room)) < 1e-9
        below = supports(room)
        for i, (item, poly) in enumerate(zip(room.items, polys, strict=True)):
            assert item.label in FURNITURE and item.interactable == (item.label in CLASSES)
            assert inside.covers(poly), f'{room.room_id}: {item.label} outside the room'
            if floor[i]:
                assert below[i] == -1
                continue
            # Resting on another item: bottom on its top, footprint within its footprint.
            j = below[i]
            assert j >= 0, f'{room.room_id}: {item.label} floats'
            top = room.items[j].box[2] + room.items[j].box[5] / 2
            assert abs(bottoms(room)[i] - top) < 1e-9
            assert polys[j].buffer(1e-6).covers(poly)
        standing = [p for p, f in zip(polys, floor, strict=True) if f]
        for a in range(len(standing)):
            for b in range(a + 1, len(standing)):
                assert standing[a].intersection(standing[b]).area < 1e-6, room.room_id


def test_door_openings_stay_clear(rooms):
    for room in rooms:
        polygon = Polygon(room.outline)
        for a, b in room.doors:
            along = (b - a) / np.linalg.norm(b - a)
            inward = np.array([-along[1], along[0]])
            if not polygon.contains(Point((a + b) / 2 + 0.01 * inward)):
                inward = -inward
            zone = Polygon([a, b, b + 0.9 * inward, a + 0.9 * inward]).buffer(-1e-6)
            for poly in footprints(room):
                assert not zone.intersects(poly), f'{room.room_id}: furniture in a doorway'


def test_typical_contents(rooms):
    by_kind = {kind: [r for r in rooms if r.kind == kind] for kind in ROOM_KINDS}
    for room in by_kind['kitchen']:
        labels = Counter(item.label for item in room.items)
        assert labels['fridge'] == 1 and labels['stove'] == 1 and labels['cabinet'] >= 2
    for room in by_kind['bedroom']:
        assert any(item.label == 'bed' for item in room.items)
    for room in by_kind['bathroom']:
        assert any(item.label == 'toilet' for item in room.items)
    counts = {kind: np.mean([sum(i.interactable for i in r.items) >= 10 for r in group])
              for kind, group in by_kind.items()}
    for kind in ('kitchen', 'living_room', 'bedroom', 'office'):
        assert counts[kind] >= 0.5, f'too few {kind}s with 10 interactables: {counts[kind]:.0%}'
    yaws = np.concatenate([r.boxes()[:, 6] for r in rooms])
    off_grid = np.abs(wrap_angle(yaws - np.round(yaws / (np.pi / 2)) * np.pi / 2)) > np.radians(5)
    assert 0.0 < off_grid.mean() < 0.1, 'mostly wall-aligned yaws with a few free rotations'


def test_seat_tops_sit_below_box_tops(rooms):
    seen = Counter()
    for room in rooms:
        for item in room.items:
            if item.label in SEAT_RANGES:
                top = seat_top(item.label, item.box)
                low, high = SEAT_RANGES[item.label]
                assert low - 1e-9 <= top <= high + 1e-9, (item.label, top)
                if item.label != 'bench':
                    assert top < item.box[5] - 0.1, f'{item.label} seat not below its back'
                seen[item.label] += 1
    assert set(seen) == set(SEAT_RANGES)


def test_derived_shapes_by_hand():
    chair = np.array([0, 0, 0.45, 0.54, 0.49, 0.90, 0.0])
    assert seat_top('chair', chair) == pytest.approx(0.45)  # halfway up 0.80-1.00 -> 0.42-0.48
    assert seat_top('sofa', np.array([0, 0, 0.4, 0.9, 2.0, 0.80, 0.0])) == pytest.approx(0.38)
    assert seat_top('bed', np.array([0, 0, 0.6, 2.0, 1.4, 1.15, 0.0])) == pytest.approx(0.65)
    boards = shelf_heights(np.array([0, 0, 0.9, 0.3, 0.8, 1.8, 0.0]))
    assert boards[0] == pytest.approx(0.1) and len(boards) == 5  # (1.8 - 0.1) / 0.35 -> 5 boards
    assert np.allclose(np.diff(boards), 0.34)
    assert is_laptop(np.array([0, 0, 0.74 + 0.115, 0.24, 0.34, 0.23, 0.0]))
    assert not is_laptop(np.array([0, 0, 0.215, 0.45, 0.2, 0.43, 0.0]))
    with pytest.raises(ValueError, match='has no seat'):
        seat_top('fridge', chair)


def test_size_priors_are_truncated_normals():
    rng = np.random.default_rng(0)
    prior = SizePrior((1.0, 2.0, 0.5), (0.1, 0.2, 0.05))
    draws = np.array([prior.sample(rng) for _ in range(4000)])
    assert (np.abs(draws - prior.mean) <= 2 * np.array(prior.std) + 1e-12).all()
    # Symmetric truncation keeps the mean; the std of N(0,1) cut at +-2 is 0.880.
    assert np.allclose(draws.mean(axis=0), prior.mean, atol=4 * 0.88 * np.array(prior.std) / 63)
    assert np.allclose(draws.std(axis=0), 0.880 * np.array(prior.std), rtol=0.05)


def test_table_covers_every_class():
    assert set(CLASSES) <= set(FURNITURE)
    assert set(CLUTTER) == set(FURNITURE) - set(CLASSES)
    offered = {kind for label in CLASSES for kind in FURNITURE[label].options}
    assert offered == set(INTERACTIONS)
    for label in CLUTTER:
        assert FURNITURE[label].options == ()
    for info in FURNITURE.values():
        for variant in info.variants.values():
            assert set(variant.rooms) <= set(ROOM_KINDS)
            rule, _, anchors = variant.placement.partition(':')
            assert rule in PLACEMENTS and bool(anchors) == (rule not in ('wall', 'run', 'free'))
            for anchor in filter(None, anchors.split(',')):
                label, _, name = anchor.partition('/')
                assert label in FURNITURE and (not name or name in FURNITURE[label].variants)


# --------------------------------------------------------------------------------- scripts
def test_every_target_reachable(scripted):
    for room, _, legs in scripted:
        assert legs, f'{room.room_id}: empty script'
        for path, spec in legs:
            assert path is not None, f'{room.room_id}: {spec.kind} stand point unreachable'
            assert np.array_equal(path[-1], spec.stand_xy)


def test_paths_keep_clearance(scripted):
    """Sample every path every 2 cm: CLEARANCE except within APPROACH of an end (END_CLEARANCE)."""
    checked = 0
    for room, _, legs in scripted:
        for path, _ in legs:
            seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
            arc = np.concatenate([[0.0], np.cumsum(seg)])
            samples, where = [], []
            for k, length in enumerate(seg):
                t = np.linspace(0.0, 1.0, max(2, int(np.ceil(length / 0.02)) + 1))
                samples.append(path[k] + t[:, None] * (path[k + 1] - path[k]))
                where.append(arc[k] + t * length)
            if not samples:
                continue
            xy, s = np.concatenate(samples), np.concatenate(where)
            end_zone = np.minimum(s, arc[-1] - s) <= APPROACH + 1e-9
            need = np.where(end_zone, END_CLEARANCE, CLEARANCE)
            gap = clearances(room, xy)
            assert (gap >= need - 1e-6).all(), (room.room_id, float((gap - need).min()))
            assert Polygon(room.outline).buffer(1e-9).covers(shapely.multipoints(xy))
            checked += 1
    assert checked > 500


def test_stand_points_are_free(scripted):
    for room, nav, legs in scripted:
        stands = np.array([spec.stand_xy for _, spec in legs])
        assert (clearances(room, stands) >= END_CLEARANCE).all()
        assert all(nav.is_free(p) for p in stands)


def test_contacts_on_their_objects(scripted):
    for room, _, legs in scripted:
        for _, spec in legs:
            box = room.items[spec.item_index].box
            gap = distance_to_boxes(spec.contact[None], box[None])[0, 0]
            assert gap <= 0.05 + 1e-9, (room.room_id, spec.kind, room.items[spec.item_index].label)
            if spec.kind == 'put_in':  # the hand goes in through the front opening
                local = points_to_box_frames(spec.contact[None], box[None])[0, 0]
                assert gap == 0.0 and local[0] > box[3] / 2 - 0.26


def test_reach_interactions_face_their_hand_target(scripted):
    for room, _, legs in scripted:
        for _, spec in legs:
            if spec.kind not in REACH_KINDS:
                continue
            reach = np.linalg.norm(spec.contact[:2] - spec.stand_xy)
            assert REACH[0] - 1e-9 <= reach <= REACH[1] + 1e-9
            target = Polygon(bev_corners(room.items[spec.item_index].box)[0])
            assert REACH[0] - 1e-9 <= target.distance(Point(spec.stand_xy)) <= REACH[1] + 1e-9
            toward = np.arctan2(*(spec.contact[:2] - spec.stand_xy)[::-1])
            assert abs(wrap_angle(spec.facing_yaw - toward)) < 1e-9


def test_seated_interactions(scripted):
    seen = Counter()
    for room, _, legs in scripted:
        for _, spec in legs:
            item = room.items[spec.item_index]
            if spec.kind in ('sit', 'lie'):
                seen[spec.kind] += 1
                assert spec.seat[2] == pytest.approx(seat_top(item.label, item.box))
                assert spec.seat[2] < item.box[5] or item.label == 'bench'
                inside = points_to_box_frames(spec.seat[None], item.box[None])[0, 0, :2]
                assert (np.abs(inside) <= item.box[3:5] / 2).all(), 'pelvis off the seat'
                # Beside the seat; a wide bed is got into from its edge, then shifted across.
                reach = 0.9 if spec.kind == 'sit' else 0.3 + item.box[4]
                assert np.linalg.norm(spec.stand_xy - spec.seat[:2]) < reach
            if spec.kind == 'sit' and item.label in ('chair', 'sofa', 'toilet'):
                assert abs(wrap_angle(spec.facing_yaw - item.box[6])) < 1e-9  # back to the backrest
            if spec.kind == 'lie':
                head = np.r_[spec.head_xy, spec.seat[2]]
                local = points_to_box_frames(head[None], item.box[None])[0, 0, :2]
                assert (np.abs(local) <= item.box[3:5] / 2).all()
                assert 0.5 <= np.linalg.norm(spec.head_xy - spec.seat[:2]) <= 0.9
            if spec.kind == 'type':
                seen['type'] += 1
                desk = item.box if item.label == 'desk' else room.items[supports(room)[spec.item_index]].box
                assert chair_at(room, spec.item_index if item.label == 'desk'
                                else int(supports(room)[spec.item_index])) is not None
                if item.label == 'desk':
                    assert spec.contact[2] == pytest.approx(desk[2] + desk[5] / 2)
                    local = points_to_box_frames(spec.contact[None], desk[None])[0, 0]
                    assert 0.2 - 1e-9 <= desk[3] / 2 - local[0] <= 0.4 + 1e-9
                assert 0.3 < np.linalg.norm(spec.contact[:2] - spec.seat[:2]) < 0.9
    assert seen['sit'] and seen['lie'] and seen['type']


def test_scripts_use_each_target_once_and_grab_before_carrying(scripted):
    for room, _, legs in scripted:
        specs = [spec for _, spec in legs]
        targets = [s.item_index for s in specs if s.is_target]
        assert len(targets) == len(set(targets)) and 1 <= len(targets) <= 10
        assert all(room.items[i].interactable for i in targets)
        for k, spec in enumerate(specs):
            if spec.kind == GRAB:
                assert not spec.is_target and k + 1 < len(specs)
                assert specs[k + 1].kind in ('put_in', 'put_on')
                assert spec.item_index != specs[k + 1].item_index
                assert spec.item_index in grab_sources(room)
            else:
                assert spec.is_target and spec.kind in INTERACTIONS
                assert spec.kind in FURNITURE[room.items[spec.item_index].label].options
            if spec.kind in ('put_in', 'put_on'):
                assert k > 0 and specs[k - 1].kind == GRAB
            assert 2.0 <= spec.duration_s <= 12.0


def test_target_counts_match_the_paper(scripted):
    big = [sum(s.is_target for _, s in legs) for room, _, legs in scripted
           if sum(i.interactable for i in room.items) >= 10]
    assert len(big) > 60
    assert 7.0 <= np.mean(big) <= 8.5, np.mean(big)
    rng = np.random.default_rng(5)
    drawn = np.array([target_count(10, rng) for _ in range(20000)])
    assert drawn.min() >= 1 and drawn.max() <= 10
    # 10 - Poisson(2.14): mean 7.86 (the max(1, .) clip is negligible), std sqrt(2.14) / sqrt(n).
    assert abs(drawn.mean() - 10 * MEAN_TARGET_SHARE) < 4 * np.sqrt(2.14 / len(drawn))


def test_every_class_and_interaction_occurs(rooms):
    classes, kinds = Counter(), Counter()
    for r, room in enumerate(rooms):
        nav = Navigator(room)
        rng = np.random.default_rng([13, r])
        for _ in range(4):
            for spec in plan_script(room, nav, rng):
                if spec.is_target:
                    classes[room.items[spec.item_index].label] += 1
                    kinds[spec.kind] += 1
    assert set(classes) == set(CLASSES), set(CLASSES) - set(classes)
    assert set(kinds) == set(INTERACTIONS), set(INTERACTIONS) - set(kinds)
    assert min(kinds.values()) >= 0.01 * sum(kinds.values()), kinds


def test_determinism():
    for kind in ROOM_KINDS:
        a = generate_room('same', np.random.default_rng(42), kind)
        b = generate_room('same', np.random.default_rng(42), kind)
        assert np.array_equal(a.outline, b.outline) and np.array_equal(a.doors, b.doors)
        assert np.array_equal(a.boxes(), b.boxes())
        assert [i.label for i in a.items] == [i.label for i in b.items]
        specs = [plan_script(a, Navigator(a), np.random.default_rng(1)),
                 plan_script(b, Navigator(b), np.random.default_rng(1))]
        assert [s.kind for s in specs[0]] == [s.kind for s in specs[1]]
        for s, t in zip(*specs, strict=True):
            assert np.array_equal(s.stand_xy, t.stand_xy) and np.array_equal(s.contact, t.contact)
    assert generate_room('r', np.random.default_rng(1)).kind in ROOM_KINDS


# ----------------------------------------------------------------------- hand-made rooms
def hand_room(boxes, labels=None, doors=None, size=(6.0, 4.0)):
    w, d = size
    outline = np.array([[-w / 2, -d / 2], [w / 2, -d / 2], [w / 2, d / 2], [-w / 2, d / 2]])
    labels = labels or ['box'] * len(boxes)
    items = tuple(FurnitureItem(lab, np.asarray(b, dtype=float), lab in CLASSES)
                  for lab, b in zip(labels, boxes, strict=True))
    door = np.zeros((0, 2, 2)) if doors is None else np.asarray(doors, dtype=float)
    return Room('hand', 'office', outline, door, items)


def test_path_around_one_obstacle_is_the_taut_string():
    room = hand_room([[0, 0, 0.5, 1.0, 2.0, 1.0, 0.0]])
    nav = Navigator(room)
    path = nav.path(np.array([-2.0, 0.0]), np.array([2.0, 0.0]))
    # Around the obstacle grown by the clearance (plus the planner's 1 cm of margins): the shortest
    # walk touches two grown corners, (-0.5 - c, +-(1 + c)) and (0.5 + c, +-(1 + c)).
    c = CLEARANCE + 0.01
    corner = np.array([0.5 + c, 1 + c])
    expected = 2 * np.linalg.norm(np.array([2.0, 0.0]) - corner) + 2 * corner[0]
    length = np.linalg.norm(np.diff(path, axis=0), axis=1).sum()
    assert length == pytest.approx(expected, abs=1e-6)
    assert len(path) == 4 and np.allclose(np.abs(path[1:3]), corner, atol=1e-6)
    assert nav.path(np.array([-2.0, 1.5]), np.array([-2.0, -1.5])).shape == (2, 2)  # in the open


def test_stand_points_close_to_furniture_join_the_free_space():
    cabinet = [0.0, -1.7, 0.45, 0.6, 1.0, 0.9, np.pi / 2]  # back at the y = -2 wall, front +y
    room = hand_room([cabinet], ['cabinet'])
    nav = Navigator(room)
    stand = np.array([0.0, -1.4 + 0.2])  # 0.2 m before the front: inside the clearance
    assert nav.is_free(stand)
    path = nav.path(np.array([2.0, 1.0]), stand)
    assert path is not None and np.array_equal(path[-1], stand)
    last = np.linalg.norm(path[-1] - path[-2])
    assert last <= APPROACH
    assert not nav.is_free(np.array([0.0, -1.5]))  # inside the cabinet
    assert nav.path(np.array([2.0, 1.0]), np.array([0.0, -1.5])) is None
    assert nav.reachable(np.array([[0.0, -1.2], [0.0, -1.5], [2.0, 1.0]])).tolist() == [True, False, True]


def test_a_wall_to_wall_obstacle_splits_the_room():
    room = hand_room([[0, 0, 0.5, 0.4, 4.0, 1.0, 0.0]], doors=[[[-2.5, -2.0], [-1.7, -2.0]]])
    nav = Navigator(room)
    left, right = np.array([-2.0, 0.0]), np.array([2.0, 0.0])
    assert not nav.connected(left, right) and nav.path(left, right) is None
    assert nav.reachable(left) and not nav.reachable(right)
    assert np.allclose(nav.door_point(0), [-2.1, -2.0 + CLEARANCE + 0.3])
    rng = np.random.default_rng(0)
    for _ in range(20):  # starts are drawn in the doors' part only
        assert nav.random_free_point(rng)[0] < 0


def test_interaction_spec_by_hand():
    fridge = [2.66, 0.0, 0.9, 0.68, 0.75, 1.8, 0.0]  # back near the x = 3 wall ... facing -x
    fridge[6] = np.pi
    chair = [-1.0, 0.0, 0.45, 0.54, 0.49, 0.9, 0.5]
    room = hand_room([fridge, chair], ['fridge', 'chair'])
    rng = np.random.default_rng(3)
    for _ in range(50):
        spec = interaction_spec(room, 0, 'open_close', rng)
        front = 2.66 - 0.34
        assert 0.3 - 1e-9 <= front - spec.stand_xy[0] <= 0.6 + 1e-9
        assert spec.contact[0] == pytest.approx(front - 0.03)  # the handle stands out 3 cm
        assert 0.3 <= spec.contact[2] <= 0.6 or 1.0 <= spec.contact[2] <= 1.3
        sit = interaction_spec(room, 1, 'sit', rng)
        assert np.allclose(sit.seat, [-1.0 + np.cos(0.5) * (-0.27 + 0.21),
                                      np.sin(0.5) * (-0.27 + 0.21), 0.45])
        ahead = (sit.stand_xy - np.array([-1.0, 0.0])) @ np.array([np.cos(0.5), np.sin(0.5)])
        assert 0.27 + SIT_STEP[0] - 1e-9 <= ahead <= 0.27 + SIT_STEP[1] + 1e-9
        assert sit.facing_yaw == pytest.approx(0.5)
    assert interaction_spec(room, 1, 'put_on', rng) is not None
    blocked = hand_room([fridge, [2.0, 0.0, 0.5, 0.3, 2.0, 1.0, 0.0]], ['fridge', 'box'])
    assert interaction_spec(blocked, 0, 'open_close', rng) is None  # a box stands in front


def test_bad_input_raises_value_error():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match='unknown room kind'):
        generate_room('r', rng, 'garage')
    with pytest.raises(ValueError, match='room_id'):
        generate_room('', rng)
    with pytest.raises(ValueError, match='Generator'):
        generate_room('r', 42)
    room = generate_room('r', rng, 'kitchen')
    fridge = next(i for i, item in enumerate(room.items) if item.label == 'fridge')
    with pytest.raises(ValueError, match='does not offer'):
        interaction_spec(room, fridge, 'sit', rng)
    with pytest.raises(ValueError, match='unknown interaction'):
        interaction_spec(room, fridge, 'dance', rng)
    with pytest.raises(ValueError, match='item index'):
        interaction_spec(room, len(room.items), 'put_in', rng)
    with pytest.raises(ValueError, match='holds nothing'):
        interaction_spec(room, fridge, GRAB, rng)
    with pytest.raises(ValueError, match='clearance'):
        Navigator(room, clearance=0.1)
    nav = Navigator(room)
    with pytest.raises(ValueError, match='shape'):
        nav.path(np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match='NaN'):
        nav.path(np.array([np.nan, 0.0]), np.zeros(2))
    with pytest.raises(ValueError, match='door index'):
        nav.door_point(5)
    with pytest.raises(ValueError, match='max_targets'):
        plan_script(room, nav, rng, max_targets=0)
    with pytest.raises(ValueError, match='Navigator built for this room'):
        plan_script(generate_room('other', rng, 'office'), nav, rng)
