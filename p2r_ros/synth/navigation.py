"""Walking paths for the generated person: collision-free, human-looking and fast to query.

The pelvis walks through the room's free space: the floor inset from the walls and outside every
furniture footprint grown by `clearance`. Paths are shortest paths in that space, found on a
visibility graph (among polygonal obstacles a shortest path bends only at obstacle corners), so a
path is already line-of-sight shortcut: straight wherever the room allows, cutting past corners the
way people do, never stair-stepped like a grid path.

A stand point serves an object from closer than `clearance` (a cabinet is operated from 0.3 m, a
chair sat on from 0.2 m), so the ends of a path follow a relaxed rule. This is the contract:

- a path point within APPROACH metres of path length from either end keeps END_CLEARANCE from
  every footprint and wall, so the pelvis never enters a footprint, even on the last step;
- every other path point keeps `clearance`.

Per-room work (free-space polygons; the graph and its all-pairs shortest paths) happens once per
Navigator, the graph lazily on the first path query, so a Navigator used only to ask which points
are connected stays cheap.
"""

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from p2r_ros.core.geometry import bev_corners
from p2r_ros.synth.scene import Room

CLEARANCE = 0.3  # m, default distance kept from furniture and walls away from the path ends
END_CLEARANCE = 0.2  # m, the least distance from furniture and walls anywhere on a path
APPROACH = 0.6  # m of path length at either end that may use END_CLEARANCE
DOOR_DEPTH = 0.3  # m beyond the clearance: how far inside the room a door's entry point lies
# Free space is built twice more, a little tighter: graph nodes at +2 margins and visibility tested
# at +1 margin, so a segment between nodes is strictly inside the tested space and never grazes.
_MARGIN = 0.005
_MIN_AREA = 1e-3  # m^2, slivers of free space smaller than this are nobody's standing room
_CHUNK = 4096  # segments tested against all edges at once
_CACHE_SIZE = 512


class Navigator:
    """Paths between points of one room; build it once per room and reuse it for every sequence.

    generate_room keeps its rooms walkable at the default clearance; a larger one may cut them up.
    """

    def __init__(self, room: Room, clearance: float = CLEARANCE) -> None:
        if not isinstance(room, Room):
            raise ValueError(f'room must be a Room, got {type(room).__name__}')
        if not np.isfinite(clearance) or not END_CLEARANCE < clearance <= 1.0:
            raise ValueError(f'clearance must lie in ({END_CLEARANCE}, 1.0] m, got {clearance}')
        self.room = room
        self.clearance = float(clearance)
        outline = Polygon(np.asarray(room.outline, dtype=np.float64))
        if not outline.is_valid or outline.area <= 0:
            raise ValueError('room outline is not a valid simple polygon')
        obstacles = None
        if room.items:
            obstacles = shapely.union_all(shapely.polygons(bev_corners(room.boxes())))
        self._end = _free_space(outline, obstacles, END_CLEARANCE)
        self._vis = _free_space(outline, obstacles, self.clearance + _MARGIN)
        self._parts = _free_space(outline, obstacles, self.clearance + 2 * _MARGIN)
        self._part_array = np.array(self._parts, dtype=object)
        self._end_geom = shapely.multipolygons(self._end) if self._end else None
        for geom in [self._end_geom, *self._parts]:
            if geom is not None:
                shapely.prepare(geom)
        self._end_edges = _edges(self._end)
        self._vis_edges = _edges(self._vis)
        self._nodes, self._node_part = _reflex_vertices(self._parts)
        self._dist: np.ndarray | None = None
        self._next: np.ndarray | None = None
        self._cache: dict[bytes, np.ndarray | None] = {}
        self._doors = door_entries(room.outline, room.doors, self.clearance)
        self._main = self._main_part()

    # ----------------------------------------------------------------------------- queries
    def path(self, start_xy: np.ndarray, goal_xy: np.ndarray) -> np.ndarray | None:
        """(P, 2) polyline from start to goal, both included, or None when no walk connects them."""
        start = _as_xy(start_xy, 'start_xy')
        goal = _as_xy(goal_xy, 'goal_xy')
        key = start.tobytes() + goal.tobytes()
        if key not in self._cache:
            if len(self._cache) >= _CACHE_SIZE:
                self._cache.clear()
            self._cache[key] = self._plan(start, goal)
        found = self._cache[key]
        return None if found is None else found.copy()

    def is_free(self, xy: np.ndarray) -> bool:
        """True where the pelvis may stand: inside the room, END_CLEARANCE clear of everything."""
        x, y = _as_xy(xy, 'xy')
        return self._end_geom is not None and bool(shapely.intersects_xy(self._end_geom, x, y))

    def connected(self, a_xy: np.ndarray, b_xy: np.ndarray) -> bool:
        """True when path(a, b) exists; much cheaper than asking for the path itself."""
        _, part = self._locate(np.stack([_as_xy(a_xy, 'a_xy'), _as_xy(b_xy, 'b_xy')]))
        return bool(part[0] >= 0 and part[0] == part[1])

    def reachable(self, xy: np.ndarray) -> bool | np.ndarray:
        """Whether a point (2,), or each of (K, 2) points, joins the main free space (the doors').

        Vectorised, so a stand point can be chosen among many candidates at once.
        """
        points = np.asarray(xy, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 2:
            points = _as_xy(points, 'xy')[None]
        elif not np.isfinite(points).all():
            raise ValueError('xy contains NaN or infinite values')
        part = self._locate(points)[1]
        found = (part >= 0) & (part == self._main)
        return bool(found[0]) if np.ndim(xy) == 1 else found

    def random_free_point(self, rng: np.random.Generator) -> np.ndarray:
        """A uniform point of the main free space, at full clearance (a start for a walk)."""
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f'rng must be a numpy Generator, got {type(rng).__name__}')
        if self._main < 0:
            raise ValueError(f'room {self.room.room_id} has no free space to walk in')
        part = self._parts[self._main]
        x0, y0, x1, y1 = part.bounds
        while True:
            xy = rng.uniform((x0, y0), (x1, y1), size=(32, 2))
            inside = shapely.contains_xy(part, xy[:, 0], xy[:, 1])
            if inside.any():
                return xy[np.argmax(inside)].copy()

    def door_point(self, index: int) -> np.ndarray:
        """The point just inside door `index` where a person entering the room stands first."""
        if not isinstance(index, (int, np.integer)) or not 0 <= index < len(self._doors):
            raise ValueError(f'door index must be in [0, {len(self._doors)}), got {index!r}')
        return self._doors[index].copy()

    # --------------------------------------------------------------------------- internals
    def _main_part(self) -> int:
        if len(self._doors):
            joined = self._locate(self._doors)[1]
            if (joined >= 0).any():
                return int(joined[joined >= 0][0])
        if not self._parts:
            return -1
        return int(np.argmax([part.area for part in self._parts]))

    def _locate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where walks from (K, 2) points join the free space, and the index of that part (-1: none).

        A point in the free space joins where it is. One closer to furniture (a stand point) joins
        at the nearest free-space point, if the straight step there is at most APPROACH long and
        END_CLEARANCE clear.
        """
        joined = points.copy()
        part = np.full(len(points), -1)
        if not self._parts:
            return joined, part
        x, y = points[:, 0], points[:, 1]
        for index, polygon in enumerate(self._parts):
            part[(part < 0) & shapely.intersects_xy(polygon, x, y)] = index
        rest = np.flatnonzero((part < 0) & shapely.intersects_xy(self._end_geom, x, y))
        if len(rest):
            targets = shapely.points(points[rest])
            gaps = np.stack([shapely.distance(polygon, targets) for polygon in self._parts])
            nearest = np.argmin(gaps, axis=0)
            ends = shapely.get_point(shapely.shortest_line(targets, self._part_array[nearest]), 1)
            steps = shapely.get_coordinates(ends)
            ok = (gaps[nearest, np.arange(len(rest))] <= APPROACH) \
                & _clear(points[rest], steps, self._end_edges)
            joined[rest[ok]] = steps[ok]
            part[rest[ok]] = nearest[ok]
        return joined, part

    def _plan(self, start: np.ndarray, goal: np.ndarray) -> np.ndarray | None:
        if np.linalg.norm(goal - start) <= 2 * APPROACH and self.is_free(start) \
                and self.is_free(goal) and _clear(start[None], goal[None], self._end_edges)[0]:
            return np.stack([start, goal])
        joined, part = self._locate(np.stack([start, goal]))
        if part[0] < 0 or part[0] != part[1]:
            return None
        middle = self._between(joined[0], joined[1])
        if middle is None:
            return None
        points = [start] if not np.array_equal(joined[0], start) else []
        points += middle
        if not np.array_equal(joined[1], goal):
            points.append(goal)
        route = np.stack(points)
        route = self._shortcut_start(route)
        return self._shortcut_start(route[::-1])[::-1].copy()

    def _between(self, a: np.ndarray, b: np.ndarray) -> list[np.ndarray] | None:
        """Shortest free-space polyline between two points of the same part, both included."""
        if _clear(a[None], b[None], self._vis_edges)[0]:
            return [a, b]
        self._build_graph()
        n = len(self._nodes)
        if n == 0:
            return None
        seen_a = np.flatnonzero(_clear(np.broadcast_to(a, (n, 2)), self._nodes, self._vis_edges))
        seen_b = np.flatnonzero(_clear(np.broadcast_to(b, (n, 2)), self._nodes, self._vis_edges))
        if not len(seen_a) or not len(seen_b):
            return None
        cost = (np.linalg.norm(self._nodes[seen_a] - a, axis=1)[:, None]
                + self._dist[np.ix_(seen_a, seen_b)]
                + np.linalg.norm(self._nodes[seen_b] - b, axis=1)[None, :])
        flat = int(np.argmin(cost))
        if not np.isfinite(cost.flat[flat]):
            return None
        i, j = seen_a[flat // len(seen_b)], seen_b[flat % len(seen_b)]
        hops = [i]
        while hops[-1] != j:
            hops.append(int(self._next[hops[-1], j]))
        return [a, *self._nodes[hops], b]

    def _shortcut_start(self, route: np.ndarray) -> np.ndarray:
        """Skip waypoints after the first point where a short END_CLEARANCE-clear step allows."""
        if len(route) <= 2:
            return route
        later = route[2:]
        ok = (np.linalg.norm(later - route[0], axis=1) <= APPROACH) \
            & _clear(np.broadcast_to(route[0], later.shape), later, self._end_edges)
        if not ok.any():
            return route
        last = 2 + int(np.flatnonzero(ok)[-1])
        return np.concatenate([route[:1], route[last:]])

    def _build_graph(self) -> None:
        if self._dist is not None:
            return
        n = len(self._nodes)
        dist = np.full((n, n), np.inf)
        np.fill_diagonal(dist, 0.0)
        i, j = np.triu_indices(n, k=1)
        same = self._node_part[i] == self._node_part[j]
        i, j = i[same], j[same]
        seen = _clear(self._nodes[i], self._nodes[j], self._vis_edges)
        i, j = i[seen], j[seen]
        length = np.linalg.norm(self._nodes[i] - self._nodes[j], axis=1)
        dist[i, j] = length
        dist[j, i] = length
        nxt = np.where(np.isfinite(dist), np.arange(n)[None, :], -1)
        for k in range(n):  # Floyd-Warshall, one vectorised relaxation per pivot
            via = dist[:, k:k + 1] + dist[k:k + 1, :]
            better = via < dist
            dist = np.where(better, via, dist)
            nxt = np.where(better, nxt[:, k:k + 1], nxt)
        self._dist, self._next = dist, nxt


def door_entries(outline: np.ndarray, doors: np.ndarray, clearance: float = CLEARANCE) -> np.ndarray:
    """(D, 2) points just inside each door opening, where a person entering stands first."""
    doors = np.asarray(doors, dtype=np.float64).reshape(-1, 2, 2)
    room = Polygon(np.asarray(outline, dtype=np.float64))
    middle = doors.mean(axis=1)
    along = doors[:, 1] - doors[:, 0]
    normal = np.c_[-along[:, 1], along[:, 0]] / np.linalg.norm(along, axis=1, keepdims=True)
    probe = middle + 0.01 * normal
    normal[~shapely.contains_xy(room, probe[:, 0], probe[:, 1])] *= -1.0
    return middle + normal * (clearance + DOOR_DEPTH)


def _as_xy(value: np.ndarray, name: str) -> np.ndarray:
    xy = np.asarray(value, dtype=np.float64)
    if xy.shape != (2,):
        raise ValueError(f'{name} must have shape (2,), got {np.shape(value)}')
    if not np.isfinite(xy).all():
        raise ValueError(f'{name} contains NaN or infinite values')
    return xy


def _free_space(outline: Polygon, obstacles: shapely.Geometry | None,
                distance: float) -> list[Polygon]:
    """Polygons of the points at least `distance` from the walls and from every obstacle.

    Mitre joins keep corners sharp (few vertices, a small graph) and lie outside the round offset,
    so every point of the result keeps at least `distance`.
    """
    free = outline.buffer(-distance, join_style='mitre')
    if obstacles is not None:
        free = free.difference(obstacles.buffer(distance, join_style='mitre'))
    parts = [part for part in shapely.get_parts(free)
             if isinstance(part, Polygon) and part.area > _MIN_AREA]
    return [orient(part, 1.0) for part in parts]


def _edges(polygons: list[Polygon]) -> np.ndarray:
    """(E, 2, 2) boundary segments of the polygons, holes included."""
    segments = [np.zeros((0, 2, 2))]
    for polygon in polygons:
        for ring in [polygon.exterior, *polygon.interiors]:
            coords = np.asarray(ring.coords)
            segments.append(np.stack([coords[:-1], coords[1:]], axis=1))
    return np.concatenate(segments)


def _reflex_vertices(polygons: list[Polygon]) -> tuple[np.ndarray, np.ndarray]:
    """Free-space vertices where a shortest path can bend, and the index of their polygon.

    With the interior on the left of every ring (outer counter-clockwise, holes clockwise), those
    are the right turns: obstacle corners poking into the free space.
    """
    nodes, owner = [np.zeros((0, 2))], [np.zeros(0, dtype=np.int64)]
    for index, polygon in enumerate(polygons):
        for ring in [polygon.exterior, *polygon.interiors]:
            coords = np.asarray(ring.coords)[:-1]
            before = coords - np.roll(coords, 1, axis=0)
            after = np.roll(coords, -1, axis=0) - coords
            turn = before[:, 0] * after[:, 1] - before[:, 1] * after[:, 0]
            reflex = coords[turn < -1e-12]
            nodes.append(reflex)
            owner.append(np.full(len(reflex), index))
    return np.concatenate(nodes), np.concatenate(owner)


def _clear(a: np.ndarray, b: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """(S,) True where segment a->b crosses no edge (endpoints are known to be inside)."""
    out = np.ones(len(a), dtype=bool)
    if not len(edges):
        return out
    e0, e1 = edges[:, 0], edges[:, 1]
    along = e1 - e0
    for first in range(0, len(a), _CHUNK):
        p = a[first:first + _CHUNK, None, :]
        q = b[first:first + _CHUNK, None, :]
        d = q - p
        side0 = d[..., 0] * (e0[None, :, 1] - p[..., 1]) - d[..., 1] * (e0[None, :, 0] - p[..., 0])
        side1 = d[..., 0] * (e1[None, :, 1] - p[..., 1]) - d[..., 1] * (e1[None, :, 0] - p[..., 0])
        sidep = along[None, :, 0] * (p[..., 1] - e0[None, :, 1]) \
            - along[None, :, 1] * (p[..., 0] - e0[None, :, 0])
        sideq = along[None, :, 0] * (q[..., 1] - e0[None, :, 1]) \
            - along[None, :, 1] * (q[..., 0] - e0[None, :, 0])
        crossing = (side0 * side1 < 0) & (sidep * sideq < 0)
        out[first:first + _CHUNK] = ~crossing.any(axis=1)
    return out
