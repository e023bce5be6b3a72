"""p2r_node over real DDS: streamed poses in, layouts out, and everything a live graph throws at it."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseArray
from k4a_driver import body_at, driver_message
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.time import Time
from ros_graph import make_node, probe, spin_until
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from p2r_ros.core.skeleton import NUM_JOINTS
from p2r_ros.messages.markers import SAMPLE_NS_PREFIX, layout_from_markers
from p2r_ros.messages.poses import joints_from_pose_array, pose_array
from p2r_ros.messages.topics import LAYOUT_TOPIC, POSES_TOPIC, SAMPLES_TOPIC
from p2r_ros.ros.node import P2RNode
from p2r_ros.streaming.params import PARAMS
from p2r_ros.streaming.window import PoseWindow

RELIABLE = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)
START_NS = 1_700_000_000_000_000_000
FRAME_NS = 33_333_333  # 30 Hz
ROOT = Path(__file__).resolve().parents[2]


def stream_and_listen(ros_context, executor, node):
    """A reliable pose publisher and a list filling with the node's layouts, both matched."""
    tester = probe(ros_context, executor)
    pub = tester.create_publisher(PoseArray, POSES_TOPIC, RELIABLE)
    got: list[MarkerArray] = []
    tester.create_subscription(MarkerArray, LAYOUT_TOPIC, got.append, RELIABLE)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0
                      and node.layout_pub.get_subscription_count() > 0)
    return pub, got


def frames(sample, count, first=0):
    """PoseArrays of a generated 30 fps sequence, stamped at 30 Hz from START_NS."""
    return [pose_array(sample.joints[i], START_NS + i * FRAME_NS, 'world')
            for i in range(first, first + count)]


def test_streamed_sequence_gives_the_predictors_layouts(ros_context, executor, shipped_predictor,
                                                        sample_30hz):
    # Every box of a window shown as the model gives it: each layout is compared with the
    # predictor's on that window alone (confirmation has tests of its own).
    settings = dict(input_reliability='reliable', input_depth=5000, window_s=20.0, min_window_s=8.0,
                    inference_rate_hz=4.0, min_new_frames=30, confirm_windows=0)
    node = make_node(ros_context, executor, shipped_predictor, **settings)
    pub, got = stream_and_listen(ros_context, executor, node)
    messages = frames(sample_30hz, min(len(sample_30hz.joints), 30 * 40))
    sent = iter(messages)
    began = time.monotonic()

    def publish_paced():  # 200 messages/s: faster than the stamps' 30 Hz, slower than the ticks
        due = int((time.monotonic() - began) * 200)
        while publish_paced.count < due and (m := next(sent, None)) is not None:
            pub.publish(m)
            publish_paced.count += 1
    publish_paced.count = 0
    # Windows with boxes, not messages: on a loaded machine the node skips busy ticks, and many of
    # the windows it does run hold no box above the publish threshold.
    def with_boxes():
        return sum(bool(layout_from_markers(msg).boxes) for msg in got)
    assert spin_until(executor, lambda: len(got) >= 4 and with_boxes() >= 2, step=publish_paced,
                      timeout_s=60.0), node.counters()
    compared = 0
    for msg in got:
        layout = layout_from_markers(msg)
        assert layout.frame_id == 'world'
        stamp = layout.stamp_ns if layout.boxes else None
        if stamp is None:
            continue
        # The node saw every frame up to the layout's stamp: the same window, built independently.
        reference = PoseWindow(20.0, 20000, 1 / 30.0, 5.0, 2.0)
        for m in messages:
            if m.header.stamp.sec * 10**9 + m.header.stamp.nanosec > stamp:
                break
            joints, mask = node.source.convert(joints_from_pose_array(m))
            reference.push(m.header.stamp.sec * 10**9 + m.header.stamp.nanosec, joints, mask, 'world')
        expected = shipped_predictor.predict(reference.trajectory(), threshold=0.5)
        assert [b.label for b in layout.boxes] == [b.label for b in expected.boxes]
        np.testing.assert_allclose([b.center for b in layout.boxes], [b.center for b in expected.boxes],
                                   atol=1e-5)
        np.testing.assert_allclose([b.size for b in layout.boxes], [b.size for b in expected.boxes],
                                   atol=1e-5)
        np.testing.assert_allclose([b.score for b in layout.boxes], [b.score for b in expected.boxes],
                                   atol=0.006)
        compared += 1
    assert compared >= 2, 'the shipped model found boxes in fewer than two windows'
    counts = node.counters()
    assert counts['inferences'] >= 4 and counts['inference_errors'] == 0
    assert counts['unconfirmed_boxes'] == 0
    # The worker thread's CPU time of the last run is real and within its wall time.
    assert 0.0 < node.last_cpu_s <= node.last_latency_s + 1e-3
    node.destroy_node()


def test_bad_input_is_counted_and_the_node_keeps_working(ros_context, executor, shipped_predictor,
                                                         sample_30hz):
    node = make_node(ros_context, executor, shipped_predictor, input_reliability='reliable',
                     input_depth=20000, min_window_s=2.0, inference_rate_hz=5.0, window_s=30.0)
    tester = probe(ros_context, executor)
    pub = tester.create_publisher(PoseArray, POSES_TOPIC, QoSProfile(depth=20000,
                                                                     reliability=ReliabilityPolicy.RELIABLE))
    diagnostics: list[DiagnosticArray] = []
    tester.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    layouts: list[MarkerArray] = []
    tester.create_subscription(MarkerArray, LAYOUT_TOPIC, layouts.append, RELIABLE)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0)

    good = frames(sample_30hz, 200)
    bad = []
    nan = pose_array(np.full((NUM_JOINTS, 3), np.nan), START_NS + 10, 'world')
    bad.append(nan)
    bad.append(pose_array(np.zeros((5, 3)), START_NS + 20, 'world'))           # wrong joint count
    bad.append(PoseArray())                                                   # empty
    bad.append(pose_array(np.full((NUM_JOINTS, 3), 5e4), START_NS + 30, 'world'))  # absurd: 50 km
    for m in good[:100] + bad:
        pub.publish(m)
    backwards = [good[50], good[90]]                      # older than the newest: out of order
    for m in backwards:
        pub.publish(m)
    for m in good[100:]:
        pub.publish(m)

    def counted():
        c = node.counters()
        return c['received'] >= 206
    assert spin_until(executor, counted, timeout_s=20.0)
    c = node.counters()
    assert c['rejected_no_joints'] == 1 and c['rejected_joint_count'] == 1
    assert c['rejected_empty'] == 1 and c['rejected_absurd_coordinates'] == 1
    assert c['out_of_order'] == 2 and c['accepted'] == 200

    # A frame change and a jump 100 s back each clear the window once.
    pub.publish(pose_array(sample_30hz.joints[0], START_NS + 201 * FRAME_NS, 'map'))
    pub.publish(pose_array(sample_30hz.joints[1], START_NS - 100 * 10**9, 'map'))
    assert spin_until(executor, lambda: node.counters()['reset_time_jump'] == 1)
    assert node.counters()['reset_frame_change'] == 1 and len(node.stream.window) == 1
    assert node.counters()['inference_errors'] == 0

    assert spin_until(executor, lambda: any(
        {kv.key: kv.value for kv in d.status[0].values}.get('rejected_joint_count') == '1'
        for d in diagnostics), timeout_s=5.0)
    node.destroy_node()


def test_a_burst_of_10000_messages_is_taken_or_counted_as_lost(ros_context, executor, shipped_predictor,
                                                               sample_30hz):
    node = make_node(ros_context, executor, shipped_predictor, min_window_s=2.0, inference_rate_hz=5.0)
    tester = probe(ros_context, executor)
    pub = tester.create_publisher(PoseArray, POSES_TOPIC, qos_profile_sensor_data)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0)
    for i in range(10_000):  # as fast as the publisher goes: the depth-100 queue overflows
        pub.publish(pose_array(sample_30hz.joints[i % len(sample_30hz.joints)],
                               START_NS + i * FRAME_NS, 'world'))
    spin_until(executor, lambda: False, timeout_s=3.0)  # let everything in flight arrive
    c = node.counters()
    # Keep-last queues hold the newest messages: what arrives is the end of the burst, in order.
    assert 0 < c['received'] <= 10_000 and c['accepted'] == c['received']
    assert node.stream.window.newest_stamp_ns == START_NS + 9_999 * FRAME_NS
    # Then the node still takes a normal stream and infers on it.
    before = c['inferences']
    sent = [pose_array(sample_30hz.joints[i % len(sample_30hz.joints)], START_NS + i * FRAME_NS,
                       'world') for i in range(10_000, 10_300)]
    for m in sent:
        pub.publish(m)
        executor.spin_once(timeout_sec=0.01)
    assert spin_until(executor, lambda: node.counters()['inferences'] > before, timeout_s=20.0)
    node.destroy_node()


def test_incompatible_publisher_is_reported(ros_context, executor, shipped_predictor):
    node = make_node(ros_context, executor, shipped_predictor, input_reliability='reliable')
    tester = probe(ros_context, executor)
    tester.create_publisher(PoseArray, POSES_TOPIC, qos_profile_sensor_data)  # best effort
    assert spin_until(executor, lambda: node.counters()['qos_incompatible'] >= 1)
    node.destroy_node()


def _set(executor, client, name, value, kind):
    request = SetParameters.Request(parameters=[ParameterMsg(name=name, value=ParameterValue(
        type=kind, **{ {ParameterType.PARAMETER_DOUBLE: 'double_value',
                        ParameterType.PARAMETER_INTEGER: 'integer_value',
                        ParameterType.PARAMETER_STRING: 'string_value'}[kind]: value}))])
    future = client.call_async(request)
    executor.spin_until_future_complete(future, timeout_sec=5.0)
    return future.result().results[0]


def test_parameters_are_validated_and_applied_live(ros_context, executor, shipped_predictor):
    node = make_node(ros_context, executor, shipped_predictor)
    tester = probe(ros_context, executor)
    client = tester.create_client(SetParameters, '/p2r_node/set_parameters')
    assert client.wait_for_service(timeout_sec=5.0)
    result = _set(executor, client, 'score_threshold', 1.5, ParameterType.PARAMETER_DOUBLE)
    assert not result.successful and node.stream.settings.score_threshold == 0.5
    assert _set(executor, client, 'score_threshold', 0.3, ParameterType.PARAMETER_DOUBLE).successful
    assert node.stream.settings.score_threshold == 0.3
    assert _set(executor, client, 'num_samples', 3, ParameterType.PARAMETER_INTEGER).successful
    assert node.stream.settings.num_samples == 3
    assert _set(executor, client, 'inference_rate_hz', 4.0, ParameterType.PARAMETER_DOUBLE).successful
    assert node.timer.timer_period_ns == 250_000_000
    assert _set(executor, client, 'box_alpha', 0.9, ParameterType.PARAMETER_DOUBLE).successful
    assert node.output.style.box_alpha == 0.9
    assert node.output.confirmation.settings.windows == 2
    assert _set(executor, client, 'confirm_windows', 0, ParameterType.PARAMETER_INTEGER).successful
    assert node.output.confirmation.settings.windows == 0
    result = _set(executor, client, 'confirm_distance_m', -1.0, ParameterType.PARAMETER_DOUBLE)
    assert not result.successful and node.output.confirmation.settings.distance_m == 0.5
    result = _set(executor, client, 'model_path', '/tmp/other', ParameterType.PARAMETER_STRING)
    assert not result.successful and 'read-only' in result.reason
    result = _set(executor, client, 'input_reliability', 'reliable', ParameterType.PARAMETER_STRING)
    assert not result.successful
    node.destroy_node()


def test_params_file_values_apply_and_bad_values_refuse_to_start(ros_context, shipped_predictor):
    node = P2RNode(shipped_predictor, context=ros_context, cli_args=[
        '--ros-args', '--params-file', str(ROOT / 'config' / 'p2r_node.yaml'), '-p', 'window_s:=30.0'])
    declared = {p.name: p.default for p in PARAMS}
    for name, default in declared.items():
        value = node.get_parameter(name).value
        assert (list(value) if isinstance(default, list) else value) == \
            (default if name != 'window_s' else 30.0), name
    node.destroy_node()
    with pytest.raises(ValueError, match='input_reliability'):
        P2RNode(shipped_predictor, context=ros_context,
                parameter_overrides=[Parameter('input_reliability', value='sometimes')])


def test_samples_are_built_only_for_subscribers(ros_context, executor, shipped_predictor, sample_30hz):
    node = make_node(ros_context, executor, shipped_predictor, input_reliability='reliable',
                     input_depth=1000, min_window_s=5.0, inference_rate_hz=5.0, num_samples=3,
                     score_threshold=0.2)
    tester = probe(ros_context, executor)
    pub = tester.create_publisher(PoseArray, POSES_TOPIC, RELIABLE)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0)
    for m in frames(sample_30hz, 300):
        pub.publish(m)
    assert spin_until(executor, lambda: node.counters()['inferences'] >= 1)
    assert node.last_prediction.samples == ()
    samples: list[MarkerArray] = []
    tester.create_subscription(MarkerArray, SAMPLES_TOPIC, samples.append, RELIABLE)
    assert spin_until(executor, lambda: node.samples_pub.get_subscription_count() > 0)
    for m in frames(sample_30hz, 300, first=300):
        pub.publish(m)
    assert spin_until(executor, lambda: samples, timeout_s=10.0)
    spaces = {m.ns for m in samples[-1].markers}
    assert spaces <= {f'{SAMPLE_NS_PREFIX}{k}' for k in range(3)}
    assert len(node.last_prediction.samples) == 3
    node.destroy_node()


def test_sim_time_stamps_and_a_backward_clock_jump_clears_the_window(ros_context, executor,
                                                                    shipped_predictor, sample_30hz):
    node = make_node(ros_context, executor, shipped_predictor, use_sim_time=True,
                     input_reliability='reliable', input_depth=1000, min_window_s=2.0,
                     inference_rate_hz=2.0)
    tester = probe(ros_context, executor)
    clock = tester.create_publisher(Clock, '/clock', 10)
    pub = tester.create_publisher(PoseArray, POSES_TOPIC, RELIABLE)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0 and clock.get_subscription_count())
    assert node.get_clock().now().nanoseconds == 0
    sent = frames(sample_30hz, 150)
    for m in sent:
        pub.publish(m)
    assert spin_until(executor, lambda: node.counters()['received'] == 150)
    assert node.counters()['inferences'] == 0  # no /clock yet: the timer has not run
    t = {'ns': START_NS, 'wall': time.monotonic()}

    def advance():  # sim time runs with the stamps, 10x faster than wall time; the 2 Hz timer follows
        now = time.monotonic()
        if now - t['wall'] >= 0.01:  # unpaced, the timer would fire thousands of times a second
            t['ns'] += 100_000_000
            t['wall'] = now
            clock.publish(Clock(clock=Time(nanoseconds=t['ns']).to_msg()))
    assert spin_until(executor, lambda: node.counters()['inferences'] >= 1, step=advance, timeout_s=15.0)
    assert node.get_clock().now().nanoseconds >= START_NS
    assert node.last_prediction.ml.stamp_ns == START_NS + 149 * FRAME_NS
    assert len(node.stream.window) > 0
    clock.publish(Clock(clock=Time(nanoseconds=START_NS - 50 * 10**9).to_msg()))
    assert spin_until(executor, lambda: node.counters()['clock_jumps'] >= 1)
    assert len(node.stream.window) == 0
    node.destroy_node()


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_console_script_stops_cleanly_on_signals(ros_context, executor, signum):
    script = Path(sys.executable).parent / 'p2r_node'
    assert script.exists(), 'p2r_node console script missing: pip install -e . again'
    proc = subprocess.Popen([str(script), '--ros-args', '--params-file',
                             str(ROOT / 'config' / 'p2r_node.yaml'), '-p', 'inference_rate_hz:=5.0',
                             '-r', f'{POSES_TOPIC}:=/mocap/poses'],
                            env=os.environ.copy(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    tester = probe(ros_context, executor)
    pub = tester.create_publisher(PoseArray, '/mocap/poses', qos_profile_sensor_data)
    try:
        # The remapped subscription appears once the model is loaded and the node is up.
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0, timeout_s=60.0)
        end = time.monotonic() + 1.0
        i = 0
        while time.monotonic() < end:  # signal it while messages are arriving
            pub.publish(pose_array(np.zeros((NUM_JOINTS, 3)), START_NS + i * FRAME_NS, 'world'))
            i += 1
            executor.spin_once(timeout_sec=0.01)
        proc.send_signal(signum)
        assert proc.wait(timeout=20) == 0, proc.stdout.read().decode()
    finally:
        if proc.poll() is None:
            proc.kill()


def test_console_script_explains_bad_parameters():
    script = Path(sys.executable).parent / 'p2r_node'
    run = subprocess.run([str(script), '--ros-args', '-p', 'convention:=sideways'], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == [
        "p2r: error: convention must be one of ros, unity, got 'sideways'"]


def test_azure_kinect_input_follows_one_body_into_the_world_frame(ros_context, executor,
                                                                 shipped_predictor):
    node = make_node(ros_context, executor, shipped_predictor, input_type='k4a_marker_array',
                     input_reliability='reliable', world_frame='map',
                     sensor_to_world=[1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0])
    tester = probe(ros_context, executor)
    pub = tester.create_publisher(MarkerArray, 'body_tracking_data', RELIABLE)
    assert spin_until(executor, lambda: pub.get_subscription_count() > 0)
    for i in range(3):
        pub.publish(driver_message({2: body_at(3.0), 4: body_at(1.5)}, stamp_ns=START_NS + i * FRAME_NS))
    pub.publish(MarkerArray())  # nobody in view
    assert spin_until(executor, lambda: node.counters()['received'] == 4)
    c = node.counters()
    assert c['accepted'] == 3 and c['rejected_no_body'] == 1
    window = node.stream.window.trajectory()
    assert window.frame_id == 'map' and node.k4a.following == 4
    # The pelvis (K4ABT joint 0) is copied to the SMPL pelvis, shifted by the transform.
    np.testing.assert_allclose(window.joints[-1, 0], body_at(1.5)[0] + [1.0, 2.0, 0.0], atol=1e-6)
    node.destroy_node()


def test_layouts_are_deleted_when_the_input_goes_silent(ros_context, executor, shipped_predictor,
                                                        sample_30hz):
    from visualization_msgs.msg import Marker

    # The poses arrive in one burst, so one window runs: its boxes are shown as given.
    node = make_node(ros_context, executor, shipped_predictor, input_reliability='reliable',
                     input_depth=1000, min_window_s=2.0, inference_rate_hz=5.0, score_threshold=0.2,
                     stale_timeout_s=1.0, confirm_windows=0)
    pub, got = stream_and_listen(ros_context, executor, node)
    for m in frames(sample_30hz, 300):
        pub.publish(m)
    assert spin_until(executor, lambda: any(m.markers for m in got))
    assert spin_until(executor, lambda: node.counters()['stale_clears'] == 1, timeout_s=5.0)
    assert spin_until(executor, lambda: got[-1].markers and all(
        m.action == Marker.DELETE for m in got[-1].markers))
    # The clear deletes exactly what the last layout before it showed.
    shown = {(m.ns, m.id) for m in got[-2].markers if m.action == Marker.ADD}
    assert shown and {(m.ns, m.id) for m in got[-1].markers} == shown
    done = node.counters()['inferences']
    spin_until(executor, lambda: False, timeout_s=1.0)
    after = node.counters()
    assert after['stale_clears'] == 1  # once, not at every tick
    # What the window still holds is as old as the silence: no new layouts come from it.
    assert after['inferences'] == done and after['skipped_stale_input'] >= 4
    node.destroy_node()
