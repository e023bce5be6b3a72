"""Training targets and losses."""

import math

import numpy as np
import pytest
import torch
from hand_made import synthetic_batch

from p2r_ros.core.classes import CLASS_INDEX, NUM_CLASSES
from p2r_ros.core.geometry import distance_to_boxes
from p2r_ros.model import LOSS_TERMS, LossConfig, compute_loss
from p2r_ros.model.loss import check_targets, class_weights, point_box_distance, vote_targets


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


def _training_pass(small, interacting: slice):
    """(enc, out, boxes, labels, mask, config, interaction) of a synthetic batch of two whose
    frames in `interacting` use ground-truth row 0."""
    small.train()
    joints, boxes, labels, mask = synthetic_batch(small.config.num_frames, count=2)
    enc, out = small(joints)
    interaction = torch.full((2, small.config.num_frames), -1)
    interaction[:, interacting] = 0
    return enc, out, boxes, labels, mask, LossConfig.from_preset('small'), interaction


def test_compute_loss_rejects_an_interaction_with_a_padded_row(small):
    frames = small.config.num_frames
    enc, out, boxes, labels, mask, config, inside = _training_pass(small, slice(0, frames // 2))
    compute_loss(enc, out, boxes, labels, mask, config, inside)
    for row in (mask.shape[1], mask.shape[1] + 5):
        with pytest.raises(ValueError, match='no real box'):
            compute_loss(enc, out, boxes, labels, mask, config, torch.full((2, frames), row))
    with pytest.raises(ValueError, match=r'shape \(2, '):
        compute_loss(enc, out, boxes, labels, mask, config, inside[:, 1:])


def test_the_interaction_term_is_the_frames_binary_cross_entropy(small):
    enc, out, boxes, labels, mask, config, inside = _training_pass(small, slice(10, 30))
    loss = compute_loss(enc, out, boxes, labels, mask, config, inside)
    p = torch.sigmoid(enc.interaction_logits)
    expected = -(torch.where(inside >= 0, p.log(), (1 - p).log())).mean()
    torch.testing.assert_close(loss['interaction'], expected, rtol=1e-5, atol=1e-6)
    assert loss['interaction'].requires_grad
    # No frame labels, or no head (infinite logits): no term.
    assert compute_loss(enc, out, boxes, labels, mask, config)['interaction'] == 0.0
    enc.interaction_logits = torch.full_like(enc.interaction_logits, math.inf)
    assert compute_loss(enc, out, boxes, labels, mask, config, inside)['interaction'] == 0.0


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
