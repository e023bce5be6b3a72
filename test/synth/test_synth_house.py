"""Houses: rooms joined door to door into one floor, and sequences that walk through them."""

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from p2r_ros.synth.behaviour import behaviour
from p2r_ros.synth.dataset import (
    _house,
    _HousePlanError,
    _room_and_navigator,
    default_options,
    generate_dataset,
)
from p2r_ros.synth.house import WALL_THICKNESS, join_rooms
from p2r_ros.synth.navigation import Navigator
from p2r_ros.synth.rooms import generate_room
from p2r_ros.synth.scene import Room
from p2r_ros.synth.sequence import generate_sequence
from p2r_ros.training.data import open_dataset


@pytest.fixture(scope='module')
def rooms():
    rng = np.random.default_rng(7)
    return generate_room('a', rng, 'bedroom'), generate_room('b', rng, 'living_room')


@pytest.fixture(scope='module')
def house(rooms):
    return join_rooms(*rooms, np.random.default_rng(1), 'house')


def test_the_floor_is_both_rooms_and_a_doorway_between_them(rooms, house):
    a, b = rooms
    floor = Polygon(house.outline)
    assert floor.is_valid and not floor.interiors
    assert house.kind == 'bedroom+living_room' and house.room_id == 'house'
    # Room a is where it was; b is moved rigidly; the doorway adds a door's width times the wall.
    doorway_area = floor.area - Polygon(a.outline).area - Polygon(b.outline).area
    assert 0.8 * 0.8 * WALL_THICKNESS < doorway_area < 1.0 * (WALL_THICKNESS + 0.03)
    assert Polygon(a.outline).within(floor.buffer(1e-9))
    moved_b = floor.difference(Polygon(a.outline).buffer(WALL_THICKNESS + 0.02))
    assert moved_b.area == pytest.approx(Polygon(b.outline).area, rel=0.02)
    # Every item is kept; b's keep their distances and heights, so they moved as one.
    assert [i.label for i in house.items] == [i.label for i in a.items + b.items]
    before = np.stack([i.box for i in b.items])
    after = np.stack([i.box for i in house.items[len(a.items):]])
    np.testing.assert_allclose(np.linalg.norm(after[:, None, :2] - after[None, :, :2], axis=-1),
                               np.linalg.norm(before[:, None, :2] - before[None, :, :2], axis=-1),
                               atol=1e-9)
    np.testing.assert_allclose(after[:, 2:6], before[:, 2:6])
    # The two doors used for the join are inside now; the others are still on the outline.
    assert len(house.doors) == len(a.doors) + len(b.doors) - 2
    for door in house.doors:
        assert floor.exterior.distance(Point(door.mean(axis=0))) < 1e-6


def test_a_person_walks_from_one_room_into_the_other(rooms, house):
    a, _ = rooms
    nav = Navigator(house)
    in_a = [i.box[:2] for i in house.items[:len(a.items)] if i.interactable]
    in_b = [i.box[:2] for i in house.items[len(a.items):] if i.interactable]
    assert in_a and in_b
    sample = generate_sequence(0, house, nav, np.random.default_rng(3), 30.0, 30.0, 16, 20)
    floor_a = Polygon(a.outline)
    root_in_a = np.array([floor_a.contains(Point(*p)) for p in sample.joints[::15, 0, :2]])
    assert 0.1 < root_in_a.mean() < 0.9  # some of the time in each room
    labels = [house.items[i].label for i in sample.target_items]
    assert len(sample.target_items) >= 2 and len(set(labels)) >= 2


def test_rooms_that_cannot_meet_are_refused(rooms):
    a, b = rooms
    doorless = Room('c', 'bedroom', a.outline, np.zeros((0, 2, 2)), a.items)
    with pytest.raises(ValueError, match='need a door'):
        join_rooms(doorless, b, np.random.default_rng(0))
    # An L whose only door is on the inner corner's wall: a 5 m room outside it hits the other arm.
    ell = Room('l', 'kitchen', np.array([[0, 0], [6, 0], [6, 2], [2, 2], [2, 6], [0, 6.0]]),
               np.array([[[4.5, 2.0], [3.5, 2.0]]]), ())
    square = Room('s', 'office', np.array([[-2.5, -2.5], [2.5, -2.5], [2.5, 2.5], [-2.5, 2.5]]),
                  np.array([[[-0.5, -2.5], [0.5, -2.5]]]), ())
    with pytest.raises(ValueError, match='collide at every pair'):
        join_rooms(ell, square, np.random.default_rng(0))


def test_generate_writes_house_sequences(tmp_path):
    with pytest.raises(ValueError, match='rooms-per-house'):
        default_options(2, rooms=1, rooms_per_house=4)
    options = default_options(2, rooms=1, seed=2026, fps=30.0, rooms_per_house=2)
    assert options.max_targets == 2 * default_options(2, rooms=1).max_targets
    manifest = generate_dataset(tmp_path / 'houses', options, workers=1, progress=False)
    assert manifest['rooms'] == {'room_00000': 'kitchen+living_room'}
    samples = list(open_dataset(tmp_path / 'houses'))
    assert len(samples) == 2 and {s.room_kind for s in samples} == {'kitchen+living_room'}


def test_a_house_plan_whose_last_room_fits_at_no_door_is_drawn_anew():
    # Seed 2028's first plan of kitchen, living room and bedroom leaves the bedroom no door.
    kinds, style = ['kitchen', 'living_room', 'bedroom'], behaviour(4)
    with pytest.raises(_HousePlanError, match='no bedroom fits at a door of kitchen\\+living_room'):
        _house(0, kinds, np.random.default_rng([2028, 1, 0]), style)
    room, nav = _room_and_navigator.__wrapped__(2028, 0, 3, 4)
    assert room.kind == 'kitchen+living_room+bedroom' and Polygon(room.outline).is_valid
