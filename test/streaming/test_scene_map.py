"""The scene map on hand-made layouts and paths: association, fusion, beliefs, and its file."""

import json
import math

import numpy as np
import pytest

from p2r_ros.core.layout import Box, Layout, Prediction
from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.streaming.errors import MapError
from p2r_ros.streaming.scene_map import MapSettings, SceneMap, fold_yaw

START_NS = 1_700_000_000_000_000_000
HZ = 10
CHAIR = Box('chair', 0.9, (2.0, 0.0, 0.45), (0.5, 0.5, 0.9), 0.0)
SOFA = Box('sofa', 0.8, (2.0, 0.0, 0.4), (1.8, 0.9, 0.8), 0.0)
FAR = (-8.0, -8.0)
FRONT = (2.0, -0.8)  # where one stands before sitting down at (2, 0), clear of the sofa there
# One window's box supports an episode, and a 10 s stay without one is a miss: the bookkeeping
# of a single window each, where the defaults want the box held for support_s over many windows.
ONE_WINDOW = MapSettings(support_s=0.0, dwell_s=10.0)


class Walk:
    """A person's path at 10 Hz: stays (sitting or standing) and straight walks, one after another."""

    def __init__(self) -> None:
        self.points: list[tuple[float, float, bool]] = []  # x, y, seated

    def stay(self, xy, seconds, seated=False):
        self.points += [(*xy, seated)] * round(seconds * HZ)
        return self

    def walk(self, a, b, seconds):
        for t in np.linspace(0.0, 1.0, round(seconds * HZ)):
            self.points.append((a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), False))
        return self

    @property
    def seconds(self) -> float:
        return len(self.points) / HZ

    def window(self, end_s, span_s=120.0, frame_id='world') -> Trajectory:
        """The poses of the span_s up to end_s, as the node's window would hold them."""
        last = round(end_s * HZ)
        first = max(0, last - round(span_s * HZ))
        rows = self.points[first:last]
        joints = np.zeros((len(rows), 22, 3), np.float32)
        for k, (x, y, seated) in enumerate(rows):
            joints[k, :, :2] = (x, y)
            joints[k, :, 2] = 0.45 if seated else 0.95
            joints[k, [JOINT_INDEX['left_foot'], JOINT_INDEX['right_foot']], 2] = 0.05
        stamps = START_NS + np.arange(first, last, dtype=np.int64) * (1_000_000_000 // HZ)
        return Trajectory(joints, np.ones(joints.shape[:2], bool), stamps, frame_id)


def _prediction(*boxes: Box, samples=()) -> Prediction:
    return Prediction(Layout(tuple(boxes)), tuple(Layout(tuple(s)) for s in samples))


def _moved(box: Box, **changes) -> Box:
    return Box(**{**vars(box), **changes})


def _logit(p):
    return math.log(p / (1 - p))


def _belief(*steps):
    return 1 / (1 + math.exp(-sum(_logit(p) for p in steps)))


def _two_visits() -> Walk:
    """Sits on the chair at (2, 0), leaves for 30 s, comes back and sits again."""
    return (Walk().walk((0, 0), FRONT, 4).stay((2, 0), 20, seated=True).walk(FRONT, FAR, 8)
            .stay(FAR, 30).walk(FAR, FRONT, 8).stay((2, 0), 20, seated=True))


def test_the_same_chair_in_two_episodes_fuses_into_one_weighted_object():
    walk = _two_visits()
    scene = SceneMap(ONE_WINDOW)
    first = scene.update(_prediction(CHAIR), walk.window(20))
    second = scene.update(_prediction(_moved(CHAIR, center=(2.1, 0.05, 0.45), score=0.6)),
                          walk.window(walk.seconds))
    assert first.added == (0,) and second.added == () and second.supported == (0,)
    (chair,) = scene.objects()
    assert chair.id == 0 and chair.label == 'chair' and chair.windows == 2 and chair.episodes == 2
    np.testing.assert_allclose(chair.box.center, ((2 * 0.9 + 2.1 * 0.6) / 1.5, 0.05 * 0.6 / 1.5, 0.45))
    assert chair.box.score == pytest.approx(0.75)
    assert chair.belief == pytest.approx(_belief(0.5, 0.7, 0.7))
    assert chair.first_seen_ns == START_NS + 199 * 100_000_000  # the newest pose of its window
    assert chair.last_seen_ns == START_NS + (len(walk.points) - 1) * 100_000_000


def test_objects_at_the_capped_belief_rank_by_their_windows_scores():
    """A chair and a sofa the windows give at one seat over many visits both stop at max_belief;
    their confidence (belief times the windows' mean score) still tells the steadily scored one
    from the doubtful one, in the map and in its file."""
    walk = Walk()
    for _ in range(8):
        walk.walk(FAR, FRONT, 8).stay((2, 0), 20, seated=True).walk(FRONT, FAR, 8).stay(FAR, 30)
    sure, doubtful = CHAIR, _moved(SOFA, score=0.4)
    scene = SceneMap(ONE_WINDOW)
    visit = 20 + 4 + 8
    for k in range(8):
        scene.update(_prediction(sure, doubtful), walk.window(visit + k * 66))
    first, second = scene.objects()
    assert first.belief == second.belief == pytest.approx(ONE_WINDOW.max_belief)
    assert first.confidence == pytest.approx(ONE_WINDOW.max_belief * 0.9)
    assert second.confidence == pytest.approx(ONE_WINDOW.max_belief * 0.4)
    saved = [o['confidence'] for o in scene.to_dict()['objects']]
    assert saved == pytest.approx([first.confidence, second.confidence], abs=1e-6)
    assert SceneMap.from_dict(scene.to_dict()).objects() == scene.objects()


def test_a_hundred_overlapping_windows_of_one_sitting_count_once():
    walk = Walk().walk((0, 0), FRONT, 4).stay((2, 0), 120, seated=True)
    scene = SceneMap()
    for end in range(20, 121):
        scene.update(_prediction(CHAIR), walk.window(end))
    (chair,) = scene.objects()
    assert chair.windows == 101 and chair.episodes == 1
    # 100 s of support is log2(1 + 100 / 10) hits, not 101 of them (which would reach max_belief).
    assert chair.belief == pytest.approx(1 / (1 + math.exp(-math.log2(11) * _logit(0.7))))


def test_a_box_the_windows_hold_for_support_s_supports_its_episode_and_a_brief_one_does_not():
    walk = Walk().walk((0, 0), FRONT, 4).stay((2, 0), 60, seated=True).walk(FRONT, FAR, 8).stay(FAR, 30)
    held, brief = SceneMap(), SceneMap()  # the defaults: support_s 10, dwell_s 30
    for end in range(10, 64):  # a window a second; the map's first adds no time
        held.update(_prediction(CHAIR), walk.window(end))
        brief.update(_prediction(CHAIR) if end < 13 else _prediction(), walk.window(end))
        if end == 19:
            assert held.shown() == () and held.objects()[0].belief == 0.5  # 9 s held
        if end == 20:
            assert held.objects()[0].belief == pytest.approx(0.7)  # 10 s: one hit, shown
    # 53 s held: a hit more at each doubling of 10 s + support, not one per window.
    assert held.objects()[0].belief == pytest.approx(1 / (1 + math.exp(-math.log2(6.3) * _logit(0.7))))
    assert [o.id for o in held.shown()] == [0] and held.objects()[0].episodes == 1
    assert brief.shown() == () and brief.objects()[0].belief == 0.5
    # Gone for 38 s after a 60 s stay: the brief box's episode ends in a miss, the held one's not.
    assert brief.update(_prediction(), walk.window(walk.seconds)).weakened == (0,)
    assert brief.objects()[0].belief == pytest.approx(_belief(0.5, MapSettings().miss))
    before = held.objects()[0].belief
    assert held.update(_prediction(), walk.window(walk.seconds)).weakened == ()
    assert held.objects()[0].belief == before


def test_a_chair_and_a_sofa_at_one_spot_stay_two_objects():
    walk = _two_visits()
    scene = SceneMap()
    scene.update(_prediction(CHAIR), walk.window(20))
    update = scene.update(_prediction(SOFA), walk.window(walk.seconds))
    assert update.added == (1,)
    assert [(o.id, o.label) for o in scene.objects()] == [(0, 'chair'), (1, 'sofa')]


def test_an_object_the_person_walks_through_is_refuted_and_removed():
    # A phantom chair where the person stood exercising, then they walk straight through it.
    walk = (Walk().walk((0, 0), (1.2, 0), 4).stay((1.2, 0), 20).walk((1.2, 0), FAR, 8).stay(FAR, 20)
            .walk(FAR, (4, 0), 12).walk((4, 0), (0, 0), 4))
    scene = SceneMap(ONE_WINDOW)
    assert scene.update(_prediction(CHAIR), walk.window(24)).added == (0,)
    assert [o.id for o in scene.shown()] == [0]
    update = scene.update(_prediction(), walk.window(walk.seconds))
    assert update.refuted == (0,) and update.changed
    assert scene.objects() == () and scene.shown() == ()


def test_a_stay_without_a_box_weakens_and_walking_past_does_not():
    walk = (Walk().walk((0, 0), FRONT, 4).stay((2, 0), 20, seated=True).walk(FRONT, FAR, 8)
            .stay(FAR, 30).walk(FAR, (2.0, 0.9), 8).walk((2.0, 0.9), (-2.0, 4.0), 3).stay((-2, 4), 15))
    scene = SceneMap(ONE_WINDOW)
    scene.update(_prediction(CHAIR), walk.window(24))
    passing = scene.update(_prediction(), walk.window(walk.seconds))  # walked by, no box: no evidence
    assert passing.weakened == () and scene.objects()[0].belief == pytest.approx(_belief(0.5, 0.7))
    walk.walk((-2, 4), (2, 0.6), 6).stay((2, 0.6), 20).walk((2, 0.6), FAR, 8).stay(FAR, 15)
    stayed = scene.update(_prediction(), walk.window(walk.seconds))  # 20 s beside it (dwell_s 10), no box
    assert stayed.weakened == (0,)
    assert scene.objects()[0].belief == pytest.approx(_belief(0.5, 0.7, ONE_WINDOW.miss))


def test_an_object_the_person_never_comes_near_again_is_kept():
    walk = Walk().walk((0, 0), FRONT, 4).stay((2, 0), 20, seated=True).walk(FRONT, FAR, 8).stay(FAR, 600)
    scene = SceneMap()
    scene.update(_prediction(CHAIR), walk.window(24))
    kept = scene.objects()
    for end in range(60, int(walk.seconds), 30):  # ten minutes elsewhere, nothing found
        update = scene.update(_prediction(), walk.window(end))
        assert update.added == update.supported == update.weakened == update.refuted == ()
        assert not update.changed or end == 60  # the first still sees the walk away from it
    assert scene.objects() == kept


@pytest.mark.parametrize('yaws, expected', [
    ((3.1, -3.1), math.pi),          # across +-pi: the mean is pi, not 0
    ((0.1, 0.1 + math.pi), 0.1),     # a half turn is the same rectangle
    ((-0.2, 0.2 - math.pi), 0.0),    # -0.2 and 0.2 after the fold
])
def test_yaw_fuses_on_the_circle_and_by_the_box_symmetry(yaws, expected):
    walk = _two_visits()
    scene = SceneMap()
    box = Box('sofa', 0.5, (2.0, 0.0, 0.4), (1.8, 0.9, 0.8), 0.0)
    scene.update(_prediction(_moved(box, yaw=yaws[0])), walk.window(20))
    scene.update(_prediction(_moved(box, yaw=yaws[1])), walk.window(walk.seconds))
    (sofa,) = scene.objects()
    difference = (sofa.box.yaw - expected + math.pi / 2) % math.pi - math.pi / 2
    assert abs(difference) < 1e-9 and sofa.box.size == pytest.approx((1.8, 0.9, 0.8))


def test_a_nearly_square_box_folds_by_quarter_turns_and_swaps_its_sides():
    assert fold_yaw(0.58, 0.6, 0.0, 0.0) == pytest.approx((0.58, 0.6, 0.0))  # nearest the reference
    length, width, yaw = fold_yaw(0.6, 0.57, math.pi / 2 - 0.04, 0.0)
    assert (length, width) == (0.57, 0.6) and yaw == pytest.approx(-0.04)
    assert fold_yaw(1.0, 0.5, 0.0, math.pi / 2) == pytest.approx((1.0, 0.5, 0.0))  # elongated: no
    assert fold_yaw(0.5, 1.0, 0.0, math.pi / 2) == pytest.approx((1.0, 0.5, math.pi / 2))  # swap


def test_samples_that_scatter_make_a_window_count_less():
    walk = _two_visits()
    scene = SceneMap()
    steady = [[_moved(CHAIR, center=(2.0, 0.0, 0.45))]] * 3
    scattered = [[_moved(CHAIR, center=(2.3, 0.3, 0.45), score=0.6)]] * 3
    scene.update(_prediction(CHAIR, samples=steady), walk.window(20))
    scene.update(_prediction(_moved(CHAIR, center=(2.4, 0.0, 0.45)), samples=scattered),
                 walk.window(walk.seconds))
    (chair,) = scene.objects()
    spread = math.hypot(0.1, 0.3)  # the scattered samples' distance from their ML box
    weight = 0.9 * 0.01 / (0.01 + spread ** 2)
    assert chair.box.center[0] == pytest.approx((2.0 * 0.9 + 2.4 * weight) / (0.9 + weight))
    assert chair.spread_m == pytest.approx(spread * weight / (0.9 + weight))


def test_save_and_load_keep_ids_beliefs_stamps_and_the_fusion(tmp_path):
    walk = _two_visits()
    scene = SceneMap()
    scene.update(_prediction(CHAIR, SOFA), walk.window(20))
    scene.clear()
    scene.update(_prediction(CHAIR, _moved(SOFA, center=(5.0, 0.0, 0.4))), walk.window(24))
    path = tmp_path / 'map.json'
    scene.save(path)
    loaded = SceneMap.load(path)
    assert loaded.objects() == scene.objects() and [o.id for o in loaded.objects()] == [2, 3]
    assert (loaded.frame_id, loaded.stamp_ns) == (scene.frame_id, scene.stamp_ns)
    assert not [p for p in tmp_path.iterdir() if p.name != 'map.json']  # no temporary left behind
    later = _prediction(_moved(CHAIR, center=(2.1, 0.0, 0.45), score=0.5))
    a, b = scene.update(later, walk.window(walk.seconds)), loaded.update(later, walk.window(walk.seconds))
    assert a == b and loaded.to_dict() == scene.to_dict()  # it goes on exactly where it stopped
    new = loaded.update(_prediction(_moved(CHAIR, center=(-3.0, 0.0, 0.45))), walk.window(walk.seconds))
    assert new.added == (4,)  # ids are never given twice, not even after a clear and a restart


def test_a_map_saved_before_episodes_counted_their_support_loads_with_none(tmp_path):
    walk = _two_visits()
    scene = SceneMap()
    scene.update(_prediction(CHAIR), walk.window(20))
    scene.update(_prediction(CHAIR), walk.window(24))
    data = scene.to_dict()
    assert data['objects'][0]['fusion'].pop('episode_support_ns') == 4_000_000_000
    loaded = SceneMap.from_dict(data)
    assert loaded.objects() == scene.objects()
    assert loaded.to_dict()['objects'][0]['fusion']['episode_support_ns'] == 0


def _write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize('content, message', [
    ('{"format": "p2r_ros.scene_map", "format_version": 1', 'not valid JSON'),
    ('{"format": "p2r_ros.checkpoint", "format_version": 1}', 'is not a p2r_ros.scene_map v1 file'),
    ('[]', 'is not a p2r_ros.scene_map v1 file'),
    ('classes', 'another class list'),
    ('label', "object 0: unknown class 'armchair'"),
    ('weight', 'object 0: weight must be a finite number'),
    ('id', 'id 0 repeats'),
])
def test_a_corrupt_or_mismatched_map_file_is_one_clear_error(tmp_path, content, message):
    walk = _two_visits()
    scene = SceneMap()
    scene.update(_prediction(CHAIR), walk.window(20))
    data = scene.to_dict()
    if content == 'classes':
        data['classes'] = data['classes'][::-1]
    elif content == 'label':
        data['objects'][0]['label'] = 'armchair'
    elif content == 'weight':
        data['objects'][0]['fusion']['weight'] = 'heavy'
    elif content == 'id':
        data['objects'].append(data['objects'][0])
    text = content if content.startswith(('{', '[')) else json.dumps(data)
    with pytest.raises(MapError, match=message) as error:
        SceneMap.load(_write(tmp_path / 'map.json', text))
    assert '\n' not in str(error.value) and 'map.json' in str(error.value)
    with pytest.raises(MapError, match='cannot read the scene map'):
        SceneMap.load(tmp_path / 'missing.json')


def test_a_window_in_another_frame_is_refused_until_the_map_is_cleared():
    walk = _two_visits()
    scene = SceneMap()
    scene.update(_prediction(CHAIR), walk.window(20))
    with pytest.raises(MapError, match="frame 'map'.*frame 'world'"):
        scene.update(_prediction(CHAIR), walk.window(30, frame_id='map'))
    assert scene.clear() == (0,)
    assert scene.update(_prediction(CHAIR), walk.window(30, frame_id='map')).added == (1,)


@pytest.mark.parametrize('changes, message', [
    (dict(hit=0.4), 'hit must be above 0.5'),
    (dict(miss=1.0), 'probability'),
    (dict(delete_below=0.7), 'delete_below < initial'),
    (dict(revisit_s=0.0), 'revisit_s'),
    (dict(reach_m=float('nan')), 'finite'),
])
def test_settings_are_checked(changes, message):
    with pytest.raises(ValueError, match=message):
        MapSettings(**changes)
