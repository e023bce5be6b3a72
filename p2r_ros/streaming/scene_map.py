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
the belief once: a hit when a window gives a matching box during it, or a miss when none did by the
time the person has been away `revisit_s` (and only if they stayed `dwell_s`: walking past gives
the model nothing to see, a real chair included). Walking upright through the footprint is a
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
from pathlib import Path

import numpy as np

from p2r_ros.core.classes import CLASSES, class_index
from p2r_ros.core.files import atomic_output, read_versioned_json
from p2r_ros.core.geometry import pair_iou, points_to_box_frames, wrap_angle
from p2r_ros.core.layout import Box, Layout, Prediction
from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.streaming.errors import MapError

MAP_FORMAT = 'p2r_ros.scene_map'
MAP_FORMAT_VERSION = 1
# A box no wider than this share of its length is treated as square when yaws are fused.
SQUARE_RATIO = 0.9
# Sample spread at which a window's box counts half: about the centre error of a good box.
SPREAD_SCALE_M = 0.1
# The least standing pelvis height over the feet: a window spent seated has no standing frames to
# measure the person's own by, and must not take sitting for walking.
LEAST_STANDING_PELVIS_M = 0.7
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

    miss and dwell_s are set by bench/scene_map_eval.py on three 20-minute house walks
    (docs/SCENE_MAP.md): the model misses most real objects in most windows (a window's layout
    finds about a third of what was used in it), so a miss is weak evidence. At miss 0.4 after a
    5 s stay the map showed 35 % of the used objects at mAP@0.25 0.27; at 0.45 after a 10 s stay
    40 % at 0.30, with no duplicates and no id switches either way. A stronger miss (0.3) lost
    true objects faster than phantoms (recall 0.24).
    """

    match_iou: float = 0.1         # oriented IoU at which a box is the same object
    match_distance_m: float = 0.5  # or centres this close on the floor (small boxes jitter off IoU)
    reach_m: float = 1.0           # the person this close to a footprint could have used the object
    revisit_s: float = 10.0        # away this long, the next approach is a new episode
    dwell_s: float = 10.0          # an episode this short without a box is walking past, no miss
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
        for name in ('match_iou', 'match_distance_m', 'reach_m', 'revisit_s', 'dwell_s',
                     'pass_margin_m', 'upright_share', 'hit', 'miss', 'pass_through', 'initial',
                     'delete_below', 'publish_above', 'max_belief'):
            _finite(getattr(self, name), f'map setting {name}')
        if not 0.0 < self.match_iou <= 1.0:
            raise ValueError(f'match_iou must be in (0, 1], got {self.match_iou}')
        for name in ('match_distance_m', 'reach_m', 'dwell_s', 'pass_margin_m'):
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
    turns = round(float(wrap_angle(reference - yaw)) / step)
    if step < math.pi and turns % 2:
        length, width = width, length
    return length, width, yaw + turns * step


class _Track:
    """The mutable state of one object: weighted sums of its boxes and its episode bookkeeping.

    Every field is saved, so a map loaded from its file goes on exactly where it stopped.
    """

    FIELDS = ('weight', 'center_sum', 'size_sum', 'yaw_cos', 'yaw_sin', 'score_sum', 'spread_sum',
              'log_odds', 'near_until_ns', 'episode_start_ns', 'episode_credited', 'passed_until_ns')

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

    def fuse(self, row: np.ndarray, score: float, spread: float, stamp_ns: int) -> None:
        """Add one window's box, weighted by its score and how little the samples spread around it:
        a confident, stable box moves the object more than a doubtful one.
        """
        weight = score * SPREAD_SCALE_M ** 2 / (SPREAD_SCALE_M ** 2 + spread ** 2)
        weight = max(weight, 1e-9)  # a box of score 0 still places an object that has no other
        reference = self.yaw if self.weight else float(row[6])
        length, width, yaw = fold_yaw(float(row[3]), float(row[4]), float(row[6]), reference)
        self.weight += weight
        self.center_sum = [s + weight * float(v) for s, v in zip(self.center_sum, row[:3], strict=True)]
        self.size_sum = [s + weight * v for s, v in zip(self.size_sum, (length, width, float(row[5])),
                                                        strict=True)]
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
                'box': shown.box.to_dict(), 'first_seen_ns': self.first_seen_ns,
                'last_seen_ns': self.last_seen_ns, 'windows': self.windows, 'episodes': self.episodes,
                'spread_m': round(shown.spread_m, 6),
                'fusion': {name: getattr(self, name) for name in self.FIELDS}}


class _BodyPath:
    """Where the person was in a window: pelvis positions, their stamps, and how high the pelvis
    stood over the lower foot (NaN where no foot was seen), against the person's standing height.
    """

    def __init__(self, window: Trajectory) -> None:
        present = window.mask[:, _PELVIS]
        self.stamps = window.timestamps_ns[present]
        self.pelvis = window.joints[present, _PELVIS].astype(np.float64)  # 3 of 22 joints read
        feet = window.joints[:, _FEET, 2][present].astype(np.float64)
        self.height = self.pelvis[:, 2] - np.fmin(feet[:, 0], feet[:, 1])  # NaN: no foot seen
        known = self.height[np.isfinite(self.height)]
        self.standing_m = max(_percentile(known, 95.0) if len(known) else 0.0, LEAST_STANDING_PELVIS_M)

    def near_and_inside(self, rows: np.ndarray, settings: MapSettings,
                        first: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(P - first, N) masks over the frames from `first` on: the pelvis within reach_m of each
        footprint, and upright (upright_share of the standing height) inside the footprint shrunk
        by pass_margin_m.
        """
        pelvis = self.pelvis[first:]
        if not len(pelvis) or not len(rows):
            empty = np.zeros((len(pelvis), len(rows)), bool)
            return empty, empty
        local = np.abs(points_to_box_frames(pelvis, rows)[..., :2])
        half = rows[None, :, 3:5] / 2.0
        near = np.linalg.norm(np.maximum(local - half, 0.0), axis=-1) <= settings.reach_m
        upright = self.height[first:] >= settings.upright_share * self.standing_m
        inside = (local <= half - settings.pass_margin_m).all(axis=-1) & upright[:, None]
        return near, inside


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
    """(first, last) stamps of the runs among the stamps after `until_ns`, split where `gap_ns`
    passes without one: the person's separate stays near (or crossings of) an object.
    """
    fresh = stamps if until_ns is None else stamps[stamps > until_ns]
    if not len(fresh):
        return []
    cuts = np.flatnonzero(np.diff(fresh) > gap_ns) + 1
    return [(int(run[0]), int(run[-1])) for run in np.split(fresh, cuts)]


class SceneMap:
    """Tracked objects of one frame, updated window by window; see the module docstring."""

    def __init__(self, settings: MapSettings | None = None) -> None:
        self.settings = settings or MapSettings()
        self._tracks: dict[int, _Track] = {}
        self._next_id = 0
        self.frame_id: str | None = None   # fixed by the first window (or the loaded file)
        self.stamp_ns = 0                  # the newest window stamp taken in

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
        tracks = [self._tracks[i] for i in sorted(self._tracks)]
        known = np.array([t.row() for t in tracks]).reshape(-1, 7)
        ok, order = self._candidates(rows, labels, known, np.array([class_index(t.label) for t in tracks],
                                                                    dtype=np.int64))
        assigned: dict[int, int] = {}  # track position -> box index
        taken: set[int] = set()
        for i, j in order:
            if i not in taken and j not in assigned:
                assigned[j] = i
                taken.add(i)
        added = []
        for i in range(len(rows)):
            if i in taken:
                continue
            track = _Track(self._next_id, prediction.ml.boxes[i].label, stamp, _logit(settings.initial))
            self._next_id += 1
            tracks.append(track)
            assigned[len(tracks) - 1] = i
            added.append(track.id)
        seen = ok.any(axis=0) if ok.size else np.zeros(len(known), bool)
        # Known objects have seen the poses of earlier windows already: only the newer ones are
        # evidence for them (and cost nothing twice); a new object looks at its whole window.
        path = _BodyPath(window)
        fresh = int(np.searchsorted(path.stamps, self.stamp_ns, side='right'))
        near, inside = path.near_and_inside(known, settings, fresh)
        born = rows[[assigned[k] for k in range(len(known), len(tracks))]].reshape(-1, 7)
        born_near, born_inside = path.near_and_inside(born, settings)
        supported, weakened = [], []
        changed = bool(added)
        # Only an object with a box, the person near or inside, or an episode to close can change.
        active = near.any(axis=0) | inside.any(axis=0) | np.array(
            [k in assigned or (t.near_until_ns is not None and not t.episode_credited)
             for k, t in enumerate(tracks[:len(known)])], bool).reshape(-1)
        for k in [*np.flatnonzero(active).tolist(), *range(len(known), len(tracks))]:
            track = tracks[k]
            before = (track.log_odds, track.near_until_ns, track.passed_until_ns, track.episode_credited)
            if k in assigned:
                i = assigned[k]
                track.fuse(rows[i], float(scores[i]), spreads[i], stamp)
                if track.id not in added:
                    supported.append(track.id)
            if k < len(known):
                stamps, near_k, inside_k = path.stamps[fresh:], near[:, k], inside[:, k]
            else:
                b = k - len(known)
                stamps, near_k, inside_k = path.stamps, born_near[:, b], born_inside[:, b]
            self._visit(track, stamps[near_k], stamp, k in assigned, bool(k < len(seen) and seen[k]))
            self._crossing(track, stamps[inside_k])
            if track.log_odds < before[0]:
                weakened.append(track.id)
            changed |= k in assigned or before != (track.log_odds, track.near_until_ns,
                                                   track.passed_until_ns, track.episode_credited)
            self._tracks[track.id] = track
        least = _logit(settings.delete_below)
        refuted = tuple(t.id for t in tracks if t.log_odds < least)
        for track_id in refuted:
            del self._tracks[track_id]
        self.frame_id = window.frame_id if self._tracks or self.frame_id else None
        self.stamp_ns = max(self.stamp_ns, stamp)
        return MapUpdate(tuple(added), tuple(supported), tuple(i for i in weakened if i not in refuted),
                         refuted, changed)

    def _candidates(self, rows: np.ndarray, labels: np.ndarray, known: np.ndarray,
                    known_labels: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int]]]:
        """(N, M) which boxes may be which objects (same class; IoU at least match_iou or centres
        within match_distance_m on the floor), and those pairs best first: IoU, then distance.
        """
        i, j, iou, distance = self._pairs(rows, labels, known, known_labels, rank=True)
        ok = np.zeros((len(rows), len(known)), bool)
        ok[i, j] = True
        order = np.lexsort((distance, -np.where(np.isnan(iou), -1.0, iou)))
        return ok, [(int(i[k]), int(j[k])) for k in order]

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
        distance = np.linalg.norm(rows[:, None, :2] - known[None, :, :2], axis=-1)
        reach = np.hypot(rows[:, 3], rows[:, 4])[:, None] / 2 + np.hypot(known[:, 3], known[:, 4])[None] / 2
        near = distance <= self.settings.match_distance_m
        i, j = np.nonzero((labels[:, None] == known_labels[None]) & (near | (distance < reach)))
        close = near[i, j]
        exact = ~close
        if rank:
            exact |= np.bincount(i, minlength=len(rows))[i] > 1
            exact |= np.bincount(j, minlength=len(known))[j] > 1
        iou = np.full(len(i), np.nan)
        iou[exact] = pair_iou(rows[i[exact]], known[j[exact]])
        keep = close | (iou >= self.settings.match_iou)
        return i[keep], j[keep], iou[keep], distance[i[keep], j[keep]]

    def _spreads(self, prediction: Prediction, rows: np.ndarray, labels: np.ndarray) -> list[float]:
        """Per ML box, the RMS centre distance of its nearest match in each sampled layout (a
        sample with none counts match_distance_m); 0 without samples. All samples are matched in
        one pass over their boxes together.
        """
        if not prediction.samples or not len(rows):
            return [0.0] * len(rows)
        pooled = Layout(tuple(box for sample in prediction.samples for box in sample.boxes))
        sample_rows, sample_labels, _ = pooled.arrays()
        owner = np.repeat(np.arange(len(prediction.samples)), [len(s.boxes) for s in prediction.samples])
        i, j, _, _ = self._pairs(rows, labels, sample_rows, sample_labels, rank=False)
        nearest = np.full((len(rows), len(prediction.samples)), self.settings.match_distance_m)
        matched = np.zeros_like(nearest, bool)
        distance = np.linalg.norm(rows[i, :3] - sample_rows[j, :3], axis=-1)
        best = np.full_like(nearest, np.inf)
        np.minimum.at(best, (i, owner[j]), distance)
        matched[i, owner[j]] = True
        nearest[matched] = best[matched]
        return np.sqrt((nearest ** 2).mean(axis=1)).tolist()

    def _visit(self, track: _Track, near: np.ndarray, stamp: int, matched: bool, seen: bool) -> None:
        """The episode bookkeeping of one window: a hit, once per episode, when a box matched; a
        miss when the episode is over (the person away revisit_s) with no box in it.
        """
        settings = self.settings
        gap_ns = round(settings.revisit_s * _NS_PER_S)
        for first, last in _runs(near, track.near_until_ns, gap_ns):
            if track.near_until_ns is None or first - track.near_until_ns > gap_ns:
                self._close_episode(track)
                track.episode_start_ns, track.episode_credited = first, False
            track.near_until_ns = last
        # A box with the person never within reach (reach_m below the decoder's root margin) is
        # support once, at its object's birth; later ones wait for an episode to credit.
        near_ever = track.near_until_ns is not None
        if matched and not track.episode_credited and (near_ever or not track.episodes):
            track.log_odds = min(track.log_odds + _logit(settings.hit), _logit(settings.max_belief))
            track.episodes += 1
            track.episode_credited = near_ever
        elif not seen and track.near_until_ns is not None and stamp - track.near_until_ns >= gap_ns:
            self._close_episode(track)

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
        if not _is_int(next_id) or next_id < 0 or not _is_int(data.get('stamp_ns')):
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


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _track_from_dict(item: Mapping) -> _Track:
    """One object of the JSON form; KeyError, TypeError or ValueError say what is malformed."""
    if not isinstance(item, Mapping):
        raise TypeError(f'expected an object, got {type(item).__name__}')
    track_id, label = item['id'], item['label']
    if not _is_int(track_id) or track_id < 0:
        raise ValueError(f'id must be a non-negative integer, got {track_id!r}')
    class_index(label)
    state = item['fusion']
    track = _Track(track_id, label, 0, 0.0)
    for name in ('first_seen_ns', 'last_seen_ns', 'windows', 'episodes'):
        if not _is_int(item[name]) or item[name] < 0:
            raise ValueError(f'{name} must be a non-negative integer, got {item[name]!r}')
        setattr(track, name, item[name])
    for name in _Track.FIELDS:
        value = state[name]
        if name in ('center_sum', 'size_sum'):
            if not isinstance(value, list) or len(value) != 3:
                raise ValueError(f'{name} must be 3 numbers, got {value!r}')
            value = [_finite(v, name) for v in value]
        elif name == 'episode_credited':
            if not isinstance(value, bool):
                raise ValueError(f'{name} must be true or false, got {value!r}')
        elif name.endswith('_ns'):
            if value is not None and not _is_int(value):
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
