"""p2r_node's scene map over real DDS: a replayed recording builds it, the services save and clear
it, and a restart from map_file brings it back."""

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from ros_graph import make_node, play_through, probe, spin_until
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from p2r_ros.bags.recording import write_recording
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.messages.markers import SCENE_NS_PREFIX, scene_from_markers
from p2r_ros.messages.topics import RECORDED_POSES_TOPIC as POSES
from p2r_ros.messages.topics import SCENE_TOPIC
from p2r_ros.ros.replay import Replayer
from p2r_ros.streaming.scene_map import SceneMap

# A 20 s window holds a box for at most 20 s, so its map wants less support than the default 10 s
# of the 120 s window: 5 s shows the lamp the windows keep giving.
SETTINGS = dict(window_s=20.0, min_window_s=5.0, inference_rate_hz=2.0, num_samples=3,
                input_reliability='reliable', input_depth=2000, map_support_s=5.0)
SECONDS = 40
LATCHED = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture(scope='module')
def recording(tmp_path_factory, sample_30hz):
    """40 s of a generated 30 fps sequence as an MCAP bag."""
    path = tmp_path_factory.mktemp('maprec') / 'rec.mcap'
    write_recording(path, Trajectory.from_array(sample_30hz.joints[:30 * SECONDS], fps=30.0), 30.0)
    return path


def _call(executor, node, service):
    client = node.create_client(Trigger, f'/p2r_node/{service}')
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(Trigger.Request())
    executor.spin_until_future_complete(future, timeout_sec=10.0)
    return future.result()


def _shown(scene):
    return {o.id: (o.label, round(o.belief, 2)) for o in scene.shown()}


def _in_message(msg):
    return {i: (b.label, b.score) for i, b in scene_from_markers(msg).items()}


def test_a_replayed_recording_builds_a_map_that_is_saved_cleared_and_reloaded(
        ros_context, executor, shipped_predictor, recording, tmp_path):
    map_file = tmp_path / 'scene.json'
    node = make_node(ros_context, executor, shipped_predictor, use_sim_time=True,
                     map_file=str(map_file), **SETTINGS)
    replayer = Replayer(str(recording), [POSES], rate=4.0, context=ros_context)
    executor.add_node(replayer)
    scenes: list[MarkerArray] = []
    replayer.create_subscription(MarkerArray, SCENE_TOPIC, scenes.append, LATCHED)
    assert spin_until(executor, lambda: replayer.publishers_by_topic[POSES].get_subscription_count()
                      and node.scene_pub.get_subscription_count())
    play_through(executor, replayer, timeout_s=60.0)
    # The last tick's inference may still be running: the map is compared once it is done.
    assert spin_until(executor, lambda: node._running is None or node._running.done())
    counts = node.counters()
    assert counts['inferences'] >= 10 and counts['map_objects'] >= 1, counts
    assert counts['map_saves'] >= 1 and counts['map_errors'] == counts['map_save_errors'] == 0
    # Every object keeps its namespace and its class for its whole life.
    labels = {}
    for msg in scenes:
        assert all(m.ns.startswith(SCENE_NS_PREFIX) for m in msg.markers)
        for object_id, (label, _) in _in_message(msg).items():
            assert labels.setdefault(object_id, label) == label
    scene = node.scene_output.scene
    # The last message on p2r/scene is the map (once the executor has delivered it).
    assert spin_until(executor, lambda: _in_message(scenes[-1]) == _shown(scene)) and _shown(scene)
    # Saved after every change: the file is the map, ids, beliefs, stamps and all.
    assert SceneMap.load(map_file).to_dict() == scene.to_dict()
    saved = _call(executor, replayer, 'save_map')
    assert saved.success and f'saved {len(scene)} objects' in saved.message
    before = scene.to_dict()
    node.destroy_node()

    # A restart from the file shows the same objects, with the same ids, to a late subscriber.
    restarted = make_node(ros_context, executor, shipped_predictor, map_file=str(map_file), **SETTINGS)
    assert restarted.scene_output.scene.to_dict() == before
    late = probe(ros_context, executor, 'late')
    latched: list[MarkerArray] = []
    late.create_subscription(MarkerArray, SCENE_TOPIC, latched.append, LATCHED)
    assert spin_until(executor, lambda: latched)
    assert _in_message(latched[-1]) == _shown(SceneMap.from_dict(before)) == _in_message(scenes[-1])
    cleared = _call(executor, late, 'clear_map')
    assert cleared.success and cleared.message == f'cleared {len(before["objects"])} objects'
    assert spin_until(executor, lambda: len(latched) >= 2)
    deletes = {(m.ns, m.id) for m in latched[-1].markers}
    assert all(m.action == Marker.DELETE for m in latched[-1].markers)
    assert deletes == {(m.ns, m.id) for m in latched[0].markers}  # exactly what was shown
    assert len(restarted.scene_output.scene) == 0 and SceneMap.load(map_file).objects() == ()
    restarted.destroy_node()


def test_a_bad_map_file_is_reported_kept_and_never_overwritten(ros_context, executor, shipped_predictor,
                                                               tmp_path):
    map_file = tmp_path / 'scene.json'
    map_file.write_text('{"format": "p2r_ros.scene_map", "objects": [')
    node = make_node(ros_context, executor, shipped_predictor, map_file=str(map_file))
    assert node.counters()['map_load_errors'] == 1 and len(node.scene_output.scene) == 0
    tester = probe(ros_context, executor)
    saved = _call(executor, tester, 'save_map')
    assert not saved.success and 'not valid JSON' in saved.message and 'not overwriting' in saved.message
    assert _call(executor, tester, 'clear_map').success
    assert map_file.read_text() == '{"format": "p2r_ros.scene_map", "objects": ['
    assert not [p for p in tmp_path.iterdir() if p != map_file]
    node.destroy_node()
    with pytest.raises(ValueError, match='not a file in a writable directory'):
        make_node(ros_context, executor, shipped_predictor, map_file=str(tmp_path / 'none' / 'map.json'))
