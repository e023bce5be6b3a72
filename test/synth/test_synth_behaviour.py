"""Behaviour profiles: the pauses, seating and rooms of the latest, and profile 1 left as it was."""

from collections import Counter

import numpy as np
import pytest

from p2r_ros.core.actions import ACTION_INDEX
from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.synth.behaviour import (
    ACTIVE_HOUSEHOLD,
    EXERCISING_HOUSEHOLD,
    HOUSEHOLD,
    LATEST,
    NATURAL_HOUSEHOLD,
    NATURAL_SITTING,
    VIRTUALHOME,
    behaviour,
)
from p2r_ros.synth.dataset import default_options, generate_dataset, stop_counts
from p2r_ros.synth.exercise import circle_points
from p2r_ros.synth.furniture import STOOL_DEPTH, seat_top, standable
from p2r_ros.synth.navigation import Navigator
from p2r_ros.synth.pauses import pause_spec
from p2r_ros.synth.rooms import generate_room
from p2r_ros.synth.scene import ROOM_KINDS
from p2r_ros.training.data import open_dataset

PELVIS = JOINT_INDEX['pelvis']


@pytest.fixture(scope='module')
def household(tmp_path_factory):
    out = tmp_path_factory.mktemp('household') / 'data'
    manifest = generate_dataset(out, default_options(40, rooms=10, seed=21), workers=1,
                                progress=False)
    return manifest, list(open_dataset(out))


def test_the_latest_profile_is_the_default_and_unknown_ones_are_refused():
    assert LATEST == 6 and default_options(1).behaviour == 6
    assert behaviour(1) is VIRTUALHOME and behaviour(2) is HOUSEHOLD
    assert behaviour(3) is ACTIVE_HOUSEHOLD and behaviour(4) is EXERCISING_HOUSEHOLD
    assert behaviour(5) is NATURAL_HOUSEHOLD and behaviour(6) is NATURAL_SITTING
    with pytest.raises(ValueError, match='unknown behaviour version 7; known: 1, 2, 3, 4, 5, 6'):
        default_options(1, behaviour_version=7)


def test_a_third_of_the_stops_use_nothing(household):
    manifest, samples = household
    stops = sum((stop_counts(s) for s in samples), Counter())
    assert manifest['stop_histogram'] == dict(stops)
    assert manifest['behaviour'] == 6
    assert stops['pause'] >= (stops['interaction'] + stops['object'] + stops['pause']) / 3


def test_sequences_hold_none_one_a_few_or_many_interactions(household):
    _, samples = household
    counts = np.array([len(s.target_items) for s in samples])
    assert (counts == 0).any() and (counts == 1).any()
    assert ((counts >= 2) & (counts <= 3)).any() and (counts >= 5).any()
    for sample in samples[:10]:  # a sequence with no target has no frame that uses one
        if len(sample.target_items) == 0:
            assert not np.isin(sample.active_item, sample.target_items).any()


def test_squats_go_as_low_as_a_bench_but_stay_over_the_feet(household):
    """A squat's pelvis drops to bench height (0.35-0.6 m) with nothing used, and stays within a
    quarter metre of the midpoint of the ankles, where a seated pelvis is 0.4 m or more behind."""
    _, samples = household
    ankles = [JOINT_INDEX['left_ankle'], JOINT_INDEX['right_ankle']]
    bottoms = []
    for sample in samples:
        squatting = sample.action == ACTION_INDEX['squat']
        assert (sample.active_item[squatting] == -1).all()
        if squatting.any():
            joints = sample.joints[squatting]
            low = joints[:, PELVIS, 2].argmin()
            over = np.linalg.norm(joints[low, PELVIS, :2] - joints[low, ankles, :2].mean(axis=0))
            bottoms.append((joints[low, PELVIS, 2], over))
    assert len(bottoms) >= 3
    heights, offsets = np.array(bottoms).T
    assert ((heights > 0.3) & (heights < 0.65)).all() and (offsets < 0.25).all()


def test_high_reaches_grab_nothing_above_the_head(household):
    _, samples = household
    wrists = [JOINT_INDEX['left_wrist'], JOINT_INDEX['right_wrist']]
    high = [((s.joints[:, wrists, 2].max(axis=1) > 1.7) & (s.active_item < 0)
             & (s.action == ACTION_INDEX['grab'])).any() for s in samples]
    assert sum(high) >= 2


def test_exercise_lifts_a_foot_and_moves_the_arms_with_nothing_used(household):
    """Kicks, knee lifts and jogging raise an ankle well off the floor while the pelvis stays at
    standing height, and nothing is used while the person exercises."""
    _, samples = household
    ankles = [JOINT_INDEX['left_ankle'], JOINT_INDEX['right_ankle']]
    exercising = [s.action == ACTION_INDEX['exercise'] for s in samples]
    assert sum(e.any() for e in exercising) >= 3
    lifted = []
    for sample, during in zip(samples, exercising, strict=True):
        assert (sample.active_item[during] == -1).all()
        if during.any():
            joints = sample.joints[during]
            high = joints[:, ankles, 2].max(axis=1).argmax()
            lifted.append((joints[high, ankles, 2].max(), joints[high, PELVIS, 2]))
    ankle, pelvis = np.array(lifted).T
    assert ankle.max() > 0.35 and (pelvis[ankle > 0.35] > 0.7).all()


def test_pauses_on_the_floor_bring_the_pelvis_low_with_nothing_used(household):
    _, samples = household
    low_and_free = [((s.joints[:, PELVIS, 2] < 0.3) & (s.active_item < 0)).sum() for s in samples]
    assert sum(n > 0 for n in low_and_free) >= 3


def test_seats_are_held_from_seconds_to_minutes(household):
    _, samples = household
    sit = ACTION_INDEX['sit']
    longest = []
    for s in samples:
        runs = np.diff(np.flatnonzero(np.diff(np.r_[0, s.action == sit, 0].astype(int))))[::2]
        longest.extend((runs / s.fps).tolist())
    assert min(longest) < 8.0 and max(longest) > 30.0


def _knee_flexion(joints: np.ndarray) -> np.ndarray:
    """(T,) degrees of flexion of the two knees, averaged."""
    bends = []
    for side in ('left', 'right'):
        hip, knee, ankle = (joints[:, JOINT_INDEX[f'{side}_{j}']].astype(np.float64)
                            for j in ('hip', 'knee', 'ankle'))
        thigh, shank = knee - hip, ankle - knee
        cos = (thigh * shank).sum(-1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shank, axis=-1)
        bends.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return np.mean(bends, axis=0)


def test_people_stand_with_knees_from_nearly_straight_to_soft(household):
    _, samples = household
    idle = ACTION_INDEX['idle']
    medians = [np.median(_knee_flexion(s.joints)[s.action == idle]) for s in samples
               if (s.action == idle).sum() > 10]
    assert min(medians) < 12.0 and max(medians) > 24.0  # 6-30 degrees drawn per person
    assert all(4.0 < m < 36.0 for m in medians)


def test_the_upright_pelvis_stays_over_the_feet_in_front_of_a_chair(household):
    # Sitting down, the pelvis goes back over the seat once the knees have bent; standing up it
    # is forward over the feet soon after seat-off. So within 0.12 m of a chair's centre it is
    # never near standing height (in profiles 1-5 it is).
    _, samples = household
    sit, checked = ACTION_INDEX['sit'], 0
    for s in samples:
        for item, label in zip(s.target_items, s.target_labels, strict=True):
            box = s.furniture_boxes[item]
            if label != 'chair' or box[3] < STOOL_DEPTH:
                continue
            using = (s.active_item == item) & (s.action == sit)
            pelvis = s.joints[using, PELVIS].astype(np.float64)
            near = np.hypot(*(pelvis[:, :2] - box[:2]).T) < 0.12
            assert (pelvis[near, 2] < 0.85 * s.joints[:, PELVIS, 2].max()).all()
            checked += 1
    assert checked >= 3


def test_rooms_have_stools_low_benches_long_sofas_and_sparse_furnishing():
    heights, sofas, stools, counts = [], [], 0, []
    for i in range(40):
        kind = ROOM_KINDS[i % len(ROOM_KINDS)]
        room = generate_room(f'r{i}', np.random.default_rng([3, i]), kind, style=HOUSEHOLD)
        counts.append((kind, len(room.items)))
        for item in room.items:
            if item.label == 'chair' and item.box[3] < STOOL_DEPTH:
                stools += 1
                assert seat_top('chair', item.box) == pytest.approx(item.box[5])
                assert 0.6 <= item.box[5] <= 0.8
            if item.label == 'bench':
                heights.append(seat_top('bench', item.box))
            if item.label == 'sofa':
                sofas.append(item.box[4])
    assert stools >= 2
    assert min(heights) < 0.35 and max(heights) <= 0.45 + 1e-9
    assert min(sofas) < 2.0 and max(sofas) > 2.7
    by_kind = {k: [n for kk, n in counts if kk == k] for k in ROOM_KINDS}
    assert all(max(v) - min(v) >= 3 for v in by_kind.values())  # sparse and full rooms


def test_a_floor_lie_clears_every_footprint():
    room = generate_room('bed', np.random.default_rng(5), 'bedroom', style=HOUSEHOLD)
    nav = Navigator(room)
    rng = np.random.default_rng(2)
    for _ in range(10):
        spec = pause_spec(room, nav, 'floor_lie', HOUSEHOLD, rng)
        if spec is None:
            continue
        assert spec.item_index == -1 and not spec.is_target and spec.seat[2] == 0.0
        head = np.asarray(spec.head_xy)
        body = spec.seat[:2] + (head - spec.seat[:2])[None] / 0.6 * np.linspace(-1.05, 0.8, 9)[:, None]
        assert nav.reachable(spec.stand_xy)
        for box in room.boxes():
            local = body - box[:2]
            c, s = np.cos(box[6]), np.sin(box[6])
            x, y = (local @ np.array([[c, -s], [s, c]])).T
            assert not ((np.abs(x) < box[3] / 2) & (np.abs(y) < box[4] / 2)).any()


def test_an_exercise_pause_jogs_only_round_a_circle_clear_of_furniture():
    rng = np.random.default_rng(6)
    circles = 0
    for kind in ROOM_KINDS:
        room = generate_room(kind, np.random.default_rng(4), kind, style=HOUSEHOLD)
        nav = Navigator(room)
        for _ in range(12):
            spec = pause_spec(room, nav, 'exercise', EXERCISING_HOUSEHOLD, rng)
            assert spec is not None and spec.kind == 'exercise' and spec.item_index == -1
            assert not spec.is_target and 6.0 <= spec.duration_s <= 60.0
            radius, turn = spec.jog
            if radius > 0:
                circles += 1
                path = circle_points(spec.stand_xy, spec.facing_yaw, radius, turn, 200)
                assert standable(room, path).all()
                assert np.linalg.norm(path - spec.stand_xy, axis=1).min() < 0.05
    assert circles >= 5  # a circle needs 1-2.6 m across of free floor; else on the spot


def test_profile_1_draws_no_pause_and_no_profile_2_furniture():
    room = generate_room('k', np.random.default_rng(9), 'kitchen', style=VIRTUALHOME)
    assert not any(i.label == 'chair' and i.box[3] < STOOL_DEPTH for i in room.items)
    assert VIRTUALHOME.target_cap(np.random.default_rng(0)) is None
    assert not VIRTUALHOME.has_pauses


def test_profile_2_datasets_are_the_same_bytes_for_any_worker_count(tmp_path):
    options = default_options(4, rooms=2, seed=8)
    generate_dataset(tmp_path / 'one', options, workers=1, progress=False)
    generate_dataset(tmp_path / 'two', options, workers=2, progress=False)
    shard = 'shards/shard_00000.npz'
    assert (tmp_path / 'one' / shard).read_bytes() == (tmp_path / 'two' / shard).read_bytes()
