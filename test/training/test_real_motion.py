"""The shipped model on real people: phantom furniture held down, a seat under every seated stop.

examples/real_motion holds 34 clips of real motion capture (HDM05, CMU) in which nobody touches
furniture, 7.2 minutes in all; every box the model publishes on them (objectness above the
publish threshold) is a phantom. The target is at most 0.2 phantom boxes per minute; the shipped
weights publish none on the five long files, the only ones as long as the node's shortest
window, and 0.84 over all clips (without the free path's test of the feet: 0.17 and 2.10), so
the test holds the long files to the target and all clips to their measured level, a guard
against regressions until the target is met everywhere (docs/MODEL.md, "On real people"). What the
node itself publishes, every window it runs over the long files and over each body's short clips
joined into one recording, is held to the target: 0.08 phantom boxes a minute of window once each
box is confirmed by one of the two windows before (streaming.confirm), 0.28 as the windows give
them. The
Pose2Room demo trajectory (the paper's simulator) sits twice. The scene map of the long files,
fed every window the node would run, shows nothing (docs/SCENE_MAP.md).
"""

from dataclasses import replace
from pathlib import Path

import pytest

from p2r_ros.bags.map_replay import record_windows, replay
from p2r_ros.bags.window_phantoms import count_window_phantoms
from p2r_ros.core.classes import SEAT_CLASSES
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.inputs import load_trajectory
from p2r_ros.streaming.params import defaults, make_map_settings
from p2r_ros.streaming.stream import StreamSettings
from p2r_ros.training.joined_clips import joined_recordings
from p2r_ros.training.phantoms import ALL, LONG, NODE_MIN_WINDOW_S, SHORT, count_phantoms
from p2r_ros.training.seat_rule import SeatRule
from p2r_ros.training.stops import read_stops

CLIPS = sorted((Path(__file__).parents[2] / 'examples' / 'real_motion').glob('*.npz'))
TARGET_PHANTOMS_PER_MINUTE = 0.2
PHANTOM_GUARD_PER_MINUTE = 0.75  # the shipped weights: 0.56 (4 boxes; 6 would be 0.83)
WINDOW_PHANTOM_GUARD_PER_MINUTE = 0.1  # the shipped weights' windows: 0.03 (7 boxes in 321)


@pytest.fixture(scope='module')
def shipped_phantoms(shipped_predictor):
    return count_phantoms(shipped_predictor, CLIPS, threshold=0.5)


def test_the_bundled_clips_are_all_there(shipped_phantoms):
    assert shipped_phantoms.clips[ALL] == 34
    assert 7.0 < shipped_phantoms.seconds[ALL] / 60 < 7.4
    assert set(shipped_phantoms.activities) == {'deposit_floor', 'lie_floor', 'mixed', 'other',
                                                'reach_high', 'squat_floor', 'walk', LONG, SHORT,
                                                ALL}
    # Only the 5 long files reach the node's minimum window; the single takes are 1-8 s.
    assert (shipped_phantoms.clips[LONG], shipped_phantoms.clips[SHORT]) == (5, 29)
    assert NODE_MIN_WINDOW_S == StreamSettings().min_window_s


def test_the_shipped_model_holds_its_phantom_rate(shipped_phantoms):
    assert shipped_phantoms.per_minute() <= PHANTOM_GUARD_PER_MINUTE, shipped_phantoms.classes
    # Short takes (1-8 s) are below the node's minimum window, where it never publishes.
    assert shipped_phantoms.per_minute(LONG) <= TARGET_PHANTOMS_PER_MINUTE


def test_the_node_holds_its_phantom_rate_over_every_window_it_runs(shipped_predictor):
    joined = [Trajectory.from_array(r.joints, fps=r.fps)
              for r in joined_recordings([p for p in CLIPS if not p.name.startswith('long_')])]
    recordings = joined + [load_trajectory(p) for p in CLIPS if p.name.startswith('long_')]
    model = count_window_phantoms(shipped_predictor, recordings, defaults())
    # 7 joined recordings of 10-14 s (the short ones: 15 windows) and the 5 long files (306).
    assert (model.recordings, model.windows) == (12, 321)
    assert model.per_minute() <= TARGET_PHANTOMS_PER_MINUTE, model.classes  # 0.00: none
    assert model.per_minute(published=False) <= WINDOW_PHANTOM_GUARD_PER_MINUTE
    assert model.published < model.given / 2  # most phantoms last one window (all 7)
    rule = count_window_phantoms(SeatRule(), recordings, {**defaults(), 'score_threshold': 0.0})
    assert rule.per_minute() > 3 * TARGET_PHANTOMS_PER_MINUTE  # 0.91: a chair under every squat


def test_the_seat_rule_does_report_phantoms_on_the_floor():
    # The baseline's failure the model must not share: lying on the floor looks like a sofa.
    rule = count_phantoms(SeatRule(), CLIPS, threshold=0.0)
    assert rule.boxes['lie_floor'] >= 3
    assert rule.per_minute() > TARGET_PHANTOMS_PER_MINUTE


def test_every_seated_stop_of_the_demo_gets_a_seat(shipped_predictor, demo_joints_path):
    trajectory = load_trajectory(demo_joints_path, 'unity53', 'unity', 5.0)
    readings = read_stops(trajectory, shipped_predictor.predict(trajectory))
    sitting = [r for r in readings if r.seated]
    assert len(sitting) == 2
    for reading in sitting:
        assert reading.seat is not None, f'no seat under the pelvis at {reading.start_s} s'
        assert reading.seat.label in SEAT_CLASSES  # published: its objectness passed 0.5


def test_the_scene_map_of_the_long_files_stays_empty(shipped_predictor):
    # Offline processing with the node's defaults, every window from the 10 s start-up on: the
    # windows do give boxes near the person, but none held for map_support_s of them.
    values = defaults()
    held = 0
    for path in [p for p in CLIPS if p.name.startswith('long_')]:
        traj = load_trajectory(path)
        windows, scene = record_windows(traj, shipped_predictor, values)
        assert len(windows) > 40 and scene.shown() == (), (path.name, scene.shown())
        # The same windows, each box an object's support at once: phantom objects appear.
        *_, (brief, _) = replay(traj, windows, replace(make_map_settings(values), support_s=0.0))
        held += len(brief.shown())
    assert held >= 1, held  # 1 with the shipped weights: support_s is what keeps it out
