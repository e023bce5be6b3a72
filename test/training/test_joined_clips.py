"""Joining clips of one body: where the next clip starts, what the fade keeps, how bodies group."""

from pathlib import Path

import numpy as np
import pytest

from p2r_ros.core.skeleton import ROOT, bone_lengths
from p2r_ros.training.joined_clips import FADE_S, heading, join_clips, joined_recordings

FPS = 30.0
BUNDLED = Path(__file__).parents[2] / 'examples' / 'real_motion'


def turned_clip(clip: np.ndarray, yaw: float, shift: tuple[float, float]) -> np.ndarray:
    cos, sin = np.cos(yaw), np.sin(yaw)
    out = clip.copy()
    out[..., 0] = cos * clip[..., 0] - sin * clip[..., 1] + shift[0]
    out[..., 1] = sin * clip[..., 0] + cos * clip[..., 1] + shift[1]
    return out


@pytest.fixture(scope='module')
def real_clips() -> tuple[np.ndarray, np.ndarray]:
    """Two bundled clips of one actor (HDM05 bd): putting something down, then a squat."""
    with np.load(BUNDLED / 'hdm05_bd_depositFloorR_001.npz') as a, \
            np.load(BUNDLED / 'hdm05_bd_squat1Reps_001.npz') as b:
        return a['joints'].astype(np.float64), b['joints'].astype(np.float64)


def test_the_next_clip_starts_where_and_facing_how_the_fade_begins(real_clips):
    first, second = real_clips
    # The second clip as recorded somewhere else, facing elsewhere: where it was must not matter.
    moved = turned_clip(second, 2.0, (5.0, -3.0))
    joined, starts = join_clips([first, moved], FPS)
    overlap = round(FADE_S * FPS)
    start = len(first) - overlap
    assert starts == (0, start)
    assert len(joined) == len(first) + len(second) - overlap
    np.testing.assert_allclose(joined[:start], first[:start])
    # After the fade the second clip runs on unchanged but for one turn and shift of the floor.
    rest = joined[len(first):]
    expected = turned_clip(second, heading(first[start]) - heading(second[0]), (0.0, 0.0))
    offset = rest[0, ROOT, :2] - expected[overlap, ROOT, :2]
    np.testing.assert_allclose(rest, turned_clip(expected[overlap:], 0.0, tuple(offset)), atol=1e-9)
    np.testing.assert_allclose(rest[..., 2], second[overlap:, :, 2])
    # Its first frame would have stood at the fade's first frame's pelvis, facing its way.
    np.testing.assert_allclose(expected[0, ROOT, :2] + offset, first[start, ROOT, :2], atol=1e-9)


def test_the_fade_keeps_the_bones_and_makes_no_jump(real_clips):
    first, second = real_clips
    joined, _ = join_clips([first, turned_clip(second, -1.0, (2.0, 2.0))], FPS)
    lengths = bone_lengths(joined)
    np.testing.assert_allclose(lengths, np.broadcast_to(bone_lengths(first[0]), lengths.shape), atol=1e-6)
    steps = np.linalg.norm(np.diff(joined, axis=0), axis=-1).max(axis=1)
    within = max(np.linalg.norm(np.diff(c, axis=0), axis=-1).max() for c in real_clips)
    assert steps.max() <= within + 0.02, (steps.max(), within)


def test_clips_that_cannot_be_joined_are_refused(real_clips):
    first, _ = real_clips
    with pytest.raises(ValueError, match='no clips'):
        join_clips([], FPS)
    with pytest.raises(ValueError, match='clip 1: expected joints of shape'):
        join_clips([first, first[:, :21]], FPS)
    missing = first.copy()
    missing[3, 5] = np.nan
    with pytest.raises(ValueError, match='clip 1: every joint must be present'):
        join_clips([first, missing], FPS)


def test_the_bundled_clips_make_one_recording_per_body_each_ending_lying():
    recordings = joined_recordings([p for p in BUNDLED.glob('*.npz') if not p.name.startswith('long_')])
    # Five HDM05 actors with five clips each, CMU subject 2, and CMU 5 and 7 on one retargeted rig:
    # the bone lengths alone tell them apart.
    by_name = {r.name: r for r in recordings}
    actors = (('bd', '001'), ('bk', '007'), ('dg', '013'), ('mm', '019'), ('tr', '027'))
    assert sorted(by_name) == ['cmu_02_01+0', 'cmu_05_01+0',
                               *(f'hdm05_{actor}_depositFloorR_{n}+0' for actor, n in actors)]
    for recording in recordings:
        prefixes = {'_'.join(c.split('_')[:2]) for c in recording.clips}
        if recording.name.startswith('hdm05'):
            assert len(prefixes) == 1 and len(recording.clips) == 5, recording.clips
            assert 'lieDownFloor' in recording.clips[-1]  # nobody gets up again
            assert recording.duration_s >= 10.0  # a window the node runs
    assert set(by_name['cmu_05_01+0'].clips) == {'cmu_05_01.npz', 'cmu_07_02.npz', 'cmu_07_09.npz'}
    assert by_name['cmu_02_01+0'].clips == ('cmu_02_01.npz',)


def test_recordings_refuse_clips_at_two_rates(tmp_path, real_clips):
    for name, fps in (('a.npz', 30.0), ('b.npz', 60.0)):
        np.savez(tmp_path / name, joints=real_clips[0].astype(np.float32), fps=fps)
    with pytest.raises(ValueError, match='b.npz: 60 fps, but the first clip has 30'):
        joined_recordings(sorted(tmp_path.glob('*.npz')))
    assert joined_recordings([]) == []
