"""The scene map: every object the person has used, remembered across windows, with a stable id.

A window's layout describes the last window_s of activity, and its box ids are slots in it. The map
keeps what the windows found: each window's maximum-likelihood boxes are associated with the
objects already known (same class, oriented-box IoU or centre distance), fused into them, or become
new objects; every object carries a belief in log-odds that rises with support and falls with
contrary evidence, and an object whose belief falls below `delete_below` is refuted and removed.
An object the person never comes near again is kept as it is: no window has anything to say of it.

Evidence counts once per episode. Windows overlap heavily (a 120 s window ticked every second sees
one sitting about a hundred times), so counting every window as support would drive the belief of
anything seen once to certainty. An *episode* is one stay of the person within `reach_m` of an
object's footprint; the next begins when they come back after `revisit_s` away. Each episode moves
the belief once: a hit when the windows keep giving a matching box during it for `support_s`
(more support is worth more, on a log scale), or a miss when they did not by the time the person
has been away `revisit_s` (and only if they stayed `dwell_s`: walking past gives the model nothing
to see, a real chair included). A box the model gives in one or two windows of the hundred that
hold the same stay is the model's noise, not an object: on furniture-free motion most phantom
boxes last a few windows, a used object's most of its episode. Walking upright through the footprint is a
pass-through, counted once per crossing the same way: nobody stands inside a cabinet. The geometry
fuses every matching window, because an average does not grow with repetition.

Pure numpy and core; no rclpy. The node and offline processing feed it the same windows, so both
build the same map (docs/ARCHITECTURE.md §4.7).
"""

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from itertools import chain
from pathlib import Path

import numpy as np

from p2r_ros.core.checks import is_integer, require_count
from p2r_ros.core.classes import CLASSES, class_index
from p2r_ros.core.files import atomic_output, read_versioned_json
from p2r_ros.core.geometry import floor_distances, pair_iou, wrap_angle, wrap_yaw
from p2r_ros.core.layout import Box, Layout, Prediction
from p2r_ros.core.skeleton import JOINT_INDEX, UPRIGHT_PELVIS_HEIGHT
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.streaming.errors import MapError

MAP_FORMAT = 'p2r_ros.scene_map'
MAP_FORMAT_VERSION = 1
# A box no wider than this share of its length is treated as square when yaws are fused.
SQUARE_RATIO = 0.9
# Sample spread at which a window's box counts half: about the centre error of a good box.
SPREAD_SCALE_M = 0.1
# Rounding room for the reach prefilter (_reachable), so that it never drops a frame the exact test takes.
_REACH_SLACK_M = 1e-6
_NS_PER_S = 1_000_000_000
_PELVIS = JOINT_INDEX['pelvis']
_FEET = [JOINT_INDEX['left_foot'], JOINT_INDEX['right_foot']]


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


def _probability(log_odds: float) -> float:
    return 1.0 / (1.0 + math.exp(-log_odds))


@dataclass(frozen=True)
class MapSettings:
    """How windows update the map; the node maps its map_* parameters onto this (reasons there).

    support_s, miss and dwell_s are set by bench/scene_map_eval.py on three 20-minute house walks
    and five furniture-free real recordings (docs/SCENE_MAP.md). A used object the model finds at
    all it finds in most windows that hold the use (55-275 of them), a phantom in a few (1-14 on
    the real recordings): 10 s of support leaves none of the 25 objects the real recordings had
    at 0 s, and lifts the three walks' map mAP@0.25 from 0.32 to 0.37 (0.343 to 0.378 over seven
    walks, four of them made to check it). The model misses most real objects in most windows (a
    window's layout finds about a third of what was used in it), so a miss is weak evidence, and
    once phantoms need support it is kept for long stays (30 s) that gave nothing (10 s: 0.372
    over the seven).
    """

    match_iou: float = 0.1         # oriented IoU at which a box is the same object
    match_distance_m: float = 0.5  # or centres this close on the floor (small boxes jitter off IoU)
    reach_m: float = 1.0           # the person this close to a footprint could have used the object
    revisit_s: float = 10.0        # away this long, the next approach is a new episode
    dwell_s: float = 30.0          # an episode this short without a box is walking past, no miss
    support_s: float = 10.0        # the windows must give the box this long for an episode's hit;
                                   # one more at each doubling of support_s + the support
    pass_margin_m: float = 0.15    # footprint shrunk by this for the pass-through test (box error)
    upright_share: float = 0.85    # pelvis over the feet at this share of standing height: upright
    hit: float = 0.7               # probabilities: one supported episode
    miss: float = 0.45             # one episode within reach with no box
    pass_through: float = 0.05     # one upright crossing of the footprint
    initial: float = 0.5           # a new object's belief before its first episode counts
    delete_below: float = 0.12     # refuted and removed below this belief
    publish_above: float = 0.6     # shown on p2r/scene from this belief
    max_belief: float = 0.97       # beliefs stop here, so a few contrary episodes still count

    def __post_init__(self) -> None:
        for name in ('match_iou', 'match_distance_m', 'reach_m', 'revisit_s', 'dwell_s', 'support_s',
                     'pass_margin_m', 'upright_share', 'hit', 'miss', 'pass_through', 'initial',
                     'delete_below', 'publish_above', 'max_belief'):
            _finite(getattr(self, name), f'map setting {name}')
        if not 0.0 < self.match_iou <= 1.0:
            raise ValueError(f'match_iou must be in (0, 1], got {self.match_iou}')
        for name in ('match_distance_m', 'reach_m', 'dwell_s', 'support_s', 'pass_margin_m'):
            if getattr(self, name) < 0:
                raise ValueError(f'{name} must be >= 0, got {getattr(self, name)}')
        if self.revisit_s <= 0:
            raise ValueError(f'revisit_s must be > 0, got {self.revisit_s}')
        if not 0.0 < self.upright_share <= 1.0:
            raise ValueError(f'upright_share must be in (0, 1], got {self.upright_share}')
        for name in ('hit', 'miss', 'pass_through', 'initial', 'delete_below', 'publish_above',
                     'max_belief'):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ValueError(f'{name} must be a probability in (0, 1), got {getattr(self, name)}')
        if self.hit <= 0.5 or self.miss >= 0.5 or self.pass_through >= 0.5:
            raise ValueError('hit must be above 0.5, miss and pass_through below it (evidence for and '
                             f'against), got {self.hit}, {self.miss}, {self.pass_through}')
        if not self.delete_below < self.initial < self.max_belief \
                or not self.delete_below < self.publish_above <= self.max_belief:
            raise ValueError('need delete_below < initial < max_belief and delete_below < '
                             f'publish_above <= max_belief, got {self.delete_below}, {self.initial}, '
                             f'{self.publish_above}, {self.max_belief}')


@dataclass(frozen=True)
class MapObject:
    """One remembered object: its fused box (score: the mean of its windows'), belief, history."""

    id: int
    label: str
    box: Box
    belief: float
    first_seen_ns: int
    last_seen_ns: int
    windows: int       # windows whose box fused into it
    episodes: int      # episodes that supported it (what its belief counts)
    spread_m: float    # weighted mean spread of the sampled layouts' boxes around its boxes

    @property
    def confidence(self) -> float:
        """The belief that the object is there times its windows' mean score for its class and
        box: what to rank the map's objects by. Beliefs alone tie: every object supported on a
        few visits stops at max_belief, and then only the windows tell a steady chair from a
        steady guess.
        """
        return self.belief * self.box.score


@dataclass(frozen=True)
class MapUpdate:
    """What one window did to the map, by object id; `changed`: anything to save."""

    added: tuple[int, ...] = ()
    supported: tuple[int, ...] = ()  # existing objects a box of the window fused into
    weakened: tuple[int, ...] = ()   # belief lowered by a miss or a pass-through, still kept
    refuted: tuple[int, ...] = ()    # removed: belief below delete_below
    changed: bool = False


def fold_yaw(length: float, width: float, yaw: float, reference: float) -> tuple[float, float, float]:
    """The same rectangle written with its yaw nearest `reference`: (length, width, yaw).

    A box's yaw is defined only up to its footprint's symmetry: a rectangle turned by half a turn
    is the same box, and the model's heading bins give either. The arithmetic mean of 179 and -179
    degrees is 0, a box turned across, and the mean of 10 and 190 degrees turns a sofa by 90. So the
    box is first written length-first (a length-width swap is a quarter turn), then turned by
    multiples of pi towards the reference; a nearly square box (width over SQUARE_RATIO of its
    length) by multiples of pi/2, swapping its sides at each quarter turn, since which side the
    model calls its length is then a coin toss.
    """
    if width > length:
        length, width, yaw = width, length, yaw + math.pi / 2
    step = math.pi / 2 if width >= SQUARE_RATIO * length else math.pi
    turns = round(wrap_yaw(reference - yaw) / step)
    if step < math.pi and turns % 2:
        length, width = width, length
    return length, width, yaw + turns * step


class _Track:
    """The mutable state of one object: weighted sums of its boxes and its episode bookkeeping.

    Every field is saved, so a map loaded from its file goes on exactly where it stopped.
    """

    FIELDS = ('weight', 'center_sum', 'size_sum', 'yaw_cos', 'yaw_sin', 'score_sum', 'spread_sum',
              'log_odds', 'near_until_ns', 'episode_start_ns', 'episode_credited', 'passed_until_ns',
              'episode_support_ns')

    def __init__(self, track_id: int, label: str, stamp_ns: int, log_odds: float) -> None:
        self.id, self.label = track_id, label
        self.weight, self.score_sum, self.spread_sum = 0.0, 0.0, 0.0
        self.center_sum, self.size_sum = [0.0] * 3, [0.0] * 3
        self.yaw_cos = self.yaw_sin = 0.0
        self.log_odds = log_odds
        self.first_seen_ns = self.last_seen_ns = stamp_ns
        self.windows = self.episodes = 0
        self.near_until_ns: int | None = None      # the last stamp the person was within reach
        self.episode_start_ns: int | None = None   # when the current (or last) episode began
        self.episode_credited = False              # it has had its hit or miss
        self.episode_support_ns = 0                # how long its windows have given the box in it
        self.passed_until_ns: int | None = None    # the last stamp of an upright crossing
        self._row: np.ndarray | None = None        # row() until the next fuse

    @property
    def yaw(self) -> float:
        return math.atan2(self.yaw_sin, self.yaw_cos)

    def row(self) -> np.ndarray:
        """The fused box [cx, cy, cz, l, w, h, yaw] (kept until the next fuse: every window asks
        every object for it).
        """
        if self._row is None:
            self._row = np.array([*(v / self.weight for v in self.center_sum),
                                  *(v / self.weight for v in self.size_sum), self.yaw])
        return self._row

    @property
    def episode_open(self) -> bool:
        """The person has come near and the episode has had no hit or miss yet."""
        return self.near_until_ns is not None and not self.episode_credited

    def fuse(self, row: list[float], score: float, spread: float, stamp_ns: int) -> None:
        """Add one window's box [cx, cy, cz, l, w, h, yaw], weighted by its score and how little the
        samples spread around it: a confident, stable box moves the object more than a doubtful one.
        """
        weight = score * SPREAD_SCALE_M ** 2 / (SPREAD_SCALE_M ** 2 + spread ** 2)
        weight = max(weight, 1e-9)  # a box of score 0 still places an object that has no other
        reference = self.yaw if self.weight else row[6]
        length, width, yaw = fold_yaw(row[3], row[4], row[6], reference)
        self.weight += weight
        self.center_sum = [s + weight * v for s, v in zip(self.center_sum, row[:3], strict=True)]
        self.size_sum = [s + weight * v for s, v in zip(self.size_sum, (length, width, row[5]), strict=True)]
        self.yaw_cos += weight * math.cos(yaw)
        self.yaw_sin += weight * math.sin(yaw)
        self.score_sum += score
        self.spread_sum += weight * spread
        self.windows += 1
        self.last_seen_ns = max(self.last_seen_ns, stamp_ns)
        self._row = None

    def public(self) -> MapObject:
        row = self.row()
        box = Box.from_row(self.label, self.score_sum / self.windows, np.append(row[:6], wrap_angle(row[6])))
        return MapObject(self.id, self.label, box, _probability(self.log_odds), self.first_seen_ns,
                         self.last_seen_ns, self.windows, self.episodes, self.spread_sum / self.weight)

    def to_dict(self) -> dict:
        shown = self.public()
        return {'id': self.id, 'label': self.label, 'belief': round(shown.belief, 6),
                'confidence': round(shown.confidence, 6), 'box': shown.box.to_dict(),
                'first_seen_ns': self.first_seen_ns, 'last_seen_ns': self.last_seen_ns,
                'windows': self.windows, 'episodes': self.episodes, 'spread_m': round(shown.spread_m, 6),
                'fusion': {name: getattr(self, name) for name in self.FIELDS}}


class _BodyPath:
    """Where the person was in a window: the frames with a pelvis and their stamps, and, read only
    when asked for, the pelvis positions of some of those frames and how high the pelvis stood over
    the lower foot against the person's standing height. A known object looks at the newest second
    of the window alone, and the person's height matters only inside a footprint, so most windows
    read a few dozen of their 3,600 poses.
    """

    def __init__(self, window: Trajectory) -> None:
        self._joints = window.joints
        self._frames = np.flatnonzero(window.mask[:, _PELVIS])
        self.stamps = window.timestamps_ns[self._frames]

    @cached_property
    def height(self) -> np.ndarray:
        """Per frame, the pelvis height over the lower foot (NaN where no foot was seen)."""
        joints = self._joints
        lowest = np.fmin(joints[:, _FEET[0], 2], joints[:, _FEET[1], 2])
        return (joints[:, _PELVIS, 2].astype(np.float64) - lowest)[self._frames]

    @cached_property
    def standing_m(self) -> float:
        """The person's standing pelvis height: the 95th percentile of the window's heights."""
        known = self.height[np.isfinite(self.height)]
        # At least an adult's upright height: a window spent seated has no standing frames to
        # measure the person's own by, and must not take sitting for walking.
        return max(_percentile(known, 95.0) if len(known) else 0.0, UPRIGHT_PELVIS_HEIGHT)

    def visits(self, rows: np.ndarray, settings: MapSettings,
               first: int = 0) -> dict[int, tuple[np.ndarray, np.ndarray]]:
        """Per footprint (by row) the person came to from frame `first` on: the stamps of the
        frames with the pelvis within reach_m of it, and of those upright inside it (shrunk by
        pass_margin_m). Footprints out of reach of all those frames (_reachable) are left out
        before the exact test: most of a long day's objects are far from where the person was in
        the last second.
        """
        if not len(rows) or first >= len(self._frames):
            return {}
        pelvis = self._joints[self._frames[first:], _PELVIS].astype(np.float64)
        reachable = _reachable(pelvis, rows, settings.reach_m)
        if not len(reachable):
            return {}
        near, inside = self._near_and_inside(pelvis, rows[reachable], settings, first)
        stamps = self.stamps[first:]
        found = near.any(axis=0) | inside.any(axis=0)
        return {int(reachable[c]): (stamps[near[:, c]], stamps[inside[:, c]])
                for c in np.flatnonzero(found).tolist()}

    def _near_and_inside(self, pelvis: np.ndarray, rows: np.ndarray, settings: MapSettings,
                         first: int) -> tuple[np.ndarray, np.ndarray]:
        """(P, N) masks over the frames from `first` on, whose pelvis positions (P, 3) are given:
        the pelvis within reach_m of each footprint, and upright (upright_share of the standing
        height) inside the footprint shrunk by pass_margin_m. Worked on the floor plane alone, one
        (P, N) array per coordinate: geometry.points_to_box_frames' checks and 3-vectors cost more
        than the test.
        """
        dx, dy = pelvis[:, 0, None] - rows[None, :, 0], pelvis[:, 1, None] - rows[None, :, 1]
        cos, sin = np.cos(rows[:, 6]), np.sin(rows[:, 6])
        along, across = np.abs(dx * cos + dy * sin), np.abs(dy * cos - dx * sin)  # in the box frame
        half_length, half_width = rows[:, 3] / 2.0, rows[:, 4] / 2.0
        out_along, out_across = np.maximum(along - half_length, 0.0), np.maximum(across - half_width, 0.0)
        near = np.sqrt(out_along * out_along + out_across * out_across) <= settings.reach_m
        inside = ((along <= half_length - settings.pass_margin_m)
                  & (across <= half_width - settings.pass_margin_m))
        if inside.any():
            inside &= (self.height[first:] >= settings.upright_share * self.standing_m)[:, None]
        return near, inside


def _reachable(points: np.ndarray, rows: np.ndarray, reach_m: float) -> np.ndarray:
    """Indices of the rows whose footprint may lie within reach_m of some point (P, 3): those whose
    centre is within half the footprint's diagonal plus reach_m of the points' bounding box on the
    floor, one vectorised test for every row.
    """
    low, high = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    centre = rows[:, :2]
    gap = np.maximum(np.maximum(low - centre, centre - high), 0.0)
    radius = np.hypot(rows[:, 3], rows[:, 4]) / 2.0 + (reach_m + _REACH_SLACK_M)
    return np.flatnonzero((gap * gap).sum(axis=1) <= radius * radius)


def _pooled(samples: tuple[Layout, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The boxes of all sampled layouts as one (K, 7) array, with their class ids and the index of
    the sample each came from: Layout.arrays' rows in one flat pass over a window's some 80 boxes,
    without the scores or a Layout to pool them in.
    """
    boxes = [box for sample in samples for box in sample.boxes]
    rows = np.fromiter(chain.from_iterable([(*b.center, *b.size, b.yaw) for b in boxes]), np.float64)
    labels = np.array([class_index(b.label) for b in boxes], np.int64)
    return rows.reshape(-1, 7), labels, np.repeat(np.arange(len(samples)), [len(s.boxes) for s in samples])


def _percentile(values: np.ndarray, q: float) -> float:
    """np.percentile's linear-interpolation value, from a partial sort of the two order
    statistics it needs (np.percentile's own checks cost more than the sort on every window).
    """
    rank = (len(values) - 1) * q / 100.0
    low = int(math.floor(rank))
    high = min(low + 1, len(values) - 1)
    lower, upper = np.partition(values, (low, high))[[low, high]]
    return float(lower + (upper - lower) * (rank - low))


def _runs(stamps: np.ndarray, until_ns: int | None, gap_ns: int) -> list[tuple[int, int]]:
    """(first, last) stamps of the runs among the (increasing) stamps after `until_ns`, split where
    `gap_ns` passes without one: the person's separate stays near (or crossings of) an object.
    """
    if until_ns is not None and len(stamps):
        stamps = stamps[np.searchsorted(stamps, until_ns, side='right'):]
    if not len(stamps):
        return []
    ends = np.flatnonzero(np.diff(stamps) > gap_ns)
    return list(zip([int(stamps[0]), *stamps[ends + 1].tolist()], [*stamps[ends].tolist(), int(stamps[-1])],
                    strict=True))


class _TrackIndex:
    """The tracks in id order with, as arrays, their fused boxes (M, 7), class ids and whether an
    episode is open: what every window matches its boxes and the person's path against. Kept
    between windows and mended for the few tracks a window changes, since building it is a Python
    pass over every track.
    """

    def __init__(self, tracks: list[_Track]) -> None:
        self.tracks = tracks
        self.rows = np.array([t.row() for t in tracks]).reshape(-1, 7)
        self.labels = np.array([class_index(t.label) for t in tracks], dtype=np.int64)
        self.open = np.array([t.episode_open for t in tracks], bool)

    def mend(self, k: int) -> None:
        """Take in what a window did to track k: its fused box and its episode."""
        track = self.tracks[k]
        self.rows[k] = track.row()
        self.open[k] = track.episode_open


class SceneMap:
    """Tracked objects of one frame, updated window by window; see the module docstring."""

    def __init__(self, settings: MapSettings | None = None) -> None:
        self.settings = settings or MapSettings()
        self._tracks: dict[int, _Track] = {}
        self._next_id = 0
        self.frame_id: str | None = None   # fixed by the first window (or the loaded file)
        self.stamp_ns = 0                  # the newest window stamp taken in
        self._index: _TrackIndex | None = None  # see _known()

    def __len__(self) -> int:
        return len(self._tracks)

    def objects(self) -> tuple[MapObject, ...]:
        """Every object, by id."""
        return tuple(self._tracks[i].public() for i in sorted(self._tracks))

    def shown(self) -> tuple[MapObject, ...]:
        """The objects believed enough to publish (belief at least publish_above), by id."""
        least = _logit(self.settings.publish_above)
        return tuple(self._tracks[i].public() for i in sorted(self._tracks)
                     if self._tracks[i].log_odds >= least)

    def clear(self) -> tuple[int, ...]:
        """Forget every object; ids are never given again, so consumers never mistake a new one
        for an old one. Returns the ids removed.
        """
        removed = tuple(sorted(self._tracks))
        self._tracks.clear()
        self._index = None
        self.frame_id = None
        return removed

    # ---- update ------------------------------------------------------------------------------------
    def update(self, prediction: Prediction, window: Trajectory) -> MapUpdate:
        """Take one window's prediction (its ML layout; its samples give each box's spread) and the
        window's poses (where the person went) in; a MapError when the window is in another frame.
        """
        if self.frame_id is not None and window.frame_id != self.frame_id:
            raise MapError(f'a window in frame {window.frame_id!r} cannot update the scene map of frame '
                           f'{self.frame_id!r}: clear the map (~/clear_map) to start one in the new frame')
        settings = self.settings
        stamp = int(window.timestamps_ns[-1])
        rows, labels, scores = prediction.ml.arrays()
        spreads = self._spreads(prediction, rows, labels)
        index = self._known()
        self._index = None  # kept again once mended at the end: a failed window leaves none stale
        order, seen = self._candidates(rows, labels, index.rows, index.labels)
        assigned: dict[int, int] = {}  # track position -> box index
        taken: set[int] = set()
        for i, j in order:
            if i not in taken and j not in assigned:
                assigned[j] = i
                taken.add(i)
        tracks = list(index.tracks)
        added = []
        for i in range(len(rows)):
            if i in taken:
                continue
            track = _Track(self._next_id, prediction.ml.boxes[i].label, stamp, _logit(settings.initial))
            self._next_id += 1
            self._tracks[track.id] = track
            assigned[len(tracks)] = i
            tracks.append(track)
            added.append(track.id)
        # Known objects have seen the poses of earlier windows already: only the newer ones are
        # evidence for them (and cost nothing twice); a new object looks at its whole window.
        path = _BodyPath(window)
        fresh = int(np.searchsorted(path.stamps, self.stamp_ns, side='right'))
        visits = path.visits(index.rows, settings, fresh)
        if added:
            born = rows[[assigned[k] for k in range(len(index.tracks), len(tracks))]]
            visits.update({len(index.tracks) + b: v for b, v in path.visits(born, settings).items()})
        no_stamps = path.stamps[:0]
        # What this window adds to a box's support: the time since the window before (at most
        # revisit_s, a gap in the stream; nothing for a map's first window).
        period = (min(max(stamp - self.stamp_ns, 0), round(settings.revisit_s * _NS_PER_S))
                  if self.stamp_ns else 0)
        box_rows, box_scores = rows.tolist(), scores.tolist()
        supported, weakened = [], []
        changed = bool(added)
        # Only an object with a box, the person near or inside, or an episode to close can change.
        active = sorted({*assigned, *visits, *np.flatnonzero(index.open).tolist()})
        for k in active:
            track = tracks[k]
            before = (track.log_odds, track.near_until_ns, track.passed_until_ns, track.episode_credited)
            matched = k in assigned
            if matched:
                i = assigned[k]
                track.fuse(box_rows[i], box_scores[i], spreads[i], stamp)
                if track.id not in added:
                    supported.append(track.id)
            near, inside = visits.get(k, (no_stamps, no_stamps))
            self._visit(track, near, stamp, period, matched, k in seen)
            self._crossing(track, inside)
            if track.log_odds < before[0]:
                weakened.append(track.id)
            changed |= matched or before != (track.log_odds, track.near_until_ns,
                                             track.passed_until_ns, track.episode_credited)
        least = _logit(settings.delete_below)
        refuted = tuple(t.id for t in tracks if t.log_odds < least)
        for track_id in refuted:
            del self._tracks[track_id]
        if not added and not refuted:  # else the next window builds the index afresh
            for k in active:
                index.mend(k)
            self._index = index
        self.frame_id = window.frame_id if self._tracks or self.frame_id else None
        self.stamp_ns = max(self.stamp_ns, stamp)
        return MapUpdate(tuple(added), tuple(supported), tuple(i for i in weakened if i not in refuted),
                         refuted, changed)

    def _known(self) -> _TrackIndex:
        """The index of the tracks, built when none is kept (a new, cleared or loaded map, or
        objects added or removed by the last window).
        """
        if self._index is None:
            self._index = _TrackIndex([self._tracks[i] for i in sorted(self._tracks)])
        return self._index

    def _candidates(self, rows: np.ndarray, labels: np.ndarray, known: np.ndarray,
                    known_labels: np.ndarray) -> tuple[list[tuple[int, int]], set[int]]:
        """The (box index, known index) pairs that may be one object (same class; IoU at least
        match_iou or centres within match_distance_m on the floor), best first: IoU, then
        distance; and the known objects in them (a box of the window could be theirs).
        """
        i, j, iou, distance = self._pairs(rows, labels, known, known_labels, rank=True)
        order = np.lexsort((distance, -np.where(np.isnan(iou), -1.0, iou)))
        return list(zip(i[order].tolist(), j[order].tolist(), strict=True)), set(j.tolist())

    def _pairs(self, rows: np.ndarray, labels: np.ndarray, known: np.ndarray, known_labels: np.ndarray,
               rank: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The matching pairs (box index, known index, IoU, floor distance of the centres).

        Only pairs of one class whose centres are close, or near enough for their footprints'
        circumscribed circles to meet, can match; the exact IoU (a polygon clip each) is taken for
        those few alone, so an update costs numpy passes over all pairs and little more. The IoU
        is taken only where it decides the match (centres beyond match_distance_m) or, with
        `rank`, where it orders the greedy assignment: a pair that shares neither its box nor its
        object with another pair is assigned wherever it stands in the order. NaN elsewhere.
        """
        if not len(rows) or not len(known):
            empty = np.zeros(0, np.int64)
            return empty, empty, np.zeros(0), np.zeros(0)
        distance = floor_distances(rows, known)
        reach = np.hypot(rows[:, 3], rows[:, 4])[:, None] / 2 + np.hypot(known[:, 3], known[:, 4])[None] / 2
        near = distance <= self.settings.match_distance_m
        i, j = np.nonzero((labels[:, None] == known_labels[None]) & (near | (distance < reach)))
        close = near[i, j]
        exact = ~close
        if rank:
            exact |= np.bincount(i, minlength=len(rows))[i] > 1
            exact |= np.bincount(j, minlength=len(known))[j] > 1
        iou = np.full(len(i), np.nan)
        if exact.any():  # mostly none: every pair is close, and matches
            iou[exact] = pair_iou(rows[i[exact]], known[j[exact]])
            keep = close | (iou >= self.settings.match_iou)
            i, j, iou = i[keep], j[keep], iou[keep]
        return i, j, iou, distance[i, j]

    def _spreads(self, prediction: Prediction, rows: np.ndarray, labels: np.ndarray) -> list[float]:
        """Per ML box, the RMS centre distance of its nearest match in each sampled layout (a
        sample with none counts match_distance_m); 0 without samples. All samples are matched in
        one pass over their boxes together.
        """
        if not prediction.samples or not len(rows):
            return [0.0] * len(rows)
        sample_rows, sample_labels, owner = _pooled(prediction.samples)
        i, j, _, _ = self._pairs(rows, labels, sample_rows, sample_labels, rank=False)
        best = np.full((len(rows), len(prediction.samples)), np.inf)
        np.minimum.at(best, (i, owner[j]), np.linalg.norm(rows[i, :3] - sample_rows[j, :3], axis=-1))
        nearest = np.where(best < np.inf, best, self.settings.match_distance_m)
        return np.sqrt((nearest ** 2).mean(axis=1)).tolist()

    def _visit(self, track: _Track, near: np.ndarray, stamp: int, period: int, matched: bool,
               seen: bool) -> None:
        """The episode bookkeeping of one window: a hit, once per episode, when its windows have
        given a box for support_s (this one adding `period`, ns); a miss when the episode is over
        (the person away revisit_s) without that.
        """
        settings = self.settings
        gap_ns = round(settings.revisit_s * _NS_PER_S)
        for first, last in _runs(near, track.near_until_ns, gap_ns):
            if track.near_until_ns is None or first - track.near_until_ns > gap_ns:
                self._close_episode(track)
                track.episode_start_ns, track.episode_credited = first, False
                track.episode_support_ns = 0
            track.near_until_ns = last
        # A box with the person never within reach (reach_m below the decoder's root margin) is
        # support once, near its object's birth; later ones wait for an episode to credit.
        near_ever = track.near_until_ns is not None
        had_hit = track.episode_credited and track.episode_support_ns >= round(settings.support_s * _NS_PER_S)
        if matched and (had_hit or not track.episode_credited) and (near_ever or not track.episodes):
            before = self._hits(track.episode_support_ns) if had_hit else 0.0
            track.episode_support_ns += period
            gained = self._hits(track.episode_support_ns) - before
            if gained > 0.0:
                track.log_odds = min(track.log_odds + gained * _logit(settings.hit),
                                     _logit(settings.max_belief))
                track.episodes += not had_hit
                track.episode_credited = near_ever
        elif not seen and track.near_until_ns is not None and stamp - track.near_until_ns >= gap_ns:
            self._close_episode(track)

    def _hits(self, support_ns: int) -> float:
        """How many hits an episode's support is worth: none below support_s, one at it, and one
        more at each doubling of support_s + support: a box the windows keep giving through a long
        stay is better evidence than one that just passed, but its windows overlap, so not in
        proportion.
        """
        support_s = self.settings.support_s
        if support_ns < round(support_s * _NS_PER_S):
            return 0.0
        return 1.0 if support_s == 0.0 else math.log2(1.0 + support_ns / _NS_PER_S / support_s)

    def _close_episode(self, track: _Track) -> None:
        """An episode without a box ends in a miss if the person stayed dwell_s within reach."""
        if track.episode_credited or track.near_until_ns is None or track.episode_start_ns is None:
            return
        if track.near_until_ns - track.episode_start_ns >= round(self.settings.dwell_s * _NS_PER_S):
            track.log_odds += _logit(self.settings.miss)
        track.episode_credited = True

    def _crossing(self, track: _Track, inside: np.ndarray) -> None:
        """An upright crossing of the footprint, once per crossing: the object is not there."""
        gap_ns = round(self.settings.revisit_s * _NS_PER_S)
        for first, last in _runs(inside, track.passed_until_ns, gap_ns):
            if track.passed_until_ns is None or first - track.passed_until_ns > gap_ns:
                track.log_odds += _logit(self.settings.pass_through)
            track.passed_until_ns = last

    # ---- persistence ---------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The map's JSON form (docs/ARCHITECTURE.md §4.7): readable objects and their exact state."""
        return {'format': MAP_FORMAT, 'format_version': MAP_FORMAT_VERSION, 'classes': list(CLASSES),
                'frame_id': self.frame_id, 'stamp_ns': self.stamp_ns, 'next_id': self._next_id,
                'objects': [self._tracks[i].to_dict() for i in sorted(self._tracks)]}

    @classmethod
    def from_dict(cls, data: Mapping, settings: MapSettings | None = None,
                  source: str = 'scene map') -> 'SceneMap':
        """Rebuild a map from to_dict's form; a MapError names what is wrong."""
        def fail(why: str) -> MapError:
            return MapError(f'{source}: {why}')

        if not isinstance(data, Mapping) or data.get('format') != MAP_FORMAT \
                or data.get('format_version') != MAP_FORMAT_VERSION:
            raise fail(f'not a {MAP_FORMAT} v{MAP_FORMAT_VERSION} map')
        if data.get('classes') != list(CLASSES):
            raise fail('the map was made with another class list')
        scene = cls(settings)
        frame, next_id = data.get('frame_id'), data.get('next_id')
        if frame is not None and (not isinstance(frame, str) or not frame):
            raise fail(f'frame_id must be a non-empty string or null, got {frame!r}')
        if not is_integer(next_id) or next_id < 0 or not is_integer(data.get('stamp_ns')):
            raise fail('next_id and stamp_ns must be non-negative integers')
        objects = data.get('objects')
        if not isinstance(objects, list):
            raise fail('"objects" must be a list')
        for n, item in enumerate(objects):
            try:
                track = _track_from_dict(item)
            except (KeyError, TypeError, ValueError) as error:
                raise fail(f'object {n}: {error}') from None
            if track.id in scene._tracks or track.id >= next_id:
                raise fail(f'object {n}: id {track.id} repeats or is not below next_id {next_id}')
            scene._tracks[track.id] = track
        if objects and frame is None:
            raise fail('a map with objects needs a frame_id')
        scene.frame_id, scene._next_id, scene.stamp_ns = frame, next_id, data['stamp_ns']
        return scene

    def save(self, path: str | Path) -> None:
        """Write the map atomically (a temporary sibling, synced, then renamed over `path`), so a
        crash at any moment leaves the previous file or the new one, never half of one.
        """
        text = json.dumps(self.to_dict(), indent=1) + '\n'
        with atomic_output(path) as tmp, open(tmp, 'w') as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())

    @classmethod
    def load(cls, path: str | Path, settings: MapSettings | None = None) -> 'SceneMap':
        """A map saved by save(); a MapError (one line) when the file cannot be one."""
        try:
            data = read_versioned_json(Path(path), MAP_FORMAT, MAP_FORMAT_VERSION)
        except OSError as error:
            raise MapError(f'cannot read the scene map {path}: {error.strerror}') from None
        except ValueError as error:
            raise MapError(f'cannot load the scene map: {error}') from None
        return cls.from_dict(data, settings, source=f'scene map {path}')


def _track_from_dict(item: Mapping) -> _Track:
    """One object of the JSON form; KeyError, TypeError or ValueError say what is malformed."""
    if not isinstance(item, Mapping):
        raise TypeError(f'expected an object, got {type(item).__name__}')
    track_id, label = item['id'], item['label']
    require_count(track_id, 'id', minimum=0)
    class_index(label)
    state = item['fusion']
    track = _Track(track_id, label, 0, 0.0)
    for name in ('first_seen_ns', 'last_seen_ns', 'windows', 'episodes'):
        require_count(item[name], name, minimum=0)
        setattr(track, name, item[name])
    for name in _Track.FIELDS:
        # A map saved before episodes counted their support has none in its open episodes.
        value = state.get(name, 0) if name == 'episode_support_ns' else state[name]
        if name == 'episode_support_ns':
            require_count(value, name, minimum=0)
        elif name in ('center_sum', 'size_sum'):
            if not isinstance(value, list) or len(value) != 3:
                raise ValueError(f'{name} must be 3 numbers, got {value!r}')
            value = [_finite(v, name) for v in value]
        elif name == 'episode_credited':
            if not isinstance(value, bool):
                raise ValueError(f'{name} must be true or false, got {value!r}')
        elif name.endswith('_ns'):
            if value is not None and not is_integer(value):
                raise ValueError(f'{name} must be an integer or null, got {value!r}')
        else:
            value = _finite(value, name)
        setattr(track, name, value)
    if track.weight <= 0 or track.windows < 1:
        raise ValueError('an object needs a positive weight and at least one window')
    return track


def _finite(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ValueError(f'{name} must be a finite number, got {value!r}')
    return float(value)
