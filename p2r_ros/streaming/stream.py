"""The streaming pipeline both the live node and offline bag processing run: one implementation.

Source frames are checked and converted to the canonical skeleton (`PoseSource`), buffered by stamp
(`window.PoseWindow`), and on each tick of an inference clock the newest window goes through the
Predictor when enough new frames arrived (`LayoutStream`). Who owns the clock differs: the node ticks
on a ROS timer and runs inference in a worker thread; the offline path ticks on bag time in a loop.
Everything that decides *what* is computed lives here, so both give the same layouts on the same input.
"""

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, replace
from itertools import groupby

import numpy as np

from p2r_ros.core.layout import Prediction
from p2r_ros.core.skeleton import (
    FOOT_JOINT_FLOOR_HEIGHT,
    FOOT_JOINTS,
    ROOT,
    UPRIGHT_PELVIS_HEIGHT,
    JointLayout,
    get_layout,
    layout_from_names,
    lowest_of_frames,
    to_canonical,
    to_ros_frame,
)
from p2r_ros.core.trajectory import MAX_ABS_COORDINATE_M, Trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.messages.k4a import K4ABodySelector
from p2r_ros.messages.markers import stamp_from_msg
from p2r_ros.messages.poses import parse_pose_array
from p2r_ros.streaming.errors import RejectedFrameError
from p2r_ros.streaming.window import Admission, PoseWindow, PushResult


class PoseSource:
    """Checks one source frame (J, 3) and converts it to canonical joints (22, 3) and a mask."""

    def __init__(self, layout: str = 'smpl22', convention: str = 'ros',
                 joint_names: Sequence[str] = ()) -> None:
        self.layout: JointLayout = (layout_from_names(joint_names) if len(joint_names)
                                       else get_layout(layout))
        to_ros_frame(np.zeros((1, 3)), convention)  # validates the convention name up front
        self.convention = convention

    @property
    def num_joints(self) -> int:
        """Joints per source frame."""
        return self.layout.num_joints

    def convert(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Canonical (22, 3) REP 103 joints (NaN where missing) and their (22,) mask."""
        if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
            raise RejectedFrameError('empty', f'expected (J, 3) joint positions, got shape {points.shape}')
        if len(points) != self.num_joints:
            raise RejectedFrameError('joint_count', f'layout {self.layout.name!r} has {self.num_joints} '
                                f'joints, the message has {len(points)}')
        finite = np.isfinite(points).all(axis=1)
        if finite.any() and np.abs(points[finite]).max() > MAX_ABS_COORDINATE_M:
            raise RejectedFrameError('absurd_coordinates', f'joint coordinates beyond '
                                f'{MAX_ABS_COORDINATE_M:g} m (millimetres?)')
        joints, mask = to_canonical(points[None], self.layout)
        if not mask.any():
            raise RejectedFrameError('no_joints', 'no joint the model uses is present (all NaN)')
        return to_ros_frame(joints[0], self.convention), mask[0]


@dataclass(frozen=True)
class StreamSettings:
    """What decides when inference runs and what it returns; the node maps parameters onto this."""

    min_window_s: float = 10.0     # a shorter window is not a room's worth of activity yet
    min_new_frames: int = 5        # stored frames since the last inference before the next one
    num_samples: int = 10          # sampled layouts per inference (when someone wants them)
    sample_seed: int = 0
    score_threshold: float = 0.5   # objectness of published boxes
    stale_timeout_s: float = 10.0  # no pose for this long: the input is stale (0 = never)

    def __post_init__(self) -> None:
        if not np.isfinite(self.min_window_s) or self.min_window_s < 0:
            raise ValueError(f'min_window_s must be >= 0, got {self.min_window_s}')
        if self.min_new_frames < 1:
            raise ValueError(f'min_new_frames must be >= 1, got {self.min_new_frames}')
        if not 0 <= self.num_samples <= 100:
            raise ValueError(f'num_samples must be in [0, 100], got {self.num_samples}')
        if not 0.0 <= self.score_threshold <= 1.0:
            raise ValueError(f'score_threshold must be in [0, 1], got {self.score_threshold}')
        if not np.isfinite(self.stale_timeout_s) or self.stale_timeout_s < 0:
            raise ValueError(f'stale_timeout_s must be >= 0, got {self.stale_timeout_s}')


@dataclass(frozen=True)
class Job:
    """One inference to run: a copy of the window, the settings of the tick that took it, and
    the floor to infer it on (None: the window's own, from its feet).
    """

    window: Trajectory
    settings: StreamSettings
    with_samples: bool
    floor: float | None = None


def standing_floor(window: Trajectory) -> float | None:
    """The floor a window's own feet give (preprocess.estimate_floor) when the person stands or
    walks in it, some frame with the pelvis UPRIGHT_PELVIS_HEIGHT or more over the lower seen
    foot; None when nobody stood, whose feet may all have been up on a bed or a sofa.
    """
    feet = np.where(window.mask[:, FOOT_JOINTS], window.joints[:, FOOT_JOINTS, 2], np.inf).min(axis=1)
    rise = np.where(window.mask[:, ROOT] & np.isfinite(feet), window.joints[:, ROOT, 2] - feet, -np.inf)
    if not (rise >= UPRIGHT_PELVIS_HEIGHT).any():
        return None
    # estimate_floor's rule, its feet branch (feet were seen), on the lows just taken.
    return lowest_of_frames(feet) - FOOT_JOINT_FLOOR_HEIGHT


class LayoutStream:
    """Source frames in, inference jobs out; counts everything it drops, rejects or skips."""

    def __init__(self, predictor: Predictor, source: PoseSource, window: PoseWindow,
                 settings: StreamSettings) -> None:
        self.predictor = predictor
        self.source = source
        self.window = window
        self.settings = settings
        self.rejected: Counter[str] = Counter()
        self.skipped: Counter[str] = Counter()
        self.received = 0
        self.last_arrival_ns: int | None = None  # the caller's clock when the last frame was stored
        # (frame_id, floor) of the newest window the person stood in: the floor of the windows
        # after it in which nobody stands (two minutes lying on a bed show no floor of their own).
        self.standing: tuple[str, float] | None = None

    def counters(self) -> dict[str, int]:
        """Messages received, window admissions and resets, rejections and skipped ticks by reason."""
        return {'received': self.received, **self.window.counters,
                **{f'rejected_{k}': v for k, v in self.rejected.items()},
                **{f'skipped_{k}': v for k, v in self.skipped.items()}}

    def update(self, **changes: object) -> None:
        """Apply new settings (validated as a whole before any takes effect)."""
        self.settings = replace(self.settings, **changes)

    def reject(self, reason: str) -> None:
        """Count a message that carried no usable frame (e.g. no tracked body in it)."""
        self.received += 1
        self.rejected[reason] += 1

    def pose_array_frame(self, raw: bytes) -> tuple[int, str, np.ndarray]:
        """(stamp_ns, frame_id, points) of a serialised PoseArray; a malformed one is counted and
        raised as a RejectedFrameError ('malformed').
        """
        try:
            return parse_pose_array(raw)
        except ValueError as error:
            self.reject('malformed')
            raise RejectedFrameError('malformed', str(error)) from None

    def k4a_frame(self, selector: K4ABodySelector, msg: object,
                  sensor_to_world: Sequence[float] | None = None) -> tuple[int, str, np.ndarray] | None:
        """The followed body of an Azure Kinect MarkerArray as (stamp_ns, world frame, points);
        None, counted as no_body, when it is not in the message.
        """
        picked = selector.select(msg, self.source.num_joints, sensor_to_world)
        if picked is None:
            self.reject('no_body')
            return None
        stamp, points = picked
        return stamp_from_msg(stamp), selector.world_frame, points

    def add(self, stamp_ns: int, frame_id: str, points: np.ndarray,
            arrival_ns: int | None = None) -> PushResult:
        """Offer one source frame that arrived at `arrival_ns` on the caller's clock (None: not
        known, e.g. sim time before its first /clock); a RejectedFrameError (counted) says why it
        cannot be used.
        """
        try:
            joints, mask = self.source.convert(points)
            if not frame_id:  # poses in no frame cannot be placed, nor can boxes made of them
                raise RejectedFrameError('no_frame_id', 'the message has an empty header.frame_id')
        except RejectedFrameError as rejection:
            self.reject(rejection.reason)
            raise
        self.received += 1
        result = self.window.push(stamp_ns, joints, mask, frame_id)
        if result.admission is Admission.ACCEPTED:
            self.last_arrival_ns = arrival_ns
        return result

    def clear(self) -> None:
        """Forget the window and the last arrival (the caller's clock jumped back)."""
        self.window.clear()
        self.last_arrival_ns = None

    def stale_from_ns(self) -> int | None:
        """When the input turns stale on the caller's clock, stale_timeout_s after the last stored
        frame (None: never, or no arrival known): the person left or the tracker stopped, and
        layouts from what the window still holds would mislead.
        """
        timeout_ns = round(self.settings.stale_timeout_s * 1e9)
        if not timeout_ns or self.last_arrival_ns is None:
            return None
        return self.last_arrival_ns + timeout_ns

    def input_is_stale(self, now_ns: int | None) -> bool:
        """Whether the input is stale at `now_ns` (see stale_from_ns)."""
        stale_from = self.stale_from_ns()
        return stale_from is not None and now_ns is not None and now_ns >= stale_from

    def take_job(self, want_samples: bool, now_ns: int | None = None) -> Job | None:
        """The newest window as a job when one is due at `now_ns`; None (counted by reason)
        otherwise.
        """
        settings = self.settings
        if self.input_is_stale(now_ns):
            self.skipped['stale_input'] += 1
            return None
        if len(self.window) < 2 or self.window.span_s < settings.min_window_s:
            self.skipped['short_window'] += 1
            return None
        if self.window.frames_since_mark < settings.min_new_frames:
            self.skipped['few_new_frames'] += 1
            return None
        window = self.window.trajectory()
        self.window.mark()
        return Job(window, settings, want_samples and settings.num_samples > 0, self._floor_for(window))

    def _floor_for(self, window: Trajectory) -> float | None:
        """None (the window's own floor) where the person stands in it, else the floor of the
        newest window in the same frame they stood in, if any.
        """
        floor = standing_floor(window)
        if floor is not None:
            self.standing = (window.frame_id, floor)
            return None
        if self.standing is not None and self.standing[0] == window.frame_id:
            return self.standing[1]
        return None

    def run(self, job: Job) -> Prediction:
        """Inference on a job's window: the maximum-likelihood layout, and samples if asked."""
        return run_job(self.predictor, job)


def run_job(predictor: Predictor, job: Job) -> Prediction:
    """A job's inference with a given predictor (offline workers hold their own copy)."""
    return run_jobs(predictor, [job])[0]


def run_jobs(predictor: Predictor, jobs: Sequence[Job]) -> list[Prediction]:
    """The jobs' inferences, in order, each run of jobs with the same settings as one batch
    (Predictor.predict_many): what each job alone gives, up to float rounding.
    """
    predictions: list[Prediction] = []
    for (settings, with_samples), group in groupby(jobs, key=lambda job: (job.settings, job.with_samples)):
        run = list(group)
        predictions += predictor.predict_many([job.window for job in run], [job.floor for job in run],
                                              samples=settings.num_samples if with_samples else 0,
                                              seed=settings.sample_seed,
                                              threshold=settings.score_threshold)
    return predictions
