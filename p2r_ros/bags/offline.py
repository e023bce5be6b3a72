"""Offline bag processing: the node's window and timer logic on bag time, without DDS.

The live node ticks on a ROS timer; a ROS timer (rcl) fires at whole multiples of its period on
its clock, which under use_sim_time is the bag's time. Here the ticks are those same instants of
log time, and each tick sees the pose messages logged up to it, so a bag processed here gives the
layouts the node gives when the bag is replayed into it, minus the scheduling noise of a live
graph. Inference runs inline (there is never a busy worker to skip a tick for), and sampled layouts
are always built, because the output bag is their subscriber.
"""

from collections import deque
from collections.abc import Iterator, Mapping
from concurrent.futures import Future, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import torch
from tqdm import tqdm

from p2r_ros.bags.bag import BagMessage, BagWriter, read_messages, require_topic
from p2r_ros.core.layout import Prediction
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.messages.cdr import MarkerRecord
from p2r_ros.messages.k4a import K4ABodySelector
from p2r_ros.messages.markers import (
    MARKER_ARRAY_TYPE,
    MarkerSlots,
    layout_markers,
    sample_markers,
    serialize_markers,
    stamp_from_msg,
)
from p2r_ros.messages.poses import parse_pose_array
from p2r_ros.messages.topics import LAYOUT_TOPIC, SAMPLES_TOPIC
from p2r_ros.streaming.params import make_settings, make_source, make_style, make_window
from p2r_ros.streaming.stream import Job, LayoutStream, RejectedFrameError, run_job

INPUT_TYPES = {'pose_array': 'geometry_msgs/msg/PoseArray', 'k4a_marker_array': MARKER_ARRAY_TYPE}


@dataclass
class OfflineResult:
    """What processing a bag gave: each tick's prediction (at its log time) and the counters."""

    predictions: list[tuple[int, Prediction]] = field(default_factory=list)
    counters: dict[str, int] = field(default_factory=dict)
    last_window: Trajectory | None = None  # the window of the last prediction

    @property
    def last(self) -> Prediction | None:
        """The prediction of the last window, the one that saw the most of the recording."""
        return self.predictions[-1][1] if self.predictions else None


_worker_predictor: Predictor | None = None  # in a worker process: its own copy of the model


def _start_worker(checkpoint: str, device: str) -> None:
    """A worker process loads the weights itself (from safetensors), runs one torch thread and
    warms up before its first window, as the node does.
    """
    global _worker_predictor
    torch.set_num_threads(1)
    _worker_predictor = Predictor.load(checkpoint, device=device)
    _worker_predictor.warm_up()


def _run_in_worker(job: Job) -> Prediction:
    return run_job(_worker_predictor, job)


def _done(prediction: Prediction) -> Future:
    future: Future = Future()
    future.set_result(prediction)
    return future


def _tick_at_or_after(time_ns: int, period_ns: int) -> int:
    """The first whole multiple of the timer period at or after a time, as rcl timers fire."""
    return -(-time_ns // period_ns) * period_ns


def _frames(messages: Iterator[BagMessage], topic: str, values: Mapping[str, object],
            stream: LayoutStream) -> Iterator[tuple[BagMessage, tuple | None]]:
    """Each message, with (stamp_ns, frame_id, points) when it is a pose frame of `topic`."""
    selector = (K4ABodySelector(values['sensor_to_world'], values['body_id'], values['world_frame'])
                if values['input_type'] == 'k4a_marker_array' else None)
    for message in messages:
        if message.topic != topic:
            yield message, None
            continue
        if selector is None:
            try:
                yield message, parse_pose_array(message.raw)
            except ValueError:
                stream.reject('malformed')
                yield message, None
            continue
        picked = selector.select(message.decode())
        if picked is None:
            stream.reject('no_body')
            yield message, None
            continue
        stamp, points = picked
        yield message, (stamp_from_msg(stamp), selector.world_frame, points)


def process_bag(bag: str | Path, topic: str, predictor: Predictor, values: Mapping[str, object],
                out_bag: str | Path | None = None, storage: str = 'mcap', force: bool = False,
                progress: bool = True, workers: int = 1) -> OfflineResult:
    """Run the node's pipeline over a bag; with `out_bag`, write its topics plus the layouts there.

    Windows are independent once cut, so with workers > 1 their inference runs in that many
    processes (one torch thread each) while this one reads the bag, cuts the windows and writes
    everything in log-time order: the same output as one process, faster on a multi-core machine.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f'workers must be a positive integer, got {workers!r}')
    if workers > 1 and 'checkpoint' not in predictor.meta:
        raise ValueError('workers > 1 need a predictor loaded from a checkpoint (Predictor.load)')
    require_topic(bag, topic, INPUT_TYPES[values['input_type']])
    stream = LayoutStream(predictor, make_source(values), make_window(values), make_settings(values))
    style, output_frame = make_style(values), values['output_frame']
    period_ns = round(1e9 / values['inference_rate_hz'])
    ml_slots, sample_slots = MarkerSlots(), MarkerSlots()
    result = OfflineResult()
    writer = BagWriter(out_bag, storage=storage, force=force) if out_bag is not None else None

    # Writes wait in log-time order until the inference of every tick before them is done.
    pending: deque = deque()
    ticks_pending = 0  # the 'tick' entries of pending
    pool = (ProcessPoolExecutor(workers, initializer=_start_worker,
                                initargs=(predictor.meta['checkpoint'], str(predictor.device)))
            if workers > 1 else None)

    shown: list[tuple[str, int]] = []  # frame and stamp of the layouts on display, as the node's
    stale_clears = 0  # layouts deleted because the input went silent (the node's counter)

    def write_markers(topic: str, markers: list[MarkerRecord], frame: str, stamp: int, at_ns: int) -> None:
        writer.write_raw('/' + topic, MARKER_ARRAY_TYPE, serialize_markers(markers, frame, stamp), at_ns)

    def publish(at_ns: int, job: Job, prediction: Prediction) -> None:
        result.predictions.append((at_ns, prediction))
        result.last_window = job.window
        frame = output_frame or job.window.frame_id
        stamp = int(job.window.timestamps_ns[-1])
        shown[:] = [(frame, stamp)]
        if writer is not None:
            write_markers(LAYOUT_TOPIC, ml_slots.update(layout_markers(prediction.ml, style)), frame,
                          stamp, at_ns)
            if job.with_samples:
                write_markers(SAMPLES_TOPIC, sample_slots.update(sample_markers(prediction.samples, style)),
                              frame, stamp, at_ns)

    def flush(wait_for: int) -> None:
        """Write from the front while its inference is done; wait while more than `wait_for` ticks
        are in flight.
        """
        nonlocal ticks_pending
        while pending:
            kind, *item = pending[0]
            if kind == 'tick':
                at_ns, job, future = item
                if not future.done() and ticks_pending <= wait_for:
                    return
                publish(at_ns, job, future.result())
                ticks_pending -= 1
            elif writer is not None:
                writer.write_raw(*item)
            pending.popleft()

    def clear_shown(at_ns: int) -> None:
        """The node's stale clear: DELETE what is on display once the input went silent."""
        nonlocal stale_clears
        (frame, stamp), = shown
        shown.clear()
        stale_clears += 1
        if writer is not None:
            write_markers(LAYOUT_TOPIC, ml_slots.clear(), frame, stamp, at_ns)
            write_markers(SAMPLES_TOPIC, sample_slots.clear(), frame, stamp, at_ns)

    def stale_tick() -> int | None:
        """The first tick at which the input counts as stale, if layouts are on display."""
        stale_from = stream.stale_from_ns()
        if not shown or stale_from is None:
            return None
        return _tick_at_or_after(stale_from, period_ns)

    def tick(at_ns: int) -> None:
        nonlocal ticks_pending
        job = stream.take_job(want_samples=True, now_ns=at_ns)
        if stream.input_is_stale(at_ns) and shown:
            flush(0)  # every layout before the clear is written first
            clear_shown(at_ns)
        if job is not None:
            future = pool.submit(_run_in_worker, job) if pool else _done(stream.run(job))
            pending.append(('tick', at_ns, job, future))
            ticks_pending += 1
            flush(2 * workers)

    def run() -> None:
        next_tick = None
        messages = read_messages(bag)
        bar = tqdm(_frames(messages, topic, values, stream), desc='messages', unit='msg',
                   disable=not progress, total=None)
        for message, frame in bar:
            if next_tick is None:
                next_tick = _tick_at_or_after(message.log_time_ns, period_ns)
            while message.log_time_ns > next_tick:
                tick(next_tick)
                next_tick += period_ns
                if stream.window.frames_since_mark == 0 and message.log_time_ns > next_tick:
                    # Nothing new until this message: the ticks in between would all be skipped,
                    # but for the one at which a silent input's layouts are deleted.
                    resume = _tick_at_or_after(message.log_time_ns, period_ns)
                    stale = stale_tick()
                    next_tick = resume if stale is None else min(resume, max(stale, next_tick))
            if frame is not None:
                try:
                    stream.add(*frame, arrival_ns=message.log_time_ns)
                except RejectedFrameError:
                    pass  # counted by the stream, as the node counts it
            pending.append(('raw', message.topic, message.msgtype, message.raw, message.log_time_ns))
            flush(2 * workers)
        if next_tick is not None:
            tick(next_tick)  # the timer fires once more after the last message, as a live node's would
        flush(0)

    try:
        if writer is None:
            run()
        else:
            with writer:
                run()
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    result.counters = {**stream.counters(), 'inferences': len(result.predictions),
                       'stale_clears': stale_clears}
    return result
