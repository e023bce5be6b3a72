"""Offline processing: the node's window and timer logic on bag time, without DDS.

The live node ticks on a ROS timer; a ROS timer (rcl) fires at whole multiples of its period on
its clock, which under use_sim_time is the bag's time. Here the ticks are those same instants of
log time, and each tick sees the pose messages logged up to it, so a bag processed here gives the
layouts the node gives when the bag is replayed into it, minus the scheduling noise of a live
graph. Inference runs inline (there is never a busy worker to skip a tick for), and sampled layouts
are always built, because the output bag is their subscriber. Every window also goes into a scene
map, as in the node (streaming/output.SceneOutput), and the map is in the result. A pose file
longer than one window goes through the same pipeline, each frame arriving at its stamp
(process_trajectory).

The windows of consecutive ticks go through the model in batches (`batch` of them in one
encoder pass, Predictor.predict_many), and are then published and written in tick order: the
node's windows, stamps and outputs, up to float rounding, at a fraction of the per-window cost of
a small model's many small operations (docs/BENCHMARKS.md).
"""

from collections import deque
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import torch
from tqdm import tqdm

from p2r_ros.bags.bag import BagMessage, BagWriter, read_messages, require_topic
from p2r_ros.core.checks import require_count
from p2r_ros.core.layout import Prediction
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.messages.k4a import K4ABodySelector
from p2r_ros.messages.markers import MARKER_ARRAY_TYPE
from p2r_ros.streaming.errors import RejectedFrameError
from p2r_ros.streaming.output import LayoutOutput, SceneOutput
from p2r_ros.streaming.params import (
    INPUT_TYPES,
    make_confirm_settings,
    make_map_settings,
    make_settings,
    make_source,
    make_style,
    make_window,
)
from p2r_ros.streaming.scene_map import SceneMap
from p2r_ros.streaming.stream import Job, LayoutStream, PoseSource, run_jobs

# Called with each tick's log time and prediction, in order, as they are published: the model's
# prediction, before confirmation (streaming.confirm) kept what the markers show.
LayoutCallback = Callable[[int, Prediction], None]

# Windows per encoder pass by default: bench/bench_offline.py --batches measures the choice.
DEFAULT_BATCH = 8


@dataclass
class OfflineResult:
    """What processing a recording gave: how many layouts, the last one and its window, the scene
    map of all windows, and the counters. Only the last layout is kept, so memory does not grow
    with the recording's length; a caller that wants every layout passes `on_layout`.
    """

    layouts: int = 0
    last: Prediction | None = None  # the last window's prediction as published (its confirmed boxes)
    last_window: Trajectory | None = None  # the window of the last prediction
    map: SceneMap | None = None  # every window fused (streaming/scene_map.py)
    counters: dict[str, int] = field(default_factory=dict)


_worker_predictor: Predictor | None = None  # in a worker process: its own copy of the model


def _start_worker(checkpoint: str, device: str) -> None:
    """A worker process loads the weights itself (from safetensors), runs one torch thread and
    warms up before its first window, as the node does.
    """
    global _worker_predictor
    torch.set_num_threads(1)
    _worker_predictor = Predictor.load(checkpoint, device=device)
    _worker_predictor.warm_up()


def _run_in_worker(jobs: list[Job]) -> list[Prediction]:
    return run_jobs(_worker_predictor, jobs)


def _done(predictions: list[Prediction]) -> Future:
    future: Future = Future()
    future.set_result(predictions)
    return future


def _tick_at_or_after(time_ns: int, period_ns: int) -> int:
    """The first whole multiple of the timer period at or after a time, as rcl timers fire."""
    return -(-time_ns // period_ns) * period_ns


# What the run is fed, in log-time order: the log time, the message to copy to the output bag
# (None: none) and the pose frame it carries as (stamp_ns, frame_id, points) (None: none).
Feed = Iterator[tuple[int, BagMessage | None, tuple | None]]


def _frames(messages: Iterator[BagMessage], topic: str, values: Mapping[str, object],
            stream: LayoutStream) -> Feed:
    """Each message, with its pose frame when it is one of `topic`."""
    selector = (K4ABodySelector(values['sensor_to_world'], values['body_id'], values['world_frame'])
                if values['input_type'] == 'k4a_marker_array' else None)
    for message in messages:
        if message.topic != topic:
            yield message.log_time_ns, message, None
            continue
        if selector is not None:
            yield message.log_time_ns, message, stream.k4a_frame(selector, message.decode())
            continue
        try:
            yield message.log_time_ns, message, stream.pose_array_frame(message.raw)
        except RejectedFrameError:  # counted by the stream, as the node counts it
            yield message.log_time_ns, message, None


def process_trajectory(traj: Trajectory, predictor: Predictor, values: Mapping[str, object],
                       progress: bool = True, on_layout: LayoutCallback | None = None,
                       batch: int = DEFAULT_BATCH) -> OfflineResult:
    """Run the node's pipeline over a trajectory (a pose file), each frame arriving at its stamp:
    the sliding windows a bag of the same poses gets, for a recording longer than one window.
    """
    require_count(batch, 'batch')
    # A Trajectory is canonical already: SMPL-22 in REP 103, NaN where a joint is missing.
    stream = LayoutStream(predictor, PoseSource(), make_window(values), make_settings(values))
    run = _BagRun(stream, values, None, None, 1, batch, on_layout)
    frames = ((int(stamp), None, (int(stamp), traj.frame_id, joints))
              for stamp, joints in zip(traj.timestamps_ns, traj.joints, strict=True))
    run.feed(tqdm(frames, desc='frames', unit='frame', total=len(traj), disable=not progress))
    return run.finished()


def process_bag(bag: str | Path, topic: str, predictor: Predictor, values: Mapping[str, object],
                out_bag: str | Path | None = None, storage: str = 'mcap', force: bool = False,
                progress: bool = True, workers: int = 1,
                on_layout: LayoutCallback | None = None, batch: int = DEFAULT_BATCH) -> OfflineResult:
    """Run the node's pipeline over a bag; with `out_bag`, write its topics plus the layouts there.

    `batch` windows of consecutive ticks run through the model as one batch. Windows are
    independent once cut, so with workers > 1 the batches run in that many processes (one torch
    thread each) while this one reads the bag, cuts the windows and writes everything in
    log-time order: the same output as one process, faster where there are cores to spare.
    """
    require_count(workers, 'workers')
    require_count(batch, 'batch')
    if workers > 1 and 'checkpoint' not in predictor.meta:
        raise ValueError('workers > 1 need a predictor loaded from a checkpoint (Predictor.load)')
    require_topic(bag, topic, INPUT_TYPES[values['input_type']])
    stream = LayoutStream(predictor, make_source(values), make_window(values), make_settings(values))
    writer = BagWriter(out_bag, storage=storage, force=force) if out_bag is not None else None
    pool = (ProcessPoolExecutor(workers, initializer=_start_worker,
                                initargs=(predictor.meta['checkpoint'], str(predictor.device)))
            if workers > 1 else None)
    run = _BagRun(stream, values, writer, pool, workers, batch, on_layout)
    messages = tqdm(_frames(read_messages(bag), topic, values, stream), desc='messages', unit='msg',
                    disable=not progress, total=None)
    try:
        if writer is None:
            run.feed(messages)
        else:
            with writer:
                run.feed(messages)
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    return run.finished()


class _Batch:
    """The jobs of consecutive ticks that run as one batch, and their inference once started."""

    def __init__(self) -> None:
        self.jobs: list[Job] = []
        self.future: Future | None = None  # None: still collecting ticks


class _BagRun:
    """One pass over a bag: the node's timer ticks on log time, and every write in log-time order.

    A tick's markers are written once its batch's inference is done, so the bag's own messages
    logged after the tick wait in `pending` behind it: at most a batch of ticks collecting, plus
    two batches per worker process in flight, which bounds the memory whatever the length.
    """

    def __init__(self, stream: LayoutStream, values: Mapping[str, object], writer: BagWriter | None,
                 pool: ProcessPoolExecutor | None, workers: int, batch: int,
                 on_layout: LayoutCallback | None = None) -> None:
        self.stream, self.writer, self.pool, self.on_layout = stream, writer, pool, on_layout
        self.period_ns = round(1e9 / values['inference_rate_hz'])
        self.batch_size = batch
        self.in_flight = 2 * workers  # batches allowed to wait for their inference before reading on
        self.output = LayoutOutput(self._write_markers, make_style(values), values['output_frame'],
                                   make_confirm_settings(values))
        self.scene_output = SceneOutput(SceneMap(make_map_settings(values)), self._write_markers,
                                        make_style(values), values['output_frame'])
        self.result = OfflineResult()
        self.pending: deque = deque()  # ('tick', at_ns, batch, index) or ('raw', topic, type, data, at_ns)
        self.collecting: _Batch | None = None  # the batch that the next ticks' jobs join
        self.ticks_pending = 0
        self.batches_started = 0  # started and not yet wholly written
        self._write_at_ns = 0  # log time of the markers being written

    def finished(self) -> OfflineResult:
        """The result of the whole run, with the stream's and the output's counters."""
        self.result.counters = {**self.stream.counters(), 'inferences': self.result.layouts,
                                'stale_clears': self.output.stale_clears,
                                'map_errors': self.scene_output.errors}
        self.result.map = self.scene_output.scene
        return self.result

    def _write_markers(self, topic: str, data: bytes) -> None:
        if self.writer is not None:
            self.writer.write_raw('/' + topic, MARKER_ARRAY_TYPE, data, self._write_at_ns)

    @property
    def showing(self) -> bool:
        """Whether layouts are on display once every pending tick is written: the node's display
        at this point of the bag, whose inferences are never behind.
        """
        return self.output.showing or self.ticks_pending > 0

    def feed(self, frames: Feed) -> None:
        """Every message in log-time order, with the ticks that fall between them."""
        next_tick = None
        for log_time_ns, message, frame in frames:
            if next_tick is None:
                next_tick = _tick_at_or_after(log_time_ns, self.period_ns)
            while log_time_ns > next_tick:
                self.tick(next_tick)
                next_tick = self._next_tick_before(log_time_ns, next_tick + self.period_ns)
            if frame is not None:
                try:
                    self.stream.add(*frame, arrival_ns=log_time_ns)
                except RejectedFrameError:
                    pass  # counted by the stream, as the node counts it
            if message is not None and self.writer is not None:
                self.pending.append(('raw', message.topic, message.msgtype, message.raw, log_time_ns))
            self.flush(self.in_flight)
        if next_tick is not None:
            self.tick(next_tick)  # the timer fires once more after the last message, as a live node's would
        self.flush(0)

    def _next_tick_before(self, log_time_ns: int, next_tick: int) -> int:
        """The next tick that can do anything before a message: with nothing new until it, the
        ticks in between would all be skipped, but for the one at which a silent input's layouts
        are deleted.
        """
        if self.stream.window.frames_since_mark or log_time_ns <= next_tick:
            return next_tick
        resume = _tick_at_or_after(log_time_ns, self.period_ns)
        stale_from = self.stream.stale_from_ns()
        if not self.showing or stale_from is None:
            return resume
        return min(resume, max(_tick_at_or_after(stale_from, self.period_ns), next_tick))

    def tick(self, at_ns: int) -> None:
        """What the node's timer does: delete a stale input's layouts, and start a due inference."""
        job = self.stream.take_job(want_samples=True, now_ns=at_ns)
        if self.stream.input_is_stale(at_ns) and self.showing:
            self.flush(0)  # every layout before the clear is written first
            self._write_at_ns = at_ns
            self.output.clear_stale()
        if job is not None:
            if self.collecting is None:
                self.collecting = _Batch()
            self.collecting.jobs.append(job)
            self.pending.append(('tick', at_ns, self.collecting, len(self.collecting.jobs) - 1))
            self.ticks_pending += 1
            if len(self.collecting.jobs) == self.batch_size:
                self._start()
            self.flush(self.in_flight)

    def _start(self) -> None:
        """Run the collecting batch: in a worker process, or here and now."""
        batch, self.collecting = self.collecting, None
        batch.future = (self.pool.submit(_run_in_worker, batch.jobs) if self.pool
                        else _done(run_jobs(self.stream.predictor, batch.jobs)))
        self.batches_started += 1

    def flush(self, wait_for: int) -> None:
        """Write from the front while its inference is done; wait while more than `wait_for`
        batches are in flight. With `wait_for` 0 a batch still collecting starts as it is.
        """
        while self.pending:
            kind, *item = self.pending[0]
            if kind == 'tick':
                at_ns, batch, index = item
                if batch.future is None:
                    if wait_for:
                        return
                    self._start()
                if not batch.future.done() and self.batches_started <= wait_for:
                    return
                self._publish(at_ns, batch.jobs[index], batch.future.result()[index])
                self.ticks_pending -= 1
                if index == len(batch.jobs) - 1:
                    self.batches_started -= 1
            else:
                self.writer.write_raw(*item)
            self.pending.popleft()

    def _publish(self, at_ns: int, job: Job, prediction: Prediction) -> None:
        self.result.layouts += 1
        if self.on_layout is not None:
            self.on_layout(at_ns, prediction)
        self._write_at_ns = at_ns
        shown = self.output.publish(prediction, job.window, job.with_samples)
        self.result.last, self.result.last_window = shown, job.window
        self.scene_output.take(prediction, job.window)
