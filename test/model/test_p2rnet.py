"""The whole network: shapes, invariances, input checks, decoding calls, folding, overfitting."""

import copy
import math

import numpy as np
import pytest
import torch
from hand_made import synthetic_batch

from p2r_ros.core.classes import NUM_CLASSES
from p2r_ros.core.skeleton import FOOT_JOINTS, JOINT_INDEX
from p2r_ros.model import LossConfig, P2RNet, P2RNetConfig, compute_loss, fold_batch_norms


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


def test_the_interaction_head_gives_per_frame_logits_and_each_proposal_its_best_vote(small):
    joints = synthetic_batch(small.config.num_frames, count=2)[0]
    small.eval()
    with torch.no_grad():
        enc = small.encode(joints)
        features = small.frame_features(joints, None)
        seeds, vote_xyz, vote_features = small.cast_votes(enc.root, features)
        _, groups, _, _ = small.propose(vote_xyz, vote_features, features)
    assert enc.interaction_logits.shape == (2, small.config.num_frames)
    assert torch.isfinite(enc.interaction_logits).all()
    for b in range(2):
        for k in (0, 7):
            votes = groups[b, k]
            expected = enc.interaction_logits[b, seeds[b, votes]].max()
            assert enc.evidence_logits[b, k] == expected


def test_without_the_head_every_frame_and_proposal_is_certain_evidence():
    config = P2RNetConfig.from_mapping({**P2RNetConfig.from_preset('small').__dict__,
                                        'interaction_head': False})
    torch.manual_seed(0)
    model = P2RNet(config).eval()
    assert model.interaction is None
    with torch.no_grad():
        enc = model.encode(synthetic_batch(config.num_frames, count=1)[0])
    assert torch.isinf(enc.interaction_logits).all() and torch.isinf(enc.evidence_logits).all()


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


def test_the_encoding_keeps_the_feet_that_were_seen(small):
    joints = synthetic_batch(small.config.num_frames, count=1)[0]
    mask = torch.ones(joints.shape[:3], dtype=torch.bool)
    mask[:, 5:9, JOINT_INDEX['right_foot']] = False  # a foot filled in at its ankle there
    with torch.no_grad():
        enc = small.encode(joints, mask)
    assert enc.feet.shape == (1, small.config.num_frames, len(FOOT_JOINTS), 3)
    right_foot = FOOT_JOINTS.index(JOINT_INDEX['right_foot'])
    assert torch.isnan(enc.feet[0, 5:9, right_foot]).all()
    seen = torch.ones(enc.feet.shape[:3], dtype=torch.bool)
    seen[0, 5:9, right_foot] = False
    torch.testing.assert_close(enc.feet[seen], joints[:, :, FOOT_JOINTS][seen].float())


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
