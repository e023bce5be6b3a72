"""Class knowledge for the generator: how big each object is, where it stands, how people use it.

Every object's box frame puts its FRONT on local +x: a person using it stands on the +x side
facing -x (a cabinet's doors, a fridge's handle, a desk's knee space), and a seat's backrest is on
-x so a seated person faces +x. Length is the extent along that front axis (depth), width the extent
across it. An object standing at a wall has its back (-x) to the wall.

Details the box alone does not state (seat top, seat depth, shelf spacing, laptop or tower) follow
from label and box by fixed proportions (`seat_top`, `shelf_heights`, `is_laptop`), so they need no
storage beside the Room and stay the same for every sequence recorded in a room.
"""

from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from p2r_ros.core.actions import GRAB, INTERACTIONS
from p2r_ros.core.classes import CLASSES
from p2r_ros.core.geometry import points_to_box_frames, wrap_angle
from p2r_ros.synth.navigation import END_CLEARANCE, Navigator
from p2r_ros.synth.scene import ROOM_KINDS, FurnitureItem, InteractionSpec, Room

REACH = (0.3, 0.6)  # m, stand point to hand target (horizontal) and to the operated face
STAND_MARGIN = END_CLEARANCE + 0.01  # m, stand points keep this from every footprint and wall
SIT_STEP = (0.22, 0.32)  # m, stand point in front of (or beside) a seat edge, ready to sit
_CANDIDATES = 48  # stand points tried per interaction
LOUNGE_DEPTH = 0.65  # m, chairs at least this deep are armchairs, with their lower, deeper seat
STOOL_DEPTH = 0.45  # m, chairs shallower than this are stools: no backrest, the seat is the top

PLACEMENTS: dict[str, str] = {
    'wall': 'back against a wall, front to the room',
    'run': 'a module of the kitchen counter run along one or two walls, fridge at an end',
    'free': 'floor-standing anywhere, facing the middle of the room',
    'facing': 'across the room, front to the anchor front (a sofa facing the TV); else at a wall',
    'at': 'in front of the anchor, facing it (a chair at a desk)',
    'around': 'around the anchor on its sides, facing it (chairs at a table)',
    'beside': 'next to a side of the anchor, backs aligned (nightstands beside a bed)',
    'foot': 'at the front end of the anchor, same facing (a bench at the foot of a bed)',
    'front': 'in front of the anchor with a walking gap (a coffee table before a sofa)',
    'on': 'resting on the top of a support, the first listed support kind that has room',
}
# 'wall', 'run', 'free', 'facing' and 'on' counts are per room; the other rules' counts are per
# anchor instance. A placement is 'rule' or 'rule:anchor[,anchor...]', an anchor 'label[/variant]'.

_DURATION_S: dict[str, tuple[float, float]] = {
    'sit': (4.0, 9.0), 'lie': (6.0, 12.0), 'type': (5.0, 10.0), 'open_close': (2.5, 5.0),
    'switch': (2.0, 4.0), 'put_in': (3.5, 6.5), 'put_on': (2.5, 5.0), 'grab_from': (3.0, 5.5),
    GRAB: (2.0, 4.0),
}


@dataclass(frozen=True)
class SizePrior:
    """Normal sizes (length along the front axis, width, height), truncated at 2 std.

    Truncated (redrawn beyond 2 std), not clipped, so no size piles up at the bounds.
    """

    mean: tuple[float, float, float]
    std: tuple[float, float, float]

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        """One (3,) size draw."""
        z = rng.normal(size=3)
        while (far := np.abs(z) > 2.0).any():
            z[far] = rng.normal(size=int(far.sum()))
        return np.asarray(self.mean) + np.asarray(self.std) * z


@dataclass(frozen=True)
class Variant:
    """One kind of a class (a base cabinet, a TV stand): its size, placement and occurrence."""

    size: SizePrior
    placement: str
    rooms: dict[str, tuple[int, int]]  # room kind -> (min, max) count, see PLACEMENTS


@dataclass(frozen=True)
class ClassInfo:
    """A label's interaction options (empty for clutter) and its variants."""

    options: tuple[str, ...]
    variants: dict[str, Variant]


def _every(count: tuple[int, int]) -> dict[str, tuple[int, int]]:
    return dict.fromkeys(ROOM_KINDS, count)


_SEATED = {'office': (1, 1), 'bedroom': (1, 1), 'living_room': (1, 1)}
_DESK_ROOMS = {'office': (0, 1), 'bedroom': (0, 1), 'living_room': (0, 1)}

# The one table of object knowledge: the 17 classes (extending the official options with lie,
# type, grab_from and open_close) and the clutter that blocks walking but is never ground truth.
FURNITURE: dict[str, ClassInfo] = {
    'bed': ClassInfo(('sit', 'lie', 'put_on'), {
        'bed': Variant(SizePrior((2.05, 1.4, 1.0), (0.05, 0.25, 0.075)), 'wall', {'bedroom': (1, 1)}),
    }),
    'bench': ClassInfo(('sit', 'put_on'), {
        'foot': Variant(SizePrior((0.42, 1.2, 0.45), (0.04, 0.15, 0.015)), 'foot:bed',
                        {'bedroom': (0, 1)}),
        'wall': Variant(SizePrior((0.42, 1.1, 0.45), (0.04, 0.15, 0.015)), 'wall',
                        {'kitchen': (0, 1), 'living_room': (0, 1), 'bathroom': (0, 1), 'office': (0, 1)}),
    }),
    'bookshelf': ClassInfo(('put_on', 'grab_from'), {
        'bookshelf': Variant(SizePrior((0.34, 0.9, 1.6), (0.03, 0.15, 0.3)), 'wall',
                             {'living_room': (1, 2), 'office': (1, 3), 'bedroom': (0, 2),
                              'kitchen': (0, 1)}),
    }),
    'cabinet': ClassInfo(('put_in', 'put_on', 'open_close', 'grab_from'), {
        'base': Variant(SizePrior((0.6, 0.65, 0.89), (0.01, 0.12, 0.015)), 'run', {'kitchen': (2, 5)}),
        'sink': Variant(SizePrior((0.6, 0.8, 0.89), (0.01, 0.08, 0.015)), 'run', {'kitchen': (1, 1)}),
        'vanity': Variant(SizePrior((0.5, 0.85, 0.85), (0.03, 0.15, 0.025)), 'wall',
                          {'bathroom': (1, 2)}),
        'tv_stand': Variant(SizePrior((0.45, 1.6, 0.52), (0.03, 0.2, 0.04)), 'wall',
                            {'living_room': (1, 1), 'bedroom': (0, 1)}),
        'dresser': Variant(SizePrior((0.5, 1.2, 0.92), (0.03, 0.2, 0.08)), 'wall',
                           {'bedroom': (1, 1), 'living_room': (0, 1)}),
        'tall': Variant(SizePrior((0.5, 0.8, 1.6), (0.05, 0.1, 0.2)), 'wall',
                        {'office': (0, 2), 'kitchen': (0, 1), 'bathroom': (0, 1),
                         'living_room': (0, 1), 'bedroom': (0, 1)}),
    }),
    'chair': ClassInfo(('sit', 'put_on'), {
        'desk': Variant(SizePrior((0.54, 0.49, 0.9), (0.03, 0.035, 0.05)), 'at:desk', _SEATED),
        'dining': Variant(SizePrior((0.54, 0.47, 0.9), (0.03, 0.035, 0.05)), 'around:table',
                          {'kitchen': (2, 6), 'living_room': (2, 6), 'office': (2, 6)}),
        'lounge': Variant(SizePrior((0.8, 0.8, 0.85), (0.05, 0.05, 0.05)), 'free',
                          {'living_room': (1, 2), 'bedroom': (0, 1), 'office': (0, 1)}),
    }),
    'desk': ClassInfo(('put_on', 'type'), {
        'desk': Variant(SizePrior((0.7, 1.3, 0.74), (0.05, 0.15, 0.01)), 'wall',
                        {'office': (1, 2), 'bedroom': (1, 1), 'living_room': (0, 1)}),
    }),
    'dishwasher': ClassInfo(('put_in', 'switch'), {
        'dishwasher': Variant(SizePrior((0.6, 0.6, 0.845), (0.01, 0.04, 0.0125)), 'run',
                              {'kitchen': (1, 1)}),
    }),
    'faucet': ClassInfo(('switch',), {
        'faucet': Variant(SizePrior((0.23, 0.12, 0.27), (0.025, 0.04, 0.035)),
                          'on:cabinet/sink,cabinet/vanity', {'kitchen': (1, 1), 'bathroom': (1, 2)}),
    }),
    'fridge': ClassInfo(('put_in', 'open_close', 'grab_from'), {
        'fridge': Variant(SizePrior((0.68, 0.75, 1.8), (0.03, 0.07, 0.05)), 'run', {'kitchen': (1, 1)}),
    }),
    'lamp': ClassInfo(('switch',), {
        'table': Variant(SizePrior((0.3, 0.3, 0.45), (0.04, 0.04, 0.07)),
                         'on:nightstand,side_table,desk,cabinet/dresser',
                         {'bedroom': (2, 3), 'living_room': (1, 2), 'office': (0, 1)}),
        'floor': Variant(SizePrior((0.38, 0.38, 1.6), (0.03, 0.03, 0.1)), 'wall',
                         {'living_room': (0, 1), 'bedroom': (0, 1), 'office': (0, 1)}),
    }),
    'microwave': ClassInfo(('put_in', 'switch'), {
        'microwave': Variant(SizePrior((0.38, 0.5, 0.29), (0.02, 0.025, 0.015)), 'on:cabinet/base',
                             {'kitchen': (1, 1)}),
    }),
    'monitor': ClassInfo(('switch',), {
        'desk': Variant(SizePrior((0.2, 0.6, 0.43), (0.025, 0.05, 0.04)), 'on:desk',
                        {'office': (1, 3), 'bedroom': (0, 1), 'living_room': (0, 1)}),
        'tv': Variant(SizePrior((0.2, 1.15, 0.7), (0.03, 0.14, 0.08)), 'on:cabinet/tv_stand',
                      {'living_room': (1, 1), 'bedroom': (1, 1)}),
    }),
    'nightstand': ClassInfo(('put_on', 'open_close'), {
        'nightstand': Variant(SizePrior((0.4, 0.48, 0.57), (0.025, 0.04, 0.035)), 'beside:bed',
                              {'bedroom': (2, 2)}),
    }),
    'sofa': ClassInfo(('sit', 'lie', 'put_on'), {
        'sofa': Variant(SizePrior((0.9, 2.0, 0.875), (0.05, 0.2, 0.0375)), 'facing:cabinet/tv_stand',
                        {'living_room': (1, 1), 'office': (0, 1)}),
    }),
    'stove': ClassInfo(('switch', 'put_on'), {
        'stove': Variant(SizePrior((0.62, 0.68, 0.89), (0.015, 0.04, 0.015)), 'run', {'kitchen': (1, 1)}),
    }),
    'toilet': ClassInfo(('sit', 'open_close'), {
        'toilet': Variant(SizePrior((0.69, 0.4, 0.78), (0.03, 0.02, 0.035)), 'wall', {'bathroom': (1, 1)}),
    }),
    'computer': ClassInfo(('switch', 'type'), {
        'laptop': Variant(SizePrior((0.24, 0.34, 0.23), (0.01, 0.02, 0.01)), 'on:desk',
                          {'office': (1, 2), 'bedroom': (0, 1), 'living_room': (0, 1)}),
        'tower': Variant(SizePrior((0.45, 0.2, 0.43), (0.025, 0.01, 0.04)), 'beside:desk',
                         _DESK_ROOMS),
    }),
    'table': ClassInfo((), {
        'table': Variant(SizePrior((1.45, 0.9, 0.75), (0.15, 0.06, 0.01)), 'free',
                         {'kitchen': (1, 1), 'living_room': (0, 1), 'office': (0, 1)}),
    }),
    'side_table': ClassInfo((), {
        'side_table': Variant(SizePrior((0.45, 0.45, 0.56), (0.04, 0.04, 0.04)), 'beside:sofa',
                              {'living_room': (0, 2), 'office': (0, 1)}),
    }),
    'coffee_table': ClassInfo((), {
        'coffee_table': Variant(SizePrior((0.6, 1.1, 0.42), (0.05, 0.1, 0.03)), 'front:sofa',
                                {'living_room': (1, 1), 'office': (0, 1)}),
    }),
    'plant': ClassInfo((), {
        'plant': Variant(SizePrior((0.4, 0.4, 0.9), (0.06, 0.06, 0.3)), 'wall', _every((0, 2))),
    }),
    'box': ClassInfo((), {
        'box': Variant(SizePrior((0.45, 0.55, 0.4), (0.06, 0.08, 0.08)), 'free',
                       {'office': (0, 2), 'bedroom': (0, 1), 'living_room': (0, 1), 'kitchen': (0, 1)}),
    }),
    'shelf': ClassInfo((), {
        'shelf': Variant(SizePrior((0.4, 1.0, 0.95), (0.05, 0.2, 0.12)), 'wall', _every((0, 1))),
    }),
    'wardrobe': ClassInfo((), {
        'wardrobe': Variant(SizePrior((0.6, 1.4, 2.05), (0.03, 0.3, 0.07)), 'wall', {'bedroom': (0, 1)}),
    }),
    'bathtub': ClassInfo((), {
        'bathtub': Variant(SizePrior((0.75, 1.65, 0.57), (0.03, 0.05, 0.03)), 'wall',
                           {'bathroom': (0, 1)}),
    }),
    'trash_can': ClassInfo((), {
        'trash_can': Variant(SizePrior((0.3, 0.3, 0.5), (0.03, 0.03, 0.06)), 'wall',
                             {'kitchen': (0, 1), 'bathroom': (0, 1), 'office': (0, 1)}),
    }),
}

def _revised(table: dict[str, ClassInfo], variants: dict[str, dict[str, Variant]]) -> dict[str, ClassInfo]:
    """The table with some labels' variants replaced or added (same options, same labels)."""
    return {label: ClassInfo(info.options, {**info.variants, **variants.get(label, {})})
            for label, info in table.items()}


_LOW_BENCH = SizePrior((0.42, 1.1, 0.33), (0.04, 0.15, 0.06))  # 0.21-0.45 m: steps, ottomans
# Behaviour profile 2's rooms (p2r_ros.synth.behaviour): sofas 1.35-3.55 m long and not always
# facing a TV, low benches and steps in any room, counter and bar stools (seat 0.6-0.8 m).
HOUSEHOLD_FURNITURE: dict[str, ClassInfo] = _revised(FURNITURE, {
    'sofa': {'sofa': Variant(SizePrior((0.9, 2.45, 0.875), (0.05, 0.55, 0.0375)),
                             'facing:cabinet/tv_stand', {'living_room': (1, 1), 'office': (0, 1),
                                                         'bedroom': (0, 1)})},
    'bench': {'foot': Variant(_LOW_BENCH, 'foot:bed', {'bedroom': (0, 1)}),
              'wall': Variant(_LOW_BENCH, 'wall', _every((0, 1)))},
    'chair': {'stool': Variant(SizePrior((0.38, 0.38, 0.7), (0.02, 0.02, 0.05)), 'free',
                               {'kitchen': (0, 3), 'living_room': (0, 1), 'office': (0, 1)})},
    'cabinet': {'tv_stand': Variant(SizePrior((0.45, 1.6, 0.52), (0.03, 0.2, 0.04)), 'wall',
                                    {'living_room': (0, 1), 'bedroom': (0, 1)})},
})
TABLES: dict[int, dict[str, ClassInfo]] = {1: FURNITURE, 2: HOUSEHOLD_FURNITURE}
CLUTTER: tuple[str, ...] = tuple(label for label in FURNITURE if label not in CLASSES)
# Clutter tops that hold small grabbable things (the detour grabs of put-in and put-on).
GRAB_SURFACES: tuple[str, ...] = ('table', 'coffee_table', 'side_table', 'shelf', 'box')
COUNTER_TOP = (0.7, 1.0)  # m, a cabinet top in this band that carries nothing is a counter to grab from
# Objects reachable from more sides than the front: side index 0 = front (+x), 1 = left (+y),
# 2 = back (-x), 3 = right (-y).
_SIDES: dict[str, tuple[int, ...]] = {
    'bed': (1, 3, 0), 'bench': (0, 2), 'table': (0, 1, 2, 3), 'coffee_table': (0, 1, 2, 3),
    'side_table': (0, 1, 2, 3), 'box': (0, 1, 2, 3),
}


def options(label: str) -> tuple[str, ...]:
    """The interactions an object of this label offers (empty for clutter)."""
    if label not in FURNITURE:
        raise ValueError(f'unknown furniture label {label!r}; known: {", ".join(FURNITURE)}')
    return FURNITURE[label].options


def seat_top(label: str, box: np.ndarray) -> float:
    """Height of the surface a person sits or lies on.

    The box holds the whole object (backrest, headboard, tank), so the seat sits below its top; it
    scales with the object's height, the way a taller chair or bed also sits higher.
    """
    box = _as_box(box)
    height, depth = box[5], box[3]
    if label == 'chair':
        if depth < STOOL_DEPTH:
            return float(height)
        if depth >= LOUNGE_DEPTH:
            return _lerp(height, (0.75, 0.95), (0.38, 0.45))
        return _lerp(height, (0.80, 1.00), (0.42, 0.48))
    if label == 'sofa':
        return _lerp(height, (0.80, 0.95), (0.38, 0.46))
    if label == 'toilet':
        return _lerp(height, (0.70, 0.85), (0.38, 0.43))
    if label == 'bed':
        return _lerp(height, (0.85, 1.15), (0.45, 0.65))
    if label == 'bench':
        return float(height)
    raise ValueError(f'{label!r} has no seat; seats: bed, bench, chair, sofa, toilet')


def _seat_x(label: str, box: np.ndarray) -> float:
    """Local x of a seated pelvis: ~0.15 m forward of the backrest, over a toilet's bowl."""
    half = box[3] / 2.0
    if label == 'chair':
        if box[3] < STOOL_DEPTH:
            return 0.0
        back = 0.17 if box[3] >= LOUNGE_DEPTH else 0.06
        return -half + back + 0.15
    if label == 'sofa':
        depth = _lerp(box[3], (0.8, 1.0), (0.5, 0.6))
        return half - depth + 0.17
    if label == 'toilet':
        return half - 0.28
    return 0.0


def shelf_heights(box: np.ndarray) -> np.ndarray:
    """Heights of a bookshelf's boards: the first at 0.1 m, then evenly spaced 0.3-0.4 m apart."""
    height = _as_box(box)[5]
    count = max(2, int(round((height - 0.1) / 0.35)))
    return 0.1 + (height - 0.1) * np.arange(count) / count


def is_laptop(box: np.ndarray) -> bool:
    """A computer resting on something is a laptop; one standing on the floor is a tower."""
    box = _as_box(box)
    return bool(box[2] - box[5] / 2.0 > 0.3)


def supports(room: Room) -> np.ndarray:
    """(M,) index of the item each item rests on (its bottom on the other's top), -1 for the floor."""
    boxes = room.boxes()
    out = np.full(len(boxes), -1)
    if not len(boxes):
        return out
    bottom = boxes[:, 2] - boxes[:, 5] / 2.0
    top = boxes[:, 2] + boxes[:, 5] / 2.0
    local = points_to_box_frames(boxes[:, :3], boxes)[..., :2]
    inside = (np.abs(local) <= boxes[None, :, 3:5] / 2.0 + 1e-6).all(axis=-1)
    resting = inside & (np.abs(bottom[:, None] - top[None, :]) < 0.01)
    np.fill_diagonal(resting, False)
    found = resting.any(axis=1) & (bottom > 0.01)
    out[found] = np.argmax(resting[found], axis=1)
    return out


def chair_at(room: Room, index: int) -> int | None:
    """The chair facing item `index` (a desk) from close in front (the nearest one), or None."""
    desk = _item(room, index).box
    best, best_gap = None, np.inf
    for other, item in enumerate(room.items):
        if item.label != 'chair' or item.box[3] >= LOUNGE_DEPTH:
            continue
        local = points_to_box_frames(np.r_[item.box[:2], desk[2]], desk)[0, 0]
        facing = abs(float(wrap_angle(item.box[6] - desk[6] - np.pi))) < np.radians(25)
        gap = local[0] - desk[3] / 2.0
        if facing and 0.0 < gap < 0.7 and abs(local[1]) < desk[4] / 2.0 and gap < best_gap:
            best, best_gap = other, gap
    return best


def grab_sources(room: Room) -> list[int]:
    """Items whose top holds small things to grab: clutter tables, shelves, boxes, bare counters."""
    rests_on = supports(room)
    carrying = set(rests_on[rests_on >= 0].tolist())
    found = []
    for index, item in enumerate(room.items):
        top = item.box[2] + item.box[5] / 2.0
        counter = item.label == 'cabinet' and COUNTER_TOP[0] <= top <= COUNTER_TOP[1]
        if (item.label in GRAB_SURFACES or counter) and index not in carrying:
            found.append(index)
    return found


def interaction_spec(
    room: Room,
    item_index: int,
    kind: str,
    rng: np.random.Generator,
    is_target: bool = True,
    nav: Navigator | None = None,
) -> InteractionSpec | None:
    """How a person performs `kind` on item `item_index`, from the object's geometry.

    Returns None when the geometry rules the kind out here: no free stand point within reach (with
    `nav`: none reachable from the room's main free space), no chair at the desk to type from, a
    tower computer to type on. Asking for a kind the class does not offer (or a grab from something
    that holds nothing) is a ValueError.
    """
    item = _item(room, item_index)
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f'rng must be a numpy Generator, got {type(rng).__name__}')
    if kind == GRAB:
        if item_index not in grab_sources(room):
            raise ValueError(f'item {item_index} ({item.label}) holds nothing to grab')
    elif kind not in INTERACTIONS:
        raise ValueError(f'unknown interaction {kind!r}; known: {", ".join(INTERACTIONS)}, {GRAB}')
    elif kind not in options(item.label):
        raise ValueError(f'{item.label} does not offer {kind!r}; it offers {options(item.label)}')
    if nav is not None and (not isinstance(nav, Navigator) or nav.room is not room):
        raise ValueError('nav must be a Navigator built for this room')
    ctx = _Context(room, item_index, rng, bool(is_target), kind, nav)
    if kind == 'sit':
        return _sit(ctx)
    if kind == 'lie':
        return _lie(ctx)
    if kind == 'type':
        return _type(ctx)
    return _reach(ctx)


# ------------------------------------------------------------------------------------- internals
def _lerp(value: float, span: tuple[float, float], out: tuple[float, float]) -> float:
    t = np.clip((value - span[0]) / (span[1] - span[0]), 0.0, 1.0)
    return float(out[0] + t * (out[1] - out[0]))


def _as_box(box: np.ndarray) -> np.ndarray:
    arr = np.asarray(box, dtype=np.float64)
    if arr.shape != (7,) or not np.isfinite(arr).all():
        raise ValueError(f'box must be a finite (7,) row, got shape {np.shape(box)}')
    return arr


def _item(room: Room, index: int) -> FurnitureItem:
    if not isinstance(room, Room):
        raise ValueError(f'room must be a Room, got {type(room).__name__}')
    if not isinstance(index, (int, np.integer)) or not 0 <= index < len(room.items):
        raise ValueError(f'item index must be in [0, {len(room.items)}), got {index!r}')
    return room.items[index]


class _Frame:
    """An item's box seen from one of its sides: that side is local +x."""

    def __init__(self, box: np.ndarray, side: int = 0) -> None:
        self.yaw = float(wrap_angle(box[6] + side * np.pi / 2.0))
        turned = side % 2 == 1
        self.half = np.array([box[4] if turned else box[3], box[3] if turned else box[4]]) / 2.0
        self.centre = box[:2].copy()
        self.bottom = box[2] - box[5] / 2.0
        self.top = box[2] + box[5] / 2.0
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        self.rot = np.array([[c, -s], [s, c]])

    def xy(self, local: np.ndarray) -> np.ndarray:
        """World xy of local xy points (..., 2)."""
        return self.centre + np.asarray(local) @ self.rot.T

    def point(self, x: float, y: float, z: float) -> np.ndarray:
        """World (3,) point of a local x, y and an absolute height z."""
        return np.r_[self.xy(np.array([x, y])), z]


class _Context:
    """One interaction being worked out: the item, the randomness, and who checks stand points."""

    def __init__(self, room: Room, index: int, rng: np.random.Generator, is_target: bool,
                 kind: str, nav: Navigator | None) -> None:
        self.room, self.index, self.rng, self.is_target, self.kind = room, index, rng, is_target, kind
        self.nav = nav
        self.item = room.items[index]
        self.box = self.item.box

    def spec(self, stand: np.ndarray, facing: float, contact: np.ndarray,
             seat: np.ndarray | None = None, head: np.ndarray | None = None) -> InteractionSpec:
        low, high = _DURATION_S[self.kind]
        return InteractionSpec(
            item_index=self.index, kind=self.kind, is_target=self.is_target,
            stand_xy=np.asarray(stand, dtype=np.float64), facing_yaw=float(wrap_angle(facing)),
            contact=np.asarray(contact, dtype=np.float64), seat=seat, head_xy=head,
            duration_s=float(self.rng.uniform(low, high)))

    def pick(self, candidates: np.ndarray, ok: np.ndarray) -> np.ndarray | None:
        """A random standable (and reachable, given a Navigator) candidate among those `ok`, or None."""
        ok = ok & standable(self.room, candidates)
        if self.nav is not None and ok.any():
            ok[ok] = self.nav.reachable(candidates[ok])
        if not ok.any():
            return None
        return candidates[self.rng.choice(np.flatnonzero(ok))].copy()


def standable(room: Room, xy: np.ndarray) -> np.ndarray:
    """(K,) True where a pelvis fits: inside the room, STAND_MARGIN clear of walls and footprints."""
    outline = np.asarray(room.outline, dtype=np.float64)
    ok = shapely.contains_xy(Polygon(outline), xy[:, 0], xy[:, 1])
    a, b = outline, np.roll(outline, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum('kej,ej->ke', xy[:, None] - a[None], ab) / (ab ** 2).sum(1), 0.0, 1.0)
    wall = np.linalg.norm(xy[:, None] - (a[None] + t[..., None] * ab[None]), axis=-1).min(axis=1)
    ok &= wall >= STAND_MARGIN
    boxes = room.boxes()
    if len(boxes):
        local = points_to_box_frames(np.c_[xy, np.zeros(len(xy))], boxes)[..., :2]
        outside = np.maximum(np.abs(local) - boxes[None, :, 3:5] / 2.0, 0.0)
        ok &= np.linalg.norm(outside, axis=-1).min(axis=1) >= STAND_MARGIN
    return ok


def _contact(ctx: _Context, frame: _Frame) -> np.ndarray:
    """Where the hand goes for a reach-like kind, in world coordinates (frame: operated side)."""
    rng, label, box, kind = ctx.rng, ctx.item.label, ctx.box, ctx.kind
    hx, hy = frame.half
    height = box[5]
    u = rng.uniform
    if kind in ('put_on', GRAB):
        if label == 'bookshelf' and (height > 1.3 or u() < 0.5):
            return _shelf_point(ctx, frame)
        # Seats carry things on the cushion, below the top of the backrest.
        top = seat_top(label, box) if label in ('bed', 'sofa', 'chair') else frame.top
        inset = u(0.1, min(0.3, max(0.1, 2 * hx - 0.05)))
        return frame.point(hx - inset, u(-1, 1) * max(hy - 0.08, 0.0), top)
    if kind in ('put_in', 'grab_from'):
        if label == 'bookshelf':
            return _shelf_point(ctx, frame)
        if label == 'microwave':
            return frame.point(hx - u(0.08, 0.15), u(-hy + 0.08, hy - 0.18), frame.bottom + u(0.04, 0.1))
        if label == 'dishwasher':
            return frame.point(hx - u(0.1, 0.25), u(-1, 1) * (hy - 0.1), u(0.25, 0.6))
        if label == 'fridge' and u() < 0.25:  # the freezer drawer
            return frame.point(hx - u(0.05, 0.15), u(-1, 1) * (hy - 0.1), u(0.3, 0.5))
        low, high = (0.8, 1.5) if label == 'fridge' else (0.15, min(height - 0.12, 1.6))
        return frame.point(hx - u(0.08, 0.2), u(-1, 1) * (hy - 0.1), u(low, high))
    if kind == 'open_close':
        if label == 'fridge':
            if u() < 0.25:
                return frame.point(hx + 0.03, u(-0.1, 0.1), u(0.3, 0.6))
            side = rng.choice([-1.0, 1.0])
            lateral = u(0.03, 0.12) if u() < 0.5 else hy - u(0.04, 0.08)
            return frame.point(hx + 0.03, side * lateral, u(1.0, 1.3))
        if label == 'toilet':
            return frame.point(hx - u(0.0, 0.05), 0.0, seat_top(label, box) + u(0.02, 0.05))
        if label == 'cabinet' and height > 1.2:
            z = min(u(0.9, 1.1), height - 0.1)
        else:
            z = max(height - u(0.06, 0.15), 0.12)
        return frame.point(hx + 0.02, u(-1, 1) * max(hy - 0.08, 0.0), z)
    # switch
    if label == 'microwave':
        return frame.point(hx + 0.01, hy - u(0.04, 0.09), (frame.bottom + frame.top) / 2 + u(-0.06, 0.06))
    if label in ('dishwasher', 'stove'):
        return frame.point(hx + 0.01, u(-1, 1) * (hy - 0.08), frame.top - u(0.02, 0.06))
    if label == 'faucet':
        return frame.point(u(0.3, 1.0) * hx, u(-1, 1) * hy, min(frame.bottom + u(0.08, 0.2), frame.top))
    if label == 'lamp':
        z = u(1.2, 1.5) if frame.bottom < 0.05 else frame.bottom + u(0.1, 0.35)
        return frame.point(u(0.0, 0.5) * hx, 0.0, min(z, frame.top - 0.05))
    if label == 'monitor':
        return frame.point(hx, rng.choice([-1.0, 1.0]) * (hy - u(0.02, 0.08)), frame.bottom + u(0.02, 0.06))
    # computer: a tower's button at its top front, a laptop's behind its keyboard
    if is_laptop(box):
        return frame.point(-hx + u(0.03, 0.06), u(-0.3, 0.3) * hy, frame.bottom + 0.02)
    return frame.point(hx + 0.01, 0.0, frame.top - u(0.03, 0.08))


def _shelf_point(ctx: _Context, frame: _Frame) -> np.ndarray:
    boards = shelf_heights(ctx.box)
    boards = boards[(boards >= 0.3) & (boards <= 1.7)]
    if not len(boards):
        boards = shelf_heights(ctx.box)[:1]
    z = ctx.rng.choice(boards) + ctx.rng.uniform(0.03, 0.1)
    hx, hy = frame.half
    return frame.point(hx - ctx.rng.uniform(0.05, 0.15), ctx.rng.uniform(-1, 1) * (hy - 0.1), z)


def _reach(ctx: _Context) -> InteractionSpec | None:
    """Stand 0.3-0.6 m before the operated face, the hand target 0.3-0.6 m away, facing it."""
    sides = list(_SIDES.get(ctx.item.label, (0,)))
    ctx.rng.shuffle(sides)
    for side in [s for s in sides for _ in range(3)]:  # a few hand targets per side
        frame = _Frame(ctx.box, side)
        contact = _contact(ctx, frame)
        local_contact = (contact[:2] - frame.centre) @ frame.rot
        n = _CANDIDATES
        # Wide to the sides, so a person can stand beside a chair that blocks the middle.
        local = np.c_[frame.half[0] + ctx.rng.uniform(*REACH, n),
                      local_contact[1] + ctx.rng.uniform(-0.5, 0.5, n)]
        stand = frame.xy(local)
        reach = np.linalg.norm(stand - contact[:2], axis=1)
        chosen = ctx.pick(stand, (reach >= REACH[0]) & (reach <= REACH[1]))
        if chosen is not None:
            facing = np.arctan2(*(contact[:2] - chosen)[::-1])
            return ctx.spec(chosen, facing, contact)
    return None


def _seat_stand(ctx: _Context, frame: _Frame, seat_local: np.ndarray,
                beside: bool) -> np.ndarray | None:
    """A stand point just in front of a seat, else (if allowed) just beside it."""
    n = _CANDIDATES // 2
    hx, hy = frame.half
    front = np.c_[hx + ctx.rng.uniform(*SIT_STEP, n), seat_local[1] + ctx.rng.uniform(-0.08, 0.08, n)]
    chosen = ctx.pick(frame.xy(front), np.ones(n, dtype=bool))
    if chosen is not None or not beside:
        return chosen
    side = ctx.rng.choice([-1.0, 1.0], n)
    flank = np.c_[seat_local[0] + ctx.rng.uniform(-0.1, 0.1, n), side * (hy + ctx.rng.uniform(*SIT_STEP, n))]
    return ctx.pick(frame.xy(flank), np.ones(n, dtype=bool))


def _bed_side_stand(ctx: _Context, frame: _Frame, along: float, sign: float) -> np.ndarray | None:
    """A stand point beside a bed's long side (sign +1: its +y side) near bed-local x `along`."""
    n = _CANDIDATES // 2
    local = np.c_[along + ctx.rng.uniform(-0.15, 0.15, n),
                  sign * (frame.half[1] + ctx.rng.uniform(*SIT_STEP, n))]
    return ctx.pick(frame.xy(local), np.ones(n, dtype=bool))


def _sit(ctx: _Context) -> InteractionSpec | None:
    """Pelvis onto the seat, facing away from the backrest; a bed is sat on from a long side."""
    label, box, rng = ctx.item.label, ctx.box, ctx.rng
    top = seat_top(label, box)
    frame = _Frame(box)
    if label == 'bed':
        hx, hy = frame.half
        for sign in rng.permutation([-1.0, 1.0]):
            seat_local = np.array([rng.uniform(-hx + 0.7, hx - 0.3), sign * (hy - rng.uniform(0.2, 0.3))])
            stand = _bed_side_stand(ctx, frame, seat_local[0], sign)
            if stand is not None:
                seat = frame.point(*seat_local, top)
                return ctx.spec(stand, frame.yaw + sign * np.pi / 2.0, seat, seat=seat)
        return None
    for side in rng.permutation([0, 2]) if label == 'bench' else [0]:
        frame = _Frame(box, side)
        span = max(frame.half[1] - 0.35, 0.0) if label in ('sofa', 'bench') else 0.0
        seat_local = np.array([_seat_x(label, box) if side == 0 else 0.0, rng.uniform(-1, 1) * span])
        stand = _seat_stand(ctx, frame, seat_local, beside=label == 'chair')
        if stand is not None:
            seat = frame.point(*seat_local, top)
            return ctx.spec(stand, frame.yaw, seat, seat=seat)
    return None


def _lie(ctx: _Context) -> InteractionSpec | None:
    """Pelvis on the mattress or sofa seat, head toward the headboard or a sofa arm.

    facing_yaw is the way the body faces while it first sits on the edge, away from the surface.
    """
    label, box, rng = ctx.item.label, ctx.box, ctx.rng
    top = seat_top(label, box)
    frame = _Frame(box)
    hx, hy = frame.half
    if label == 'bed':
        pelvis_x = -hx + rng.uniform(0.95, 1.1)
        head_x = -hx + rng.uniform(0.25, 0.35)
        for sign in rng.permutation([-1.0, 1.0]):
            stand = _bed_side_stand(ctx, frame, pelvis_x, sign)
            if stand is not None:
                pelvis_y = sign * rng.uniform(0.0, max(hy - 0.45, 0.0))
                seat = frame.point(pelvis_x, pelvis_y, top)
                return ctx.spec(stand, frame.yaw + sign * np.pi / 2.0, seat, seat=seat,
                                head=frame.xy(np.array([head_x, pelvis_y])))
        return None
    arm = rng.choice([-1.0, 1.0])
    head_y = arm * (hy - rng.uniform(0.25, 0.32))
    pelvis = np.array([_seat_x(label, box), head_y - arm * rng.uniform(0.6, 0.7)])
    stand = _seat_stand(ctx, frame, pelvis, beside=False)
    if stand is None:
        return None
    seat = frame.point(*pelvis, top)
    return ctx.spec(stand, frame.yaw, seat, seat=seat, head=frame.xy(np.array([pelvis[0], head_y])))


def _type(ctx: _Context) -> InteractionSpec | None:
    """Seated on the chair at the desk, wrists on the desk top (or a laptop) in front of the seat."""
    room, box, rng = ctx.room, ctx.box, ctx.rng
    if ctx.item.label == 'computer':
        if not is_laptop(box):
            return None
        desk_index = int(supports(room)[ctx.index])
        if desk_index < 0 or room.items[desk_index].label != 'desk':
            return None
    else:
        desk_index = ctx.index
    chair_index = chair_at(room, desk_index)
    if chair_index is None:
        return None
    chair = room.items[chair_index].box
    chair_frame = _Frame(chair)
    seat_local = np.array([_seat_x('chair', chair), 0.0])
    seat = chair_frame.point(*seat_local, seat_top('chair', chair))
    desk = _Frame(room.items[desk_index].box)
    seat_on_desk = (seat[:2] - desk.centre) @ desk.rot
    if ctx.item.label == 'computer':
        laptop = _Frame(box)
        if abs(((box[:2] - desk.centre) @ desk.rot)[1] - seat_on_desk[1]) > 0.3:
            return None
        contact = laptop.point(laptop.half[0] - rng.uniform(0.06, 0.1), rng.uniform(-0.05, 0.05),
                               laptop.bottom + 0.02)
    else:
        lateral = np.clip(seat_on_desk[1] + rng.uniform(-0.08, 0.08), -desk.half[1] + 0.1,
                          desk.half[1] - 0.1)
        contact = desk.point(desk.half[0] - rng.uniform(0.2, 0.4), lateral, desk.top)
    stand = _seat_stand(ctx, chair_frame, seat_local, beside=True)
    if stand is None:
        return None
    return ctx.spec(stand, chair_frame.yaw, contact, seat=seat)
