"""Long walks: scripts chained through a house, cut to length, every object used once in the truth."""

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from p2r_ros.cli import main
from p2r_ros.core.actions import ACTION_INDEX
from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.synth.dataset import _room_and_navigator, default_options, generate_dataset
from p2r_ros.synth.scene import Motion
from p2r_ros.synth.walk import cut_walk
from p2r_ros.training.data import open_dataset, read_manifest

MINUTES = 3.0
# Profile 4, the one the scene-map walks were made with: the counts below are of its draws.
PROFILE = 4
OPTIONS = {'rooms': 1, 'seed': 2026, 'fps': 30, 'rooms_per_house': 2, 'minutes': MINUTES,
           'behaviour_version': PROFILE}


@pytest.fixture(scope='module')
def walks(tmp_path_factory):
    out = tmp_path_factory.mktemp('walk') / 'data'
    generate_dataset(out, default_options(2, **OPTIONS), progress=False)
    return out


def test_a_walk_is_as_long_as_asked_and_ends_soon_after_an_interaction(walks):
    dataset = open_dataset(walks)
    assert len(dataset) == 2 and read_manifest(walks)['walk_minutes'] == MINUTES
    for index in range(2):
        sample = dataset[index]
        seconds = len(sample.joints) / sample.fps
        # Cut after the first interaction ending past 3 min; interactions last seconds, not minutes.
        assert MINUTES * 60 <= seconds < MINUTES * 60 + 60
        interacting = np.flatnonzero(sample.active_item >= 0)
        assert len(sample.joints) - 1 - interacting[-1] <= sample.fps  # an idle second at most


def test_the_truth_lists_every_used_object_once_and_the_person_goes_back_between_rooms(walks):
    sample = open_dataset(walks)[0]
    room, _ = _room_and_navigator(2026, 0, 2, PROFILE)
    assert len(set(sample.target_items.tolist())) == len(sample.target_items) >= 5
    assert np.array_equal(sample.furniture_boxes, room.boxes())
    # Every target is the active item somewhere, so each was used; none is missed from the truth
    # but the detour grabs' sources (not targets).
    for item in sample.target_items:
        assert (sample.active_item == item).any()
    # The house's two floors: the person leaves the first room and comes back to it.
    alone, _ = _room_and_navigator.__wrapped__(2026, 0, 1, PROFILE)
    first_floor = Polygon(alone.outline)  # a house's first room is that room alone, unmoved
    pelvis = sample.joints[::30, JOINT_INDEX['pelvis'], :2]
    inside = np.array([first_floor.contains(Point(*p)) for p in pelvis])
    assert inside.any() and (~inside).any()
    assert np.count_nonzero(np.diff(inside.astype(int))) >= 2
    assert (sample.action == ACTION_INDEX['walk']).mean() > 0.2


def test_walks_are_the_same_bytes_for_the_same_seed(walks, tmp_path):
    assert main(['generate', '--out', str(tmp_path / 'again'), '--sequences', '2', '--rooms', '1',
                 '--seed', '2026', '--fps', '30', '--rooms-per-house', '2', '--minutes', str(MINUTES),
                 '--behaviour', str(PROFILE), '--quiet']) == 0
    for name in ('shards/shard_00000.npz', 'manifest.json'):
        assert (walks / name).read_bytes() == (tmp_path / 'again' / name).read_bytes()


def test_cut_walk_keeps_the_legs_up_to_the_first_interaction_past_the_length():
    fps, frames = 10.0, 1000
    motion = Motion(np.zeros((frames, 22, 3), np.float32), fps, np.zeros(frames, np.int8),
                    np.full(frames, -1, np.int16),
                    extras={'segments': [(0, 100, 200), (2, 550, 620), (3, 700, 800)]})
    legs = [(np.zeros((2, 2)), k) for k in range(4)]
    cut, kept = cut_walk(motion, legs, minutes=1.0)  # 600 frames: the segment ending at 620
    assert len(cut.joints) == len(cut.action) == len(cut.active_item) == 630
    assert cut.extras['segments'] == [(0, 100, 200), (2, 550, 620)]
    assert [spec for _, spec in kept] == [0, 1, 2]
    whole, every = cut_walk(motion, legs, minutes=5.0)  # nothing ends that late: all of it
    assert len(whole.joints) == 810 and len(every) == 4


def test_minutes_must_not_be_negative():
    with pytest.raises(ValueError, match='--minutes'):
        default_options(2, minutes=-1.0)
