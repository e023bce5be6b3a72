"""Decoding: from network outputs to boxes."""

import dataclasses
import math

import numpy as np
import pytest
import torch
from hand_made import synthetic_batch

from p2r_ros.core.classes import CLASS_INDEX, NUM_CLASSES, SEAT_CLASSES
from p2r_ros.model import BoxOutputs, DecodeConfig, decode_boxes
from p2r_ros.model.decode import (
    class_sizes,
    once_per_object,
    passing_objectness,
    set_on_floor,
    sizes_from_json,
    sizes_to_json,
    with_class_sizes,
)


def _logit(p):
    return math.log(p / (1 - p))


def _hand_outputs(evidence: float = math.inf):
    """Six proposals along a root path on y = 0 from x = 0 to x = 4, each with interaction
    evidence `evidence` (a logit; +inf: certain)."""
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
        class_logits=class_logits, evidence_logits=torch.full((1, len(rows)), evidence),
        labels=class_logits.argmax(-1))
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


def test_interaction_gate_scales_objectness_by_the_evidence():
    config = DecodeConfig.from_preset('small')
    assert config.interaction_gate
    out, root = _hand_outputs(evidence=_logit(0.5))  # p = 0.5: the chair's 0.9 becomes 0.45
    [gated] = decode_boxes(out, root, config)
    assert len(gated) == 0
    [det] = decode_boxes(out, root, config, threshold=0.4)
    np.testing.assert_allclose(det.objectness, [0.45], rtol=1e-5)
    np.testing.assert_allclose(det.scores, [0.45 * P_TOP], rtol=1e-5)
    [ungated] = decode_boxes(out, root, dataclasses.replace(config, interaction_gate=False))
    np.testing.assert_allclose(ungated.objectness, [0.9], rtol=1e-6)
    passing = passing_objectness(out.objectness_logits, out.evidence_logits, config)
    assert not passing.any()


def test_the_objectness_calibration_maps_every_score_it_thresholds():
    out, root = _hand_outputs()
    config = dataclasses.replace(DecodeConfig.from_preset('small'), objectness_scale=0.5)
    [det] = decode_boxes(out, root, config)  # the chair's 0.9: sigmoid(0.5 logit 0.9) = 0.75
    np.testing.assert_allclose(det.objectness, [0.75], rtol=1e-6)
    np.testing.assert_allclose(det.scores, [0.75 * P_TOP], rtol=1e-6)
    [none] = decode_boxes(out, root, dataclasses.replace(config, objectness_shift=-3.0))
    assert len(none) == 0  # sigmoid(1.1 - 3) = 0.13: below the publish threshold
    for scale, shift in ((0.0, 0.0), (-1.0, 0.0), (1.0, math.inf)):
        with pytest.raises(ValueError, match='positive scale and a finite shift'):
            dataclasses.replace(config, objectness_scale=scale, objectness_shift=shift)


def _one_proposal(label: str, centre=(2.0, 0.0, 0.4)):
    """One certain proposal of class `label`, 0.8 x 0.6 x 0.8 m, at `centre`; root path as above."""
    out, root = _hand_outputs()
    out = out.rows(slice(None))
    out.center = torch.tensor([[centre]])
    out.log_size = torch.tensor([[(0.8, 0.6, 0.8)]]).log()
    out.heading = torch.tensor([[(0.0, 1.0)]])
    out.objectness_logits = torch.tensor([[[0.0, _logit(0.9)]]])
    out.class_logits = torch.zeros(1, 1, NUM_CLASSES)
    out.class_logits[0, 0, CLASS_INDEX[label]] = 3.0
    out.evidence_logits = torch.full((1, 1), math.inf)
    out.labels = out.class_logits.argmax(-1)
    return out, root


def test_free_path_drops_boxes_of_non_seat_classes_on_the_root_path():
    config = DecodeConfig.from_preset('small')
    assert config.free_path and config.free_path_margin == 0.1
    for label in ('cabinet', 'desk', 'stove'):
        out, root = _one_proposal(label)
        assert len(decode_boxes(out, root, config)[0]) == 0  # the pelvis went through it
        [kept] = decode_boxes(out, root, dataclasses.replace(config, free_path=False))
        assert kept.label_names == [label]
        # 0.6 m wide at y = 0.25: 0.05 m over the path, within the margin; at y = 0.15 not.
        [grazed] = decode_boxes(*_one_proposal(label, centre=(2.0, 0.25, 0.4)), config)
        assert grazed.label_names == [label]
        strict = dataclasses.replace(config, free_path_margin=0.0)
        assert len(decode_boxes(*_one_proposal(label, centre=(2.0, 0.25, 0.4)), strict)[0]) == 0
        assert len(decode_boxes(*_one_proposal(label, centre=(2.0, 0.15, 0.4)), config)[0]) == 0
    for seat in ('chair', 'sofa', 'bed', 'bench', 'toilet'):
        [det] = decode_boxes(*_one_proposal(seat), config)
        assert det.label_names == [seat]  # sitting down puts the pelvis over a seat
    out, root = _one_proposal('cabinet')
    kneeling = root * torch.tensor([1.0, 1.0, 0.6 / 0.9])  # the pelvis at 0.6 m all along
    assert decode_boxes(out, kneeling, config)[0].label_names == ['cabinet']
    squatting = root * torch.tensor([1.0, 1.0, 0.3 / 0.9])  # sitting on the heels: 0.3 m
    assert decode_boxes(out, squatting, config)[0].label_names == ['cabinet']
    on_the_floor = root * torch.tensor([1.0, 1.0, 0.15 / 0.9])  # sitting or lying on the floor
    assert len(decode_boxes(out, on_the_floor, config)[0]) == 0
    [det] = decode_boxes(out, root, config, mode='evaluate')  # only the seat classes' copies stay
    assert sorted(det.label_names) == sorted(['bed', 'bench', 'chair', 'sofa', 'toilet'])
    with pytest.raises(ValueError, match='free_path_margin'):
        dataclasses.replace(config, free_path_margin=-0.1)


def _feet_at(root: torch.Tensor, frames: slice, point: tuple[float, float, float]) -> torch.Tensor:
    """(1, T, 4, 3) feet: each frame's four foot joints under its root, those in `frames` at point."""
    feet = root[:, :, None].repeat(1, 1, 4, 1) * torch.tensor([1.0, 1.0, 0.0]) + torch.tensor(
        [0.0, 0.0, 0.05])
    feet[:, frames] = torch.tensor(point)
    return feet


def test_free_path_drops_boxes_a_foot_stood_in_unless_sat_on_or_at():
    config = DecodeConfig.from_preset('small')
    aside = (2.0, 0.65, 0.4)  # 0.6 m wide: y 0.35-0.95, clear of the path on y = 0 by 0.25 m
    for label in ('cabinet', 'stove', 'dishwasher', 'toilet', 'fridge'):
        out, root = _one_proposal(label, centre=aside)
        assert decode_boxes(out, root, config, feet=_feet_at(root, slice(0), (0, 0, 0)))[0].label_names \
            == [label]  # the feet walked with the pelvis, beside the box
        stepped = _feet_at(root, slice(20, 23), (2.1, 0.5, 0.05))  # 0.15 m into its front
        assert len(decode_boxes(out, root, config, feet=stepped)[0]) == 0
        assert decode_boxes(out, root, dataclasses.replace(config, free_path=False),
                            feet=stepped)[0].label_names == [label]
        toe = _feet_at(root, slice(20, 23), (2.1, 0.42, 0.05))  # 0.07 m in: within the margin
        assert decode_boxes(out, root, config, feet=toe)[0].label_names == [label]
        unseen = stepped.clone()
        unseen[:, 20:23] = float('nan')  # the feet were not seen there
        assert decode_boxes(out, root, config, feet=unseen)[0].label_names == [label]
    for label in ('chair', 'sofa', 'bed', 'bench', 'desk'):  # feet go under a seat's edge, a desk
        out, root = _one_proposal(label, centre=aside)
        stepped = _feet_at(root, slice(20, 23), (2.1, 0.5, 0.05))
        assert decode_boxes(out, root, config, feet=stepped)[0].label_names == [label]
    out, root = _one_proposal('toilet', centre=aside)  # sat on: the feet go under its front
    stepped = _feet_at(root, slice(20, 23), (2.1, 0.5, 0.05))
    root[0, 24] = torch.tensor([2.0, 0.7, 0.45])
    sat = torch.zeros(root.shape[:2], dtype=torch.bool)
    assert len(decode_boxes(out, root, config, feet=stepped, resting=sat)[0]) == 0
    sat[0, 24] = True
    assert decode_boxes(out, root, config, feet=stepped, resting=sat)[0].label_names == ['toilet']
    out, root = _one_proposal('microwave', centre=(2.0, 0.65, 1.1))  # on a counter: above the feet
    assert decode_boxes(out, root, dataclasses.replace(config, floor_gap=0.0),
                        feet=_feet_at(root, slice(20, 23), (2.1, 0.5, 0.05)))[0].label_names == ['microwave']
    with pytest.raises(ValueError, match='feet must have shape'):
        decode_boxes(out, root, config, feet=_feet_at(root, slice(0), (0, 0, 0))[:, :10])


def test_seat_evidence_unseats_chairs_nobody_sat_on():
    config = DecodeConfig.from_preset('small')
    assert config.seat_evidence and config.seat_evidence_margin == 0.3
    out, root = _one_proposal('chair')  # at x = 2 on the path, the person walking upright
    out.class_logits[0, 0, CLASS_INDEX['cabinet']] = 2.0  # the likeliest class after the seats
    out.class_logits[0, 0, CLASS_INDEX['sofa']] = 2.5
    walking = torch.zeros(1, 50, dtype=torch.bool)
    sat = walking.clone()
    sat[0, 24] = True  # x = 1.96: the pelvis over the chair in a sitting frame
    aside = walking.clone()
    aside[0, 37] = True  # x = 3.02: sat 0.62 m from the chair's centre, 0.22 m past its margin
    [kept] = decode_boxes(out, root, config, resting=sat)
    assert kept.label_names == ['chair']
    assert kept.scores[0] == pytest.approx(0.9 * _softmax_of(out)[CLASS_INDEX['chair']], rel=1e-6)
    for resting in (walking, aside):
        [det] = decode_boxes(out, root, config, resting=resting)
        # Kept where it is, of the likeliest class that is not a seat (the sofa is one too), its
        # score that class's share of the other classes; the free path then judges it: the
        # upright pelvis went through it.
        assert len(det) == 0
        [det] = decode_boxes(out, root, dataclasses.replace(config, free_path=False), resting=resting)
        others = _softmax_of(out) * ~np.isin(np.arange(NUM_CLASSES), [CLASS_INDEX[c] for c in SEAT_CLASSES])
        assert det.label_names == ['cabinet']
        assert det.scores[0] == pytest.approx(0.9 * others[CLASS_INDEX['cabinet']] / others.sum(), rel=1e-6)
        [ev] = decode_boxes(out, root, dataclasses.replace(config, free_path=False), mode='evaluate',
                            resting=resting)
        assert len(ev) == NUM_CLASSES - len(SEAT_CLASSES) and not set(ev.label_names) & SEAT_CLASSES
    # Without posture, or with the test off, nothing is unseated; a toilet is never tested.
    untested = dataclasses.replace(config, seat_evidence=False)
    for found in (decode_boxes(out, root, config)[0], decode_boxes(out, root, untested, resting=walking)[0]):
        assert found.label_names == ['chair']
    assert decode_boxes(*_one_proposal('toilet'), config, resting=walking)[0].label_names == ['toilet']
    with pytest.raises(ValueError, match='resting must have shape'):
        decode_boxes(out, root, config, resting=walking[:, :10])
    with pytest.raises(ValueError, match='seat_evidence_margin'):
        dataclasses.replace(config, seat_evidence_margin=-0.1)


def _softmax_of(out):
    return torch.softmax(out.class_logits[0, 0].double(), -1).numpy()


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


def test_a_published_layout_holds_no_two_boxes_of_a_class_that_the_class_fit_made_overlap():
    # Two small desk proposals side by side (touching, IoU 0: both pass the proposals' NMS) grow
    # into desks 0.8 m deep that overlap by half.
    rows = [((1.0, 0.5, 0.37), 0.9), ((1.0, 0.9, 0.37), 0.8)]
    class_logits = torch.zeros(1, 2, NUM_CLASSES)
    class_logits[0, :, CLASS_INDEX['desk']] = 3.0
    out = BoxOutputs(center=torch.tensor([[c for c, _ in rows]]),
                     log_size=torch.full((1, 2, 3), 0.4).log().clone(),
                     heading=torch.tensor([[(0.0, 1.0)] * 2]),
                     objectness_logits=torch.tensor([[[0.0, _logit(p)] for _, p in rows]]),
                     class_logits=class_logits, evidence_logits=torch.full((1, 2), math.inf),
                     labels=class_logits.argmax(-1))
    x = torch.linspace(0, 4, 50)
    root = torch.stack([x, torch.zeros(50), torch.full((50,), 0.9)], -1)[None]
    sizes = np.full((NUM_CLASSES, 1, 3), np.nan)
    sizes[CLASS_INDEX['desk']] = [1.4, 0.8, 0.74]
    config = dataclasses.replace(DecodeConfig.from_preset('small'), size_prior=1.0)
    [as_proposals] = decode_boxes(out, root, config)  # no class fit: both stay
    assert as_proposals.slots.tolist() == [0, 1]
    [published] = decode_boxes(out, root, config, sizes=sizes)
    assert published.slots.tolist() == [0] and published.label_names == ['desk']
    np.testing.assert_allclose(published.boxes[0, 3:6], [1.4, 0.8, 0.74], rtol=1e-6)
    [evaluated] = decode_boxes(out, root, config, mode='evaluate', sizes=sizes)  # the paper's copies
    assert sorted(set(evaluated.slots[evaluated.labels == CLASS_INDEX['desk']].tolist())) == [0, 1]


def test_once_per_object_keeps_the_best_box_of_each_class_at_one_spot():
    boxes = np.array([[0.0, 0.0, 0.4, 1.0, 1.0, 0.8, 0.0], [0.2, 0.0, 0.4, 1.0, 1.0, 0.8, 0.0],
                      [0.1, 0.0, 0.4, 1.0, 1.0, 0.8, 0.0], [3.0, 0.0, 0.4, 1.0, 1.0, 0.8, 0.0]])
    labels = np.array([CLASS_INDEX['desk'], CLASS_INDEX['desk'], CLASS_INDEX['chair'], CLASS_INDEX['desk']])
    scores = np.array([0.5, 0.9, 0.7, 0.6])
    # The better desk stays, the chair at the same spot is another class, the far desk another desk.
    assert once_per_object(boxes, labels, scores, 0.1).tolist() == [False, True, True, True]
    assert once_per_object(boxes[[0, 2]], labels[[0, 2]], scores[[0, 2]], 0.1).all()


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
