"""The streaming buffer of one person's canonical poses, ordered and bounded by capture time.

Sources publish at up to 240 Hz for minutes and their stamps are not always well behaved: bags loop,
drivers restart, transports reorder or repeat messages, and a tracker that loses the person resumes
seconds later somewhere else. The window keeps only a strictly increasing run of stamps in one
frame, says for every frame offered what became of it, and clears itself where bridging the
contents to the new frame would describe motion that never happened. Storage is a preallocated
ring, so a push costs the same whatever the window holds.

Thinning keeps one frame per min_spacing_s, but the window always ends at the newest frame
offered: the latest thinned frame stands in as the last row until the next kept frame replaces it.
Without that stand-in a layout computed at 240 Hz input with 30 Hz storage would describe, and be
stamped with, a pose up to 33 ms old.

Time thresholds are compared in whole nanoseconds (the stamps' own resolution), so a spacing that
is exactly the threshold is decided exactly, not by float rounding.
"""

import enum
from dataclasses import dataclass

import numpy as np

from p2r_ros.core.skeleton import JOINT_NAMES, NUM_JOINTS
from p2r_ros.core.trajectory import Trajectory

_NS_PER_S = 1_000_000_000
COUNTER_KEYS: tuple[str, ...] = ('accepted', 'thinned', 'duplicate', 'out_of_order',
                                 'reset_frame_change', 'reset_time_jump', 'reset_gap')


class Admission(enum.Enum):
    """What became of one offered frame."""

    ACCEPTED = 'accepted'          # stored
    THINNED = 'thinned'            # closer than min_spacing_s to the previous kept frame: the
                                   # window's last row only until a newer frame arrives
    DUPLICATE = 'duplicate'        # same stamp as the newest frame in the window
    OUT_OF_ORDER = 'out_of_order'  # older than the newest frame in the window, by at most jump_back_s


@dataclass(frozen=True)
class PushResult:
    """The admission of one frame, and why the window was cleared before storing it (or None).

    reset is 'frame_change' (another frame_id), 'time_jump' (older than the newest by more than
    jump_back_s: a bag loop or a restarted source) or 'gap' (newer than the newest by more than
    max_gap_s: bridging it would invent a straight walk).
    """

    admission: Admission
    reset: str | None = None


def _seconds_to_ns(value: float, name: str, positive: bool) -> int:
    try:
        seconds = float(value)
    except (TypeError, ValueError):
        raise ValueError(f'{name} must be a number of seconds, got {value!r}') from None
    if not np.isfinite(seconds) or seconds < 0 or (positive and seconds == 0):
        bound = '> 0' if positive else '>= 0'
        raise ValueError(f'{name} must be finite and {bound}, got {value!r}')
    return round(seconds * _NS_PER_S)


class PoseWindow:
    """The newest duration_s (and at most max_frames) of one person's poses, oldest first."""

    def __init__(self, duration_s: float, max_frames: int, min_spacing_s: float = 0.0,
                 max_gap_s: float = 5.0, jump_back_s: float = 2.0) -> None:
        self._duration_ns = _seconds_to_ns(duration_s, 'duration_s', positive=True)
        self._min_spacing_ns = _seconds_to_ns(min_spacing_s, 'min_spacing_s', positive=False)
        self._max_gap_ns = _seconds_to_ns(max_gap_s, 'max_gap_s', positive=True)
        self._jump_back_ns = _seconds_to_ns(jump_back_s, 'jump_back_s', positive=False)
        if self._min_spacing_ns > self._duration_ns:
            # Every stored frame would push the previous one out: never two frames to infer on.
            raise ValueError(f'min_spacing_s ({min_spacing_s}) must not exceed duration_s ({duration_s})')
        if isinstance(max_frames, bool) or not isinstance(max_frames, int | np.integer):
            raise ValueError(f'max_frames must be an integer, got {max_frames!r}')
        if max_frames < 2:
            raise ValueError(f'max_frames must be >= 2 (a trajectory needs two frames), got {max_frames}')
        capacity = int(max_frames)
        self._joints = np.empty((capacity, NUM_JOINTS, 3), dtype=np.float32)
        self._mask = np.empty((capacity, NUM_JOINTS), dtype=bool)
        self._stamps = np.empty(capacity, dtype=np.int64)
        self._head = 0    # slot of the oldest stored frame
        self._count = 0
        self._frame_id: str | None = None
        self._since_mark = 0
        self._stand_in = False  # the newest row is a thinned frame, not a kept one
        self._counters = dict.fromkeys(COUNTER_KEYS, 0)

    def __len__(self) -> int:
        return self._count

    @property
    def frame_id(self) -> str | None:
        """The frame of the stored poses; None when empty."""
        return self._frame_id

    @property
    def newest_stamp_ns(self) -> int | None:
        """Stamp of the newest frame in the window (kept or standing in); None when empty."""
        return int(self._stamps[self._slot(self._count - 1)]) if self._count else None

    def _newest_kept_stamp_ns(self) -> int:
        """Stamp of the newest kept frame: what thinning measures the spacing from."""
        return int(self._stamps[self._slot(self._count - 2 if self._stand_in else self._count - 1)])

    @property
    def span_s(self) -> float:
        """Seconds from the oldest to the newest stored frame (0.0 below two frames)."""
        if self._count < 2:
            return 0.0
        return (self.newest_stamp_ns - int(self._stamps[self._head])) / _NS_PER_S

    @property
    def frames_since_mark(self) -> int:
        """Frames accepted since the last mark() or clear() (a reset clears, so it counts too)."""
        return self._since_mark

    @property
    def counters(self) -> dict[str, int]:
        """A copy of the totals since construction; clear() and resets do not zero them."""
        return dict(self._counters)

    def clear(self) -> None:
        """Forget every stored frame (e.g. on a clock jump reported by ROS)."""
        self._head = 0
        self._count = 0
        self._frame_id = None
        self._since_mark = 0
        self._stand_in = False

    def mark(self) -> None:
        """Note that the caller ran inference on the current contents."""
        self._since_mark = 0

    def push(self, stamp_ns: int, joints: np.ndarray, mask: np.ndarray, frame_id: str) -> PushResult:
        """Offer one frame: joints (22, 3) (NaN where missing), mask (22,) bool, in frame_id.

        Order of decisions against the newest frame in the window (kept or standing in):
        duplicate or out of order (dropped), time jump or gap (cleared, then stored), another
        frame_id (cleared, then stored), thinning (measured from the newest kept frame). An empty
        window accepts anything.
        """
        points, observed = self._check_frame(stamp_ns, joints, mask, frame_id)
        stamp = int(stamp_ns)
        reset = None
        newest = self.newest_stamp_ns
        if newest is not None:
            if stamp == newest:
                return self._count_drop(Admission.DUPLICATE)
            if stamp < newest - self._jump_back_ns:
                reset = 'time_jump'
            elif stamp < newest:
                return self._count_drop(Admission.OUT_OF_ORDER)
            elif stamp > newest + self._max_gap_ns:
                reset = 'gap'
            elif frame_id != self._frame_id:
                reset = 'frame_change'
            elif stamp - self._newest_kept_stamp_ns() < self._min_spacing_ns:
                self._store(stamp, points, observed, frame_id, kept=False)
                return self._count_drop(Admission.THINNED)
        if reset is not None:
            self._counters[f'reset_{reset}'] += 1
            self.clear()
        self._store(stamp, points, observed, frame_id, kept=True)
        return PushResult(Admission.ACCEPTED, reset)

    def trajectory(self) -> Trajectory | None:
        """A copy of the contents, oldest first; None below two frames."""
        if self._count < 2:
            return None
        return Trajectory(joints=self._ordered(self._joints), mask=self._ordered(self._mask),
                          timestamps_ns=self._ordered(self._stamps), frame_id=self._frame_id)

    def _slot(self, position: int) -> int:
        """Ring slot of the frame `position` places after the oldest."""
        return (self._head + position) % len(self._stamps)

    def _ordered(self, ring: np.ndarray) -> np.ndarray:
        """A copy of the stored rows of a ring array, oldest first: at most two block copies."""
        end = self._head + self._count
        if end <= len(ring):
            return ring[self._head:end].copy()
        return np.concatenate([ring[self._head:], ring[:end - len(ring)]])

    def _count_drop(self, admission: Admission) -> PushResult:
        self._counters[admission.value] += 1
        return PushResult(admission)

    def _store(self, stamp: int, points: np.ndarray, observed: np.ndarray, frame_id: str,
               kept: bool) -> None:
        """Write the newest row: over a stand-in if there is one, else appended. A frame that is
        not kept becomes the stand-in.
        """
        capacity = len(self._stamps)
        if self._stand_in:
            self._count -= 1
        elif self._count == capacity:  # full: the oldest goes to make room
            self._head = (self._head + 1) % capacity
            self._count -= 1
        slot = self._slot(self._count)
        self._joints[slot] = points
        self._mask[slot] = observed
        self._stamps[slot] = stamp
        self._count += 1
        self._frame_id = frame_id
        self._stand_in = not kept
        if kept:
            self._since_mark += 1
            self._counters['accepted'] += 1
        oldest_kept = stamp - self._duration_ns
        while self._stamps[self._head] < oldest_kept:  # the newest frame always stays
            self._head = (self._head + 1) % capacity
            self._count -= 1

    @staticmethod
    def _check_frame(stamp_ns: int, joints: np.ndarray, mask: np.ndarray,
                     frame_id: str) -> tuple[np.ndarray, np.ndarray]:
        if isinstance(stamp_ns, bool) or not isinstance(stamp_ns, int | np.integer):
            raise ValueError(f'stamp_ns must be an integer number of nanoseconds, got {stamp_ns!r}')
        if not isinstance(frame_id, str) or not frame_id:
            raise ValueError(f'frame_id must be a non-empty string, got {frame_id!r}')
        try:
            points = np.asarray(joints, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f'joints must be numbers, got {type(joints).__name__}') from None
        if points.shape != (NUM_JOINTS, 3):
            raise ValueError(f'joints must have shape ({NUM_JOINTS}, 3), got {points.shape}')
        observed = np.asarray(mask)
        if observed.shape != (NUM_JOINTS,) or observed.dtype != bool:
            raise ValueError(f'mask must be ({NUM_JOINTS},) bool, got {observed.shape} of {observed.dtype}')
        bad = observed & ~np.isfinite(points).all(axis=1)
        if bad.any():
            names = ', '.join(JOINT_NAMES[i] for i in np.flatnonzero(bad))
            raise ValueError(f'joints marked observed are not finite: {names}')
        return points, observed
