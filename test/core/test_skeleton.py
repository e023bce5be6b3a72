
import numpy as np
import pytest

from p2r_ros.core import skeleton as sk
from p2r_ros.core.geometry import box_corners
from p2r_ros.core.skeleton import (
    BONES,
    CONVENTIONS,
    JOINT_INDEX,
    JOINT_NAMES,
    LAYOUT_NAMES,
    NUM_JOINTS,
    PARENTS,
    JointLayout,
    JointRule,
    bone_lengths,
    get_layout,
    layout_from_names,
    ros_to_unity_boxes,
    ros_to_unity_points,
    to_canonical,
    to_ros_frame,
    unity_to_ros_boxes,
    unity_to_ros_points,
)

DEMO_FPS = 5.0
J = JOINT_INDEX


@pytest.fixture(scope='module')
def demo_unity(demo_joints_path):
    joints = np.load(demo_joints_path)
    assert joints.shape == (341, 53, 3) and joints.dtype == np.float32
    return joints


@pytest.fixture(scope='module')
def demo_ros(demo_unity):
    canonical, mask = to_canonical(demo_unity, 'unity53')
    assert mask.all()
    return unity_to_ros_points(canonical).astype(np.float64)


def _central_velocity(track):
    return (track[2:] - track[:-2]) * DEMO_FPS / 2.0


# --- the demo trajectory, unity53 -> canonical -> REP 103 ---------------------------------------

def test_demo_head_above_pelvis_in_every_frame(demo_ros):
    rise = demo_ros[:, J['head'], 2] - demo_ros[:, J['pelvis'], 2]
    # Standing, sitting or crouching, the head stays well above the pelvis (0.3 m at least).
    assert rise.min() > 0.25


def test_demo_floor_is_at_z_zero(demo_ros):
    feet = demo_ros[:, [J['left_foot'], J['right_foot'], J['left_ankle'], J['right_ankle']], 2]
    assert abs(feet.min()) < 0.05  # the data puts the floor at the room bottom, toes at -3 cm


def test_demo_body_is_right_handed_from_hip_velocity(demo_ros, demo_unity):
    velocity = _central_velocity(demo_ros[:, J['pelvis'], :2])
    speed = np.linalg.norm(velocity, axis=1)
    walking = speed > 0.5
    assert walking.sum() > 50
    forward = np.concatenate([velocity, np.zeros((len(velocity), 1))], axis=1)
    left_dir = np.cross([0.0, 0.0, 1.0], forward)  # up x forward points to the person's left
    hips = demo_ros[1:-1, J['left_hip']] - demo_ros[1:-1, J['right_hip']]
    right_handed = (hips * left_dir).sum(axis=1) > 0
    assert right_handed[walking].mean() > 0.95
    # The same test in the raw Unity axes (y up) fails: the source really is left-handed.
    unity_hips = demo_unity[1:-1, 1].astype(np.float64) - demo_unity[1:-1, 2]
    unity_vel = _central_velocity(demo_unity[:, 0].astype(np.float64))
    unity_vel[:, 1] = 0.0
    unity_left = np.cross([0.0, 1.0, 0.0], unity_vel)
    assert ((unity_hips * unity_left).sum(axis=1) > 0)[walking].mean() < 0.05


def test_demo_body_is_right_handed_from_toes(demo_ros):
    forward = (demo_ros[:, J['left_foot']] + demo_ros[:, J['right_foot']]
               - demo_ros[:, J['left_ankle']] - demo_ros[:, J['right_ankle']])
    forward[:, 2] = 0.0
    left_dir = np.cross([0.0, 0.0, 1.0], forward)
    hips = demo_ros[:, J['left_hip']] - demo_ros[:, J['right_hip']]
    assert ((hips * left_dir).sum(axis=1) > 0).mean() > 0.95


def test_demo_walking_speed_is_plausible(demo_ros):
    speed = np.linalg.norm(_central_velocity(demo_ros[:, J['pelvis'], :2]), axis=1)
    moving = speed > 0.3
    assert moving.sum() > 50
    assert 0.5 < np.median(speed[moving]) < 2.0


def test_demo_copied_bones_keep_their_source_lengths(demo_unity, demo_ros):
    layout = get_layout('unity53')
    index = {name: j for j, name in enumerate(layout.joint_names)}
    lengths = bone_lengths(demo_ros)
    raw = demo_unity.astype(np.float64)
    checked = 0
    for b, (parent, child) in enumerate(BONES):
        rp, rc = layout.rules[parent], layout.rules[child]
        if not (rp.is_copy and rc.is_copy):
            continue
        source = np.linalg.norm(raw[:, index[rc.sources[0]]] - raw[:, index[rp.sources[0]]], axis=-1)
        np.testing.assert_allclose(lengths[:, b], source, rtol=0, atol=1e-6)
        checked += 1
    assert checked == 15  # 8 leg bones, neck-head, and 3 per arm from the collar out


def test_demo_limb_lengths_match_the_measured_character(demo_ros):
    lengths = np.median(bone_lengths(demo_ros), axis=0)
    bone = {JOINT_NAMES[c]: lengths[i] for i, (_, c) in enumerate(BONES)}
    # Female2 in the official notes: thigh 0.385-0.388 m, shin 0.382-0.383 m.
    assert 0.38 < bone['left_knee'] < 0.39 and 0.38 < bone['right_ankle'] < 0.39


# --- conventions -------------------------------------------------------------------------------

def test_unity_to_ros_points_hand_worked():
    # Unity right (+x) is ROS right (-y), Unity up (+y) is ROS up (+z), Unity forward (+z) is +x.
    np.testing.assert_array_equal(unity_to_ros_points([1.0, 2.0, 3.0]), [3.0, -1.0, 2.0])
    np.testing.assert_array_equal(ros_to_unity_points([3.0, -1.0, 2.0]), [1.0, 2.0, 3.0])
    assert CONVENTIONS == ('ros', 'unity')


def test_points_round_trip_and_reflection():
    rng = np.random.default_rng(0)
    p = rng.normal(scale=5.0, size=(7, 53, 3))
    np.testing.assert_allclose(ros_to_unity_points(unity_to_ros_points(p)), p, atol=1e-6)
    np.testing.assert_allclose(unity_to_ros_points(ros_to_unity_points(p)), p, atol=1e-6)
    # The map is linear with determinant -1 (Unity is left-handed, REP 103 right-handed).
    m = unity_to_ros_points(np.eye(3)).T
    assert np.linalg.det(m) == pytest.approx(-1.0)
    assert unity_to_ros_points(p.astype(np.float32)).dtype == np.float32
    nan = unity_to_ros_points(np.array([np.nan, 1.0, 2.0]))
    assert np.isnan(nan[1]) and nan[0] == 2.0 and nan[2] == 1.0


def test_to_ros_frame_dispatches_by_name():
    p = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_array_equal(to_ros_frame(p, 'unity'), [[3.0, -1.0, 2.0]])
    out = to_ros_frame(p, 'ros')
    np.testing.assert_array_equal(out, p)
    assert out is not p
    with pytest.raises(ValueError, match="unknown convention 'opencv'.*ros, unity"):
        to_ros_frame(p, 'opencv')


def _unity_corners(center, size, heading):
    c, s = np.cos(heading), np.sin(heading)
    zero, one = np.zeros_like(c), np.ones_like(c)
    axes = np.stack([np.stack([c, zero, -s], -1), np.stack([zero, one, zero], -1),
                     np.stack([s, zero, c], -1)], axis=1)              # (N, 3 axes, 3)
    signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]) / 2.0
    return center[:, None] + np.einsum('ca,na,nad->ncd', signs, size, axes)


def test_box_round_trip_corners_agree_on_1000_random_boxes():
    rng = np.random.default_rng(1)
    n = 1000
    center = rng.uniform(-5.0, 5.0, size=(n, 3))
    size = rng.uniform(0.1, 3.0, size=(n, 3))
    heading = rng.uniform(-np.pi, np.pi, size=n)
    boxes = unity_to_ros_boxes(center, size, heading)
    assert boxes.shape == (n, 7)
    assert (boxes[:, 6] > -np.pi).all() and (boxes[:, 6] <= np.pi).all()
    expected = unity_to_ros_points(_unity_corners(center, size, heading))
    got = box_corners(boxes)
    # As sets: every corner of one box has a coincident corner in the other, both ways.
    gap = np.linalg.norm(expected[:, :, None] - got[:, None], axis=-1)
    assert gap.min(axis=2).max() < 1e-9 and gap.min(axis=1).max() < 1e-9
    # The ROS box height is Unity's y size, and the box sits upright (z up).
    np.testing.assert_allclose(boxes[:, 5], size[:, 1])
    back_center, back_size, back_heading = ros_to_unity_boxes(boxes)
    np.testing.assert_allclose(back_center, center, atol=1e-9)
    np.testing.assert_allclose(back_size, size, atol=1e-12)
    np.testing.assert_allclose(np.angle(np.exp(1j * (back_heading - heading))), 0.0, atol=1e-9)


def test_unity_box_with_zero_heading_points_right():
    # Heading 0: the box's x axis is Unity +x (right), which is ROS -y: yaw = -pi/2.
    box = unity_to_ros_boxes([[1.0, 0.5, 2.0]], [[2.0, 1.0, 0.5]], [0.0])[0]
    np.testing.assert_allclose(box, [2.0, -1.0, 0.5, 2.0, 0.5, 1.0, -np.pi / 2], atol=1e-12)


@pytest.mark.parametrize(('center', 'size', 'heading', 'message'), [
    (np.zeros((2, 3)), np.ones((3, 3)), np.zeros(2), 'agree on N'),
    (np.zeros((2, 3)), np.ones((2, 3)), np.zeros(3), 'agree on N'),
    (np.zeros((2, 2)), np.ones((2, 3)), np.zeros(2), 'center must have shape'),
    (np.zeros((1, 3)), -np.ones((1, 3)), np.zeros(1), 'negative'),
    (np.zeros((1, 3)), np.ones((1, 3)), [np.nan], 'heading contains NaN'),
    (np.full((1, 3), np.inf), np.ones((1, 3)), [0.0], 'center contain NaN'),
])
def test_unity_to_ros_boxes_rejects_bad_input(center, size, heading, message):
    with pytest.raises(ValueError, match=message):
        unity_to_ros_boxes(center, size, heading)


def test_ros_to_unity_boxes_rejects_bad_input():
    with pytest.raises(ValueError, match=r'shape \(N, 7\)'):
        ros_to_unity_boxes(np.zeros((2, 6)))


@pytest.mark.parametrize('bad', [np.zeros((3, 2)), np.float64(1.0), [['a', 'b', 'c']]])
def test_point_conversions_reject_bad_input(bad):
    with pytest.raises(ValueError):
        unity_to_ros_points(bad)
    with pytest.raises(ValueError):
        ros_to_unity_points(bad)


# --- layouts -----------------------------------------------------------------------------------

def test_known_layouts_and_their_joint_orders():
    assert LAYOUT_NAMES == ('smpl22', 'smplx55', 'unity53', 'xsens23', 'k4abt32')
    sizes = {name: get_layout(name).num_joints for name in LAYOUT_NAMES}
    assert sizes == {'smpl22': 22, 'smplx55': 55, 'unity53': 53, 'xsens23': 23, 'k4abt32': 32}
    unity = get_layout('unity53').joint_names
    # Spot checks against the official code's Unity HumanBodyBones order.
    assert (unity[0], unity[7], unity[8], unity[17], unity[19], unity[22]) == (
        'Hips', 'Spine', 'Chest', 'LeftHand', 'LeftToes', 'RightEye')
    assert (unity[23], unity[37], unity[38], unity[52]) == (
        'LeftThumbProximal', 'LeftLittleDistal', 'RightThumbProximal', 'RightLittleDistal')
    smplx = get_layout('smplx55').joint_names
    assert smplx[:22] == JOINT_NAMES
    assert smplx[22:26] == ('jaw', 'left_eye_smplhf', 'right_eye_smplhf', 'left_index1')
    assert smplx[-1] == 'right_thumb3'
    k4 = get_layout('k4abt32').joint_names
    assert (k4[1], k4[4], k4[9], k4[18], k4[25], k4[26], k4[31]) == (
        'SPINE_NAVEL', 'CLAVICLE_LEFT', 'HANDTIP_LEFT', 'HIP_LEFT', 'FOOT_RIGHT', 'HEAD',
        'EAR_RIGHT')
    xs = get_layout('xsens23').joint_names
    assert (xs[1], xs[4], xs[7], xs[14], xs[18], xs[22]) == (
        'l5', 't8', 'right_shoulder', 'left_hand', 'right_toe', 'left_toe')


def test_unknown_layout_lists_known_names():
    with pytest.raises(ValueError, match='unknown skeleton layout .*smpl22, smplx55, unity53'):
        get_layout('coco17')
    with pytest.raises(ValueError, match='layout must be a layout name'):
        to_canonical(np.zeros((1, 22, 3)), 3)


@pytest.mark.parametrize('name', LAYOUT_NAMES)
def test_every_canonical_joint_comes_from_existing_source_joints(name):
    layout = get_layout(name)
    assert len(layout.rules) == NUM_JOINTS
    for rule in layout.rules:
        assert set(rule.sources) <= set(layout.joint_names)
        assert sum(rule.weights) == pytest.approx(1.0, abs=1e-12)
        assert min(rule.weights) > 0
    w = layout.weight_matrix
    assert (np.count_nonzero(w, axis=1) >= 1).all()
    # No zero fill: a body collapsed onto one point maps onto that point, every joint present;
    # and moving the whole source body moves every canonical joint by the same amount.
    rng = np.random.default_rng(2)
    point = np.array([1.5, -2.0, 0.75])
    canonical, mask = to_canonical(np.broadcast_to(point, (4, layout.num_joints, 3)), layout)
    assert mask.all() and canonical.dtype == np.float32
    np.testing.assert_allclose(canonical, np.broadcast_to(point, (4, NUM_JOINTS, 3)), atol=1e-6)
    body = rng.normal(size=(3, layout.num_joints, 3))
    shift = np.array([0.3, -7.0, 2.0])
    a, _ = to_canonical(body, layout)
    b, _ = to_canonical(body + shift, layout)
    np.testing.assert_allclose(b - a, np.broadcast_to(shift, a.shape), atol=1e-5)


def test_smpl_layouts_are_identity_on_the_body_joints():
    rng = np.random.default_rng(3)
    smplx = rng.normal(size=(5, 55, 3)).astype(np.float32)
    canonical, mask = to_canonical(smplx, 'smplx55')
    assert mask.all()
    np.testing.assert_array_equal(canonical, smplx[:, :22])
    canonical, _ = to_canonical(smplx[:, :22], 'smpl22')
    np.testing.assert_array_equal(canonical, smplx[:, :22])


def _synthetic(layout_name, rng):
    layout = get_layout(layout_name)
    joints = rng.normal(size=(6, layout.num_joints, 3))
    return layout, joints, {name: joints[:, j] for j, name in enumerate(layout.joint_names)}


@pytest.mark.parametrize(('layout_name', 'expected_copies'), [
    ('k4abt32', {
        'pelvis': 'PELVIS', 'neck': 'NECK', 'head': 'HEAD',
        'left_hip': 'HIP_LEFT', 'right_knee': 'KNEE_RIGHT', 'left_ankle': 'ANKLE_LEFT',
        'right_foot': 'FOOT_RIGHT', 'left_collar': 'CLAVICLE_LEFT',
        'right_shoulder': 'SHOULDER_RIGHT', 'left_elbow': 'ELBOW_LEFT',
        'right_wrist': 'WRIST_RIGHT', 'left_wrist': 'WRIST_LEFT', 'right_hip': 'HIP_RIGHT'}),
    ('xsens23', {
        'pelvis': 'pelvis', 'neck': 'neck', 'head': 'head',
        'left_hip': 'left_upper_leg', 'right_knee': 'right_lower_leg',
        'left_ankle': 'left_foot', 'right_foot': 'right_toe', 'left_collar': 'left_shoulder',
        'right_shoulder': 'right_upper_arm', 'left_elbow': 'left_forearm',
        'right_wrist': 'right_hand', 'left_wrist': 'left_hand', 'right_hip': 'right_upper_leg'}),
    ('unity53', {
        'pelvis': 'Hips', 'neck': 'Neck', 'head': 'Head', 'left_hip': 'LeftUpperLeg',
        'right_knee': 'RightLowerLeg', 'left_ankle': 'LeftFoot', 'right_foot': 'RightToes',
        'left_collar': 'LeftShoulder', 'right_shoulder': 'RightUpperArm',
        'left_elbow': 'LeftLowerArm', 'right_wrist': 'RightHand'}),
])
def test_direct_copy_joints_land_on_their_source_joints(layout_name, expected_copies):
    layout, joints, by_name = _synthetic(layout_name, np.random.default_rng(4))
    canonical, mask = to_canonical(joints, layout_name)
    assert mask.all()
    for joint, source in expected_copies.items():
        assert layout.rule(joint).is_copy
        np.testing.assert_allclose(canonical[:, J[joint]], by_name[source], atol=1e-6)


@pytest.mark.parametrize(('layout_name', 'chain'), [
    ('unity53', {'Hips': 0.0, 'Spine': 0.21, 'Chest': 0.44, 'Neck': 1.0}),
    ('xsens23', {'pelvis': 0.0, 'l5': 0.12, 'l3': 0.25, 't12': 0.46, 't8': 0.64, 'neck': 1.0}),
    ('k4abt32', {'PELVIS': 0.0, 'SPINE_NAVEL': 0.27, 'SPINE_CHEST': 0.68, 'NECK': 1.0}),
])
def test_spine_joints_sit_at_smpl_heights_on_a_straight_spine(layout_name, chain):
    # A straight, tilted spine of length 0.5 m with the source joints at their nominal heights:
    # the canonical spine joints must land at SMPL's fractions 0.22, 0.48, 0.58 of pelvis -> neck.
    layout = get_layout(layout_name)
    base, axis = np.array([0.2, -0.1, 0.9]), np.array([0.1, 0.05, 0.99])
    axis /= np.linalg.norm(axis)
    joints = np.full((1, layout.num_joints, 3), 3.0)
    for name, fraction in chain.items():
        joints[0, layout.joint_names.index(name)] = base + 0.5 * fraction * axis
    canonical, _ = to_canonical(joints, layout)
    for joint, fraction in (('spine1', 0.22), ('spine2', 0.48), ('spine3', 0.58)):
        np.testing.assert_allclose(canonical[0, J[joint]], base + 0.5 * fraction * axis,
                                   atol=1e-6)
    # xsens spine3 sits 0.12 / 0.18 = 2/3 of the way from t12 to t8.
    if layout_name == 'xsens23':
        rule = layout.rule('spine3')
        assert rule.sources == ('t12', 't8') and rule.weights[1] == pytest.approx(2 / 3)


def test_nan_source_joint_makes_exactly_its_dependents_missing():
    rng = np.random.default_rng(5)
    layout = get_layout('unity53')
    joints = rng.normal(size=(4, 53, 3)).astype(np.float32)
    joints[2, layout.joint_names.index('Neck'), 1] = np.nan
    joints[1, layout.joint_names.index('LeftLowerArm')] = np.inf
    joints[3, layout.joint_names.index('RightIndexDistal')] = np.nan  # a finger: unused
    canonical, mask = to_canonical(joints, layout)
    missing = {(t, JOINT_NAMES[k]) for t, k in zip(*np.nonzero(~mask), strict=True)}
    assert missing == {(2, 'neck'), (2, 'spine2'), (2, 'spine3'), (1, 'left_elbow')}
    assert np.isnan(canonical[~mask]).all()
    assert np.isfinite(canonical[mask]).all()
    # Frames without a missing source are unaffected by the other frames' gaps.
    clean, _ = to_canonical(np.nan_to_num(joints, nan=0.0, posinf=0.0), layout)
    np.testing.assert_array_equal(canonical[0], clean[0])


@pytest.mark.parametrize(('joints', 'message'), [
    (np.zeros((4, 52, 3)), "'unity53' expects 53 joints per frame, got 52"),
    (np.zeros((53, 3)), r'shape \(T, J, 3\)'),
    (np.zeros((4, 53, 2)), r'shape \(T, J, 3\)'),
    (np.zeros((0, 53, 3)), 'no frames'),
    ([[['x', 'y', 'z']]], 'real numbers, got an array of <U1'),
    (np.zeros((4, 53, 3), dtype=np.complex64), 'real numbers, got an array of complex64'),
    (np.zeros((4, 53, 3), dtype=bool), 'real numbers, got an array of bool'),
])
def test_to_canonical_rejects_bad_input(joints, message):
    with pytest.raises(ValueError, match=message):
        to_canonical(joints, 'unity53')


# --- custom joint orders -----------------------------------------------------------------------

def test_layout_from_names_reorders_a_known_layout():
    rng = np.random.default_rng(6)
    unity = get_layout('unity53')
    body = list(unity.joint_names[:23])  # no fingers
    order = rng.permutation(len(body))
    names = [body[i] for i in order]
    custom = layout_from_names(names)
    assert custom.name == 'custom:unity53'
    joints = rng.normal(size=(3, 53, 3))
    expected, _ = to_canonical(joints, unity)
    got, mask = to_canonical(joints[:, order], custom)
    assert mask.all()
    np.testing.assert_array_equal(got, expected)


def test_layout_from_names_ignores_spelling_and_returns_known_layouts():
    assert layout_from_names(get_layout('k4abt32').joint_names) is get_layout('k4abt32')
    assert layout_from_names(JOINT_NAMES) is get_layout('smpl22')
    spelled = ['Pelvis', 'L5', 'L3', 'T12', 'T8', 'Neck', 'Head', 'RightShoulder',
               'RightUpperArm', 'RightForearm', 'RightHand', 'LeftShoulder', 'LeftUpperArm',
               'LeftForearm', 'LeftHand', 'RightUpperLeg', 'RightLowerLeg', 'RightFoot',
               'RightToe', 'LeftUpperLeg', 'LeftLowerLeg', 'LeftFoot', 'LeftToe']
    custom = layout_from_names(spelled)
    assert custom.name == 'custom:xsens23'
    assert custom.rule('left_collar').sources == ('LeftShoulder',)
    joints = np.random.default_rng(7).normal(size=(2, 23, 3))
    np.testing.assert_array_equal(to_canonical(joints, custom)[0],
                                  to_canonical(joints, 'xsens23')[0])


def test_layout_from_names_rejects_unusable_lists():
    with pytest.raises(ValueError, match=r"match no known layout: smpl22 lacks \['spine1'"):
        layout_from_names([n for n in JOINT_NAMES if n != 'spine1'])
    with pytest.raises(ValueError, match='repeat'):
        layout_from_names(['Head', 'head', *JOINT_NAMES[:15]])
    with pytest.raises(ValueError, match='sequence of strings'):
        layout_from_names('pelvis')
    with pytest.raises(ValueError, match='sequence of strings'):
        layout_from_names([1, 2, 3])


def test_layout_and_rule_validation():
    with pytest.raises(ValueError, match='sum to 1'):
        JointRule(('a', 'b'), (0.5, 0.6))
    with pytest.raises(ValueError, match='positive'):
        JointRule(('a', 'b'), (1.5, -0.5))
    with pytest.raises(ValueError, match='2 sources but 1 weights'):
        JointRule(('a', 'b'), (1.0,))
    copies = tuple(JointRule((n,), (1.0,)) for n in JOINT_NAMES)
    with pytest.raises(ValueError, match=r"left_wrist uses joints \['left_wrist'\]"):
        JointLayout('broken', JOINT_NAMES[:20] + ('x', 'right_wrist'), copies)
    with pytest.raises(ValueError, match='has 21 rules, expected 22'):
        JointLayout('short', JOINT_NAMES, copies[:21])
    with pytest.raises(ValueError, match='repeats joint names'):
        JointLayout('twice', JOINT_NAMES + ('pelvis',), copies)
    with pytest.raises(ValueError, match="unknown canonical joint 'tail'"):
        get_layout('smpl22').rule('tail')


# --- bone lengths ------------------------------------------------------------------------------

def test_bone_lengths_of_a_built_skeleton():
    rng = np.random.default_rng(8)
    lengths = rng.uniform(0.05, 0.5, size=(2, NUM_JOINTS))
    directions = rng.normal(size=(2, NUM_JOINTS, 3))
    directions /= np.linalg.norm(directions, axis=-1, keepdims=True)
    joints = np.zeros((2, NUM_JOINTS, 3))
    joints[:, 0] = [1.0, 2.0, 0.9]
    for child, parent in enumerate(PARENTS):
        if parent >= 0:  # SMPL lists parents before children
            joints[:, child] = joints[:, parent] + lengths[:, child, None] * directions[:, child]
    got = bone_lengths(joints)
    assert got.shape == (2, NUM_JOINTS - 1)
    np.testing.assert_allclose(got, lengths[:, [c for _, c in BONES]], atol=1e-12)
    with pytest.raises(ValueError, match=r'shape \(\.\.\., 22, 3\)'):
        bone_lengths(np.zeros((2, 21, 3)))


def test_module_keeps_its_canonical_constants():
    assert NUM_JOINTS == 22 and sk.ROOT == 0 and len(BONES) == 21
    assert all(PARENTS[c] < c for c in range(1, NUM_JOINTS))
