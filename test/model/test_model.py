"""P2R-Net: presets, graph, point-set ops, seeds, mixture sampling, targets, losses, decoding."""

import copy
import dataclasses
import math

import numpy as np
import pytest
import torch

from p2r_ros.core.classes import CLASS_INDEX, NUM_CLASSES
from p2r_ros.core.geometry import distance_to_boxes, yaw_rotation
from p2r_ros.core.skeleton import JOINT_INDEX, NUM_JOINTS
from p2r_ros.model import (
    LOSS_TERMS,
    BoxOutputs,
    DecodeConfig,
    LossConfig,
    P2RNet,
    P2RNetConfig,
    TrainConfig,
    compute_loss,
    decode_boxes,
    fold_batch_norms,
)
from p2r_ros.model.decode import class_sizes, set_on_floor, sizes_from_json, sizes_to_json, with_class_sizes
from p2r_ros.model.encoder import GraphTemporalBlock, spatial_partitions
from p2r_ros.model.loss import check_targets, class_weights, point_box_distance, vote_targets
from p2r_ros.model.mixture import MixtureDecoder, _binomial_cdf, _gate_counts
from p2r_ros.model.points import ball_centroids, ball_query, furthest_point_sample
from p2r_ros.model.voting import sample_seeds

# A standing body facing +x, as offsets from the pelvis (metres); the pelvis stands 0.92 m high.
_POSE = {
    'pelvis': (0, 0, 0), 'left_hip': (0, .09, -.08), 'right_hip': (0, -.09, -.08),
    'spine1': (0, 0, .10), 'left_knee': (0, .09, -.48), 'right_knee': (0, -.09, -.48),
    'spine2': (0, 0, .23), 'left_ankle': (0, .09, -.86), 'right_ankle': (0, -.09, -.86),
    'spine3': (0, 0, .28), 'left_foot': (.12, .09, -.90), 'right_foot': (.12, -.09, -.90),
    'neck': (0, 0, .50), 'left_collar': (0, .07, .45), 'right_collar': (0, -.07, .45),
    'head': (.03, 0, .62), 'left_shoulder': (0, .17, .45), 'right_shoulder': (0, -.17, .45),
    'left_elbow': (0, .20, .20), 'right_elbow': (0, -.20, .20), 'left_wrist': (0, .22, -.05),
    'right_wrist': (0, -.22, -.05),
}
TEMPLATE = np.array([_POSE[name] for name in sorted(_POSE, key=JOINT_INDEX.get)])
PELVIS_HEIGHT = 0.92


def walk_to_boxes(start, boxes, frames):
    """(frames, 22, 3) joints of a person visiting each box in turn for a third of a leg: sitting
    on the first (a low bench: the pelvis 5 cm above its top) and standing 0.5 m in front of the
    others' -x face, reaching towards their centre with the right wrist.
    """
    per_leg = frames // len(boxes)
    still = per_leg // 3
    pelvis, reach, facing = [], [], []
    here = np.array([*start, PELVIS_HEIGHT])
    for i, box in enumerate(boxes):
        if i == 0:
            stop = np.array([box[0], box[1], box[2] + box[5] / 2 + 0.05])
        else:
            stop = np.array([box[0] - box[3] / 2 - 0.5, box[1], PELVIS_HEIGHT])
        heading = math.atan2(stop[1] - here[1], stop[0] - here[0])
        walk = per_leg - still
        pelvis += [here + (stop - here) * (f + 1) / walk for f in range(walk)] + [stop] * still
        reach += [None] * (walk + (still if i == 0 else 0)) + [box[:3]] * (0 if i == 0 else still)
        facing += [heading] * walk + [0.0] * still
        here = stop
    rest = frames - len(pelvis)
    pelvis, reach, facing = pelvis + [here] * rest, reach + [None] * rest, facing + [0.0] * rest
    joints = np.zeros((frames, NUM_JOINTS, 3))
    for t in range(frames):
        rot = np.eye(3)
        rot[:2, :2] = yaw_rotation(np.array(facing[t]))
        joints[t] = pelvis[t] + TEMPLATE @ rot.T
        if reach[t] is not None:
            shoulder = joints[t, JOINT_INDEX['right_shoulder']]
            to_box = np.asarray(reach[t]) - shoulder
            to_box /= np.linalg.norm(to_box)
            joints[t, JOINT_INDEX['right_wrist']] = shoulder + 0.55 * to_box
    return joints


def synthetic_batch(frames, count=4, seed=0):
    """Joints (count, frames, 22, 3), GT boxes (count, 3, 7), labels and mask (third row padded
    in every other sample)."""
    rng = np.random.default_rng(seed)
    joints, boxes, labels, mask = [], [], [], []
    for i in range(count):
        k = 3 if i % 2 == 0 else 2
        b = np.zeros((3, 7))
        for j in range(k):
            size = rng.uniform(0.5, 1.2, 3)
            if j == 0:
                size[2] = 0.4
            b[j] = [1.5 * (j + 1) + rng.uniform(-0.3, 0.3), rng.uniform(-1.5, 1.5), size[2] / 2,
                    *size, 0.0]
        joints.append(walk_to_boxes(rng.uniform(-1, 0, 2), b[:k], frames))
        boxes.append(b)
        labels.append(rng.integers(0, NUM_CLASSES, 3))
        mask.append(np.arange(3) < k)
    return (torch.tensor(np.array(joints), dtype=torch.float32),
            torch.tensor(np.array(boxes), dtype=torch.float32),
            torch.tensor(np.array(labels)), torch.tensor(np.array(mask)))


@pytest.fixture(scope='module')
def small():
    torch.manual_seed(0)
    return P2RNet(P2RNetConfig.from_preset('small'))


# --- Presets ------------------------------------------------------------------------------------

def test_presets_load_with_paper_sizes():
    paper = P2RNetConfig.from_preset('paper')
    assert (paper.num_frames, paper.num_seeds, paper.num_proposals, paper.gcn_blocks,
            paper.gcn_channels, paper.pose_channels, paper.frame_channels,
            paper.temporal_neighbours, paper.num_modes, paper.max_hop) == \
        (768, 512, 128, 6, 64, 64, 256, 20, 100, 5)
    assert paper.num_partitions == 11
    train = TrainConfig.from_preset('paper')
    assert (train.batch_size, train.lr, train.epochs, train.milestones) == \
        (8, 1e-3, 180, (80, 120, 160))
    loss = LossConfig.from_preset('small')
    assert [loss.weight(t) for t in ('vote', 'objectness', 'center', 'size', 'heading',
                                     'class')] == [10, 5, 10, 10, 10, 1]
    decode = DecodeConfig.from_preset('small')
    assert (decode.nms_iou, decode.eval_threshold, decode.publish_threshold) == (0.1, 0.05, 0.5)
    assert isinstance(TrainConfig.from_preset('small').milestones, tuple)


def test_bad_configs_raise():
    with pytest.raises(ValueError, match='nope'):
        P2RNetConfig.from_preset('nope')
    data = dataclasses.asdict(P2RNetConfig.from_preset('small'))
    with pytest.raises(ValueError, match='unknown keys'):
        P2RNetConfig.from_mapping({**data, 'extra': 1})
    with pytest.raises(ValueError, match='lacks keys'):
        P2RNetConfig.from_mapping({k: v for k, v in data.items() if k != 'num_seeds'})
    with pytest.raises(ValueError, match='num_seeds must be of type int'):
        P2RNetConfig.from_mapping({**data, 'num_seeds': 2.5})
    with pytest.raises(ValueError, match='temporal_kernel'):
        P2RNetConfig.from_mapping({**data, 'temporal_kernel': 4})
    with pytest.raises(ValueError, match='num_proposals'):
        P2RNetConfig.from_mapping({**data, 'num_proposals': data['num_seeds'] + 1})
    with pytest.raises(ValueError, match='milestones'):
        dataclasses.replace(TrainConfig.from_preset('small'), milestones=(5, 3))
    with pytest.raises(ValueError, match='near_threshold'):
        dataclasses.replace(LossConfig.from_preset('small'), near_threshold=0.9)
    with pytest.raises(ValueError, match='nms_iou'):
        dataclasses.replace(DecodeConfig.from_preset('small'), nms_iou=1.5)
    with pytest.raises(ValueError, match='size_templates must be >= 1'):
        dataclasses.replace(DecodeConfig.from_preset('small'), size_templates=0)
    with pytest.raises(ValueError, match='floor_gap must be >= 0'):
        dataclasses.replace(DecodeConfig.from_preset('small'), floor_gap=-0.1)
    with pytest.raises(ValueError, match='P2RNetConfig'):
        P2RNet({'num_frames': 256})


# --- Graph ------------------------------------------------------------------------------------

def test_partitions_hand_worked_hop_one():
    a = spatial_partitions(1)
    assert a.shape == (3, 22, 22)
    p, lh, rh, s1, lk = (JOINT_INDEX[n] for n in
                         ('pelvis', 'left_hip', 'right_hip', 'spine1', 'left_knee'))
    # The pelvis has 3 neighbours + itself: each weighs 1/4 at the pelvis.
    assert a[0, p, p] == pytest.approx(0.25)
    for child in (lh, rh, s1):  # deeper than the pelvis: outward kernel
        assert a[1, child, p] == pytest.approx(0.25)
        assert a[2, child, p] == 0
    # The left hip: itself, the pelvis (inward) and the knee (outward), 1/3 each.
    assert a[0, lh, lh] == pytest.approx(1 / 3)
    assert a[2, p, lh] == pytest.approx(1 / 3)
    assert a[1, lk, lh] == pytest.approx(1 / 3)
    assert a[:, rh, lh].sum() == 0  # two hops apart


def test_partitions_columns_are_averages():
    for hop in (2, 5):
        a = spatial_partitions(hop)
        assert a.shape == (1 + 2 * hop, 22, 22)
        np.testing.assert_allclose(a.sum(axis=(0, 1)), 1.0)
        assert (np.count_nonzero(a, axis=0) <= 1).all()  # each pair in one kernel
    wrist = JOINT_INDEX['left_wrist']
    a = spatial_partitions(2)
    # The wrist's hop-2 neighbours are the shoulder (inward) only: it is a leaf.
    assert a[4, JOINT_INDEX['left_shoulder'], wrist] > 0
    assert a[3, :, wrist].sum() == 0


def test_graph_block_matches_a_channels_first_reference():
    torch.manual_seed(1)
    block = GraphTemporalBlock(4, 6, 3, 3, residual=False).eval()
    with torch.no_grad():
        block.importance.uniform_(0.5, 1.5)
    adjacency = torch.from_numpy(spatial_partitions(1)).float()
    x = torch.randn(2, 7, 22, 4)
    with torch.no_grad():
        ours = block(x, adjacency)
        # ST-GCN as published: 1x1 conv to K x C, einsum with the weighted kernels, then
        # BN-ReLU-conv(kernel x 1)-BN (eval BN with fresh statistics divides by sqrt(1 + eps)).
        bn = math.sqrt(1 + block.post_temporal.eps)
        xc = x.permute(0, 3, 1, 2)
        y = torch.nn.functional.conv2d(xc, block.graph.weight[:, :, None, None])
        y = y.view(2, 3, 6, 7, 22)
        y = torch.einsum('nkctv,kvw->nctw', y, adjacency * block.importance)
        y = torch.relu(y / bn)
        w = block.temporal.weight.view(6, 3, 6).permute(0, 2, 1)[..., None]  # (out, in, k, 1)
        y = torch.nn.functional.conv2d(y, w, padding=(1, 0)) / bn
        reference = torch.relu(y).permute(0, 2, 3, 1)
    torch.testing.assert_close(ours, reference, rtol=1e-5, atol=1e-5)


# --- Point-set operations ---------------------------------------------------------------------

def _line(xs):
    return torch.tensor([[x, 0.0, 0.0] for x in xs])


def test_furthest_point_sample_hand_made():
    points = torch.stack([_line([0, 1, 2, 10, 11]), _line([5, 0, 1, 6, 20])])
    assert furthest_point_sample(points, 3).tolist() == [[0, 4, 2], [0, 4, 1]]
    assert furthest_point_sample(points, 1).tolist() == [[0], [0]]
    with pytest.raises(ValueError):
        furthest_point_sample(points, 6)


def test_ball_centroids_average_the_points_in_range():
    points = torch.tensor([[[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.25, 0.0], [1.0, 0.0, 0.0],
                            [0.3, 0.0, 0.0]]])
    centres = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [5.0, 5.0, 5.0]]])
    # Strictly within 0.3: the first three points for the origin (0.3 itself is out), itself only
    # for (1, 0, 0), nothing for the far centre (the origin comes back).
    torch.testing.assert_close(ball_centroids(points, centres, 0.3),
                               torch.tensor([[[0.2 / 3, 0.25 / 3, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]]))
    points.requires_grad_(True)
    ball_centroids(points, centres[:, :1], 0.3).sum().backward()
    torch.testing.assert_close(points.grad[0, :, 0], torch.tensor([1 / 3, 1 / 3, 1 / 3, 0.0, 0.0]))


def test_ball_query_order_and_padding():
    points = _line([0, 0.5, 0.1, 0.25, 0.29, 0.31, 5])[None]
    centres = _line([0, 0.45, 5, 3])[None]
    assert ball_query(points, centres, 0.3, 3).tolist() == \
        [[[0, 2, 3], [1, 3, 4], [6, 6, 6], [0, 0, 0]]]
    assert ball_query(points, centres[:, :1], 0.3, 6).tolist() == [[[0, 2, 3, 4, 0, 0]]]
    assert ball_query(points, centres[:, :1], 0.3, 9).tolist() == [[[0, 2, 3, 4] + [0] * 5]]


def test_seeds_follow_arc_length_and_time():
    frames = 101
    walk = torch.zeros(frames, 3)
    walk[:51, 0] = torch.arange(51) * 0.02  # 1 m of walking, then 50 frames standing still
    walk[51:, 0] = 1.0
    m = 200
    arc = sample_seeds(walk[None], m, 0.0, 0.05)[0]
    assert (arc <= 50).all()  # arc length alone: no seed in the still half
    blend = sample_seeds(walk[None], m, 0.5, 0.05)[0]
    # u = s / 2 + t / 2: the still half (t in [0.5, 1]) covers u in [0.75, 1], a quarter.
    assert abs(int((blend > 50).sum()) - m / 4) <= 2
    assert (blend.diff() >= 0).all()
    still = torch.zeros(1, frames, 3) + torch.randn(1, 1, 3)
    # A person standing still: seeds even in time, frame round(10 m) of 101 for 11 seeds.
    assert sample_seeds(still, 11, 0.0, 0.05)[0].tolist() == list(range(0, 101, 10))


# --- Mixture decoder ----------------------------------------------------------------------------

def _decoder():
    mu = torch.tensor([[1.0, -2.0], [0.5, 0.0], [-1.0, 3.0]])
    dec = MixtureDecoder(4, 4, 3, mu)
    with torch.no_grad():
        dec.log_sigma.copy_(torch.tensor([[0.0, -1.0], [-2.0, 0.5], [0.3, -0.5]]))
    return dec, mu, dec.log_sigma.detach().exp()


def test_sampled_hypotheses_have_the_gated_mixture_moments():
    dec, mu, sigma = _decoder()
    pi = torch.tensor([0.9, 0.2, 0.5])
    n, draws = 40000, 7
    with torch.no_grad():
        uniforms = torch.rand((1, 1, n, 3 + dec.dims), generator=torch.Generator().manual_seed(1))
        y = dec.sample(pi.expand(1, n, 3), draws, uniforms)[0, 0]
    mean = pi @ mu
    # One gated term b (mu + sigma eps) has variance pi (1 - pi) mu^2 + pi sigma^2; a hypothesis
    # averages `draws` independent sums of P such terms.
    var = ((pi * (1 - pi))[:, None] * mu ** 2 + pi[:, None] * sigma ** 2).sum(0) / draws
    np.testing.assert_allclose(y.mean(0), mean, atol=float(5 * (var / n).sqrt().max()))
    np.testing.assert_allclose(y.var(0), var, rtol=0.05)
    with torch.no_grad():
        assert torch.equal(dec.ml(pi[None, None]), mean[None, None])


def test_training_draw_has_the_weighted_mixture_moments():
    dec, mu, sigma = _decoder()
    pi = torch.tensor([0.9, 0.2, 0.5])
    n = 40000
    with torch.no_grad():
        y = dec.train_draw(pi.expand(1, n, 3), torch.Generator().manual_seed(2))[0]
    var = (pi[:, None] ** 2 * sigma ** 2).sum(0)
    np.testing.assert_allclose(y.mean(0), pi @ mu, atol=float(5 * (var / n).sqrt().max()))
    np.testing.assert_allclose(y.var(0), var, rtol=0.05)


# --- Network ----------------------------------------------------------------------------------

def _check_shapes(model, batch, joints):
    c = model.config
    s, m, p = c.num_proposals, c.num_seeds, c.num_modes
    enc, out = model(joints)
    expected = {
        'root': (batch, c.num_frames, 3), 'seed_index': (batch, m),
        'seed_skeleton': (batch, m, 22, 3), 'vote_xyz': (batch, m, 3),
        'proposal_index': (batch, s), 'proposal_xyz': (batch, s, 3),
        'center_scores': (batch, s, p), 'size_scores': (batch, s, p),
        'heading_scores': (batch, s, p), 'objectness_logits': (batch, s, 2),
        'class_logits': (batch, s, NUM_CLASSES),
    }
    assert {k: tuple(getattr(enc, k).shape) for k in expected} == expected
    boxes = {'center': (batch, s, 3), 'log_size': (batch, s, 3), 'heading': (batch, s, 2),
             'objectness_logits': (batch, s, 2), 'class_logits': (batch, s, NUM_CLASSES),
             'labels': (batch, s)}
    for hypothesis in [out, model.decode_ml(enc), *model.decode_samples(enc, 2, 0)]:
        assert {k: tuple(getattr(hypothesis, k).shape) for k in boxes} == boxes
        assert hypothesis.center.dtype == torch.float32
    # Proposals are picked in FPS order (slot 0 is vote 0), each centred on the centroid of the
    # votes within cluster_radius of its pick, and seeds are frames.
    assert (enc.proposal_index[:, 0] == 0).all()
    picked = torch.gather(enc.vote_xyz, 1, enc.proposal_index[..., None].expand(-1, -1, 3))
    for b in range(batch):
        for k in (0, s // 2, s - 1):
            near = (enc.vote_xyz[b] - picked[b, k]).norm(dim=-1) < c.cluster_radius
            torch.testing.assert_close(enc.proposal_xyz[b, k], enc.vote_xyz[b][near].mean(0))
    assert ((enc.seed_index >= 0) & (enc.seed_index < c.num_frames)).all()


def test_shapes_small(small):
    joints = synthetic_batch(small.config.num_frames, count=2)[0]
    small.train()
    _check_shapes(small, 2, joints)
    small.eval()
    with torch.no_grad():
        _check_shapes(small, 2, joints)


def test_shapes_paper_single_sample():
    torch.manual_seed(0)
    model = P2RNet(P2RNetConfig.from_preset('paper')).eval()
    joints = synthetic_batch(model.config.num_frames, count=1)[0]
    with torch.no_grad():
        _check_shapes(model, 1, joints)
    assert model.center.mu.dtype == model.heading.mu.dtype == torch.float32


def test_translation_moves_votes_and_boxes_and_keeps_scores(small):
    small.eval()
    joints = synthetic_batch(small.config.num_frames, count=1)[0]
    shift = torch.tensor([2.5, -1.0, 0.3])
    with torch.no_grad():
        ea, eb = small.encode(joints), small.encode(joints + shift)
        a, b = small.decode_ml(ea), small.decode_ml(eb)
    assert torch.equal(ea.seed_index, eb.seed_index)
    torch.testing.assert_close(eb.vote_xyz, ea.vote_xyz + shift, rtol=0, atol=1e-4)
    # The untrained votes of a still period nearly coincide, so rounding can flip FPS's later
    # picks; compare the slots that picked the same vote (slot 0 always does).
    same = ea.proposal_index == eb.proposal_index
    assert same[:, 0].all()
    torch.testing.assert_close(b.center[same], (a.center + shift)[same], rtol=0, atol=1e-4)
    for field in ('log_size', 'heading', 'objectness_logits', 'class_logits'):
        torch.testing.assert_close(getattr(b, field)[same], getattr(a, field)[same], rtol=0,
                                   atol=1e-4)


def test_scene_context_starts_at_zero_then_adds_a_translation_free_window_vector():
    config = P2RNetConfig.from_preset('small')
    assert config.scene_context and not P2RNetConfig.from_preset('paper').scene_context
    torch.manual_seed(5)
    plain = P2RNet(dataclasses.replace(config, scene_context=False)).eval()
    scene = P2RNet(config).eval()
    missing, unexpected = scene.load_state_dict(plain.state_dict(), strict=False)
    assert sorted(missing) == ['scene.0.bias', 'scene.0.weight', 'scene.2.bias', 'scene.2.weight']
    assert not unexpected
    joints = synthetic_batch(config.num_frames, count=2)[0]
    with torch.no_grad():
        # The zero start: weights from before the scene context compute what they did.
        torch.testing.assert_close(scene.encode(joints).class_logits, plain.encode(joints).class_logits,
                                   rtol=0, atol=0)
        scene.scene[2].weight.normal_(0.0, 0.1)
        moved = scene.encode(joints)
        shifted = scene.encode(joints + torch.tensor([1.5, -2.0, 0.0]))
        before = plain.encode(joints)
    assert (moved.class_logits - before.class_logits).abs().amax() > 1e-3
    torch.testing.assert_close(shifted.class_logits, moved.class_logits, rtol=0, atol=1e-4)


def test_bad_input_raises(small):
    t = small.config.num_frames
    with pytest.raises(ValueError, match='shape'):
        small.encode(torch.zeros(1, t + 1, 22, 3))
    with pytest.raises(ValueError, match='shape'):
        small.encode(torch.zeros(1, t, 21, 3))
    bad = torch.zeros(1, t, 22, 3)
    bad[0, 3, 4, 1] = math.nan
    with pytest.raises(ValueError, match='NaN'):
        small.encode(bad)
    with pytest.raises(ValueError, match='mask'):
        small.encode(torch.zeros(1, t, 22, 3), torch.ones(1, t, 22))
    with pytest.raises(ValueError, match='positive integer'):
        small.decode_samples(small.encode(torch.zeros(1, t, 22, 3)), 0, 0)


def test_masked_joints_lose_their_features(small):
    small.eval()
    joints = synthetic_batch(small.config.num_frames, count=1)[0]
    mask = torch.ones(joints.shape[:3], dtype=torch.bool)
    mask[:, :, JOINT_INDEX['left_wrist']] = False
    moved = joints.clone()
    moved[:, :, JOINT_INDEX['left_wrist']] += 0.3
    with torch.no_grad():
        a = small.decode_ml(small.encode(joints, mask))
        b = small.decode_ml(small.encode(moved, mask))
        c = small.decode_ml(small.encode(moved))
    assert torch.allclose(a.center, b.center) and torch.allclose(a.class_logits, b.class_logits)
    assert not torch.allclose(a.class_logits, c.class_logits)


def test_ml_decode_is_deterministic(small):
    small.eval()
    joints = synthetic_batch(small.config.num_frames, count=2)[0]
    with torch.no_grad():
        enc = small.encode(joints)
        a, b = small.decode_ml(enc), small.decode_ml(enc)
        _, c = small(joints)
        d = small.decode_ml(small.encode(joints.double()))  # cast to the model's float32
    for field in ('center', 'log_size', 'heading', 'class_logits', 'labels'):
        for other in (b, c, d):
            assert torch.equal(getattr(a, field), getattr(other, field))


def test_samples_reproducible_distinct_and_one_encoder_pass(small):
    small.eval()
    joints = synthetic_batch(small.config.num_frames, count=1)[0]
    calls = []
    hook = small.blocks[0].register_forward_hook(lambda *_: calls.append(1))
    try:
        with torch.no_grad():
            enc = small.encode(joints)
            first = small.decode_samples(enc, 4, 7)
            again = small.decode_samples(enc, 4, torch.Generator().manual_seed(7))
            prefix = small.decode_samples(enc, 2, 7)
            other = small.decode_samples(enc, 4, 8)
    finally:
        hook.remove()
    assert len(calls) == 1  # four decode_samples calls, one encoder pass
    fields = ('center', 'log_size', 'heading', 'labels')
    for x, y in zip(first, again, strict=True):
        assert all(torch.equal(getattr(x, f), getattr(y, f)) for f in fields)
    for x, y in zip(prefix, first[:2], strict=True):
        assert all(torch.equal(getattr(x, f), getattr(y, f)) for f in fields)
    for x, y in zip(first, other, strict=True):
        assert not torch.allclose(x.center, y.center)
    assert not torch.allclose(first[0].center, first[1].center)


def test_samples_of_wanted_proposals_do_not_depend_on_the_mask(small):
    small.eval()
    joints = synthetic_batch(small.config.num_frames, count=2)[0]
    with torch.no_grad():
        enc = small.encode(joints)
        wanted = torch.zeros(enc.objectness_logits.shape[:2], dtype=torch.bool)
        wanted[0, ::3] = True
        wanted[1, :5] = True
        every = small.decode_samples(enc, 3, 11)
        some = small.decode_samples(enc, 3, 11, wanted)
    for full, part in zip(every, some, strict=True):
        assert torch.equal(full.labels, part.labels)
        for field in ('center', 'log_size', 'heading'):
            assert torch.equal(getattr(full, field)[wanted], getattr(part, field)[wanted])
            assert getattr(part, field)[~wanted].isnan().all()
    with pytest.raises(ValueError, match='proposals must be a bool tensor of shape'):
        small.decode_samples(enc, 3, 11, wanted[:1])


# --- Targets and losses -----------------------------------------------------------------------

def test_point_box_distance_matches_geometry():
    rng = np.random.default_rng(3)
    boxes = np.concatenate([rng.uniform(-2, 2, (5, 3)), rng.uniform(0.2, 2, (5, 3)),
                            rng.uniform(-np.pi, np.pi, (5, 1))], axis=1)
    points = rng.uniform(-4, 4, (40, 3))
    ours = point_box_distance(torch.tensor(points)[None], torch.tensor(boxes)[None])[0]
    np.testing.assert_allclose(ours.numpy(), distance_to_boxes(points, boxes), atol=1e-12)


def test_vote_targets_hand_made():
    a = [0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]  # x in [-0.5, 0.5]
    b = [3.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]  # x in [2.5, 3.5]
    garbage = [math.nan, 1e9, 0.0, -1.0, 0.0, 0.0, 0.0]
    boxes = torch.tensor([[a, b, garbage]])
    mask = torch.tensor([[True, True, False]])
    boxes, _, mask = check_targets(boxes, torch.zeros(1, 3, dtype=torch.long), mask)
    skeleton = torch.zeros(1, 3, 22, 3)
    skeleton[0, 0] = torch.tensor([1.0, 0.0, 0.5])  # 0.5 m from A, 1.5 m from B
    skeleton[0, 1] = torch.tensor([0.0, 3.5, 0.5])  # 3 m from A, 3.9 m from B
    skeleton[0, 2] = torch.tensor([2.0, 0.0, 0.5])  # 1.5 m from A, 0.5 m from B
    skeleton[0, 2, 5] = torch.tensor([0.0, 1.2, 0.5])  # one joint 0.7 m from A: B still nearer
    target, has = vote_targets(skeleton, boxes, mask, 1.0)
    assert has.tolist() == [[True, False, True]]
    assert target[0, 0].tolist() == a[:3] and target[0, 2].tolist() == b[:3]


def test_an_interacting_seed_votes_for_its_object_not_the_nearest():
    counter = [0.0, 0.0, 0.45, 1.2, 0.6, 0.9, 0.0]
    microwave = [0.2, 0.0, 1.05, 0.4, 0.35, 0.3, 0.0]  # on the counter
    boxes = torch.tensor([[counter, microwave]], dtype=torch.float64)
    mask = torch.tensor([[True, True]])
    skeleton = torch.zeros(1, 3, 22, 3, dtype=torch.float64)
    skeleton[0, :] = torch.tensor([0.0, -0.35, 0.9])  # touching the counter's front
    skeleton[0, 2] = torch.tensor([3.0, 0.0, 0.9])  # 2.4 m from both
    interaction = torch.tensor([[1, -1, 1]])
    target, has = vote_targets(skeleton, boxes, mask, 1.0)
    assert has.tolist() == [[True, True, False]] and target[0, 0].tolist() == counter[:3]
    target, has = vote_targets(skeleton, boxes, mask, 1.0, interaction)
    assert has.tolist() == [[True, True, True]]
    assert [t.tolist() for t in target[0]] == [microwave[:3], counter[:3], microwave[:3]]


def test_compute_loss_rejects_an_interaction_with_a_padded_row(small):
    small.train()
    config = LossConfig.from_preset('small')
    joints, boxes, labels, mask = synthetic_batch(small.config.num_frames, count=2)
    enc, out = small(joints)
    frames = small.config.num_frames
    inside = torch.full((2, frames), -1)
    inside[:, : frames // 2] = 0
    compute_loss(enc, out, boxes, labels, mask, config, inside)
    for row in (mask.shape[1], mask.shape[1] + 5):
        with pytest.raises(ValueError, match='no real box'):
            compute_loss(enc, out, boxes, labels, mask, config, torch.full((2, frames), row))
    with pytest.raises(ValueError, match=r'shape \(2, '):
        compute_loss(enc, out, boxes, labels, mask, config, inside[:, 1:])


def test_class_weights_favour_rare_classes_and_keep_the_loss_scale():
    counts = np.full(NUM_CLASSES, 100)
    counts[CLASS_INDEX['cabinet']], counts[CLASS_INDEX['fridge']] = 1000, 10
    weights = class_weights(counts, 0.5)
    assert weights.shape == (NUM_CLASSES,)
    assert float((weights.double() * torch.tensor(counts)).sum()) == pytest.approx(counts.sum())
    # (count / mean)^-0.5: a class 100x rarer than another weighs 10x more.
    assert float(weights[CLASS_INDEX['fridge']] / weights[CLASS_INDEX['cabinet']]) \
        == pytest.approx(10.0)
    assert torch.allclose(class_weights(counts, 0.0), torch.ones(NUM_CLASSES))
    for bad in (np.zeros(NUM_CLASSES), np.ones(NUM_CLASSES - 1), -counts):
        with pytest.raises(ValueError, match='target counts'):
            class_weights(bad, 0.5)
    with pytest.raises(ValueError, match='balance'):
        class_weights(counts, -1.0)


def test_class_weights_change_only_the_classification_term(small):
    small.train()
    config = LossConfig.from_preset('small')
    joints, boxes, labels, mask = synthetic_batch(small.config.num_frames, count=2)
    enc, out = small(joints)
    plain = compute_loss(enc, out, boxes, labels, mask, config)
    weights = torch.full((NUM_CLASSES,), 2.0)
    doubled = compute_loss(enc, out, boxes, labels, mask, config, label_weights=weights)
    for term in LOSS_TERMS:
        scale = 2.0 if term == 'class' else 1.0
        assert torch.allclose(doubled[term], plain[term] * scale, rtol=1e-5), term


def _losses(model, joints, boxes, labels, mask, config):
    torch.manual_seed(5)
    enc, out = model(joints)
    return enc, out, compute_loss(enc, out, boxes, labels, mask, config)


def test_padded_boxes_never_affect_the_loss(small):
    small.train()
    config = LossConfig.from_preset('small')
    joints, boxes, labels, mask = synthetic_batch(small.config.num_frames, count=2)
    torch.manual_seed(5)
    enc, out = small(joints)
    clean = compute_loss(enc, out, boxes, labels, mask, config)
    garbage = torch.tensor([[math.nan, 1e9, -3.0, -1.0, 0.0, math.inf, 2.0]] * 2)
    padded_boxes = torch.cat([boxes, garbage[:, None].expand(2, 3, 7)], dim=1)
    padded_labels = torch.cat([labels, torch.full((2, 3), 99)], dim=1)
    padded_mask = torch.cat([mask, torch.zeros(2, 3, dtype=torch.bool)], dim=1)
    padded_boxes[~padded_mask] = garbage[0]  # also the padded third row of the second sample
    noisy = compute_loss(enc, out, padded_boxes, padded_labels, padded_mask, config)
    for key, value in clean.items():
        assert torch.isfinite(value), key
        assert torch.allclose(value, noisy[key], rtol=1e-6, atol=1e-7), key
    inputs = [out.center, out.log_size, out.heading, out.class_logits, enc.vote_xyz]
    g_clean = torch.autograd.grad(clean['total'], inputs, retain_graph=True)
    g_noisy = torch.autograd.grad(noisy['total'], inputs)
    for a, b in zip(g_clean, g_noisy, strict=True):
        assert torch.isfinite(b).all() and torch.allclose(a, b, rtol=1e-6, atol=1e-7)
    assert clean['positive_ratio'] > 0 or clean['center'] > 0


@pytest.mark.parametrize('columns', [0, 3])
def test_no_ground_truth_gives_finite_losses(small, columns):
    small.train()
    joints = synthetic_batch(small.config.num_frames, count=2)[0]
    boxes = torch.full((2, columns, 7), math.nan)
    labels = torch.zeros(2, columns, dtype=torch.long)
    mask = torch.zeros(2, columns, dtype=torch.bool)
    enc, out, loss = _losses(small, joints, boxes, labels, mask, LossConfig.from_preset('small'))
    assert all(torch.isfinite(v) for v in loss.values())
    assert loss['vote'] == loss['center'] == loss['size'] == loss['class'] == 0
    assert loss['objectness'] > 0 and loss['negative_ratio'] == 1
    small.zero_grad()
    loss['total'].backward()
    assert all(torch.isfinite(p.grad).all() for p in small.parameters() if p.grad is not None)


def test_bad_targets_raise():
    boxes = torch.tensor([[[0, 0, 0.5, 1, 1, 1, 0.0]]])
    ok = torch.ones(1, 1, dtype=torch.bool)
    with pytest.raises(ValueError, match='non-positive sizes'):
        check_targets(boxes * torch.tensor([1, 1, 1, -1, 1, 1, 1]), torch.zeros(1, 1).long(), ok)
    with pytest.raises(ValueError, match='class ids'):
        check_targets(boxes, torch.full((1, 1), NUM_CLASSES), ok)
    with pytest.raises(ValueError, match='bool'):
        check_targets(boxes, torch.zeros(1, 1).long(), torch.ones(1, 1))
    with pytest.raises(ValueError, match='shape'):
        check_targets(boxes[..., :6], torch.zeros(1, 1).long(), ok)


def test_overfitting_four_sequences_cuts_the_loss_tenfold():
    torch.manual_seed(0)
    model = P2RNet(P2RNetConfig.from_preset('small')).train()
    config = LossConfig.from_preset('small')
    joints, boxes, labels, mask = synthetic_batch(model.config.num_frames, count=4, seed=1)
    optimiser = torch.optim.AdamW(model.parameters(), lr=3e-3, weight_decay=0.0)
    totals, positives = [], []
    # About 60 steps (~12 s on 2 cores) get there; other seeds took up to 92.
    for _ in range(200):
        enc, out = model(joints)
        loss = compute_loss(enc, out, boxes, labels, mask, config)
        optimiser.zero_grad()
        loss['total'].backward()
        optimiser.step()
        totals.append(loss['total'].item())
        positives.append(loss['positive_ratio'].item())
        if len(totals) >= 10 and np.mean(totals[-5:]) < totals[0] / 10 \
                and np.mean(positives[-5:]) >= 0.2:
            break
    # The sitting frames put cluster centres within 0.3 m of a bench from the start, so the first
    # loss already includes the box regressions; at the end they must be active too (votes have
    # moved onto the objects), or a loss could "fall" by merely losing its positives.
    assert positives[0] > 0
    assert np.mean(positives[-5:]) >= 0.2, positives[-5:]
    assert np.mean(totals[-5:]) < totals[0] / 10, (totals[0], totals[-5:], len(totals))


# --- Decoding ---------------------------------------------------------------------------------

def _logit(p):
    return math.log(p / (1 - p))


def _hand_outputs():
    """Six proposals along a root path on y = 0 from x = 0 to x = 4."""
    rows = [  # centre, size, (sin, cos), objectness, class
        ((1.0, 1.2, 0.4), (0.8, 0.6, 0.8), (-0.0, -2.0), 0.9, 'chair'),  # kept
        ((1.05, 1.2, 0.4), (0.8, 0.6, 0.8), (0.0, 1.0), 0.8, 'sofa'),  # suppressed by NMS
        ((2.0, 4.0, 0.4), (0.5, 0.5, 0.5), (0.0, 1.0), 0.95, 'bed'),  # no root within 1 m
        ((3.0, 1.0, 0.4), (12.0, 0.5, 0.5), (0.0, 1.0), 0.95, 'bed'),  # too long
        ((3.0, 1.0, 0.4), (0.5, 0.005, 0.5), (0.0, 1.0), 0.95, 'bed'),  # too thin
        ((3.0, -1.2, 0.5), (1.0, 1.0, 1.0), (1.0, 0.0), 0.3, 'desk'),  # low objectness
    ]
    class_logits = torch.zeros(1, len(rows), NUM_CLASSES)
    for i, row in enumerate(rows):
        class_logits[0, i, CLASS_INDEX[row[4]]] = 3.0
    out = BoxOutputs(
        center=torch.tensor([[r[0] for r in rows]]),
        log_size=torch.tensor([[r[1] for r in rows]]).log(),
        heading=torch.tensor([[r[2] for r in rows]]),
        objectness_logits=torch.tensor([[[0.0, _logit(r[3])] for r in rows]]),
        class_logits=class_logits, labels=class_logits.argmax(-1))
    x = torch.linspace(0, 4, 50)
    root = torch.stack([x, torch.zeros(50), torch.full((50,), 0.9)], -1)[None]
    return out, root


P_TOP = math.exp(3) / (math.exp(3) + NUM_CLASSES - 1)


def test_decode_publish_drops_far_thin_and_duplicate_boxes():
    out, root = _hand_outputs()
    config = DecodeConfig.from_preset('small')
    [det] = decode_boxes(out, root, config)
    assert det.slots.tolist() == [0]
    assert det.label_names == ['chair']
    np.testing.assert_allclose(det.boxes, [[1.0, 1.2, 0.4, 0.8, 0.6, 0.8, np.pi]], rtol=1e-6)
    np.testing.assert_allclose(det.scores, [0.9 * P_TOP], rtol=1e-6)
    np.testing.assert_allclose(det.objectness, [0.9], rtol=1e-6)


def test_decode_evaluate_emits_per_class_copies():
    out, root = _hand_outputs()
    [det] = decode_boxes(out, root, DecodeConfig.from_preset('small'), mode='evaluate')
    assert len(det) == 2 * NUM_CLASSES
    assert set(det.slots.tolist()) == {0, 5}
    assert (np.diff(det.scores) <= 0).all()
    for slot, p_obj in ((0, 0.9), (5, 0.3)):
        rows = det.slots == slot
        assert sorted(det.labels[rows].tolist()) == list(range(NUM_CLASSES))
        np.testing.assert_allclose(det.scores[rows].sum(), p_obj, rtol=1e-6)
    np.testing.assert_allclose(det.scores[0], 0.9 * P_TOP, rtol=1e-6)


def test_decode_batches_rows_with_their_own_or_a_shared_root():
    out, root = _hand_outputs()
    config = DecodeConfig.from_preset('small')
    far = root + torch.tensor([0.0, 50.0, 0.0])  # no box is near this one
    pair = BoxOutputs.concat([out, out])
    own = decode_boxes(pair, torch.cat([root, far]), config)
    assert [d.slots.tolist() for d in own] == [[0], []]
    shared = decode_boxes(pair, root.expand(2, -1, -1), config)  # one window's hypotheses
    for det in shared:
        single = decode_boxes(out, root, config)[0]
        assert det.slots.tolist() == single.slots.tolist() == [0]
        np.testing.assert_array_equal(det.boxes, single.boxes)


def test_decode_all_removed_is_empty():
    out, root = _hand_outputs()
    config = DecodeConfig.from_preset('small')
    for det in (decode_boxes(out, root, config, threshold=0.99)[0],
                decode_boxes(out, root + torch.tensor([0.0, 50.0, 0.0]), config)[0],
                decode_boxes(out, root, config, mode='evaluate', threshold=0.99)[0]):
        assert len(det) == 0
        assert det.boxes.shape == (0, 7) and det.labels.shape == det.slots.shape == (0,)
    with pytest.raises(ValueError, match='mode'):
        decode_boxes(out, root, config, mode='best')
    with pytest.raises(ValueError, match='root'):
        decode_boxes(out, root[0], config)


def test_set_on_floor_moves_floor_classes_near_the_floor_only():
    boxes = np.array([[0.0, 0.0, 0.6, 0.5, 0.5, 0.8, 0.3],  # cabinet, bottom 0.2: set down
                      [1.0, 0.0, 1.7, 0.5, 0.4, 0.6, 0.0],  # cabinet, bottom 1.4 (on a wall): kept
                      [2.0, 0.0, 0.2, 1.0, 0.6, 0.8, 0.0],  # bed sunk 0.2 into the floor: raised
                      [3.0, 0.0, 1.0, 0.4, 0.3, 0.3, 0.0]])  # microwave, bottom 0.85: kept
    labels = np.array([CLASS_INDEX[c] for c in ('cabinet', 'cabinet', 'bed', 'microwave')])
    before = boxes.copy()
    placed = set_on_floor(boxes, labels, 1.0)
    np.testing.assert_array_equal(boxes, before)  # a copy
    np.testing.assert_allclose(placed[:, 2], [0.4, 1.7, 0.4, 1.0])
    np.testing.assert_array_equal(np.delete(placed, 2, axis=1), np.delete(before, 2, axis=1))
    np.testing.assert_array_equal(set_on_floor(boxes, labels, 0.0), before)
    np.testing.assert_allclose(set_on_floor(boxes, labels, 0.1)[:, 2], [0.6, 1.7, 0.2, 1.0])


def test_class_sizes_are_per_class_kmeans_templates_and_round_trip_through_json():
    boxes = np.zeros((7, 7))
    boxes[:, 3:6] = [[0.3, 0.3, 1.6], [0.3, 0.3, 1.8], [0.4, 0.4, 1.7],  # floor lamps
                     [0.2, 0.2, 0.4], [0.2, 0.2, 0.5], [0.25, 0.25, 0.45],  # desk lamps
                     [0.4, 0.3, 0.2]]  # one microwave
    labels = np.array([CLASS_INDEX['lamp']] * 6 + [CLASS_INDEX['microwave']])
    sizes = class_sizes(boxes, labels, 2)
    assert sizes.shape == (NUM_CLASSES, 2, 3)
    lamps = sizes[CLASS_INDEX['lamp']][np.argsort(sizes[CLASS_INDEX['lamp'], :, 2])]
    for kind, rows in ((0, slice(3, 6)), (1, slice(0, 3))):  # each kind's geometric mean
        np.testing.assert_allclose(lamps[kind], np.exp(np.log(boxes[rows, 3:6]).mean(axis=0)))
    np.testing.assert_allclose(sizes[CLASS_INDEX['microwave']], [[0.4, 0.3, 0.2]] * 2)
    assert np.isnan(np.delete(sizes, [CLASS_INDEX['lamp'], CLASS_INDEX['microwave']], axis=0)).all()
    np.testing.assert_array_equal(class_sizes(boxes, labels, 2), sizes)  # deterministic
    as_json = sizes_to_json(sizes)
    assert set(as_json) == {'lamp', 'microwave'} and len(as_json['lamp']) == 2
    np.testing.assert_array_equal(sizes_from_json(as_json), sizes)
    with pytest.raises(ValueError, match='unknown class'):
        sizes_from_json({'piano': [[1.0, 1.0, 1.0]]})
    with pytest.raises(ValueError, match='triples of positive sizes'):
        sizes_from_json({'bed': [[1.0, 0.0, 1.0]]})
    with pytest.raises(ValueError, match='same positive number'):
        sizes_from_json({'bed': [[1.0, 1.0, 1.0]], 'lamp': [[1.0, 1.0, 1.0]] * 2})
    with pytest.raises(ValueError, match='templates must be a positive integer'):
        class_sizes(boxes, labels, 0)


def test_with_class_sizes_blends_towards_the_nearest_size_of_the_class():
    boxes = np.array([[0.0, 0.0, 0.5, 4.0, 1.0, 1.0, 0.2],   # bed, 2x the long bed in length
                      [1.0, 0.0, 1.0, 0.9, 0.6, 0.4, 0.0],   # lamp: no sizes known
                      [2.0, 0.0, 0.5, 1.0, 0.5, 0.3, 0.0]])  # bed, nearest the short one
    labels = np.array([CLASS_INDEX['bed'], CLASS_INDEX['lamp'], CLASS_INDEX['bed']])
    sizes = np.full((NUM_CLASSES, 2, 3), np.nan)
    sizes[CLASS_INDEX['bed']] = [[2.0, 1.0, 0.25], [1.0, 1.0, 0.3]]
    fitted = with_class_sizes(boxes, labels, sizes, 0.5)
    np.testing.assert_allclose(fitted[0, 3:6], [np.sqrt(8.0), 1.0, 0.5])  # geometric means
    np.testing.assert_array_equal(fitted[1], boxes[1])
    np.testing.assert_allclose(fitted[2, 3:6], np.sqrt([1.0, 0.5, 0.09]))
    np.testing.assert_array_equal(np.delete(fitted, [3, 4, 5], axis=1), np.delete(boxes, [3, 4, 5], axis=1))
    np.testing.assert_allclose(with_class_sizes(boxes, labels, sizes, 1.0)[[0, 2], 3:6],
                               [[2.0, 1.0, 0.25], [1.0, 1.0, 0.3]])
    np.testing.assert_array_equal(with_class_sizes(boxes, labels, sizes, 0.0), boxes)
    np.testing.assert_array_equal(with_class_sizes(boxes, labels, None, 0.7), boxes)


def test_decode_fits_sizes_to_the_class_before_the_floor():
    out, root = _hand_outputs()
    config = DecodeConfig.from_preset('small')
    sizes = np.full((NUM_CLASSES, 1, 3), np.nan)
    sizes[CLASS_INDEX['chair']] = [0.5, 0.5, 1.0]
    [det] = decode_boxes(out, root, dataclasses.replace(config, size_prior=1.0), sizes=sizes)
    # The chair takes its class's size, then stands on the floor with the new height.
    np.testing.assert_allclose(det.boxes[0, 2:6], [0.5, 0.5, 0.5, 1.0])
    [own] = decode_boxes(out, root, config)  # no sizes: the network's own
    np.testing.assert_allclose(own.boxes[0, 3:6], [0.8, 0.6, 0.8], rtol=1e-6)
    with pytest.raises(ValueError, match='sizes must have shape'):
        decode_boxes(out, root, config, sizes=sizes[:3])


def test_decode_sets_each_class_copy_down_by_its_own_class():
    out, root = _hand_outputs()
    out.center[0, 0, 2] = 0.7  # the chair's box floats 0.3 m above the floor
    config = DecodeConfig.from_preset('small')
    [det] = decode_boxes(out, root, config, mode='evaluate')
    chair = (det.slots == 0) & (det.labels == CLASS_INDEX['chair'])
    lamp = (det.slots == 0) & (det.labels == CLASS_INDEX['lamp'])
    assert det.boxes[chair, 2].tolist() == pytest.approx([0.4])  # height 0.8, on the floor
    assert det.boxes[lamp, 2].tolist() == pytest.approx([0.7])  # lamps may stand on furniture
    [published] = decode_boxes(out, root, config)
    assert published.boxes[0, 2] == pytest.approx(0.4)
    [untouched] = decode_boxes(out, root, dataclasses.replace(config, floor_gap=0.0))
    assert untouched.boxes[0, 2] == pytest.approx(0.7)


def test_decode_network_outputs_end_to_end(small):
    small.eval()
    joints = synthetic_batch(small.config.num_frames, count=2)[0]
    with torch.no_grad():
        enc = small.encode(joints)
        dets = decode_boxes(small.decode_ml(enc), enc.root, DecodeConfig.from_preset('small'),
                            mode='evaluate', threshold=0.0)
    assert len(dets) == 2
    for det in dets:
        assert det.boxes.shape[1] == 7 and len(det.scores) == len(det.labels)


@pytest.mark.parametrize('trials, dtype, atol', [(10, torch.float64, 1e-12), (100, torch.float64, 1e-12),
                                                 (10, torch.float32, 1e-6), (100, torch.float32, 5e-6)])
def test_binomial_cdf_matches_the_formula_and_the_edges(trials, dtype, atol):
    p = torch.tensor([0.0, 1e-6, 0.03, 0.5, 0.77, 1 - 1e-6, 1.0], dtype=dtype)
    cdf = _binomial_cdf(p, trials)
    assert cdf.dtype == dtype
    for row, prob in zip(cdf.tolist(), p.tolist(), strict=True):
        want = np.cumsum([math.comb(trials, j) * prob ** j * (1 - prob) ** (trials - j)
                          for j in range(trials + 1)])[:trials]
        np.testing.assert_allclose(row, want, rtol=0, atol=atol)
    assert cdf[0].tolist() == [1.0] * trials and cdf[-1].tolist() == [0.0] * trials


@pytest.mark.parametrize('trials', [1, 5, 12, 13, 100])
def test_binomial_cdf_head_is_the_whole_cdfs_first_values(trials):
    p = torch.cat([torch.tensor([0.0, 1.0, 1e-6, 1 - 1e-6]),
                   torch.rand(200, generator=torch.Generator().manual_seed(0)) ** 3])
    whole = _binomial_cdf(p, trials)
    for terms in sorted({1, min(5, trials), min(12, trials), trials}):
        assert torch.equal(_binomial_cdf(p, trials, terms), whole[:, :terms])


def test_gate_counts_are_the_binary_search_in_the_whole_cdf():
    # Scores from 0 to 1, so that some modes need more than the CDF's head and some do not.
    generator = torch.Generator().manual_seed(4)
    pi = torch.rand(6, 50, generator=generator) ** 4
    pi[0, :3] = torch.tensor([0.0, 1.0, 0.5])
    gate = torch.rand(10, 6, 50, generator=generator)
    counts = _gate_counts(pi, 100, gate)
    want = torch.searchsorted(_binomial_cdf(pi, 100), gate.movedim(0, -1).contiguous(), right=True)
    assert counts.shape == (10, 6, 50) and counts.dtype == torch.int64
    assert torch.equal(counts, want.movedim(-1, 0))
    assert (counts[:, 0, 0] == 0).all() and (counts[:, 0, 1] == 100).all()
    assert counts.max() > 12  # the whole-CDF path ran
    # The first k of n hypotheses' counts are the counts of k hypotheses.
    assert torch.equal(_gate_counts(pi, 100, gate[:2]), counts[:2])


def test_sampled_labels_follow_the_class_softmax(small):
    small.eval()
    with torch.no_grad():
        enc = small.encode(synthetic_batch(small.config.num_frames, count=1)[0])
        n = 300
        labels = torch.stack([h.labels[0] for h in small.decode_samples(enc, n, 3)])  # (n, S)
    probs = enc.class_logits[0].softmax(-1)  # (S, C)
    counts = torch.zeros_like(probs).scatter_add_(1, labels.T, torch.ones_like(labels.T, dtype=probs.dtype))
    expected = n * probs
    # Pooled over the proposals, every class's count is within 5 standard deviations.
    spread = (n * probs * (1 - probs)).sum(0).sqrt()
    assert ((counts.sum(0) - expected.sum(0)).abs() <= 5 * spread + 1).all()


def test_folded_batch_norms_give_the_same_outputs(small):
    model = copy.deepcopy(small).eval()
    generator = torch.Generator().manual_seed(4)
    with torch.no_grad():  # BatchNorms far from identity, so that a wrong fold shows
        for module in model.modules():
            if isinstance(module, torch.nn.BatchNorm1d):
                c = module.num_features
                module.running_mean.copy_(torch.randn(c, generator=generator) * 0.5)
                module.running_var.copy_(torch.rand(c, generator=generator) * 2 + 0.2)
                module.weight.copy_(torch.randn(c, generator=generator))
                module.bias.copy_(torch.randn(c, generator=generator) * 0.3)
    folded = fold_batch_norms(model)
    assert not any(isinstance(m, torch.nn.BatchNorm1d) for m in folded.modules())
    assert any(isinstance(m, torch.nn.BatchNorm1d) for m in model.modules())  # the original is kept
    joints = synthetic_batch(model.config.num_frames, count=2)[0]
    features = torch.randn(2, 64, model.config.frame_channels, generator=generator)
    with torch.no_grad():
        # Module by module on the same inputs: the proposals' furthest point sampling is not
        # continuous (a rounding-level change can swap two near-tied picks), so whole encodings
        # are not compared.
        pairs = [(model.frame_features(joints, None), folded.frame_features(joints, None))]
        for part in ('vote', 'objectness_class'):
            pairs.append((getattr(model, part)(features), getattr(folded, part)(features)))
        for part in ('center', 'size', 'heading'):
            decoders = getattr(model, part), getattr(folded, part)
            pairs.append(tuple(decoder.mode_scores(features) for decoder in decoders))
    for want, got in pairs:
        torch.testing.assert_close(got, want, rtol=1e-4, atol=1e-4 * float(want.abs().max()))
