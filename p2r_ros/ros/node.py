"""p2r_node: a person's skeleton poses in, the furniture they used out, live (docs/ARCHITECTURE.md §4.4).

Pose callbacks only convert and append to the window, so input never queues behind the model. A
timer takes the newest window and hands it to one worker thread; while that thread is busy, ticks are
skipped (and counted), never queued. Markers carry the input frame and the stamp of the newest pose
in the window, so downstream consumers and RViz line them up with the data, also on bag replay.
The worker also feeds each window into the scene map, which p2r/scene shows and map_file keeps.
"""

import os
import sys
import threading
import time
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseArray
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.clock import JumpThreshold, TimeJump
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from std_msgs.msg import Header
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from p2r_ros.core.entry import run_program
from p2r_ros.core.layout import Prediction
from p2r_ros.inference.predictor import Predictor
from p2r_ros.messages.k4a import K4ABodySelector
from p2r_ros.messages.markers import MarkerStyle
from p2r_ros.messages.topics import (
    DIAGNOSTICS_TOPIC,
    K4A_TOPIC,
    LAYOUT_TOPIC,
    POSES_TOPIC,
    SAMPLES_TOPIC,
    SCENE_TOPIC,
)
from p2r_ros.ros.process import ros_process
from p2r_ros.streaming.errors import MapError, ParameterError, RejectedFrameError
from p2r_ros.streaming.output import LayoutOutput, SceneOutput
from p2r_ros.streaming.params import (
    CONFIRM_PARAMS,
    INPUT_TYPES,
    MAP_PARAMS,
    NODE_NAME,
    PARAM_BY_NAME,
    PARAMS,
    SETTINGS_PARAMS,
    STYLE_PARAMS,
    Param,
    check_value,
    check_values,
    make_confirm_settings,
    make_map_settings,
    make_settings,
    make_source,
    make_style,
    make_window,
)
from p2r_ros.streaming.scene_map import SceneMap
from p2r_ros.streaming.stream import Job, LayoutStream

try:  # a real ROS install has tf2; the PyPI wheels do not
    import tf2_ros
except ImportError:
    tf2_ros = None

OUTPUT_QOS = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
# Every scene message holds the whole shown map, so the last one, latched, is all a late
# subscriber (RViz started later, a planner restarted) needs; volatile subscribers match it too.
SCENE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _descriptor(param: Param) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(description=param.description, read_only=not param.live)
    if param.low is not None and isinstance(param.default, int):
        descriptor.integer_range = [IntegerRange(from_value=int(param.low), to_value=int(param.high))]
    elif param.low is not None:
        descriptor.floating_point_range = [FloatingPointRange(from_value=float(param.low),
                                                              to_value=float(param.high))]
    return descriptor


class P2RNode(Node):
    """The streaming P2R-Net node; `predictor` may be given (tests, benches), else it is loaded."""

    def __init__(self, predictor: Predictor | None = None, **node_kwargs: object) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        for param in PARAMS:
            self.declare_parameter(param.name, param.default, _descriptor(param))
        values = {p.name: self.get_parameter(p.name).value for p in PARAMS}
        check_values(values)

        self.source = make_source(values)
        if predictor is None:
            import torch
            torch.set_num_threads(values['threads'])
            predictor = Predictor.load(values['model_path'] or None, device=values['device'])
        self.stream = LayoutStream(predictor, self.source, make_window(values), make_settings(values))
        predictor.warm_up()  # the first window then costs what every later one costs
        self.k4a = K4ABodySelector(values['sensor_to_world'], values['body_id'], values['world_frame'])
        self.tf_buffer = None
        if values['transform_source'] == 'tf':
            if tf2_ros is None:
                raise ValueError('transform_source is tf, but tf2_ros does not import here (PyPI ROS has '
                                 'no tf2): use transform_source parameter and sensor_to_world')
            self.tf_buffer = tf2_ros.Buffer()
            self.tf_listener = tf2_ros.TransformListener(self.tf_buffer, self)

        # The window is shared by the executor thread (callbacks) and the worker (reads a copy).
        self._lock = threading.Lock()
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix='p2r_inference')
        self._running: Future | None = None
        self.stats = {'inferences': 0, 'inference_errors': 0, 'skipped_busy': 0, 'clock_jumps': 0,
                      'qos_incompatible': 0, 'input_lost': 0, 'wrong_type_publishers': 0,
                      'map_load_errors': 0, 'map_saves': 0, 'map_save_errors': 0}
        self._input_type = INPUT_TYPES[values['input_type']]
        self._warned_publishers: set[tuple[str, str, str]] = set()
        self.last_latency_s: float | None = None
        # The worker thread's CPU time for the same run: far below the latency means it waited
        # (for the GIL, for a core); close to it, with the latency high, means a slow or busy CPU.
        self.last_cpu_s: float | None = None
        self.last_prediction: Prediction | None = None
        self._received_at_last_report = 0
        self._last_report = time.monotonic()

        output_events = PublisherEventCallbacks(incompatible_qos=self._on_output_qos)
        self.layout_pub = self.create_publisher(MarkerArray, LAYOUT_TOPIC, OUTPUT_QOS,
                                                event_callbacks=output_events)
        self.samples_pub = self.create_publisher(MarkerArray, SAMPLES_TOPIC, OUTPUT_QOS,
                                                 event_callbacks=output_events)
        self.diagnostics_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, 10)
        self.scene_pub = self.create_publisher(MarkerArray, SCENE_TOPIC, SCENE_QOS,
                                               event_callbacks=output_events)
        publishers = {LAYOUT_TOPIC: self.layout_pub, SAMPLES_TOPIC: self.samples_pub,
                      SCENE_TOPIC: self.scene_pub}
        # Serialised by the output, so that publishing is one copy into DDS (p2r_ros.messages.cdr).

        def send(topic: str, data: bytes) -> None:
            publishers[topic].publish(data)

        self.output = LayoutOutput(send, make_style(values), values['output_frame'],
                                   make_confirm_settings(values))
        # The map is shared by the worker (updates) and the executor thread (services, diagnostics).
        self._map_lock = threading.Lock()
        self.map_path: Path | None = None       # where the map is saved; None: nowhere
        self._map_unsaved_reason = 'map_file is empty: the map is kept in memory only'
        self.scene_output = SceneOutput(self._open_map(values), send, make_style(values),
                                        values['output_frame'])
        self.scene_output.show()  # a loaded map is on p2r/scene (latched) before the first window
        self.create_service(Trigger, '~/save_map', self._on_save_map)
        self.create_service(Trigger, '~/clear_map', self._on_clear_map)
        input_qos = QoSProfile(depth=values['input_depth'],
                               reliability=qos_profile_sensor_data.reliability
                               if values['input_reliability'] == 'best_effort'
                               else ReliabilityPolicy.RELIABLE,
                               durability=qos_profile_sensor_data.durability)
        input_events = SubscriptionEventCallbacks(incompatible_qos=self._on_input_qos,
                                                  message_lost=self._on_message_lost)
        if values['input_type'] == 'pose_array':
            # Raw: the callback parses the bytes itself, 50x faster than rclpy's message objects.
            self.subscription = self.create_subscription(PoseArray, POSES_TOPIC, self._on_pose_array,
                                                         input_qos, event_callbacks=input_events, raw=True)
        else:
            self.subscription = self.create_subscription(MarkerArray, K4A_TOPIC, self._on_k4a_markers,
                                                         input_qos, event_callbacks=input_events)
        self.timer = self.create_timer(1.0 / values['inference_rate_hz'], self._on_tick)
        self.diagnostics_timer = self.create_timer(values['diagnostics_period_s'], self._publish_diagnostics)
        # A backward jump of ROS time (a bag replayed in a loop with /clock) clears the window.
        self._jump_handle = self.get_clock().create_jump_callback(
            JumpThreshold(min_forward=None, min_backward=Duration(nanoseconds=-1), on_clock_change=True),
            post_callback=self._on_time_jump)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        model = predictor.meta.get('preset', '?')
        model += ' (untrained)' if predictor.meta.get('untrained') else ''
        self.get_logger().info(
            f'P2R-Net {model} ready: {self.source.layout.name} joints on '
            f'{self.subscription.topic_name}, window {values["window_s"]:g} s, inference at '
            f'{values["inference_rate_hz"]:g} Hz, layouts on {self.layout_pub.topic_name}')

    # ---- scene map ---------------------------------------------------------------------------------
    def _open_map(self, values: dict) -> SceneMap:
        """The map of map_file when it holds one, else an empty map. A file that cannot be a map
        is reported in one line and counted, and never overwritten (someone may want it back): the
        node then keeps its map in memory. A directory that cannot take the file is a bad
        parameter, refused at start-up.
        """
        settings = make_map_settings(values)
        if not values['map_file']:
            return SceneMap(settings)
        path = Path(values['map_file']).expanduser()
        if path.is_dir() or not path.parent.is_dir() or not os.access(path.parent, os.W_OK):
            raise ParameterError(f'map_file {path}: not a file in a writable directory')
        if not path.exists():
            self.map_path = path
            return SceneMap(settings)
        try:
            scene = SceneMap.load(path, settings)
        except MapError as error:
            self.stats['map_load_errors'] += 1
            self._map_unsaved_reason = f'{error}; not overwriting it: move it away and restart'
            self.get_logger().error(f'{error}; starting with an empty map kept in memory only, '
                                    f'the file is left as it is')
            return SceneMap(settings)
        self.map_path = path
        self.get_logger().info(f'scene map {path}: {len(scene)} objects, {len(scene.shown())} shown')
        return scene

    def _save_map(self) -> str | None:
        """Save the map to map_file (the caller holds the map lock); why not, or None."""
        if self.map_path is None:
            return self._map_unsaved_reason
        try:
            self.scene_output.scene.save(self.map_path)
        except OSError as error:  # a full disk: the map stays in memory, the next change tries again
            self.stats['map_save_errors'] += 1
            self.get_logger().error(f'cannot save the scene map to {self.map_path}: {error}',
                                    throttle_duration_sec=5.0)
            return f'cannot save to {self.map_path}: {error}'
        self.stats['map_saves'] += 1
        return None

    def _on_save_map(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._map_lock:
            failure = self._save_map()
            count = len(self.scene_output.scene)
        response.success = failure is None
        response.message = failure or f'saved {count} objects to {self.map_path}'
        return response

    def _on_clear_map(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self._map_lock:
            removed = self.scene_output.scene.clear()
            self.scene_output.show()  # DELETEs every object on display
            failure = self._save_map() if self.map_path is not None else None
        response.success = failure is None
        response.message = failure or f'cleared {len(removed)} objects'
        self.get_logger().info(f'scene map cleared ({len(removed)} objects)')
        return response

    # ---- input -------------------------------------------------------------------------------------
    def _on_pose_array(self, raw: bytes) -> None:
        try:
            with self._lock:
                frame = self.stream.pose_array_frame(raw)
        except RejectedFrameError as rejection:
            self.get_logger().warn(f'rejected a pose message: {rejection}', throttle_duration_sec=5.0)
            return
        self._add(*frame)

    def _sensor_pose_from_tf(self, msg: MarkerArray) -> list[float] | None:
        """[x, y, z, qx, qy, qz, qw] of the message's frame in world_frame, from TF."""
        header = msg.markers[0].header
        try:
            t = self.tf_buffer.lookup_transform(self.k4a.world_frame, header.frame_id, header.stamp)
        except tf2_ros.TransformException as error:
            self.get_logger().warn(f'no transform {header.frame_id} -> {self.k4a.world_frame}: {error}',
                                   throttle_duration_sec=5.0)
            return None
        p, q = t.transform.translation, t.transform.rotation
        return [p.x, p.y, p.z, q.x, q.y, q.z, q.w]

    def _on_k4a_markers(self, msg: MarkerArray) -> None:
        pose = None
        if self.tf_buffer is not None and msg.markers:
            pose = self._sensor_pose_from_tf(msg)
            if pose is None:
                with self._lock:
                    self.stream.reject('no_transform')
                return
        with self._lock:
            frame = self.stream.k4a_frame(self.k4a, msg, pose)
        if frame is not None:
            self._add(*frame)

    def _add(self, stamp_ns: int, frame_id: str, points: np.ndarray) -> None:
        # Under sim time before the first /clock the node clock reads 0: no arrival time yet.
        arrival_ns = self.get_clock().now().nanoseconds or None
        try:
            with self._lock:
                result = self.stream.add(stamp_ns, frame_id, points, arrival_ns)
        except RejectedFrameError as rejection:
            self.get_logger().warn(f'rejected a pose message: {rejection}', throttle_duration_sec=5.0)
            return
        if result.reset is not None:
            self.get_logger().warn(f'pose window cleared ({result.reset.replace("_", " ")}) at a '
                                   f'message stamped {stamp_ns / 1e9:.3f} s in frame {frame_id!r}')

    def _on_time_jump(self, jump: TimeJump) -> None:
        with self._lock:
            had = len(self.stream.window)
            self.stream.clear()
            self.stats['clock_jumps'] += 1
        self.get_logger().warn(f'ROS time jumped by {jump.delta.nanoseconds / 1e9:+.3f} s: cleared the '
                               f'pose window ({had} frames)')

    def _on_input_qos(self, event: object) -> None:
        self.stats['qos_incompatible'] += 1
        self.get_logger().warn(f'a publisher on {self.subscription.topic_name} offers QoS this node cannot '
                               f'accept (policy {event.last_policy_kind.name}): its messages never arrive;'
                               f' set input_reliability or change the publisher',
                               throttle_duration_sec=5.0)

    def _on_message_lost(self, event: object) -> None:
        # The middleware saw sequence numbers it never delivered: input faster than the callbacks.
        self.stats['input_lost'] += event.total_count_change
        self.get_logger().warn(f'{event.total_count_change} pose messages lost before the node could take '
                               f'them (input_depth {self.subscription.qos_profile.depth})',
                               throttle_duration_sec=5.0)

    def _on_output_qos(self, event: object) -> None:
        self.stats['qos_incompatible'] += 1
        self.get_logger().warn(f'a subscriber of the layouts requests QoS the publisher does not offer '
                               f'(policy {event.last_policy_kind.name}); it gets nothing',
                               throttle_duration_sec=5.0)

    # ---- inference ---------------------------------------------------------------------------------
    def _on_tick(self) -> None:
        if self._running is not None and not self._running.done():
            self.stats['skipped_busy'] += 1
            return
        now_ns = self.get_clock().now().nanoseconds or None
        with self._lock:
            job = self.stream.take_job(self.samples_pub.get_subscription_count() > 0, now_ns)
            stale = self.stream.input_is_stale(now_ns)
        if stale and self.output.clear_stale():
            self.get_logger().info(f'no poses for {self.stream.settings.stale_timeout_s:g} s: deleted the '
                                   f'published layouts')
        if job is not None:
            self._running = self._worker.submit(self._infer, job)

    def _infer(self, job: Job) -> None:
        began, cpu_began = time.monotonic(), time.thread_time()
        try:
            prediction = self.stream.run(job)
        except Exception as error:  # a model failure must not stop the node; it is reported
            self.stats['inference_errors'] += 1
            self.get_logger().error(f'inference failed: {error}', throttle_duration_sec=5.0)
            return
        self.last_latency_s = time.monotonic() - began
        self.last_cpu_s = time.thread_time() - cpu_began
        self.stats['inferences'] += 1
        self.last_prediction = self.output.publish(prediction, job.window, job.with_samples)
        with self._map_lock:
            update = self.scene_output.take(prediction, job.window)
            if update is not None and update.changed and self.map_path is not None:
                self._save_map()
        if update is None:
            self.get_logger().warn(f'scene map: {self.scene_output.last_error}',
                                   throttle_duration_sec=5.0)

    # ---- parameters --------------------------------------------------------------------------------
    def _on_set_parameters(self, params: Sequence[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params if p.name in PARAM_BY_NAME}
        for name, value in changes.items():
            reason = check_value(name, value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        settings = {k: v for k, v in changes.items() if k in SETTINGS_PARAMS}
        style = {STYLE_PARAMS[k]: v for k, v in changes.items() if k in STYLE_PARAMS}
        map_settings = {MAP_PARAMS[k]: v for k, v in changes.items() if k in MAP_PARAMS}
        confirm = {CONFIRM_PARAMS[k]: v for k, v in changes.items() if k in CONFIRM_PARAMS}
        try:
            if settings:
                with self._lock:
                    self.stream.update(**settings)
            if map_settings:
                with self._map_lock:
                    scene = self.scene_output.scene
                    scene.settings = replace(scene.settings, **map_settings)
            if confirm:
                confirmation = self.output.confirmation
                confirmation.settings = replace(confirmation.settings, **confirm)
            if style:
                self.output.style = MarkerStyle(**{**vars(self.output.style), **style})
                self.scene_output.style = self.output.style
            if {'body_id', 'sensor_to_world', 'world_frame'} & changes.keys():
                self.k4a = K4ABodySelector(changes.get('sensor_to_world', self.k4a.sensor_to_world),
                                           changes.get('body_id', self.k4a.body_id),
                                           changes.get('world_frame', self.k4a.world_frame))
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        if 'output_frame' in changes:
            self.output.output_frame = self.scene_output.output_frame = changes['output_frame']
        if 'inference_rate_hz' in changes:
            self.timer.cancel()
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(1.0 / changes['inference_rate_hz'], self._on_tick)
        return SetParametersResult(successful=True)

    # ---- diagnostics -------------------------------------------------------------------------------
    def counters(self) -> dict[str, int]:
        """Every count the node keeps: received, window admissions and resets, rejections, skips."""
        with self._lock:
            out = self.stream.counters()
        out.update(self.stats)
        out.update(published_layouts=self.output.published, stale_clears=self.output.stale_clears,
                   unconfirmed_boxes=self.output.confirmation.held_back)
        with self._map_lock:
            scene = self.scene_output.scene
            out.update(map_objects=len(scene), map_shown=len(scene.shown()),
                       map_errors=self.scene_output.errors)
        return out

    def _check_input_publishers(self) -> None:
        """Publishers of another type on the input topic: DDS never connects them, so their
        messages arrive nowhere and are counted nowhere; the graph knows them. Warned once each,
        and their number is in the diagnostics.
        """
        topic = self.subscription.topic_name
        wrong = [info for info in self.get_publishers_info_by_topic(topic)
                 if info.topic_type != self._input_type]
        self.stats['wrong_type_publishers'] = len(wrong)
        for info in wrong:
            key = (info.node_namespace, info.node_name, info.topic_type)
            if key not in self._warned_publishers:
                self._warned_publishers.add(key)
                self.get_logger().warn(
                    f'{info.node_namespace.rstrip("/")}/{info.node_name} publishes {info.topic_type} '
                    f'on {topic}, which takes {self._input_type}: its messages never arrive')

    def _publish_diagnostics(self) -> None:
        self._check_input_publishers()
        now = time.monotonic()
        counts = self.counters()
        rate = (counts['received'] - self._received_at_last_report) / max(now - self._last_report, 1e-9)
        self._received_at_last_report, self._last_report = counts['received'], now
        window = self.stream.window
        level, message = DiagnosticStatus.OK, 'running'
        if rate == 0.0:
            level, message = DiagnosticStatus.WARN, 'no pose messages arriving'
        elif window.span_s < self.stream.settings.min_window_s:
            message = f'collecting poses: {window.span_s:.1f} of {self.stream.settings.min_window_s:g} s'
        if counts['inference_errors']:
            level, message = DiagnosticStatus.ERROR, f'{counts["inference_errors"]} inferences failed'
        values = {'input_rate_hz': f'{rate:.2f}', 'window_span_s': f'{window.span_s:.3f}',
                  'window_frames': str(len(window)),
                  **{key: '' if seconds is None else f'{seconds * 1e3:.1f}'
                     for key, seconds in (('inference_latency_ms', self.last_latency_s),
                                          ('inference_cpu_ms', self.last_cpu_s))},
                  **{k: str(v) for k, v in counts.items()}}
        status = DiagnosticStatus(level=level, name=f'{self.get_name()}: layout inference',
                                  hardware_id=self.get_fully_qualified_name(), message=message,
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        self.diagnostics_pub.publish(DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()),
                                                     status=[status]))

    def destroy_node(self) -> None:
        """Stop the worker (waiting for a running inference) before the node goes."""
        self._worker.shutdown(wait=True)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """`p2r_node [--ros-args ...]` (console entry point: p2r_ros.cli.node_main); SIGINT and SIGTERM
    stop it with code 0, a bad parameter or checkpoint raises a ValueError saying which.
    """
    with ros_process(args) as stop:
        try:
            node = P2RNode()
        except ParameterException as error:  # a parameter of the wrong type, from rclpy
            raise ParameterError(str(error)) from None
        # rclpy's C++ events executor: at 240 poses a second it takes about half the CPU of the
        # SingleThreadedExecutor, and the time it holds the GIL is time stolen from inference
        # (measured with bench/bench_node.py: docs/BENCHMARKS.md).
        executor = EventsExecutor()
        executor.add_node(node)
        try:
            while not stop.is_set() and rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
        finally:
            executor.shutdown()
            node.destroy_node()
    return 0


if __name__ == '__main__':
    sys.exit(run_program(main))
