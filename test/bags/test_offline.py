"""Recordings end to end: offline bag processing, replay into the live node, and bad recordings."""

import array
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_graph import play_through, spin_until
from visualization_msgs.msg import Marker, MarkerArray

from p2r_ros.bags.bag import bag_topics, read_messages
from p2r_ros.bags.offline import process_bag, process_trajectory
from p2r_ros.bags.recording import read_ground_truth, write_recording
from p2r_ros.cli import main
from p2r_ros.core.layout import Prediction
from p2r_ros.core.resources import share_path
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.messages.markers import layout_from_markers, scene_from_markers
from p2r_ros.messages.poses import parse_pose_array
from p2r_ros.messages.topics import GROUND_TRUTH_TOPIC, LAYOUT_TOPIC, SCENE_TOPIC
from p2r_ros.messages.topics import RECORDED_POSES_TOPIC as POSES
from p2r_ros.ros.node import P2RNode
from p2r_ros.ros.replay import Replayer
from p2r_ros.streaming.params import defaults, make_settings, make_source, make_window
from p2r_ros.streaming.scene_map import SceneMap
from p2r_ros.streaming.stream import Job, LayoutStream, run_job

SETTINGS = dict(window_s=20.0, min_window_s=5.0, inference_rate_hz=2.0, num_samples=3)
SECONDS = 30


@pytest.fixture(scope='module')
def recording(tmp_path_factory, sample_30hz):
    """The first 30 s of a generated 30 fps sequence as an MCAP bag, with its ground truth."""
    path = tmp_path_factory.mktemp('rec') / 'rec.mcap'
    traj = Trajectory.from_array(sample_30hz.joints[:30 * SECONDS], fps=30.0)
    write_recording(path, traj, 30.0, ground_truth=(sample_30hz.target_boxes, sample_30hz.target_labels))
    return path


def values(**changes):
    return {**defaults(), **SETTINGS, **changes}


def run_collecting(*args, **kwargs):
    """process_bag, and every (tick, prediction) it published, in order, as the model gave it."""
    published = []
    result = process_bag(*args, on_layout=lambda tick, p: published.append((tick, p)), **kwargs)
    assert result.layouts == len(published)
    if published:  # the last layout as shown: the model's, its confirmed boxes (streaming.confirm)
        last = published[-1][1]
        assert result.last.ml.stamp_ns == last.ml.stamp_ns
        assert set(result.last.ml.boxes) <= set(last.ml.boxes)
    else:
        assert result.last is None
    return result, published


def test_offline_processing_is_deterministic_and_copies_the_recording(tmp_path, recording,
                                                                       shipped_predictor):
    first, first_layouts = run_collecting(recording, POSES, shipped_predictor, values(),
                                          out_bag=tmp_path / 'a.mcap', progress=False)
    second, second_layouts = run_collecting(recording, POSES, shipped_predictor, values(),
                                            out_bag=tmp_path / 'b.mcap', progress=False)
    assert first.counters == second.counters and first.counters['accepted'] == 30 * SECONDS
    assert first_layouts == second_layouts
    # Ticks at whole multiples of the 0.5 s period of bag time, from 5 s of poses on.
    ticks = [t for t, _ in first_layouts]
    assert all(t % 500_000_000 == 0 for t in ticks) and len(ticks) >= 2 * (SECONDS - 5) - 1
    # Same messages (decoded: rclpy leaves CDR padding bytes unset, so raw bytes may differ there).
    a = [(m.topic, m.log_time_ns, m.decode()) for m in read_messages(tmp_path / 'a.mcap')]
    assert a == [(m.topic, m.log_time_ns, m.decode()) for m in read_messages(tmp_path / 'b.mcap')]
    copied = [(m.topic, m.log_time_ns, m.raw) for m in read_messages(recording)]
    assert [(m.topic, m.log_time_ns, m.raw) for m in read_messages(tmp_path / 'a.mcap', [
        POSES, GROUND_TRUTH_TOPIC])] == copied  # the recording is copied byte for byte
    assert bag_topics(tmp_path / 'a.mcap')['/p2r/layout'] == 'visualization_msgs/msg/MarkerArray'
    # The markers in the bag are the predictions' confirmed boxes (each kept where one of the two
    # windows before, as the model gave them, had its class within 0.5 m), stamped with the newest
    # pose of their window.
    layouts = [m for m in read_messages(tmp_path / 'a.mcap', ['/p2r/layout'])]
    assert len(layouts) == len(first_layouts)
    predictions = [p for _, p in first_layouts]
    for i, (message, (tick, prediction)) in enumerate(zip(layouts, first_layouts, strict=True)):
        parsed = layout_from_markers(message.decode())
        confirmed = [b for b in prediction.ml.boxes if any(
            e.label == b.label and np.hypot(e.center[0] - b.center[0], e.center[1] - b.center[1]) <= 0.5
            for earlier in predictions[max(i - 2, 0):i] for e in earlier.ml.boxes)]
        assert message.log_time_ns == tick
        assert [b.label for b in parsed.boxes] == [b.label for b in confirmed]
        if parsed.boxes:
            assert tick - 34_000_000 < parsed.stamp_ns <= tick


def test_a_pose_file_gets_the_windows_its_bag_gets(recording, sample_30hz, shipped_predictor):
    """A long pose file streams through the same windows and ticks as a bag of the same poses."""
    start_ns = next(read_messages(recording, [POSES])).log_time_ns  # write_recording's start
    frames = 30 * SECONDS
    stamps = start_ns + np.round(np.arange(frames) * 1e9 / 30).astype(np.int64)
    traj = Trajectory.from_array(sample_30hz.joints[:frames], timestamps_ns=stamps)
    from_file = []
    result = process_trajectory(traj, shipped_predictor, values(), progress=False,
                                on_layout=lambda tick, p: from_file.append((tick, p)))
    bag_result, from_bag = run_collecting(recording, POSES, shipped_predictor, values(), progress=False)
    assert len(from_file) >= 2 * (SECONDS - 5) - 1 and result.layouts == len(from_file)
    assert from_file == from_bag and result.last == bag_result.last
    assert result.counters['accepted'] == 30 * SECONDS
    # Both fuse every window into the scene map through the same code: the same map, ids and all.
    assert len(result.map) >= 1 and result.counters['map_errors'] == 0
    assert result.map.to_dict() == bag_result.map.to_dict()


def windows_ending_at(recording, stamps_ns, predictor, settings):
    """The maximum-likelihood layout of the window the stream holds once every recorded pose up to
    each of `stamps_ns` has arrived, by stamp: what a live node that received exactly those poses
    publishes, whenever its tick fired.
    """
    stream = LayoutStream(predictor, make_source(settings), make_window(settings), make_settings(settings))
    wanted, layouts = sorted(set(stamps_ns)), {}
    for message in read_messages(recording, [POSES]):
        stamp_ns, frame_id, points = parse_pose_array(message.raw)
        while wanted and wanted[0] < stamp_ns:  # a stamp that is no pose's cannot be matched
            wanted.pop(0)
        stream.add(stamp_ns, frame_id, points)
        if wanted and wanted[0] == stamp_ns:
            job = Job(stream.window.trajectory(), stream.settings, with_samples=False)
            layouts[wanted.pop(0)] = run_job(predictor, job).ml
    return layouts


def test_replayed_bag_gives_the_live_node_the_offline_layouts(ros_context, executor, recording,
                                                             shipped_predictor):
    # A low publish threshold, so that most windows of these 30 s have boxes to compare by, each
    # window's shown as it came (a loaded machine's late tick changes the window before as well).
    live_settings = {**SETTINGS, 'num_samples': 0, 'score_threshold': 0.3, 'confirm_windows': 0}
    _, offline = run_collecting(recording, POSES, shipped_predictor, values(**live_settings),
                                progress=False)
    by_stamp = {p.ml.stamp_ns: p.ml for _, p in offline}
    node = P2RNode(shipped_predictor, context=ros_context, parameter_overrides=[
        Parameter('use_sim_time', value=True), Parameter('input_reliability', value='reliable'),
        Parameter('input_depth', value=2000), *[Parameter(k, value=v) for k, v in live_settings.items()]])
    executor.add_node(node)
    replayer = Replayer(str(recording), [POSES], rate=2.0, context=ros_context)
    probe = replayer  # the replayer node also records the layouts
    got: list[MarkerArray] = []
    probe.create_subscription(MarkerArray, LAYOUT_TOPIC, got.append,
                              QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    executor.add_node(replayer)
    assert spin_until(executor, lambda: replayer.publishers_by_topic[POSES].get_subscription_count()
                      and node.layout_pub.get_subscription_count())
    play_through(executor, replayer, timeout_s=30.0)
    assert replayer.sent == 30 * SECONDS and node.counters()['accepted'] == 30 * SECONDS
    live = [layout_from_markers(m) for m in got]
    live = [layout for layout in live if layout.boxes]
    assert len(live) >= 10
    # The live timer fires at the offline ticks' instants of bag time, so most windows are the
    # offline ones; on a loaded machine a tick can fire before the poses of its instant are taken,
    # and its window then ends a pose or two earlier. Each live layout is the prediction on the
    # poses up to its stamp, whichever those are.
    assert sum(layout.stamp_ns in by_stamp for layout in live) >= 0.3 * len(live)
    expected = windows_ending_at(recording, [layout.stamp_ns for layout in live], shipped_predictor,
                                 values(**live_settings))
    assert set(expected) == {layout.stamp_ns for layout in live}
    for layout in live:
        reference = expected[layout.stamp_ns]
        if layout.stamp_ns in by_stamp:  # the offline run's own window
            assert [b.label for b in by_stamp[layout.stamp_ns].boxes] == [b.label for b in reference.boxes]
        assert [b.label for b in layout.boxes] == [b.label for b in reference.boxes]
        np.testing.assert_allclose([b.center for b in layout.boxes], [b.center for b in reference.boxes],
                                   atol=1e-5)
    node.destroy_node()


def test_predict_bag_command_writes_the_layout_bag_and_json(tmp_path, recording, capsys):
    code = main(['predict', str(recording), '--out', str(tmp_path / 'layout.json'), '--out-bag',
                 str(tmp_path / 'layout.mcap'), '--quiet', '--samples', '2'])
    assert code == 0
    data = json.loads((tmp_path / 'layout.json').read_text())
    prediction = Prediction.from_dict(data)
    assert len(prediction.samples) == 2
    # The scene map of every window sits beside the last window's layout, and the bag shows it.
    scene = SceneMap.from_dict(data['map'])
    assert len(scene) >= 1 and scene.frame_id == prediction.ml.frame_id
    topics = bag_topics(tmp_path / 'layout.mcap')
    assert set(topics) == {POSES, GROUND_TRUTH_TOPIC, '/p2r/layout', '/p2r/layout_samples', '/p2r/scene'}
    last_scene = list(read_messages(tmp_path / 'layout.mcap', ['/' + SCENE_TOPIC]))[-1].decode()
    assert {i: b.label for i, b in scene_from_markers(last_scene).items()} == \
        {o.id: o.label for o in scene.shown()}
    boxes, labels = read_ground_truth(tmp_path / 'layout.mcap')
    assert len(boxes) == len(labels) > 0
    out = capsys.readouterr().out
    assert 'pose messages' in out and f'scene map: {len(scene)} objects' in out


def test_predict_of_a_one_window_pose_file_writes_the_map_of_that_window(tmp_path, sample_30hz):
    path = tmp_path / 'take.npz'
    np.savez(path, joints=sample_30hz.joints[:30 * 20], fps=30.0)
    assert main(['predict', str(path), '--out', str(tmp_path / 'o.json'), '--quiet']) == 0
    data = json.loads((tmp_path / 'o.json').read_text())
    scene = SceneMap.from_dict(data['map'])
    # Every box of the one window is a new object, ids in the layout's order.
    assert [(o.id, o.label) for o in scene.objects()] == list(enumerate(b['label'] for b in data['ml']))
    assert all(o.windows == 1 and o.first_seen_ns == data['stamp_ns'] for o in scene.objects())


def _damaged(tmp_path, recording, kind):
    if kind == 'missing':
        return tmp_path / 'nothing.mcap'
    if kind == 'truncated':
        path = tmp_path / 'cut.mcap'
        data = recording.read_bytes()
        path.write_bytes(data[:len(data) // 2])
        return path
    if kind == 'not a bag':
        path = tmp_path / 'notes.mcap'
        path.write_text('these are not the bytes you are looking for')
        return path
    if kind == 'unknown storage':
        path = tmp_path / 'bag'
        path.mkdir()
        (path / 'metadata.yaml').write_text('rosbag2_bagfile_information:\n  storage_identifier: hdf5\n')
        return path
    raise AssertionError(kind)


@pytest.mark.parametrize('kind', ['missing', 'truncated', 'not a bag', 'unknown storage'])
def test_bad_recordings_fail_in_one_line_and_leave_nothing(tmp_path, recording, capsys, kind):
    bag = _damaged(tmp_path, recording, kind)
    out, out_bag = tmp_path / 'out.json', tmp_path / 'out.mcap'
    code = main(['predict', str(bag), '--out', str(out), '--out-bag', str(out_bag), '--quiet'])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith('p2r: error:'), err
    assert not out.exists() and not out_bag.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith('.out')]  # no partial files


@pytest.mark.parametrize('args, message', [
    (['--topic', '/other'], 'has no topic /other'),
    (['--topic', GROUND_TRUTH_TOPIC], 'carries visualization_msgs/msg/MarkerArray'),
])
def test_wrong_topics_are_named(tmp_path, recording, capsys, args, message):
    code = main(['predict', str(recording), '--out', str(tmp_path / 'o.json'), '--quiet', *args])
    assert code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / 'o.json').exists()


def test_empty_bag_and_unwritable_outputs(tmp_path, recording, capsys):
    from p2r_ros.bags.bag import BagWriter

    empty = tmp_path / 'empty.mcap'
    with BagWriter(empty):
        pass
    assert main(['predict', str(empty), '--out', str(tmp_path / 'o.json'), '--quiet']) == 2
    assert 'holds no messages' in capsys.readouterr().err
    blocker = tmp_path / 'a_file'
    blocker.write_text('')  # a path through a file is unwritable for every user, root included
    assert main(['predict', str(recording), '--out-bag', str(blocker / 'o.mcap'), '--quiet']) == 2
    assert 'not a writable directory' in capsys.readouterr().err
    assert main(['predict', str(recording), '--out', str(blocker / 'o.json'), '--quiet']) == 2
    assert 'not a writable directory' in capsys.readouterr().err


def test_replay_console_script_stops_cleanly_and_explains_bad_bags(tmp_path, recording):
    script = Path(sys.executable).parent / 'p2r_replay'
    bad = subprocess.run([str(script), str(tmp_path / 'none.mcap')], capture_output=True, text=True,
                         timeout=60)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [
        f'p2r: error: bag {tmp_path / "none.mcap"} not found']
    proc = subprocess.Popen([str(script), str(recording), '--loop'], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, env=os.environ.copy())
    try:
        try:
            proc.wait(timeout=3.0)
        except subprocess.TimeoutExpired:
            pass
        assert proc.poll() is None, proc.stdout.read().decode()  # still playing (in a loop)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()


def test_sqlite3_recordings_go_through_the_same_pipeline(tmp_path, sample_30hz, recording, shipped_predictor):
    path = tmp_path / 'rec_db3'
    traj = Trajectory.from_array(sample_30hz.joints[:30 * SECONDS], fps=30.0)
    write_recording(path, traj, 30.0, storage='sqlite3')
    assert (path / 'rec_db3.db3').is_file()
    _, from_db3 = run_collecting(path, POSES, shipped_predictor, values(num_samples=0),
                                 out_bag=tmp_path / 'out_db3', storage='sqlite3', progress=False)
    _, from_mcap = run_collecting(recording, POSES, shipped_predictor, values(num_samples=0),
                                  progress=False)
    assert [p.ml for _, p in from_db3] == [p.ml for _, p in from_mcap]
    assert bag_topics(tmp_path / 'out_db3')['/p2r/layout'] == 'visualization_msgs/msg/MarkerArray'


def test_worker_processes_give_the_single_process_output(tmp_path, recording, shipped_predictor):
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as in the workers, so that the float sums run in the same order
    try:
        _, one = run_collecting(recording, POSES, shipped_predictor, values(),
                                out_bag=tmp_path / '1.mcap', progress=False)
    finally:
        torch.set_num_threads(threads)
    _, two = run_collecting(recording, POSES, shipped_predictor, values(),
                            out_bag=tmp_path / '2.mcap', progress=False, workers=2)
    assert one == two
    assert [(m.topic, m.log_time_ns, m.decode()) for m in read_messages(tmp_path / '1.mcap')] == \
        [(m.topic, m.log_time_ns, m.decode()) for m in read_messages(tmp_path / '2.mcap')]
    with pytest.raises(ValueError, match='workers'):
        process_bag(recording, POSES, shipped_predictor, values(), workers=0)


def far_floats(a, b, tol=1e-5, where='') -> list[tuple[str, float]]:
    """The float fields of a and b (ROS messages field by field, mappings, sequences, scalars)
    further apart than tol, as (where, difference); everything else must be equal.
    """
    if hasattr(a, 'get_fields_and_field_types'):
        assert type(a) is type(b), where
        return [f for name in a.get_fields_and_field_types()
                for f in far_floats(getattr(a, name), getattr(b, name), tol, f'{where}.{name}')]
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        return [f for key in a for f in far_floats(a[key], b[key], tol, f'{where}[{key!r}]')]
    if isinstance(a, list | tuple | array.array | np.ndarray):
        assert len(a) == len(b), where
        return [f for i, (x, y) in enumerate(zip(a, b, strict=True))
                for f in far_floats(x, y, tol, f'{where}[{i}]')]
    if isinstance(a, float | np.floating):
        return [(where, abs(a - b))] if abs(a - b) > tol else []
    assert a == b, f'{where}: {a!r} != {b!r}'
    return []


def assert_close(a, b, tol=1e-5, where='') -> None:
    """a == b, floats within tol (far_floats)."""
    far = far_floats(a, b, tol, where)
    assert not far, far[:5]


def test_batched_windows_give_the_outputs_of_one_window_at_a_time(tmp_path, shipped_predictor):
    """Batches of ticks through the encoder: the same layouts, bag messages and scene map, equal
    up to float rounding (batched matrix products sum in another order), on a real recording.

    A sampled box draws its mixture mode by comparing a uniform number with the modes' cumulative
    probabilities, so where the number falls within rounding of a boundary, the other batch size
    takes the neighbouring mode: a few centimetres off, the class and the rest the same. The
    sampled layouts, and the scene map they feed, may hold a few such boxes; the ML layouts none.
    """
    bag = share_path('examples', 'bedroom_30hz.mcap')
    one, by_one = run_collecting(bag, POSES, shipped_predictor, defaults(), out_bag=tmp_path / '1.mcap',
                                 progress=False, batch=1)
    many, by_many = run_collecting(bag, POSES, shipped_predictor, defaults(), out_bag=tmp_path / '8.mcap',
                                   progress=False, batch=8)
    assert [t for t, _ in by_one] == [t for t, _ in by_many] and len(by_one) > 100
    predictions = [[p.to_dict() for _, p in by] for by in (by_one, by_many)]
    assert_close(*[[{k: v for k, v in p.items() if k != 'samples'} for p in ps] for ps in predictions])
    assert one.counters == many.counters
    other_mode = far_floats(*[[p['samples'] for p in ps] for ps in predictions])
    sampled_boxes = sum(len(s.boxes) for _, p in by_one for s in p.samples)
    assert len(other_mode) <= 7 * max(1, sampled_boxes // 1000) and all(d < 0.1 for _, d in other_mode)
    written = [list(read_messages(tmp_path / name)) for name in ('1.mcap', '8.mcap')]
    assert [(m.topic, m.log_time_ns) for m in written[0]] == [(m.topic, m.log_time_ns) for m in written[1]]
    for a, b in zip(*written, strict=True):
        if a.topic == '/' + LAYOUT_TOPIC:
            assert_close(a.decode(), b.decode(), where=a.topic)
        elif a.topic.startswith('/p2r/'):  # the samples and the map that fuses them
            assert all(d < 0.1 for _, d in far_floats(a.decode(), b.decode(), where=a.topic))
        else:
            assert a.raw == b.raw  # the recording's own messages, copied byte for byte
    assert all(d < 0.1 for _, d in far_floats(one.map.to_dict(), many.map.to_dict()))
    with pytest.raises(ValueError, match='batch'):
        process_bag(bag, POSES, shipped_predictor, defaults(), batch=0)


def test_a_silent_input_deletes_the_layouts_once_as_the_node_does(tmp_path, sample_30hz,
                                                                   shipped_predictor):
    from p2r_ros.bags.bag import BagWriter
    from p2r_ros.messages.poses import pose_array

    # 15 s of poses, 15 s of silence (a tracker that lost the person), 15 s of poses again.
    path, start = tmp_path / 'pause.mcap', 1_700_000_000_000_000_000
    frames = [k for k in range(30 * 45) if not 30 * 15 <= k < 30 * 30]
    with BagWriter(path) as bag:
        for k in frames:
            stamp = start + k * 33_333_333
            bag.write(POSES, pose_array(sample_30hz.joints[k], stamp, 'world'), stamp)
    # Every box shown as given (no confirmation), so that only a stale input empties a layout.
    result = process_bag(path, POSES, shipped_predictor,
                         values(stale_timeout_s=5.0, score_threshold=0.0, confirm_windows=0),
                         out_bag=tmp_path / 'out.mcap', progress=False)
    assert result.counters['stale_clears'] == 1 and result.counters['skipped_stale_input'] >= 1
    layouts = [(m.log_time_ns, m.decode())
               for m in read_messages(tmp_path / 'out.mcap', ['/' + LAYOUT_TOPIC])]
    cleared = [t for t, msg in layouts if msg.markers
               and all(m.action == Marker.DELETE for m in msg.markers)]
    last_pose_s = (frames[30 * 15 - 1] * 33_333_333) / 1e9
    # The first tick (2 Hz) at least stale_timeout_s after the last pose, and nothing from the old
    # window until the poses come back.
    assert [round((t - start) / 1e9, 1) for t in cleared] == [np.ceil((last_pose_s + 5.0) * 2) / 2]
    between = [t for t, msg in layouts if cleared[0] < t < start + 30 * 10**9]
    assert between == []
    assert any(t > start + 30 * 10**9 for t, _ in layouts)  # layouts again once poses return
