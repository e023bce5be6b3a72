"""Furnished rooms the way homes are furnished: a kitchen run along the walls, a bed with its
nightstands, a desk with its chair and screen, a sofa facing the TV, clutter in the way.

What occurs where, how often, how big, and by which placement rule comes from one table of
`furniture.TABLES` (one per behaviour profile); this module turns it into geometry. Every
floor-standing footprint is inside the outline and overlaps no other; interactable objects keep
a use zone in front free of other furniture; door openings keep a clear zone; and a finished room
keeps only objects a person can reach and use from the free space that the doors lead into.
"""

from dataclasses import dataclass, field
from functools import cache

import numpy as np
import shapely
from shapely.geometry import Polygon

from p2r_ros.core.classes import CLASSES
from p2r_ros.core.geometry import bev_corners, wrap_angle
from p2r_ros.synth.behaviour import VIRTUALHOME, Behaviour
from p2r_ros.synth.furniture import (
    PLACEMENTS,
    SIT_STEP,
    TABLES,
    Variant,
    interaction_spec,
    options,
)
from p2r_ros.synth.navigation import APPROACH, CLEARANCE, END_CLEARANCE, Navigator, door_entries
from p2r_ros.synth.scene import ROOM_KINDS, FurnitureItem, Room

ROOM_SIDES: dict[str, tuple[float, float]] = {  # m, range of each bounding-box side
    'kitchen': (3.0, 6.0), 'living_room': (3.8, 8.0), 'bedroom': (3.0, 6.0),
    'bathroom': (3.0, 4.0), 'office': (3.0, 7.0),
}
L_SHAPED: dict[str, float] = {  # probability of an L-shaped outline
    'kitchen': 0.3, 'living_room': 0.4, 'bedroom': 0.25, 'bathroom': 0.15, 'office': 0.3,
}
DOORS: dict[str, tuple[int, int]] = {
    'kitchen': (1, 2), 'living_room': (1, 2), 'bedroom': (1, 2), 'bathroom': (1, 1), 'office': (1, 2),
}
ESSENTIAL: dict[str, tuple[str, ...]] = {  # what makes a room its kind; redrawn without them
    'kitchen': ('fridge', 'stove', 'cabinet/sink'), 'living_room': ('sofa',), 'bedroom': ('bed',),
    'bathroom': ('toilet', 'cabinet/vanity'), 'office': ('desk',),
}
DOOR_WIDTH = (0.8, 0.95)  # m
DOOR_ZONE = (0.1, 1.0)  # m: kept free beside the opening and into the room
MIN_ARM = 1.8  # m, narrowest arm of an L-shaped room
TUCKED = 0.35  # share of chairs at a table pushed in (sat on from the side)
ROTATED = 0.15  # share of free-standing objects turned by any angle, not a multiple of 90 degrees
USE_DEPTH: dict[str, float] = {  # m, use zone in front of an object, kept free of other furniture
    'desk': 0.75, 'sofa': 0.45, 'fridge': 0.6, 'toilet': 0.55, 'chair': 0.4, 'bed': 0.5,
}
DEFAULT_USE_DEPTH = 0.5
FACING_ROOM = 2.7  # m, wanted free ahead of an item that a follower faces (TV stand to sofa back)
_JITTER = np.radians(1.0)  # yaw spread of objects aligned to a wall
_TRIES = 30
_ROOM_TRIES = 20
_TOUCH = 1e-6  # m, footprints closer than this to each other count as touching, not overlapping
_DOOR = -2  # owner of a door's clear zone, which nothing may ignore
_WALK = CLEARANCE + 0.01  # m, placement keeps this walkable, a little more than paths need


@dataclass
class _Placed:
    label: str
    variant: str
    box: np.ndarray
    rule: str
    support: int = -1  # index of the item it rests on
    anchor: int = -1  # index of the item its placement followed
    wall_x: float = float('nan')  # local x of the wall line behind it


@dataclass
class _Edge:
    start: np.ndarray
    end: np.ndarray
    along: np.ndarray = field(init=False)
    inward: np.ndarray = field(init=False)
    length: float = field(init=False)

    def __post_init__(self) -> None:
        d = self.end - self.start
        self.length = float(np.linalg.norm(d))
        self.along = d / self.length
        self.inward = np.array([-self.along[1], self.along[0]])  # left of a CCW outline


def generate_room(room_id: str, rng: np.random.Generator, kind: str | None = None,
                  style: Behaviour = VIRTUALHOME) -> Room:
    """A random furnished room of `kind` (a random kind when None), furnished as `style` says."""
    if not isinstance(room_id, str) or not room_id:
        raise ValueError(f'room_id must be a non-empty string, got {room_id!r}')
    if not isinstance(rng, np.random.Generator):
        raise ValueError(f'rng must be a numpy Generator, got {type(rng).__name__}')
    if kind is None:
        kind = str(rng.choice(ROOM_KINDS))
    if kind not in ROOM_KINDS:
        raise ValueError(f'unknown room kind {kind!r}; known: {", ".join(ROOM_KINDS)}')
    for _ in range(_ROOM_TRIES):
        outline = _outline(kind, rng)
        doors = _doors(outline, kind, rng)
        layout = _Layout(outline, doors)
        _Furnisher(layout, kind, rng, style).furnish()
        room, kept = _usable_room(layout, room_id, kind, rng)
        if all(any(_matches(layout.placed[i], ref) for i in kept) for ref in ESSENTIAL[kind]):
            return room
    raise RuntimeError(f'no {kind} with {", ".join(ESSENTIAL[kind])} after {_ROOM_TRIES} layouts')


# ----------------------------------------------------------------------------------- outline
def _outline(kind: str, rng: np.random.Generator) -> np.ndarray:
    """CCW outline, bounding box centred on the origin: a rectangle or an L (one corner cut)."""
    low, high = ROOM_SIDES[kind]
    w, d = rng.uniform(low, high, 2)
    x0, y0, x1, y1 = -w / 2, -d / 2, w / 2, d / 2
    if rng.uniform() >= L_SHAPED[kind]:
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    cut_w = rng.uniform(1.0, max(1.0, w - MIN_ARM))
    cut_d = rng.uniform(1.0, max(1.0, d - MIN_ARM))
    corners = np.array([[x0, y0], [x1, y0], [x1, y1 - cut_d], [x1 - cut_w, y1 - cut_d],
                        [x1 - cut_w, y1], [x0, y1]])
    quarter = int(rng.integers(4))  # which corner is cut: turn the shape about the origin
    c, s = np.cos(quarter * np.pi / 2), np.sin(quarter * np.pi / 2)
    return np.round(corners @ np.array([[c, s], [-s, c]]), 12)


def _doors(outline: np.ndarray, kind: str, rng: np.random.Generator) -> np.ndarray:
    """(D, 2, 2) door openings on the outline, apart from each other and from corners."""
    edges = [_Edge(a, b) for a, b in zip(outline, np.roll(outline, -1, axis=0), strict=True)]
    lengths = np.array([e.length for e in edges])
    count = int(rng.integers(DOORS[kind][0], DOORS[kind][1] + 1))
    doors: list[tuple[int, float, float]] = []
    for _ in range(count * _TRIES):
        if len(doors) == count:
            break
        width = rng.uniform(*DOOR_WIDTH)
        usable = lengths >= width + 0.4
        index = int(rng.choice(len(edges), p=usable * lengths / (usable * lengths).sum()))
        centre = rng.uniform(0.15 + width / 2, lengths[index] - 0.15 - width / 2)
        if all(i != index or abs(c - centre) > (w + width) / 2 + 1.0 for i, c, w in doors):
            doors.append((index, centre, width))
    return np.array([[edges[i].start + edges[i].along * (c - w / 2),
                      edges[i].start + edges[i].along * (c + w / 2)] for i, c, w in doors])


# ------------------------------------------------------------------------------------ layout
class _Layout:
    """The room being furnished: what is placed, what must stay free, where one can still walk.

    `walk` is the floor a walking pelvis may use (CLEARANCE from everything), `stand` where it may
    stand (END_CLEARANCE). Each floor item is accepted only if the doors stay joined in `walk` and
    every placed interactable keeps an access point that a short step joins to the doors' part.
    """

    def __init__(self, outline: np.ndarray, doors: np.ndarray) -> None:
        self.outline = outline
        self.doors = doors
        self.polygon = Polygon(outline)
        self.inside = self.polygon.buffer(1e-6)
        self.edges = [_Edge(a, b) for a, b in zip(outline, np.roll(outline, -1, axis=0), strict=True)]
        self.placed: list[_Placed] = []
        self.floor: list[Polygon] = []  # footprints of floor-standing items
        self.zones: list[tuple[Polygon, int]] = []  # (keep-free area, owner; _DOOR for doors)
        self.access: list[np.ndarray] = []  # per interactable: points, one must stay reachable
        self.entries = door_entries(outline, doors)
        self.walk = self.polygon.buffer(-_WALK, join_style='mitre')
        self.stand = self.polygon.buffer(-END_CLEARANCE, join_style='mitre')
        for a, b in doors:
            along = (b - a) / np.linalg.norm(b - a)
            inward = np.array([-along[1], along[0]])
            if not self.polygon.contains(shapely.Point((a + b) / 2 + 0.01 * inward)):
                inward = -inward
            side, depth = DOOR_ZONE
            p, q = a - side * along, b + side * along
            self.zones.append((Polygon([p, q, q + depth * inward, p + depth * inward]), _DOOR))

    def fits(self, box: np.ndarray, zones: list[Polygon] = (), need: int | None = None,
             ignore: tuple[int, ...] = (), extra: list[Polygon] = ()) -> list[Polygon] | None:
        """The item's clear use zones if it can stand here (at least `need` of them), else None.

        `extra` are footprints not yet placed (a kitchen run being tried out).
        """
        if not self.inside.covers(_polygon(box)):
            return None
        footprint = _polygon(box).buffer(-_TOUCH)  # touching neighbours is fine, overlapping not
        floor = [*self.floor, *extra]
        if floor and shapely.intersects(footprint, floor).any():
            return None
        if any(owner not in ignore and footprint.intersects(zone) for zone, owner in self.zones):
            return None
        clear = [z for z in zones if self.inside.covers(z)
                 and not (floor and shapely.intersects(z.buffer(-_TOUCH), floor).any())]
        if len(clear) < (len(zones) if need is None else need):
            return None
        return clear

    def still_open(self, box: np.ndarray, access: np.ndarray | None) -> tuple | None:
        """The walk and stand spaces with this footprint added, if everything stays reachable."""
        footprint = _polygon(box)
        walk = self.walk.difference(footprint.buffer(_WALK, join_style='mitre'))
        stand = self.stand.difference(footprint.buffer(END_CLEARANCE, join_style='mitre'))
        x, y = self.entries[:, 0], self.entries[:, 1]
        main = [p for p in shapely.get_parts(walk) if shapely.intersects_xy(p, x[0], y[0])]
        if not main or not shapely.intersects_xy(main[0], x, y).all():
            return None
        for points in [*self.access, *([] if access is None else [access])]:
            near = shapely.distance(main[0], shapely.points(points)) <= APPROACH - 0.05
            if not (near & shapely.intersects_xy(stand, points[:, 0], points[:, 1])).any():
                return None
        return walk, stand

    def place(self, label: str, variant: str, box: np.ndarray, rule: str, anchor: int = -1,
              wall_x: float = float('nan')) -> int | None:
        """Place a floor item if it fits and leaves the room walkable; its anchor's zones yield."""
        zones, need = _use_zones(label, box, rule)
        clear = self.fits(box, zones, need, ignore=(anchor,))
        if clear is None:
            return None
        access = _access_points(label, box)
        spaces = self.still_open(box, access)
        if spaces is None:
            return None
        self.walk, self.stand = spaces
        if access is not None:
            self.access.append(access)
        return self.add(_Placed(label, variant, box, rule, anchor=anchor, wall_x=wall_x), clear)

    def add(self, placed: _Placed, zones: list[Polygon] = ()) -> int:
        """Record a placed item (and the zones it keeps free); returns its index."""
        index = len(self.placed)
        self.placed.append(placed)
        if placed.support < 0:
            self.floor.append(_polygon(placed.box))
        self.zones.extend((zone, index) for zone in zones)
        return index

    def wall_box(self, edge: _Edge, along: float, size: np.ndarray,
                 jitter: float = 0.0) -> tuple[np.ndarray, float]:
        """A box with its back to the wall at `along` metres along the edge, and its wall line x."""
        length, width, height = size
        gap = abs(np.sin(jitter)) * width / 2 + 0.005
        centre = edge.start + edge.along * along + edge.inward * (length / 2 + gap)
        yaw = float(np.arctan2(edge.inward[1], edge.inward[0])) + jitter
        return _box(centre, size, yaw), -length / 2 - gap


def _across(polygon: Polygon, box: np.ndarray) -> float:
    """Free distance from the middle of a box's front straight ahead to the room's outline."""
    front = _local(box, box[3] / 2, 0.0)
    hit = shapely.LineString([front, _local(box, box[3] / 2 + 20.0, 0.0)]).intersection(polygon.exterior)
    if hit.is_empty:
        return 0.0
    return float(min(shapely.distance(shapely.Point(front), p) for p in shapely.get_parts(hit)))


def _polygon(box: np.ndarray) -> Polygon:
    return Polygon(bev_corners(box)[0])


def _box(centre: np.ndarray, size: np.ndarray, yaw: float, bottom: float = 0.0) -> np.ndarray:
    return np.array([centre[0], centre[1], bottom + size[2] / 2, *size, float(wrap_angle(yaw))])


def _local(box: np.ndarray, x: float, y: float) -> np.ndarray:
    """World xy of a point given in a box's own frame."""
    c, s = np.cos(box[6]), np.sin(box[6])
    return box[:2] + np.array([c * x - s * y, s * x + c * y])


def _use_zones(label: str, box: np.ndarray, rule: str) -> tuple[list[Polygon], int | None]:
    """Areas a person needs to use the item (kept free), and how many of them must be clear."""
    if label not in CLASSES or rule in ('at', 'around'):
        return [], None
    hx, hy = box[3] / 2, box[4] / 2
    depth = USE_DEPTH.get(label, DEFAULT_USE_DEPTH)
    if label == 'bed':  # its long sides beyond the nightstands; one side may be at a wall
        sides = [[(-hx + 0.5, s * hy), (hx, s * hy), (hx, s * (hy + depth)), (-hx + 0.5, s * (hy + depth))]
                 for s in (1.0, -1.0)]
        return [Polygon([_local(box, *p) for p in side]) for side in sides], 1
    front = [(hx, -hy), (hx + depth, -hy), (hx + depth, hy), (hx, hy)]
    return [Polygon([_local(box, *p) for p in front])], None


def _access_points(label: str, box: np.ndarray) -> np.ndarray | None:
    """Where a person may stand to use the item; placement keeps one of them reachable."""
    if label not in CLASSES:
        return None
    hx, hy = box[3] / 2, box[4] / 2
    step = float(np.mean(SIT_STEP))
    if label == 'bed':
        local = [(x, s * (hy + step)) for s in (1.0, -1.0) for x in (-hx + 1.0, hx - 0.4)]
    elif label == 'chair':
        local = [(hx + step, 0.0), (0.0, hy + step), (0.0, -hy - step)]
    else:
        local = [(hx + 0.35, y) for y in (-0.5 * hy, 0.0, 0.5 * hy)]
    return np.array([_local(box, *p) for p in local])


# ---------------------------------------------------------------------------------- furnish
@dataclass(frozen=True)
class _Entry:
    label: str
    variant: str
    row: Variant  # the table's row for this label and variant
    rule: str
    anchors: tuple[str, ...]


@cache
def _entries(kind: str, table: int) -> tuple[_Entry, ...]:
    """The variants of furniture.TABLES[table] that occur in this room kind, with their placement."""
    found = []
    for label, info in TABLES[table].items():
        for name, variant in info.variants.items():
            if kind in variant.rooms:
                rule, _, refs = variant.placement.partition(':')
                if rule not in PLACEMENTS:
                    raise ValueError(f'{label}/{name}: unknown placement rule {rule!r}')
                found.append(_Entry(label, name, variant, rule, tuple(filter(None, refs.split(',')))))
    return tuple(found)


def _matches(placed: _Placed, ref: str) -> bool:
    label, _, variant = ref.partition('/')
    return placed.label == label and variant in ('', placed.variant)


class _Furnisher:
    """Fills a layout from the table's entries for one room kind."""

    def __init__(self, layout: _Layout, kind: str, rng: np.random.Generator,
                 style: Behaviour) -> None:
        self.layout, self.kind, self.rng = layout, kind, rng
        self.entries = _entries(kind, style.furniture)
        # A sparse room gets the least of everything: a chair with no desk, a sofa with no TV.
        self.sparse = style.sparse_room_p > 0.0 and bool(rng.random() < style.sparse_room_p)

    def count(self, entry: _Entry) -> int:
        low, high = entry.row.rooms[self.kind]
        if self.sparse:
            return low
        return int(self.rng.integers(low, high + 1))

    def furnish(self) -> None:
        """Run first; then big wall pieces, free-standing pieces, small wall pieces; tops last.

        An item's followers (its chair, nightstands, coffee table, the sofa facing a TV stand) are
        placed right after it, before anything else can take their spot.
        """
        rng = self.rng
        self.run([e for e in self.entries if e.rule == 'run'])
        todo = [(e, e.row.size.sample(rng)) for e in self.entries if e.rule in ('wall', 'free')
                for _ in range(self.count(e))]
        stage = [0 if e.rule == 'wall' and s[0] * s[1] >= 0.25 else 1 if e.rule == 'free' else 2
                 for e, s in todo]
        order = sorted(range(len(todo)), key=lambda i: (stage[i], -todo[i][1][0] * todo[i][1][1]))
        self.facing = [e for e in self.entries if e.rule == 'facing' for _ in range(self.count(e))]
        for i in order:
            entry, size = todo[i]
            index = self.alone(entry.label, entry.variant, entry.rule, size)
            if index is not None:
                self.follow(index)
        while self.facing:  # nothing to face: stand at a wall like any sofa
            entry = self.facing.pop()
            index = self.alone(entry.label, entry.variant, 'wall', entry.row.size.sample(rng))
            if index is not None:
                self.follow(index)
        for entry in self.entries:
            if entry.rule == 'on':
                for _ in range(self.count(entry)):
                    self.on(entry)

    def alone(self, label: str, variant: str, rule: str, size: np.ndarray) -> int | None:
        """An independent item at a wall or free-standing, wherever it fits."""
        layout, rng = self.layout, self.rng
        usable = [e for e in layout.edges if e.length >= size[1] + 0.05]
        # At first, leave room along the wall for followers beside it (nightstands) and room
        # across for a follower that faces it (a sofa facing a TV stand).
        flank = 0.6 if self.anchors(label, variant, 'beside') else 0.0
        across = FACING_ROOM if self.anchors(label, variant, 'facing') else 0.0
        for attempt in range(_TRIES):
            if rule == 'wall':
                if not usable:
                    return None
                weights = np.array([e.length for e in usable])
                edge = usable[int(rng.choice(len(usable), p=weights / weights.sum()))]
                jitter = float(np.clip(rng.normal(0, _JITTER), -2 * _JITTER, 2 * _JITTER))
                spare = flank if attempt < _TRIES // 2 and edge.length >= size[1] + 2 * flank else 0.0
                along = rng.uniform(size[1] / 2 + spare, edge.length - size[1] / 2 - spare)
                box, wall_x = layout.wall_box(edge, along, size, jitter)
                if attempt < _TRIES // 2 and _across(layout.polygon, box) < across:
                    continue
                index = layout.place(label, variant, box, 'wall', wall_x=wall_x)
            else:
                x0, y0, x1, y1 = layout.polygon.bounds
                centre = rng.uniform((x0, y0), (x1, y1))
                if rng.uniform() < ROTATED:
                    yaw = rng.uniform(-np.pi, np.pi)
                else:  # turned toward the middle of the room, squared to the walls
                    middle = np.asarray(layout.polygon.centroid.coords[0]) - centre
                    yaw = np.round(np.arctan2(middle[1], middle[0]) / (np.pi / 2)) * np.pi / 2
                    yaw += rng.normal(0, 3 * _JITTER)
                index = layout.place(label, variant, _box(centre, size, yaw), 'free')
            if index is not None:
                return index
        return None

    def anchors(self, label: str, variant: str, rule: str) -> bool:
        """True when some entry of this room follows items of this label/variant by `rule`."""
        probe = _Placed(label, variant, np.zeros(7), '')
        return any(e.rule == rule and any(_matches(probe, r) for r in e.anchors) for e in self.entries)

    def follow(self, anchor: int) -> None:
        """Place the followers of a newly placed anchor (and theirs in turn)."""
        base = self.layout.placed[anchor]
        for entry in [e for e in self.facing if any(_matches(base, ref) for ref in e.anchors)]:
            self.facing.remove(entry)
            if not self.face(anchor, entry):  # no room across: at a wall, while walls are free
                index = self.alone(entry.label, entry.variant, 'wall', entry.row.size.sample(self.rng))
                if index is not None:
                    self.follow(index)
        for entry in self.entries:
            if entry.rule not in ('at', 'around', 'beside', 'foot', 'front') \
                    or not any(_matches(base, ref) for ref in entry.anchors):
                continue
            count = self.count(entry)
            if entry.rule == 'around':
                self.around(anchor, entry, count)
                continue
            sides = self.rng.permutation([1.0, -1.0])[:count] if entry.rule == 'beside' \
                else [0.0] * min(count, 1)
            for side in sides:
                index = self.by(anchor, entry, float(side))
                if index is not None:
                    self.follow(index)

    def by(self, anchor: int, entry: _Entry, side: float) -> int | None:
        """A follower at, beside (side +1 left, -1 right), at the foot of, or in front of it."""
        rng = self.rng
        base = self.layout.placed[anchor]
        abox = base.box
        hx, hy = abox[3] / 2, abox[4] / 2
        for _ in range(5):
            size = entry.row.size.sample(rng)
            yaw = abox[6] + rng.normal(0, _JITTER)
            wall_x = float('nan')
            if entry.rule == 'at':  # facing the anchor from close in front of it
                lateral = rng.uniform(-0.5, 0.5) * max(hy - size[1] / 2 - 0.05, 0.0)
                centre = _local(abox, hx + rng.uniform(0.02, 0.08) + size[0] / 2, lateral)
                yaw = abox[6] + np.pi + rng.normal(0, 2 * _JITTER)
            elif entry.rule == 'beside':  # backs aligned, against the same wall when there is one
                back = base.wall_x if np.isfinite(base.wall_x) else -hx
                x = back + 0.01 + size[0] / 2
                centre = _local(abox, x, side * (hy + rng.uniform(0.02, 0.08) + size[1] / 2))
                wall_x = back - x
            elif entry.rule == 'foot':
                size[1] = min(size[1], abox[4] - 0.1)
                centre = _local(abox, hx + rng.uniform(0.05, 0.2) + size[0] / 2, 0.0)
            else:  # front: a walking gap away, a coffee table before a sofa
                size[1] = min(size[1], abox[4] - 0.2)
                centre = _local(abox, hx + rng.uniform(0.45, 0.6) + size[0] / 2, rng.uniform(-0.1, 0.1))
            index = self.layout.place(entry.label, entry.variant, _box(centre, size, yaw), entry.rule,
                                      anchor=anchor, wall_x=wall_x)
            if index is not None:
                return index
        return None

    def face(self, anchor: int, entry: _Entry) -> bool:
        """Across the room from the anchor, front to front (a sofa 1.5-3.2 m from a TV stand).

        The sofa may end up with its back to the opposite wall, as living rooms often have it.
        """
        rng = self.rng
        abox = self.layout.placed[anchor].box
        across = _across(self.layout.polygon, abox)
        for _ in range(_TRIES // 2):
            size = entry.row.size.sample(rng)
            farthest = min(3.2, across - size[0] - 0.01)
            if farthest < 1.5:
                return False
            centre = _local(abox, abox[3] / 2 + rng.uniform(1.5, farthest) + size[0] / 2,
                            rng.uniform(-0.3, 0.3))
            box = _box(centre, size, abox[6] + np.pi + rng.normal(0, 2 * _JITTER))
            index = self.layout.place(entry.label, entry.variant, box, 'facing', anchor=anchor)
            if index is not None:
                self.follow(index)
                return True
        return False

    def around(self, anchor: int, entry: _Entry, count: int) -> None:
        """Chairs on a table's long sides (spaced for elbows) and ends, each facing the table.

        Some are tucked in, the others pulled out far enough to stand in front of.
        """
        rng = self.rng
        abox = self.layout.placed[anchor].box
        hx, hy = abox[3] / 2, abox[4] / 2
        per_side = int(np.clip(abox[3] // 0.62, 1, 3))
        along = -hx + (np.arange(per_side) + 0.5) * abox[3] / per_side
        slots = [(x, s, True) for s in (1.0, -1.0) for x in along]
        if abox[4] >= 0.75:
            slots += [(s, 0.0, False) for s in (1.0, -1.0)]
        for k in rng.permutation(len(slots))[:count]:
            a, b, on_side = slots[k]
            size = entry.row.size.sample(rng)
            gap = rng.uniform(0.02, 0.1) if rng.uniform() < TUCKED else rng.uniform(0.4, 0.5)
            if on_side:  # on the +-y side, its front toward the table
                centre = _local(abox, a, b * (hy + gap + size[0] / 2))
                yaw = abox[6] - b * np.pi / 2
            else:
                centre = _local(abox, a * (hx + gap + size[0] / 2), 0.0)
                yaw = abox[6] + (np.pi if a > 0 else 0.0)
            box = _box(centre, size, yaw + rng.normal(0, 3 * _JITTER))
            self.layout.place(entry.label, entry.variant, box, 'around', anchor=anchor)

    def run(self, run: list[_Entry]) -> None:
        """The kitchen counter: modules side by side from a corner, around one convex corner.

        The fridge stands at the run's end, the dishwasher next to the sink, and extra base
        cabinets come last so a short wall drops those first. Every start (each wall, either way)
        is tried out and the one that fits the most modules is built.
        """
        if not run:
            return
        rng = self.rng
        modules = [(e, e.row.size.sample(rng)) for e in run for _ in range(self.count(e))]
        ends = [m for m in modules if m[0].label == 'fridge']
        sinks = [m for m in modules if m[0].variant == 'sink']
        washers = [m for m in modules if m[0].label == 'dishwasher']
        rest = [m for m in modules if m[0].label not in ('fridge', 'dishwasher') and m[0].variant != 'sink']
        blocks = [[s, *washers] if rng.uniform() < 0.5 else [*washers, s] for s in sinks[:1]]
        blocks += [[m] for m in rest[:3]]
        order = ends + [m for k in rng.permutation(len(blocks)) for m in blocks[k]] + rest[3:]
        best: list[tuple[_Entry, np.ndarray, float]] = []
        starts = [(edge, step) for edge in range(len(self.layout.edges)) for step in (1, -1)]
        for k in rng.permutation(len(starts)):
            trial = self.lay_run(order, *starts[k])
            if len(trial) > len(best):
                best = trial
        for entry, box, wall_x in best:
            self.layout.place(entry.label, entry.variant, box, 'run', wall_x=wall_x)

    def lay_run(self, order: list, edge: int, step: int) -> list[tuple[_Entry, np.ndarray, float]]:
        """Modules of a run starting at a corner of `edge`, walking along it (step +-1)."""
        edges = self.layout.edges
        queue = list(order)
        laid: list[tuple[_Entry, np.ndarray, float]] = []
        position, depth, wrapped = 0.0, 0.0, False
        while queue:
            entry, size = queue[0]
            current = edges[edge]
            if position + size[1] > current.length:
                corner = edge + 1 if step > 0 else edge
                before = edges[(corner - 1) % len(edges)].along
                after = edges[corner % len(edges)].along
                if wrapped or before[0] * after[1] - before[1] * after[0] <= 0:
                    break  # a second corner, or a reflex one: the run ends here
                edge = (edge + step) % len(edges)
                position, wrapped = depth + 0.02, True
                continue
            along = position + size[1] / 2 if step > 0 else current.length - position - size[1] / 2
            box, wall_x = self.layout.wall_box(current, along, size)
            if self.layout.fits(box, extra=[_polygon(b) for _, b, _ in laid]) is not None:
                laid.append((entry, box, wall_x))
                queue.pop(0)
                position += size[1] + 0.002
                depth = max(depth, size[0])
            else:
                position += 0.1
        return laid

    def on(self, entry: _Entry) -> None:
        """Rest one item on the first kind of support in the entry's list that has room."""
        layout, rng = self.layout, self.rng
        for ref in entry.anchors:
            supports = [i for i, p in enumerate(layout.placed) if _matches(p, ref) and p.support < 0]
            for support in rng.permutation(supports):
                for attempt in range(4):
                    box = self.top_box(entry, int(support), attempt)
                    if self.rests(box, int(support)):
                        layout.add(_Placed(entry.label, entry.variant, box, 'on', support=int(support)))
                        return

    def top_box(self, entry: _Entry, support: int, attempt: int) -> np.ndarray:
        """Where the item sits on its support: faucets at the back, laptops before the chair..."""
        rng = self.rng
        sbox = self.layout.placed[support].box
        size = entry.row.size.sample(rng)
        hx, hy = sbox[3] / 2, sbox[4] / 2
        room_y = max(hy - size[1] / 2, 0.0)
        seat_y = self.chair_y(support)
        yaw = sbox[6] + rng.normal(0, _JITTER)
        label = entry.label
        if label == 'faucet':
            x, y = -hx + rng.uniform(0.05, 0.1) + size[0] / 2, rng.uniform(-0.3, 0.3) * room_y
        elif label == 'microwave':
            x, y = hx - rng.uniform(0.03, 0.12) - size[0] / 2, rng.uniform(-1, 1) * room_y
        elif label == 'monitor' and entry.variant == 'tv':  # as wide as the stand at most
            size[1] = min(size[1], sbox[4] - 0.1)
            x, y = -hx + size[0] / 2 + rng.uniform(0.02, 0.1), rng.uniform(-0.15, 0.15)
        elif label == 'monitor':  # an arm's length from the seated eyes
            x = max(hx - rng.uniform(0.22, 0.32) - size[0] / 2, -hx + size[0] / 2 + 0.02)
            y = np.clip(seat_y + rng.uniform(-0.35, 0.35), -room_y, room_y)
            yaw += rng.uniform(-0.15, 0.15)
        elif label == 'computer':  # before the chair, or beside a monitor already there
            x = hx - rng.uniform(0.06, 0.15) - size[0] / 2
            y = seat_y + rng.uniform(-0.1, 0.1) if attempt == 0 else rng.uniform(-1, 1) * room_y
            y = np.clip(y, -room_y, room_y)
            yaw += rng.uniform(-0.15, 0.15)
        elif self.layout.placed[support].label in ('desk', 'cabinet'):  # a lamp toward a back corner
            x = -hx + size[0] / 2 + rng.uniform(0.1, 0.25)
            y = rng.choice([-1.0, 1.0]) * max(room_y - 0.03, 0.0)
        else:  # a lamp in the middle of a nightstand or side table
            x, y = rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05)
        return _box(_local(sbox, x, y), size, yaw, bottom=sbox[2] + sbox[5] / 2)

    def chair_y(self, support: int) -> float:
        """Lateral offset (in the support's frame) of the chair placed at it; 0 without one."""
        for placed in self.layout.placed:
            if placed.anchor == support and placed.label == 'chair':
                sbox = self.layout.placed[support].box
                d = placed.box[:2] - sbox[:2]
                return float(-np.sin(sbox[6]) * d[0] + np.cos(sbox[6]) * d[1])
        return 0.0

    def rests(self, box: np.ndarray, support: int) -> bool:
        """True when the item's footprint is on the support top, clear of what already rests there."""
        footprint = _polygon(box)
        if not _polygon(self.layout.placed[support].box).buffer(1e-6).covers(footprint):
            return False
        others = [_polygon(p.box) for p in self.layout.placed if p.support == support]
        return not (others and shapely.intersects(footprint.buffer(-_TOUCH), others).any())


# ------------------------------------------------------------------------------------- prune
def _usable_room(layout: _Layout, room_id: str, kind: str,
                 rng: np.random.Generator) -> tuple[Room, list[int]]:
    """The layout as a Room of what a person can use, and the indices of the placed items kept.

    Doors must stay joined and every target reachable: free-standing pieces that cut a door off
    are removed (latest first) with their followers; then every interactable without one usable
    interaction from the main free space goes, with what rests on it.
    """
    placed = layout.placed
    keep = list(range(len(placed)))

    def build() -> tuple[Room, Navigator]:
        items = tuple(FurnitureItem(placed[i].label, placed[i].box, placed[i].label in CLASSES)
                      for i in keep)
        room = Room(room_id, kind, layout.outline, layout.doors, items)
        return room, Navigator(room)

    room, nav = build()
    blockers = [i for i in reversed(keep) if placed[i].rule == 'free']
    while blockers and not all(nav.reachable(nav.door_point(d)) for d in range(len(layout.doors))):
        keep = _without(placed, keep, {blockers.pop(0)}, followers=True)
        room, nav = build()
    useless = {index for position, index in enumerate(keep)
               if room.items[position].interactable and not _usable(room, nav, position, rng)}
    if useless:
        keep = _without(placed, keep, useless, followers=False)
        room, nav = build()
    return room, keep


def _without(placed: list[_Placed], keep: list[int], gone: set[int], followers: bool) -> list[int]:
    """`keep` minus `gone` and, transitively, what rests on (or, if asked, follows) a removed item."""
    gone = set(gone)
    while True:
        extra = {i for i in keep if placed[i].support in gone
                 or (followers and placed[i].anchor in gone)} - gone
        if not extra:
            return [i for i in keep if i not in gone]
        gone |= extra


def _usable(room: Room, nav: Navigator, index: int, rng: np.random.Generator) -> bool:
    return any(interaction_spec(room, index, str(kind), rng, nav=nav) is not None
               for kind in options(room.items[index].label))
