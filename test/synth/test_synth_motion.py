"""Physical checks of the generator's human motion: bodies, gait and interactions.

Every measure here is computed from the output joints alone (positions, their differences, angles
between bones), on hand-built legs: a straight walk, an L-shaped path, a chair, a bed, low, mid and
high reaches, a desk.
"""

import dataclasses
import time

import numpy as np
import pytest

from p2r_ros.core.actions import ACTION_INDEX, GRAB
from p2r_ros.core.skeleton import BONES, JOINT_INDEX
from p2r_ros.synth.body import sample_body
from p2r_ros.synth.motion import perform
from p2r_ros.synth.scene import InteractionSpec

J = JOINT_INDEX
FPS = 30.0


def spec(kind, stand, yaw, contact, seat=None, head=None, duration=4.0, item=0):
    return InteractionSpec(
        item_index=item, kind=kind, is_target=kind != GRAB, stand_xy=np.array(stand, float),
        facing_yaw=float(yaw), contact=np.array(contact, float),
        seat=None if seat is None else np.array(seat, float),
        head_xy=None if head is None else np.array(head, float), duration_s=duration)


def chain(start, stops):
    """Legs from (waypoints, spec) pairs: each path runs from the previous stand_xy."""
    here, legs = np.asarray(start, float), []
    for waypoints, sp in stops:
        path = np.vstack([here, np.asarray(waypoints, float).reshape(-1, 2)])
        legs.append((path, sp))
        here = sp.stand_xy
    return legs


def body(seed, **changes):
    b = sample_body(np.random.default_rng(seed))
    return dataclasses.replace(b, **changes) if changes else b


def run(b, legs, seed=0, start=(0.0, 0.0), yaw=0.0):
    m = perform(b, np.array(start), yaw, legs, np.random.default_rng(seed), fps=FPS)
    return m, m.joints.astype(np.float64)


def segment(m, leg):
    (_, first, end), = [s for s in m.extras['segments'] if s[0] == leg]
    return first, end


def speed(j, joint):
    return np.r_[0.0, np.linalg.norm(np.diff(j[:, joint], axis=0), axis=1) * FPS]


def runs(mask):
    idx = np.flatnonzero(mask)
    return np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if len(idx) else []


def angle(a, b):
    cos = np.sum(a * b, axis=-1) / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def everything():
    """Ten interactions of every kind, about 100 s."""
    return chain((0, 0), [
        ([[4, 0]], spec('switch', [4, 0], 0.0, [4.45, 0.1, 1.2], item=1)),
        ([[4, 2], [2, 2]], spec('sit', [2, 2], np.pi / 2, [2, 1.6, 0.45], seat=[2, 1.55, 0.45],
                                duration=6, item=2)),
        ([[2, 3.5]], spec('open_close', [2, 3.5], np.pi / 2, [2.1, 3.95, 1.1], duration=5,
                          item=3)),
        ([[0, 3.5]], spec('put_on', [0, 3.5], np.pi, [-0.5, 3.5, 0.3], item=4)),
        ([[0, 5]], spec('grab_from', [0, 5], np.pi / 2, [0.05, 5.45, 1.6], item=5)),
        ([[1, 5]], spec('put_in', [1, 5], 0.0, [1.5, 5.0, 0.9], item=6)),
        ([[3, 5], [3, 6.3]], spec('lie', [3, 6.3], np.pi / 2, [3, 7.2, 0.55],
                                  seat=[3, 7.3, 0.55], head=[4.0, 7.3], duration=9, item=7)),
        ([[5, 6.3]], spec('type', [5, 6.3], np.pi / 2, [5, 7.0, 0.74], seat=[5, 6.6, 0.45],
                          duration=7, item=8)),
        ([[5, 4]], spec(GRAB, [5, 4], 0.0, [5.4, 4.1, 0.75], item=9)),
        ([[6, 4], [6, 2]], spec('put_in', [6, 2], -np.pi / 2, [6, 1.5, 0.5], item=10)),
    ])


# --- bodies --------------------------------------------------------------------------------------

def test_bodies_span_adult_proportions():
    bodies = [sample_body(np.random.default_rng(s)) for s in range(300)]
    stature = np.array([b.stature for b in bodies])
    assert stature.min() >= 1.5 and stature.max() <= 1.95 and stature.std() > 0.05
    ratio = {name: np.array([b.length(name) / b.stature for b in bodies])
             for name in ('left_knee', 'right_ankle', 'left_elbow', 'right_wrist', 'left_foot')}
    assert 0.22 <= ratio['left_knee'].min() and ratio['left_knee'].max() <= 0.27  # Winter 0.245
    assert 0.22 <= ratio['right_ankle'].min() and ratio['right_ankle'].max() <= 0.28
    assert 0.14 <= ratio['left_elbow'].min() and ratio['left_elbow'].max() <= 0.2
    assert 0.13 <= ratio['right_wrist'].min() and ratio['right_wrist'].max() <= 0.18
    assert abs(ratio['left_knee'].mean() - 0.238) < 0.004  # Winter blended with SMPL's template
    for b in bodies[:50]:
        for name in ('hip', 'knee', 'ankle', 'elbow', 'wrist', 'collar'):
            diff = abs(b.length(f'left_{name}') - b.length(f'right_{name}'))
            assert diff <= 0.012  # asymmetric by a few millimetres at most
    assert any(b.length('left_knee') != b.length('right_knee') for b in bodies)
    left = np.mean([b.handedness == 'left' for b in bodies])
    assert 0.05 <= left <= 0.16
    speed = np.array([b.walk_speed for b in bodies])
    cadence = np.array([b.cadence for b in bodies])
    step = np.array([b.step_length / b.stature for b in bodies])
    assert speed.min() >= 0.8 and speed.max() <= 1.5
    assert cadence.min() >= 95 and cadence.max() <= 125 and 100 <= np.median(cadence) <= 120
    assert step.min() >= 0.355 and step.max() <= 0.465 and 0.4 <= np.median(step) <= 0.45
    np.testing.assert_allclose(speed, cadence / 60 * step * stature, rtol=1e-9)


def test_standing_skeleton_has_human_heights():
    for seed in range(5):
        b = body(seed)
        m, j = run(b, chain((0, 0), [([[0.1, 0]], spec('switch', [0.1, 0], 0, [0.6, 0, 1]))]))
        still = j[0]
        assert 0.5 <= still[J['left_hip'], 2] / b.stature <= 0.56  # Winter: 0.53
        assert 0.53 <= still[J['pelvis'], 2] / b.stature <= 0.6
        assert 0.88 <= still[J['head'], 2] / b.stature <= 0.97  # eyes: 0.936
        assert 0.76 <= still[J['left_shoulder'], 2] / b.stature <= 0.83  # acromion: 0.818
        shoulders = np.linalg.norm(still[J['left_shoulder']] - still[J['right_shoulder']])
        assert 0.19 <= shoulders / b.stature <= 0.25
        assert abs(still[J['left_ankle'], 2] - b.ankle_height) < 1e-6


def test_body_rejects_bad_fields():
    b = body(0)
    with pytest.raises(ValueError, match='bone_lengths'):
        dataclasses.replace(b, bone_lengths=np.ones(20))
    with pytest.raises(ValueError, match='handedness'):
        dataclasses.replace(b, handedness='both')
    with pytest.raises(ValueError, match='Generator'):
        sample_body(0)


# --- the whole sequence --------------------------------------------------------------------------

@pytest.fixture(scope='module')
def sequence():
    b = body(3)
    legs = everything()
    start = time.perf_counter()
    m = perform(b, np.zeros(2), 0.0, legs, np.random.default_rng(11), fps=FPS)
    elapsed = time.perf_counter() - start
    print(f'\nperform: {len(m.joints)} frames ({len(m.joints) / FPS:.0f} s), 10 interactions, '
          f'{elapsed * 1e3:.1f} ms')
    return b, legs, m, elapsed


def test_output_types_and_shapes(sequence):
    _, legs, m, _ = sequence
    t = len(m.joints)
    assert m.joints.dtype == np.float32 and m.joints.shape == (t, 22, 3)
    assert m.action.dtype == np.int8 and m.action.shape == (t,)
    assert m.active_item.dtype == np.int16 and m.active_item.shape == (t,)
    assert m.fps == FPS and np.isfinite(m.joints).all()
    assert 90 * FPS < t < 170 * FPS


def test_bone_lengths_constant_and_the_bodys(sequence):
    b, _, m, _ = sequence
    j = m.joints.astype(np.float64)
    lengths = np.stack([np.linalg.norm(j[:, c] - j[:, p], axis=1) for p, c in BONES], axis=1)
    assert np.abs(lengths - b.bone_lengths).max() < 1e-5


def test_physically_valid(sequence):
    _, _, m, _ = sequence
    j = m.joints.astype(np.float64)
    assert j[..., 2].min() >= -0.02  # nothing below the floor
    fastest = (np.linalg.norm(np.diff(j, axis=0), axis=-1) * FPS).max()
    assert fastest <= 5.0
    lying = m.action == ACTION_INDEX['lie']
    assert (j[~lying, J['head'], 2] > j[~lying, J['pelvis'], 2]).all()


def test_labels_and_segments(sequence):
    _, legs, m, _ = sequence
    segments = m.extras['segments']
    assert [s[0] for s in segments] == list(range(len(legs)))
    inside = np.zeros(len(m.action), bool)
    for leg, first, end in segments:
        sp = legs[leg][1]
        assert 0 < first < end <= len(m.action)
        assert (m.action[first:end] == ACTION_INDEX[sp.kind]).all()
        assert (m.active_item[first:end] == sp.item_index).all()
        assert m.action[first - 1] != ACTION_INDEX[sp.kind] or first == 0
        assert end - first >= sp.duration_s * FPS - 1  # the spec's time, transitions included
        inside[first:end] = True
    outside = m.action[~inside]
    assert (m.active_item[~inside] == -1).all()
    assert np.isin(outside, [ACTION_INDEX['idle'], ACTION_INDEX['walk']]).all()
    assert m.action[0] == ACTION_INDEX['idle'] and m.action[-1] == ACTION_INDEX['idle']
    # whoever covers ground is walking: over 0.6 m in a second
    second = int(FPS)
    travel = np.linalg.norm(m.joints[second:, 0, :2] - m.joints[:-second, 0, :2], axis=1)
    assert (m.action[second // 2:-second // 2][travel > 0.6] == ACTION_INDEX['walk']).all()
    pelvis = np.r_[0, np.linalg.norm(np.diff(m.joints[:, 0, :2], axis=0), axis=1) * FPS]
    assert (pelvis[m.action == ACTION_INDEX['idle']] < 0.3).all()


def test_fast_enough(sequence):
    _, _, m, elapsed = sequence
    assert elapsed < 1.0  # the budget is about 60 ms; this bound only catches gross regressions


def test_deterministic_and_varied():
    b, legs = body(1), everything()[:3]
    first, again = run(b, legs, seed=5), run(b, legs, seed=5)
    np.testing.assert_array_equal(first[0].joints, again[0].joints)
    np.testing.assert_array_equal(first[0].action, again[0].action)
    other = run(b, legs, seed=6)
    n = min(len(first[1]), len(other[1]))
    assert len(first[1]) != len(other[1]) or (first[0].action != other[0].action).any()
    assert np.abs(first[1][:n] - other[1][:n]).mean() > 0.05  # visibly different


# --- walking -------------------------------------------------------------------------------------

def straight(b, seed=0, length=6.0):
    legs = chain((0, 0), [([[length, 0]], spec('switch', [length, 0], 0.0,
                                               [length + 0.45, 0.1, 1.1]))])
    m, j = run(b, legs, seed=seed)
    walk = np.flatnonzero(m.action == ACTION_INDEX['walk'])
    walk = walk[walk < segment(m, 0)[0]]
    return m, j, walk


def planted(b, j, side):
    """Frames where the foot is flat on the floor and still: the ankle joint is the contact."""
    ankle = J['left_ankle'] + side
    return (speed(j, ankle) < 0.15) & (j[:, ankle, 2] < b.ankle_height + 0.005)


@pytest.mark.parametrize('seed', range(4))
def test_walk_speed_and_cadence_follow_the_body(seed):
    b = body(seed)
    m, j, walk = straight(b, seed)
    middle = walk[len(walk) // 3: 2 * len(walk) // 3]
    pace = np.linalg.norm(j[middle[-1], 0, :2] - j[middle[0], 0, :2]) / (len(middle) - 1) * FPS
    assert abs(pace / b.walk_speed - 1) < 0.15
    strikes = sorted((r[0], side, j[r[0], J['left_ankle'] + side, 0])
                     for side in (0, 1) for r in runs(planted(b, j, side))[1:])
    sides = [s for _, s, _ in strikes]
    assert all(a != c for a, c in zip(sides, sides[1:], strict=False))  # feet alternate
    frames = np.array([f for f, _, _ in strikes])
    x = np.array([x for _, _, x in strikes])
    cruise = slice(1, -2)  # skip starting and stopping
    cadence = 60 * FPS / np.median(np.diff(frames)[cruise])
    assert abs(cadence / b.cadence - 1) < 0.12 and 90 <= cadence <= 130
    step = np.median(np.diff(x)[cruise])
    assert abs(step / b.step_length - 1) < 0.12
    assert 0.34 <= step / b.stature <= 0.48
    assert np.diff(x).min() > -0.01  # never a step back
    assert abs(x[-1] - x[-2]) < 0.02  # the last step closes alongside


@pytest.mark.parametrize('seed', range(4))
def test_planted_feet_do_not_slide(seed):
    b = body(seed)
    _, j, _ = straight(b, seed)
    for side in (0, 1):
        ankle = J['left_ankle'] + side
        for r in runs(planted(b, j, side)):
            assert np.linalg.norm(j[r, ankle, :2] - j[r[0], ankle, :2], axis=1).max() < 0.01
        # while the heel rises the toe joint holds instead
        toe = J['left_foot'] + side
        rolling = (speed(j, toe) < 0.15) & (j[:, toe, 2] < b.toe_height + 0.003) \
            & (j[:, ankle, 2] > b.ankle_height + 0.01)
        for r in runs(rolling):
            assert np.linalg.norm(j[r, toe, :2] - j[r[0], toe, :2], axis=1).max() < 0.01


@pytest.mark.parametrize('seed', range(4))
def test_gait_shape(seed):
    b = body(seed)
    _, j, walk = straight(b, seed)
    middle = walk[len(walk) // 4: 3 * len(walk) // 4]
    pelvis = j[middle, 0]
    assert 0.02 <= np.ptp(pelvis[:, 2]) <= 0.06  # bob
    assert 0.015 <= np.ptp(pelvis[:, 1]) <= 0.05  # sway
    hips = j[middle, J['left_hip']] - j[middle, J['right_hip']]
    yaw = np.degrees(np.arctan2(-hips[:, 0], hips[:, 1]))
    assert 4 <= np.ptp(yaw) <= 14  # pelvis rotation about +-5 degrees
    # bob twice per stride: as many pelvis peaks as heel strikes
    z = pelvis[:, 2]
    peaks = np.sum((z[1:-1] > z[:-2]) & (z[1:-1] >= z[2:]))
    strikes = sum(len([r for r in runs(planted(b, j, s)) if middle[0] < r[0] < middle[-1]])
                  for s in (0, 1))
    assert abs(peaks - strikes) <= 1
    # stance about 60 %, with double support
    contact = np.stack([(j[middle, J['left_ankle'] + s, 2] < b.ankle_height + 0.005)
                        | (j[middle, J['left_foot'] + s, 2] < b.toe_height + 0.005)
                        for s in (0, 1)], axis=1)
    assert 0.45 <= contact.mean() <= 0.68
    assert contact.all(axis=1).mean() > 0.03 and contact.any(axis=1).all()
    # the swing foot clears the floor by 1-3 cm at mid-swing
    for s in (0, 1):
        toe = J['left_foot'] + s
        for r in runs(~contact[:, s]):
            if 0 < r[0] and r[-1] < len(middle) - 1 and len(r) > 5:
                lowest = j[middle[r[len(r) // 4: 3 * len(r) // 4]], toe, 2].min()
                assert 0.008 <= lowest - b.toe_height <= 0.035


@pytest.mark.parametrize('seed', range(3))
def test_arms_swing_against_the_legs(seed):
    b = body(seed)
    _, j, walk = straight(b, seed)
    middle = walk[len(walk) // 4: 3 * len(walk) // 4]
    ahead = j[middle, :, 0] - j[middle, 0, 0, None]  # forward offsets from the pelvis
    for side in (0, 1):
        wrist, same, other = (J['left_wrist'] + side, J['left_ankle'] + side,
                              J['right_ankle'] - side)
        assert np.corrcoef(ahead[:, wrist], ahead[:, same])[0, 1] < -0.5
        assert np.corrcoef(ahead[:, wrist], ahead[:, other])[0, 1] > 0.5
        upper = j[middle, J['left_elbow'] + side] - j[middle, J['left_shoulder'] + side]
        swing = np.degrees(np.arctan2(upper[:, 0], -upper[:, 2]))
        assert 20 <= np.ptp(swing) <= 65  # +-10..30 degrees


@pytest.mark.parametrize('seed', range(3))
def test_knees_and_toes_point_forward(seed):
    b = body(seed)
    _, j, walk = straight(b, seed)
    knee_out = j[walk, J['left_knee']] - (j[walk, J['left_hip']] + j[walk, J['left_ankle']]) / 2
    assert (knee_out[:, 0] > -0.005).mean() > 0.99
    assert (j[walk, J['left_foot'], 0] - j[walk, J['left_ankle'], 0]).min() > 0.02
    assert (j[walk, J['right_foot'], 0] - j[walk, J['right_ankle'], 0]).min() > 0.02


def test_l_shaped_path_is_followed():
    b = body(2)
    legs = chain((0, 0), [([[2.5, 0], [2.5, 2.5]], spec('switch', [2.5, 2.5], np.pi / 2,
                                                         [2.6, 2.95, 1.1]))])
    m, j = run(b, legs, yaw=np.pi)  # starts facing away: turns in place first
    walk = np.flatnonzero(m.action == ACTION_INDEX['walk'])
    pelvis = j[walk, 0, :2]
    on_first = np.abs(pelvis[:, 1])
    on_second = np.abs(pelvis[:, 0] - 2.5)
    off = np.where(pelvis[:, 0] < 2.5, on_first, 0) + np.where(pelvis[:, 0] >= 2.5, on_second, 0)
    assert np.minimum(off, np.minimum(on_first, on_second)).max() < 0.2
    # the turn in place: both feet step while the pelvis stays put
    early = walk[walk < walk[0] + 2.5 * FPS]
    turning = early[np.linalg.norm(j[early, 0, :2], axis=1) < 0.1]
    assert len(turning) > 10
    for side in (0, 1):
        assert np.ptp(j[turning, J['left_ankle'] + side, 1]) > 0.05
    hips = j[turning[[0, -1]], J['left_hip']] - j[turning[[0, -1]], J['right_hip']]
    facing = np.arctan2(-hips[:, 0], hips[:, 1])
    assert abs(np.cos(facing[0]) + 1) < 0.2 and np.cos(facing[-1]) > 0.8
    # ends facing facing_yaw at the end of the path
    first, _ = segment(m, 0)
    hip = j[first, J['left_hip']] - j[first, J['right_hip']]
    assert abs(np.arctan2(-hip[0], hip[1]) - np.pi / 2) < 0.3
    assert np.linalg.norm(j[first, 0, :2] - [2.5, 2.5]) < 0.1
    fastest = (np.linalg.norm(np.diff(j, axis=0), axis=-1) * FPS).max()
    assert fastest <= 5.0 and j[..., 2].min() >= 0.0


# --- interactions --------------------------------------------------------------------------------

def knee_angle(j, side):
    hip, knee, ankle = (J['left_hip'] + side, J['left_knee'] + side, J['left_ankle'] + side)
    return angle(j[:, hip] - j[:, knee], j[:, ankle] - j[:, knee])


@pytest.mark.parametrize('seed', range(4))
def test_sit_on_a_chair(seed):
    b = body(seed)
    chair = spec('sit', [0.6, 0], 0.0, [0.3, 0, 0.45], seat=[0, 0, 0.45], duration=7, item=4)
    m, j = run(b, chain((3, 0), [([[0.6, 0]], chair)]), seed=seed, start=(3, 0), yaw=np.pi)
    first, end = segment(m, 0)
    seg = j[first:end]
    still = (seg[:, 0, 2] < 0.45 + 0.15) & (speed(j, 0)[first:end] < 0.05) \
        & (speed(j, J['left_ankle'])[first:end] < 0.02) \
        & (speed(j, J['right_ankle'])[first:end] < 0.02)
    hold = max(runs(still), key=len)  # seated, feet settled
    assert len(hold) > FPS
    s = seg[hold]
    assert (s[:, 0, 2] - 0.45 >= 0).all() and (s[:, 0, 2] - 0.45 <= 0.15).all()
    assert (np.linalg.norm(s[:, 0, :2], axis=1) < 0.15).all()
    for side in (0, 1):
        assert 80 <= knee_angle(s, side).mean() <= 118
        thigh = s[:, J['left_knee'] + side] - s[:, J['left_hip'] + side]
        slope = np.degrees(np.arctan2(thigh[:, 2], np.linalg.norm(thigh[:, :2], axis=1)))
        assert np.abs(slope).max() < 25  # thighs near horizontal
        assert np.abs(s[:, J['left_ankle'] + side, 2] - b.ankle_height).max() < 0.01  # feet flat
        assert (s[:, J['left_knee'] + side, 0] > 0.25).all()  # knees forward, facing +x
    hips = s[:, J['left_hip']] - s[:, J['right_hip']]
    assert np.abs(np.arctan2(-hips[:, 0], hips[:, 1])).max() < 0.35  # faces facing_yaw
    assert (s[:, J['head'], 2] > s[:, 0, 2] + 0.45).all()  # sitting up
    # the trunk leans forward on the way down and up
    trunk = seg[:, J['neck']] - seg[:, 0]
    lean = np.degrees(np.arctan2(trunk[:, 0], trunk[:, 2]))
    assert 15 <= lean[:hold[0]].max() <= 50 and 15 <= lean[hold[-1]:].max() <= 55
    # getting up takes 1-2 s from seated to standing height
    rising = np.flatnonzero(seg[hold[-1]:, 0, 2] > b.pelvis_height - 0.05)
    assert 0.6 * FPS <= rising[0] <= 2.6 * FPS
    assert (speed(j, 0)[first:end] < 2.0).all()


@pytest.mark.parametrize('seed', range(3))
def test_lie_on_a_bed(seed):
    b = body(seed)
    bed = spec('lie', [3, 1.3], np.pi / 2, [3, 0.5, 0.55], seat=[3, 0, 0.55], head=[4, 0],
               duration=10, item=2)
    m, j = run(b, chain((0, 2), [([[3, 2], [3, 1.3]], bed)]), seed=seed, start=(0, 2))
    first, end = segment(m, 0)
    seg = j[first:end]
    flat = np.abs(seg[:, J['head'], 2] - seg[:, 0, 2]) < 0.35
    hold = runs(flat)
    hold = max(hold, key=len)
    hold = hold[len(hold) // 4: 3 * len(hold) // 4]
    s = seg[hold]
    assert len(hold) > FPS
    assert (s[:, 0, 2] - 0.55 >= 0.05).all() and (s[:, 0, 2] - 0.55 <= 0.15).all()
    assert (np.linalg.norm(s[:, 0, :2] - [3, 0], axis=1) < 0.15).all()
    along = s[:, J['head'], :2] - s[:, 0, :2]
    assert (along[:, 0] / np.linalg.norm(along, axis=1) > 0.8).all()  # torso toward head_xy
    for side in (0, 1):
        ankle = s[:, J['left_ankle'] + side]
        assert (ankle[:, 0] < s[:, 0, 0] - 0.5).all()  # legs along the bed, away from the head
        assert (ankle[:, 2] > 0.55).all()  # on the mattress, not hanging
    # sits on the edge first, upright, near the standing side
    sitting = (seg[:, 0, 2] < 0.55 + 0.16) & (seg[:, J['head'], 2] > seg[:, 0, 2] + 0.45)
    assert sitting[:len(seg) // 2].sum() > 0.3 * FPS
    edge = seg[np.flatnonzero(sitting)[0], 0, :2]
    assert edge[1] > 0.3  # on the +y side, where the person came from
    assert (speed(j, 0)[first:end] < 2.0).all()


REACHES = {'low': [0.45, 0.05, 0.3], 'mid': [0.5, -0.05, 0.9], 'high': [0.45, -0.1, 1.6]}


@pytest.mark.parametrize('height', REACHES)
@pytest.mark.parametrize('hand', ['right', 'left'])
def test_reach_puts_the_hand_on_the_contact(height, hand):
    b = body(4, handedness=hand)
    contact = np.array(REACHES[height]) + [2, 0, 0]
    kind = {'low': 'put_on', 'mid': 'switch', 'high': 'grab_from'}[height]
    m, j = run(b, chain((0, 0), [([[2, 0]], spec(kind, [2, 0], 0.0, contact, item=3))]))
    first, end = segment(m, 0)
    seg = j[first:end]
    wrist = J['left_wrist'] if hand == 'left' else J['right_wrist']
    other = J['right_wrist'] if hand == 'left' else J['left_wrist']
    gap = np.linalg.norm(seg[:, wrist] - contact, axis=1)
    assert gap.min() < 0.05
    assert np.linalg.norm(seg[:, other] - contact, axis=1).min() > gap.min() + 0.1
    touch = gap.argmin()
    trunk = seg[:, J['neck']] - seg[:, 0]
    flexion = angle(trunk, np.array([0.0, 0.0, 1.0]))
    if height == 'low':
        dropped = b.pelvis_height - seg[:, 0, 2].min()
        assert dropped > 0.15 or flexion.max() > 30
    if height == 'high':
        assert seg[touch, wrist, 2] > seg[touch, J['left_shoulder'], 2] + 0.1
        assert flexion.max() < 20
    # the hand comes back
    assert np.linalg.norm(seg[-1, wrist] - contact) > 0.25


def test_typing_at_a_desk():
    b = body(5)
    desk = spec('type', [0.7, 0], 0.0, [0.45, 0, 0.74], seat=[0, 0, 0.45], duration=9, item=6)
    m, j = run(b, chain((3, 0), [([[0.7, 0]], desk)]), start=(3, 0), yaw=np.pi)
    first, end = segment(m, 0)
    seg = j[first:end]
    wrists = seg[:, [J['left_wrist'], J['right_wrist']]]
    on_desk = (np.abs(wrists[..., 2] - 0.74 - 0.05) < 0.02).all(axis=1) & \
        (np.linalg.norm(wrists.mean(axis=1)[:, :2] - [0.45, 0], axis=1) < 0.1)
    typing = max(runs(on_desk), key=len)
    assert len(typing) > 2 * FPS
    height = wrists[typing, :, 2] - 0.74
    assert 0.03 <= height.mean() <= 0.07
    assert 0.0005 < height.std() < 0.015  # small periodic tapping
    assert (seg[typing, 0, 2] - 0.45 <= 0.15).all() and (seg[typing, 0, 2] > 0.45).all()
    apart = np.linalg.norm(wrists[typing, 0] - wrists[typing, 1], axis=1)
    assert (apart > 0.15).all() and (apart < 0.4).all()


def test_open_close_pulls_the_door_and_may_step_back():
    b = body(6)
    door = spec('open_close', [2, 0], 0.0, [2.45, 0.1, 1.1], duration=6, item=1)
    stepped = []
    for seed in range(6):
        m, j = run(b, chain((0, 0), [([[2, 0]], door)]), seed=seed)
        first, end = segment(m, 0)
        wrist = j[first:end, J['right_wrist']]
        touching = np.linalg.norm(wrist - door.contact, axis=1) < 0.05
        touches = runs(touching)
        assert len(touches) >= 2  # reach the handle, then come back to it to close
        between = wrist[touches[0][-1]:touches[-1][0]]
        assert (door.contact[0] - between[:, 0]).max() > 0.15  # pulled back toward the body
        stepped.append(j[first:end, 0, 0].min() < j[first, 0, 0] - 0.08)
    assert any(stepped)


def test_carrying_bends_the_elbow_until_put_away():
    b = body(7)
    legs = chain((0, 0), [
        ([[1.5, 0]], spec(GRAB, [1.5, 0], 0.0, [1.95, 0, 0.8], item=1)),
        ([[1.5, 2.5]], spec('put_in', [1.5, 2.5], np.pi / 2, [1.5, 2.95, 1.0], item=2)),
        ([[0, 2.5]], spec('switch', [0, 2.5], np.pi, [-0.45, 2.5, 1.2], item=3)),
    ])
    m, j = run(b, legs)
    hand = J['right_wrist'] if b.handedness == 'right' else J['left_wrist']
    shoulder = hand - 4
    reach = np.linalg.norm(j[:, hand] - j[:, shoulder], axis=1) / b.arms[b.dominant].sum()
    walking = m.action == ACTION_INDEX['walk']
    frames = np.arange(len(m.action))
    carry = walking & (frames > segment(m, 0)[1]) & (frames < segment(m, 1)[0])
    empty = walking & (frames > segment(m, 1)[1]) & (frames < segment(m, 2)[0])
    assert reach[carry].max() < 0.8 and reach[empty].min() > 0.85


def test_idle_fidgets_differ_between_seeds():
    b = body(8)
    legs = chain((0, 0), [([[0.5, 0]], spec('switch', [0.5, 0], 0.0, [1.0, 0, 1.0]))])
    heads = []
    for seed in range(6):
        m, j = run(b, legs, seed=seed)
        idle = np.flatnonzero(m.action == ACTION_INDEX['idle'])
        idle = idle[idle < segment(m, 0)[0]]
        face = j[idle, J['head'], :2] - j[idle, J['neck'], :2]
        heads.append(np.ptp(np.degrees(np.arctan2(face[:, 1], face[:, 0]))))
        assert (speed(j, J['pelvis'])[idle] < 0.3).all()
    assert max(heads) > 10 and np.ptp(heads) > 3


# --- bad input -----------------------------------------------------------------------------------

def test_bad_input_is_rejected():
    b = body(0)
    good = spec('switch', [2, 0], 0.0, [2.45, 0, 1.1])
    rng = np.random.default_rng(0)

    def attempt(legs, start=(0.0, 0.0), yaw=0.0, fps=FPS, r=rng, who=b):
        perform(who, np.array(start), yaw, legs, r, fps=fps)

    path = np.array([[0.0, 0.0], [2.0, 0.0]])
    attempt([(path, good)])  # the reference case is fine
    cases = {
        'starts': [(path + [0.5, 0], good)],
        'ends at': [(np.array([[0.0, 0.0], [1.0, 0.0]]), good)],
        'unknown interaction kind': [(path, dataclasses.replace(good, kind='dance'))],
        'P >= 2': [(path[:1], good)],
        'NaN': [(np.array([[0.0, 0.0], [np.nan, 0.0], [2.0, 0.0]]), good)],
        'needs a seat': [(path, dataclasses.replace(good, kind='sit'))],
        'needs head_xy': [(path, dataclasses.replace(good, kind='lie', seat=np.zeros(3)))],
        'duration_s': [(path, dataclasses.replace(good, duration_s=-1.0))],
        'contact': [(path, dataclasses.replace(good, contact=np.array([1.0, np.inf, 0.0])))],
        'non-empty': [],
        'InteractionSpec': [(path, 'switch')],
    }
    for message, legs in cases.items():
        with pytest.raises(ValueError, match=message):
            attempt(legs)
    with pytest.raises(ValueError, match='start_xy'):
        attempt([(path, good)], start=(np.nan, 0.0))
    with pytest.raises(ValueError, match='fps'):
        attempt([(path, good)], fps=0.0)
    with pytest.raises(ValueError, match='Generator'):
        attempt([(path, good)], r=1)
    with pytest.raises(ValueError, match='Body'):
        attempt([(path, good)], who='someone')
    with pytest.raises(ValueError, match='item_index'):
        attempt([(path, dataclasses.replace(good, item_index=1.5))])
