import numpy as np
import pytest

from p2r_ros.core.skeleton import JOINT_INDEX, NUM_JOINTS
from p2r_ros.streaming.window import Admission, PoseWindow, PushResult

S = 1_000_000_000  # ns per second
ALL = np.ones(NUM_JOINTS, dtype=bool)


def pose(value: float) -> np.ndarray:
    return np.full((NUM_JOINTS, 3), value, dtype=np.float64)


def push(window, stamp_ns, frame='map', value=None):
    joints = pose(stamp_ns / S if value is None else value)
    return window.push(stamp_ns, joints, ALL, frame)


def stamps_s(window):
    trajectory = window.trajectory()
    return [] if trajectory is None else (trajectory.timestamps_ns / S).tolist()


def test_hand_built_sequence_admissions_and_counters():
    window = PoseWindow(10.0, 100, min_spacing_s=0.1)
    sequence = [
        (1_000_000_000, Admission.ACCEPTED),
        (1_000_000_000, Admission.DUPLICATE),
        (500_000_000, Admission.OUT_OF_ORDER),
        (1_050_000_000, Admission.THINNED),
        (1_100_000_000, Admission.ACCEPTED),  # exactly min_spacing after the last stored: kept
        (1_100_000_000, Admission.DUPLICATE),
        (1_000_000_000, Admission.OUT_OF_ORDER),  # older than the newest, even though it was stored once
        (1_199_999_999, Admission.THINNED),
        (1_300_000_000, Admission.ACCEPTED),
    ]
    shown = [[], [], [], [1.0, 1.05], [1.0, 1.1], [1.0, 1.1], [1.0, 1.1],
             [1.0, 1.1, 1.199999999], [1.0, 1.1, 1.3]]
    for (stamp, expected), contents in zip(sequence, shown, strict=True):
        assert push(window, stamp) == PushResult(expected, None), stamp
        assert stamps_s(window) == contents, stamp
    assert window.newest_stamp_ns == 1_300_000_000 and window.frame_id == 'map'
    assert window.span_s == pytest.approx(0.3, abs=1e-12)
    assert window.counters == {'accepted': 3, 'thinned': 2, 'duplicate': 2, 'out_of_order': 2,
                               'reset_frame_change': 0, 'reset_time_jump': 0, 'reset_gap': 0}


def test_counters_property_is_a_copy():
    window = PoseWindow(10.0, 10)
    window.counters['accepted'] = 99
    assert window.counters['accepted'] == 0


def test_empty_and_single_frame_window():
    window = PoseWindow(10.0, 10)
    assert len(window) == 0 and window.frame_id is None and window.newest_stamp_ns is None
    assert window.span_s == 0.0 and window.trajectory() is None and window.frames_since_mark == 0
    assert push(window, 5 * S).admission is Admission.ACCEPTED
    assert len(window) == 1 and window.span_s == 0.0 and window.trajectory() is None


def test_duration_bound_keeps_the_frame_exactly_duration_old():
    window = PoseWindow(1.0, 100)
    for stamp in (0, S // 2, S):
        push(window, stamp)
    assert stamps_s(window) == [0.0, 0.5, 1.0]  # 0 is newest - duration: kept
    push(window, 1_200_000_000)
    assert stamps_s(window) == [0.5, 1.0, 1.2]
    assert window.span_s == pytest.approx(0.7, abs=1e-12)
    push(window, 2_600_000_000)  # 1.4 s after the newest: everything but itself is older than 1 s
    assert len(window) == 1 and window.newest_stamp_ns == 2_600_000_000


def test_count_bound_drops_the_oldest():
    window = PoseWindow(100.0, 3)
    for i in range(5):
        push(window, i * S, value=float(i))
    trajectory = window.trajectory()
    assert (trajectory.timestamps_ns == np.array([2, 3, 4]) * S).all()
    np.testing.assert_array_equal(trajectory.joints[:, 0, 0], [2.0, 3.0, 4.0])
    assert len(window) == 3


def test_frame_change_reset():
    window = PoseWindow(10.0, 10)
    push(window, 1 * S)
    push(window, 2 * S)
    window.mark()
    result = push(window, 3 * S, frame='odom')
    assert result == PushResult(Admission.ACCEPTED, 'frame_change')
    assert len(window) == 1 and window.newest_stamp_ns == 3 * S and window.frame_id == 'odom'
    assert window.frames_since_mark == 1
    assert window.counters['reset_frame_change'] == 1 and window.counters['accepted'] == 3


def test_time_jump_reset_only_beyond_jump_back():
    window = PoseWindow(30.0, 100, jump_back_s=2.0)
    push(window, 9 * S)
    push(window, 10 * S)
    assert push(window, 8 * S) == PushResult(Admission.OUT_OF_ORDER)  # exactly 2 s back: a reorder
    assert push(window, 8 * S - 1) == PushResult(Admission.ACCEPTED, 'time_jump')  # a bag loop
    assert len(window) == 1 and window.newest_stamp_ns == 8 * S - 1
    assert window.counters['reset_time_jump'] == 1 and window.counters['out_of_order'] == 1


def test_gap_reset_only_beyond_max_gap():
    window = PoseWindow(30.0, 100, max_gap_s=5.0)
    push(window, 10 * S)
    assert push(window, 15 * S) == PushResult(Admission.ACCEPTED)  # exactly max_gap: bridged
    assert len(window) == 2
    assert push(window, 20 * S + 1) == PushResult(Admission.ACCEPTED, 'gap')
    assert len(window) == 1 and window.counters['reset_gap'] == 1


def test_a_frame_change_does_not_skip_the_duplicate_check():
    window = PoseWindow(10.0, 10)
    push(window, 2 * S)
    assert push(window, 2 * S, frame='odom') == PushResult(Admission.DUPLICATE)
    assert push(window, S, frame='odom') == PushResult(Admission.OUT_OF_ORDER)
    assert window.frame_id == 'map'


def test_clear_forgets_contents_not_counters():
    window = PoseWindow(10.0, 10, min_spacing_s=1.0)
    push(window, 5 * S)
    push(window, 6 * S)
    window.clear()
    assert len(window) == 0 and window.frame_id is None and window.newest_stamp_ns is None
    assert window.frames_since_mark == 0 and window.counters['accepted'] == 2
    # An empty window accepts anything: older, closer than min_spacing, another frame.
    assert push(window, 1 * S, frame='odom') == PushResult(Admission.ACCEPTED)
    assert window.frame_id == 'odom'


def test_frames_since_mark_counts_only_stored_frames():
    window = PoseWindow(10.0, 100, min_spacing_s=0.1)
    for stamp in (0, 50_000_000, 100_000_000, 100_000_000, 200_000_000):
        push(window, stamp)
    assert window.frames_since_mark == 3
    window.mark()
    assert window.frames_since_mark == 0 and len(window) == 3
    push(window, 300_000_000)
    assert window.frames_since_mark == 1


def test_thinning_exact_240hz_to_30hz_keeps_every_eighth_frame():
    stamps = np.round(np.arange(2401) * (S / 240)).astype(np.int64)  # 10 s at 240 Hz
    window = PoseWindow(60.0, 10_000, min_spacing_s=1 / 30)
    for stamp in stamps:
        push(window, int(stamp))
    kept = window.trajectory().timestamps_ns
    # 8 frames = 33333333.33 ns, rounded stamps make it 33333333 or 33333334, both >= the
    # threshold (1/30 s in whole ns); 7 frames = 29.2 ms is under it.
    np.testing.assert_array_equal(kept, stamps[::8])
    assert (len(kept) - 1) / (window.span_s) == pytest.approx(30.0, abs=1e-6)
    assert window.counters['thinned'] == 2401 - len(kept)


def test_thinning_jittered_240hz_gives_spacing_at_least_min_and_about_30hz():
    rng = np.random.default_rng(7)
    stamps = np.round(np.arange(240 * 20) * (S / 240) + rng.uniform(-1e6, 1e6, 240 * 20)).astype(np.int64)
    assert (np.diff(stamps) > 0).all()
    window = PoseWindow(60.0, 10_000, min_spacing_s=1 / 30)
    for stamp in stamps:
        push(window, int(stamp))
    rows = window.trajectory().timestamps_ns
    assert rows[-1] == stamps[-1]  # the newest frame, standing in when it is not kept
    kept = rows[:-1] if window.counters['accepted'] < len(rows) else rows
    assert np.diff(kept).min() >= round(S / 30)
    rate = (len(kept) - 1) / (kept[-1] - kept[0]) * S
    # Each kept spacing is 1/30 s plus the wait for the next input frame (0 to one 240 Hz period,
    # about half of one on average): expect about 1 / (1/30 + 1/480) = 28.2 Hz, never above 30.
    assert 27.0 < rate <= 30.0


def test_thinned_frame_stands_in_as_the_newest_row_until_a_kept_frame_replaces_it():
    window = PoseWindow(10.0, 3, min_spacing_s=0.1)
    push(window, 0)
    push(window, 100_000_000)
    push(window, 200_000_000)
    window.mark()
    assert push(window, 230_000_000).admission is Admission.THINNED
    # The ring holds 3: the stand-in took the oldest frame's place, like any newest frame.
    assert stamps_s(window) == [0.1, 0.2, 0.23] and window.newest_stamp_ns == 230_000_000
    np.testing.assert_array_equal(window.trajectory().joints[-1], pose(0.23).astype(np.float32))
    assert window.frames_since_mark == 0 and window.counters['accepted'] == 3
    assert push(window, 260_000_000).admission is Admission.THINNED  # replaces the stand-in
    assert stamps_s(window) == [0.1, 0.2, 0.26]
    assert push(window, 260_000_000).admission is Admission.DUPLICATE
    assert push(window, 250_000_000).admission is Admission.OUT_OF_ORDER  # older than what was shown
    assert push(window, 300_000_000).admission is Admission.ACCEPTED  # 0.1 s after the kept 0.2
    assert stamps_s(window) == [0.1, 0.2, 0.3] and window.frames_since_mark == 1
    assert window.counters == {'accepted': 4, 'thinned': 2, 'duplicate': 1, 'out_of_order': 1,
                               'reset_frame_change': 0, 'reset_time_jump': 0, 'reset_gap': 0}
    window.clear()
    assert push(window, 5 * S).admission is Admission.ACCEPTED and stamps_s(window) == []
    assert push(window, 5 * S + 1).admission is Admission.THINNED and stamps_s(window) == [5.0, 5.0 + 1e-9]


def test_trajectory_is_a_copy_and_push_copies_its_input():
    window = PoseWindow(10.0, 10)
    joints = pose(1.0)
    mask = ALL.copy()
    window.push(S, joints, mask, 'map')
    joints[:] = 5.0
    mask[:] = False
    push(window, 2 * S, value=2.0)
    first = window.trajectory()
    assert first.joints.dtype == np.float32 and first.timestamps_ns.dtype == np.int64
    assert first.joints.shape == (2, NUM_JOINTS, 3) and first.mask.shape == (2, NUM_JOINTS)
    assert first.frame_id == 'map'
    np.testing.assert_array_equal(first.joints[:, 3, 1], [1.0, 2.0])
    assert first.mask.all()
    first.joints[:] = -1.0
    first.mask[:] = False
    first.timestamps_ns[:] = 0
    second = window.trajectory()
    np.testing.assert_array_equal(second.joints[:, 3, 1], [1.0, 2.0])
    assert second.mask.all() and second.timestamps_ns.tolist() == [S, 2 * S]


def test_nan_joints_with_mask_false_survive():
    window = PoseWindow(10.0, 10)
    hand = JOINT_INDEX['left_wrist']
    joints = pose(0.5)
    joints[hand] = np.nan
    mask = ALL.copy()
    mask[hand] = False
    window.push(S, joints, mask, 'map')
    window.push(2 * S, joints, mask, 'map')
    trajectory = window.trajectory()
    assert np.isnan(trajectory.joints[:, hand]).all() and not trajectory.mask[:, hand].any()
    others = np.delete(np.arange(NUM_JOINTS), hand)
    assert (trajectory.joints[:, others] == np.float32(0.5)).all() and trajectory.mask[:, others].all()


@pytest.mark.parametrize('stamp, joints, mask, frame, message', [
    (S, np.zeros((21, 3)), ALL, 'map', 'joints must have shape'),
    (S, np.zeros((22, 2)), ALL, 'map', 'joints must have shape'),
    (S, np.zeros((1, 22, 3)), ALL, 'map', 'joints must have shape'),
    (S, np.zeros((22, 3)), np.ones(21, bool), 'map', 'mask must be'),
    (S, np.zeros((22, 3)), np.ones(22, int), 'map', 'mask must be'),
    (S, np.full((22, 3), np.nan), ALL, 'map', 'marked observed are not finite: pelvis'),
    (S, [['a', 'b', 'c']] * 22, ALL, 'map', 'joints must be numbers'),
    (1.5e9, np.zeros((22, 3)), ALL, 'map', 'stamp_ns must be an integer'),
    (True, np.zeros((22, 3)), ALL, 'map', 'stamp_ns must be an integer'),
    (S, np.zeros((22, 3)), ALL, '', 'frame_id must be a non-empty string'),
    (S, np.zeros((22, 3)), ALL, None, 'frame_id must be a non-empty string'),
])
def test_bad_frames_raise(stamp, joints, mask, frame, message):
    window = PoseWindow(10.0, 10)
    with pytest.raises(ValueError, match=message):
        window.push(stamp, joints, mask, frame)
    assert len(window) == 0 and sum(window.counters.values()) == 0


def test_numpy_integer_stamps_are_accepted():
    window = PoseWindow(10.0, 10)
    assert window.push(np.int64(S), pose(0.0), ALL, 'map').admission is Admission.ACCEPTED
    assert type(window.newest_stamp_ns) is int


@pytest.mark.parametrize('kwargs, message', [
    ({'duration_s': 0.0}, 'duration_s must be finite and > 0'),
    ({'duration_s': float('nan')}, 'duration_s must be finite'),
    ({'duration_s': 'long'}, 'duration_s must be a number'),
    ({'max_frames': 1}, 'max_frames must be >= 2'),
    ({'max_frames': 2.5}, 'max_frames must be an integer'),
    ({'max_frames': True}, 'max_frames must be an integer'),
    ({'min_spacing_s': -0.1}, 'min_spacing_s must be finite and >= 0'),
    ({'min_spacing_s': 11.0}, 'must not exceed duration_s'),
    ({'max_gap_s': 0.0}, 'max_gap_s must be finite and > 0'),
    ({'jump_back_s': -1.0}, 'jump_back_s must be finite and >= 0'),
    ({'jump_back_s': float('inf')}, 'jump_back_s must be finite'),
])
def test_bad_settings_raise(kwargs, message):
    settings = {'duration_s': 10.0, 'max_frames': 10} | kwargs
    with pytest.raises(ValueError, match=message):
        PoseWindow(**settings)


class ListWindow:
    """The same rules, written the plain way: a list, rebuilt on every push."""

    def __init__(self, duration_ns, max_frames, spacing_ns, gap_ns, back_ns):
        self.duration_ns, self.max_frames = duration_ns, max_frames
        self.spacing_ns, self.gap_ns, self.back_ns = spacing_ns, gap_ns, back_ns
        self.frames = []  # (stamp, joints, mask, kept)
        self.frame_id = None

    def push(self, stamp, joints, mask, frame_id):
        reset = None
        admission = Admission.ACCEPTED
        if self.frames:
            newest = self.frames[-1][0]
            kept_newest = [f[0] for f in self.frames if f[3]][-1]
            if stamp == newest:
                return PushResult(Admission.DUPLICATE)
            if newest - stamp > self.back_ns:
                reset = 'time_jump'
            elif stamp < newest:
                return PushResult(Admission.OUT_OF_ORDER)
            elif stamp - newest > self.gap_ns:
                reset = 'gap'
            elif frame_id != self.frame_id:
                reset = 'frame_change'
            elif stamp - kept_newest < self.spacing_ns:
                admission = Admission.THINNED
        if reset:
            self.frames = []
        self.frames = [f for f in self.frames if f[3]]  # a stand-in always gives way
        self.frames.append((stamp, joints.copy(), mask.copy(), admission is Admission.ACCEPTED))
        self.frame_id = frame_id
        self.frames = [f for f in self.frames if f[0] >= stamp - self.duration_ns][-self.max_frames:]
        return PushResult(admission, reset)


def random_stream(rng, count):
    """Stamps at ~100 Hz with jitter, duplicates, reorders, bag loops, gaps and frame switches."""
    stamp, frame = 10 * S, 'map'
    for _ in range(count):
        roll = rng.random()
        if roll < 0.06:
            offered = stamp  # a repeated message
        elif roll < 0.12:
            offered = stamp - int(rng.integers(1, 60_000_000))  # a reorder
        else:
            if roll < 0.125:
                stamp -= int(rng.integers(3, 8)) * S  # the bag looped
            elif roll < 0.13:
                stamp += int(rng.integers(6, 9)) * S  # the tracker lost the person
            stamp += int(rng.integers(2_000_000, 18_000_000))
            if rng.random() < 0.003:
                frame = 'odom' if frame == 'map' else 'map'
            offered = stamp
        joints = rng.normal(size=(NUM_JOINTS, 3))
        mask = rng.random(NUM_JOINTS) > 0.1
        joints[~mask] = np.nan
        yield offered, joints, mask, frame


@pytest.mark.parametrize('duration_s, max_frames', [(1.5, 60), (0.4, 500)])  # count binds, then time
def test_ring_buffer_matches_a_plain_list_on_a_random_stream(duration_s, max_frames):
    rng = np.random.default_rng(int(duration_s * 10))
    window = PoseWindow(duration_s, max_frames, min_spacing_s=0.005, max_gap_s=5.0, jump_back_s=2.0)
    reference = ListWindow(round(duration_s * S), max_frames, 5_000_000, 5 * S, 2 * S)
    seen = {admission: 0 for admission in Admission}
    resets = {'time_jump': 0, 'gap': 0, 'frame_change': 0}
    longest = 0
    for i, (stamp, joints, mask, frame) in enumerate(random_stream(rng, 5000)):
        result = window.push(stamp, joints, mask, frame)
        assert result == reference.push(stamp, joints, mask, frame), i
        seen[result.admission] += 1
        if result.reset:
            resets[result.reset] += 1
        assert len(window) == len(reference.frames)
        longest = max(longest, len(window))
        trajectory = window.trajectory()
        if len(reference.frames) < 2:
            assert trajectory is None
            continue
        expected_stamps = np.array([f[0] for f in reference.frames])
        np.testing.assert_array_equal(trajectory.timestamps_ns, expected_stamps)
        np.testing.assert_array_equal(trajectory.joints,
                                      np.stack([f[1] for f in reference.frames]).astype(np.float32))
        np.testing.assert_array_equal(trajectory.mask, np.stack([f[2] for f in reference.frames]))
        assert trajectory.frame_id == reference.frame_id
        assert window.span_s == pytest.approx((expected_stamps[-1] - expected_stamps[0]) / S)
    # The stream exercised every path, and the ring wrapped around many times.
    assert all(seen.values()) and all(resets.values()), (seen, resets)
    assert seen[Admission.ACCEPTED] > 5 * max_frames
    assert window.counters['accepted'] == seen[Admission.ACCEPTED]
    assert window.counters['reset_gap'] == resets['gap']
    if max_frames == 60:
        assert longest == max_frames  # the count bound was reached
    else:
        assert longest < max_frames  # only the duration bound acted
