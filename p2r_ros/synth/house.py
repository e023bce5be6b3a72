"""Houses: generated rooms joined door to door, so that one recording can walk through several.

Two rooms meet at a door of each, facing each other across a wall WALL_THICKNESS thick, and a
doorway through that wall joins their floors into one outline. Everything downstream (the
navigator, scripts, motion, checks) then treats the house as one room with more furniture: a
person walks from the bedroom to the living room through the doorway, as in a real flat.
"""

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from p2r_ros.core.geometry import wrap_angle, yaw_rotation
from p2r_ros.synth.scene import FurnitureItem, Room

WALL_THICKNESS = 0.15  # m, between two joined rooms
_OVERLAP = 0.01  # m, the doorway reaches this far into both floors, so that the union is one piece
_MIN_GAP = 0.5 * WALL_THICKNESS  # m, two joined rooms' floors stay this far apart but at the doorway


def _moved(room: Room, angle: float, shift: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple]:
    """The outline, doors and items of `room` turned by `angle` about the origin, then shifted."""
    turn = yaw_rotation(angle)
    outline = room.outline @ turn.T + shift
    doors = room.doors @ turn.T + shift
    items = []
    for item in room.items:
        box = item.box.copy()
        box[:2] = turn @ box[:2] + shift
        box[6] = wrap_angle(box[6] + angle)
        items.append(FurnitureItem(item.label, box, item.interactable))
    return outline, doors, tuple(items)


def _joined(a: Room, b: Room, door_a: int, door_b: int, house_id: str) -> Room | None:
    """`b` placed outside door `door_a` of `a`, its door `door_b` facing it; None if they collide."""
    p0, p1 = a.doors[door_a]
    q0, q1 = b.doors[door_b]
    along = (p1 - p0) / np.linalg.norm(p1 - p0)
    outward = np.array([along[1], -along[0]])  # a's outline is counter-clockwise: inside is left
    # b's door runs the other way along the shared wall, its centre opposite a's door centre.
    angle = np.arctan2(-along[1], -along[0]) - np.arctan2(*(q1 - q0)[::-1])
    shift = (p0 + p1) / 2 + WALL_THICKNESS * outward - yaw_rotation(angle) @ ((q0 + q1) / 2)
    outline_b, doors_b, items_b = _moved(b, angle, shift)
    floor_a, floor_b = Polygon(a.outline), Polygon(outline_b)
    if floor_a.distance(floor_b) < _MIN_GAP:
        return None
    half = min(np.linalg.norm(p1 - p0), np.linalg.norm(q1 - q0)) / 2
    centre = (p0 + p1) / 2
    near, far = -_OVERLAP, WALL_THICKNESS + _OVERLAP
    doorway = Polygon([centre + s * half * along + d * outward
                       for s, d in ((-1, near), (1, near), (1, far), (-1, far))])
    floor = shapely.union_all([floor_a, doorway, floor_b])
    if not isinstance(floor, Polygon) or floor.interiors:
        return None
    floor = orient(shapely.simplify(floor, 1e-9), 1.0)
    doors = np.concatenate([np.delete(a.doors, door_a, axis=0), np.delete(doors_b, door_b, axis=0)])
    return Room(house_id, f'{a.kind}+{b.kind}', np.asarray(floor.exterior.coords)[:-1], doors,
                a.items + items_b)


def join_rooms(a: Room, b: Room, rng: np.random.Generator, house_id: str | None = None) -> Room:
    """One floor of `a` and `b` joined through a doorway between a door of each (in random order,
    the first pair whose rooms do not collide). The doors used are inside the house now; the
    others stay doors. A ValueError when no pair of doors fits.
    """
    if len(a.doors) < 1 or len(b.doors) < 1:
        raise ValueError('both rooms need a door to be joined')
    pairs = [(i, j) for i in range(len(a.doors)) for j in range(len(b.doors))]
    for k in rng.permutation(len(pairs)):
        house = _joined(a, b, *pairs[k], house_id or f'{a.room_id}+{b.room_id}')
        if house is not None:
            return house
    raise ValueError(f'rooms {a.room_id} and {b.room_id} collide at every pair of their doors')
