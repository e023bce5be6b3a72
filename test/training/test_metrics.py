import math

import numpy as np
import pytest

from p2r_ros.core.classes import CLASS_INDEX
from p2r_ros.core.geometry import box_iou
from p2r_ros.training.metrics import (
    AP_IOU_THRESHOLDS,
    GroundTruth,
    ScoredBoxes,
    SlotPrediction,
    average_precision,
    evaluate,
    map_interval,
    mmd_best_of_n,
    mmd_whole_run,
    resampled_maps,
    total_mutual_diversity,
    voc_ap,
)

CHAIR, SOFA, BED = CLASS_INDEX['chair'], CLASS_INDEX['sofa'], CLASS_INDEX['bed']


def cube(x=0.0, y=0.0, z=0.5, size=(1.0, 1.0, 1.0), yaw=0.0):
    return [x, y, z, *size, yaw]


def dets(boxes, labels, scores):
    return ScoredBoxes(np.array(boxes, dtype=float).reshape(-1, 7), np.array(labels, dtype=int),
                      np.array(scores, dtype=float))


def gts(boxes, labels):
    return GroundTruth(np.array(boxes, dtype=float).reshape(-1, 7), np.array(labels, dtype=int))


def test_voc_ap_by_hand():
    # recall 0.5, 0.5, 1.0 with precision 1, 1/2, 2/3: the envelope is 1, 2/3, 2/3, so
    # AP = 0.5 * 1 + 0.5 * 2/3.
    assert voc_ap([0.5, 0.5, 1.0], [1.0, 0.5, 2 / 3]) == pytest.approx(0.5 + 1 / 3)
    assert voc_ap([0.5, 1.0], [1.0, 1.0]) == pytest.approx(1.0)
    assert voc_ap([], []) == 0.0
    with pytest.raises(ValueError, match='non-decreasing'):
        voc_ap([0.5, 0.2], [1.0, 1.0])
    with pytest.raises(ValueError, match='equal-length'):
        voc_ap([0.5], [1.0, 1.0])
    with pytest.raises(ValueError, match=r'\[0, 1\]'):
        voc_ap([0.5], [1.5])


def test_three_gt_four_detections_with_an_fp_and_a_duplicate():
    truth = [gts([cube(0), cube(3), cube(6)], [CHAIR] * 3)]
    found = [dets([cube(0),            # 0.9: TP on GT 0
                   cube(20),           # 0.8: FP, nothing there
                   cube(0.1),          # 0.7: duplicate of GT 0 (IoU 0.82), already taken -> FP
                   cube(3)],           # 0.6: TP on GT 1; GT 2 is never found
                  [CHAIR] * 4, [0.9, 0.8, 0.7, 0.6])]
    # In score order: TP FP FP TP, cumulative TP 1 1 1 2.
    # precision 1, 1/2, 1/3, 1/2; recall 1/3, 1/3, 1/3, 2/3.
    # Envelope 1, 1/2, 1/2, 1/2: AP = 1/3 * 1 + 1/3 * 1/2 = 1/2.
    result = average_precision(found, truth, 0.5)
    chair = result.per_class['chair']
    assert chair.ap == pytest.approx(0.5)
    assert chair.recall == pytest.approx(2 / 3)
    assert (chair.num_gt, chair.num_detections, chair.num_tp) == (3, 4, 2)
    assert result.mean_ap == pytest.approx(0.5)
    assert result.mean_recall == pytest.approx(2 / 3)
    assert list(result.per_class) == ['chair']


def test_classes_without_gt_are_excluded_and_gt_without_detections_score_zero():
    truth = [gts([cube(0), cube(5)], [CHAIR, SOFA])]
    # A perfect chair, a bed that has no GT anywhere, and no sofa detection at all.
    found = [dets([cube(0), cube(5)], [CHAIR, BED], [0.9, 0.95])]
    result = average_precision(found, truth, 0.25)
    assert set(result.per_class) == {'chair', 'sofa'}
    assert result.per_class['chair'].ap == pytest.approx(1.0)
    assert result.per_class['sofa'].ap == 0.0 and result.per_class['sofa'].recall == 0.0
    assert result.mean_ap == pytest.approx(0.5)


def test_iou_exactly_at_the_threshold_is_not_a_hit():
    # The detection is the GT's lower half: IoU = 0.5 / 1 exactly.
    truth = [gts([cube()], [CHAIR])]
    found = [dets([cube(z=0.25, size=(1.0, 1.0, 0.5))], [CHAIR], [0.9])]
    assert box_iou(found[0].boxes, truth[0].boxes)[0, 0] == 0.5
    results = evaluate(found, truth)
    assert sorted(results) == sorted(AP_IOU_THRESHOLDS)
    assert results[0.5].mean_ap == 0.0
    assert results[0.25].mean_ap == pytest.approx(1.0)


def test_two_samples_are_pooled_and_never_matched_across():
    truth = [gts([cube(0)], [CHAIR]), gts([cube(8)], [CHAIR])]
    # Sample 0: an FP at 0.9 placed exactly on sample 1's chair (it must not match it), and a TP
    # at 0.6. Sample 1: a TP at 0.8.
    found = [dets([cube(8), cube(0)], [CHAIR, CHAIR], [0.9, 0.6]),
             dets([cube(8)], [CHAIR], [0.8])]
    # Pooled order FP (0.9), TP (0.8), TP (0.6): precision 0, 1/2, 2/3, recall 0, 1/2, 1.
    # Envelope 2/3 everywhere: AP = 1/2 * 2/3 + 1/2 * 2/3 = 2/3 (samples alone: 1/2 and 1).
    result = average_precision(found, truth, 0.5)
    assert result.per_class['chair'].ap == pytest.approx(2 / 3)
    assert result.per_class['chair'].recall == pytest.approx(1.0)


def random_test_set(count, seed=1):
    """`count` samples of 1-4 true boxes of 5 classes, with hits (some of the wrong class),
    misses and strays among 0-6 detections each."""
    rng = np.random.default_rng(seed)
    def box():
        return cube(*rng.uniform(0, 5, 2), size=tuple(0.5 + rng.uniform(0, 1, 3)), yaw=rng.uniform(0, 3))
    found, truth = [], []
    for _ in range(count):
        k = int(rng.integers(1, 5))
        true_boxes, true_labels = [box() for _ in range(k)], rng.integers(0, 5, k).tolist()
        boxes, labels = [], []
        for i in range(int(rng.integers(0, 7))):
            hit = i < k and rng.random() < 0.7
            boxes.append(np.add(true_boxes[i], [*rng.normal(0, 0.1, 3), 0, 0, 0, 0]).tolist()
                         if hit else box())
            labels.append(true_labels[i] if hit and rng.random() < 0.8 else int(rng.integers(0, 5)))
        found.append(dets(boxes, labels, rng.uniform(0, 1, len(boxes))))
        truth.append(gts(true_boxes, true_labels))
    return found, truth


def test_a_resampled_test_set_scores_as_its_copies_would():
    found, truth = random_test_set(30)
    assert resampled_maps(found, truth, 0.25, np.ones((1, 30)))[0] == pytest.approx(
        average_precision(found, truth, 0.25).mean_ap)
    counts = np.random.default_rng(2).multinomial(30, np.full(30, 1 / 30), size=3)
    copies = [average_precision([d for d, c in zip(found, row, strict=True) for _ in range(c)],
                                [g for g, c in zip(truth, row, strict=True) for _ in range(c)], 0.5).mean_ap
              for row in counts]
    assert resampled_maps(found, truth, 0.5, counts) == pytest.approx(copies)
    assert len(set(np.round(copies, 6))) == 3  # the draws differ, so the check has teeth


def test_the_map_interval_holds_the_map_and_narrows_with_more_samples():
    small, large = random_test_set(30), random_test_set(300)
    for found, truth in (small, large):
        low, high = map_interval(found, truth, 0.25)
        assert low < average_precision(found, truth, 0.25).mean_ap < high
    width = [np.subtract(*map_interval(*s, 0.25)[::-1]) for s in (small, large)]
    assert width[1] < width[0] / 2  # ten times the samples: about a third of the width
    assert map_interval(*small, 0.25, seed=3) == map_interval(*small, 0.25, seed=3)
    assert map_interval(*small, 0.25, level=0.5)[1] < map_interval(*small, 0.25, level=0.9)[1]


def test_grouped_samples_are_drawn_together():
    found, truth = random_test_set(10)
    tripled = [d for d in found for _ in range(3)], [g for g in truth for _ in range(3)]
    rooms = np.repeat(np.arange(10), 3)
    # Drawing the ten rooms of three copies each is drawing the ten samples once each.
    assert map_interval(*tripled, 0.25, groups=rooms) == map_interval(found, truth, 0.25)
    assert map_interval(*tripled, 0.25) != map_interval(found, truth, 0.25)  # the copies one by one
    assert map_interval(found, truth, 0.25, groups=list('abcdefghij')) == map_interval(found, truth, 0.25)


def test_bad_interval_inputs_raise():
    found, truth = random_test_set(5)
    with pytest.raises(ValueError, match='level'):
        map_interval(found, truth, 0.25, level=1.0)
    with pytest.raises(ValueError, match='resamples'):
        map_interval(found, truth, 0.25, resamples=0)
    with pytest.raises(ValueError, match='4 groups for 5 samples'):
        map_interval(found, truth, 0.25, groups=[0, 1, 2, 3])
    with pytest.raises(ValueError, match='weights'):
        resampled_maps(found, truth, 0.25, np.ones((2, 4)))
    with pytest.raises(ValueError, match='weights'):
        resampled_maps(found, truth, 0.25, -np.ones((1, 5)))


def test_a_detection_takes_the_best_unmatched_gt():
    # Two chairs overlapping each other; the 0.8 detection's best GT (0, IoU 2/3) is taken by
    # the 0.9 one, but it still clears 0.25 against GT 1 (IoU 0.6 / 1.4), so it is a TP.
    truth = [gts([cube(0), cube(0.6)], [CHAIR, CHAIR])]
    found = [dets([cube(0), cube(0.2)], [CHAIR, CHAIR], [0.9, 0.8])]
    assert average_precision(found, truth, 0.25).mean_ap == pytest.approx(1.0)
    # At 0.5 it only clears GT 0, which is taken: precision 1, 1/2 at recall 1/2 -> AP 1/2.
    assert average_precision(found, truth, 0.5).mean_ap == pytest.approx(0.5)


def test_empty_detections_with_gt_are_valid():
    truth = [gts([cube()], [CHAIR])]
    result = average_precision([ScoredBoxes(np.zeros((0, 7)), [], [])], truth, 0.5)
    assert result.mean_ap == 0.0
    assert result.per_class['chair'].num_detections == 0


def test_bad_detection_inputs_raise():
    with pytest.raises(ValueError, match='detection labels must be'):
        dets([cube()], [17], [0.5])
    with pytest.raises(ValueError, match='detection labels must be'):
        dets([cube()], [-1], [0.5])
    with pytest.raises(ValueError, match='detection labels must be integers'):
        ScoredBoxes(np.array([cube()]), np.array([1.5]), np.array([0.5]))
    with pytest.raises(ValueError, match=r'detection scores must have shape \(1,\)'):
        dets([cube()], [CHAIR], [0.5, 0.4])
    with pytest.raises(ValueError, match='detection scores contain NaN'):
        dets([cube()], [CHAIR], [np.nan])
    with pytest.raises(ValueError, match='detection boxes contain NaN'):
        dets([cube(x=np.nan)], [CHAIR], [0.5])
    with pytest.raises(ValueError, match='detection boxes must have shape'):
        ScoredBoxes(np.zeros((2, 6)), np.array([0, 0]), np.array([0.5, 0.5]))
    with pytest.raises(ValueError, match='ground-truth labels'):
        gts([cube()], [CHAIR, CHAIR])


def test_bad_dataset_inputs_raise():
    truth = [gts([cube()], [CHAIR])]
    found = [dets([cube()], [CHAIR], [0.5])]
    with pytest.raises(ValueError, match='2 detection samples for 1'):
        average_precision(found * 2, truth, 0.5)
    with pytest.raises(ValueError, match='no samples'):
        average_precision([], [], 0.5)
    with pytest.raises(ValueError, match='no boxes'):
        average_precision(found, [GroundTruth(np.zeros((0, 7)), [])], 0.5)
    with pytest.raises(ValueError, match='iou_threshold'):
        average_precision(found, truth, -0.1)
    with pytest.raises(ValueError, match='must be a ScoredBoxes'):
        average_precision([(np.zeros((0, 7)), [], [])], truth, 0.5)


def mmd_case():
    truth = [gts([cube(0)], [CHAIR]), gts([cube(0)], [CHAIR])]
    # Hypothesis 0 finds sample 0's chair (0.9) and misses in sample 1 (FP 0.8).
    # Hypothesis 1 misses in sample 0 (FP 0.8) and finds sample 1's chair (0.7).
    miss = cube(10)
    runs = [[dets([cube(0)], [CHAIR], [0.9]), dets([miss], [CHAIR], [0.8])],
            [dets([miss], [CHAIR], [0.8]), dets([cube(0)], [CHAIR], [0.7])]]
    return runs, truth


def test_mmd_whole_run_is_the_best_dataset_map():
    runs, truth = mmd_case()
    # Run 0: TP, FP -> precision 1, 1/2 at recall 1/2, 1/2: AP 1/2.
    # Run 1: FP, TP -> precision 0, 1/2 at recall 0, 1/2: AP 1/2 * 1/2 = 1/4.
    assert average_precision(runs[1], truth, 0.5).mean_ap == pytest.approx(0.25)
    mmd = mmd_whole_run(runs, truth, 0.5)
    assert mmd.mean_ap == pytest.approx(0.5)
    assert mmd.selection.tolist() == [0, 0]


def test_mmd_best_of_n_picks_per_sequence():
    runs, truth = mmd_case()
    # Sample 0 matches 1 GT in run 0 and 0 in run 1; sample 1 the other way round. The chosen set
    # is TP (0.9), TP (0.7): AP 1, above the whole-run MMD of 1/2.
    mmd = mmd_best_of_n(runs, truth, 0.5)
    assert mmd.selection.tolist() == [0, 1]
    assert mmd.mean_ap == pytest.approx(1.0)


def test_mmd_of_one_hypothesis_is_its_map_and_ties_go_to_the_first():
    runs, truth = mmd_case()
    assert mmd_best_of_n(runs[:1], truth).mean_ap == pytest.approx(
        average_precision(runs[0], truth, 0.5).mean_ap)
    assert mmd_whole_run([runs[0], runs[0]], truth).selection.tolist() == [0, 0]
    assert mmd_best_of_n([runs[1], runs[1]], truth).selection.tolist() == [0, 0]


def test_bad_mmd_inputs_raise():
    runs, truth = mmd_case()
    with pytest.raises(ValueError, match='hypotheses is empty'):
        mmd_whole_run([], truth)
    with pytest.raises(ValueError, match='hypothesis 1 has 1 samples for 2'):
        mmd_best_of_n([runs[0], runs[1][:1]], truth)


def slot(slots, boxes, labels):
    return SlotPrediction(np.array(slots, dtype=int), np.array(boxes, dtype=float).reshape(-1, 7),
                          np.array(labels, dtype=int))


def test_tmd_of_a_slot_seen_once_is_one():
    empty = slot([], np.zeros((0, 7)), [])
    sample = [empty, slot([5], [cube(yaw=0.3)], [CHAIR]), empty]
    assert total_mutual_diversity([sample]) == 1.0


def test_tmd_of_two_labels_on_identical_boxes_is_two():
    # H = 1 bit, shape_var = 0: (1 + 1) * (0 + 1).
    sample = [slot([0], [cube()], [CHAIR]), slot([0], [cube()], [SOFA])]
    assert total_mutual_diversity([sample]) == 2.0


def test_tmd_shape_variance_by_hand():
    # Three hypotheses of one slot, moved 0, 0.5 and 1.0 m along x: every corner moves as much,
    # so d = [[0, .5, 1], [.5, 0, .5], [1, .5, 0]], row sums 1.5, 1, 1.5, shape_var = 4/3.
    # Labels chair, chair, sofa: H = log2(3) - 2/3.
    sample = [slot([2], [cube(0.0)], [CHAIR]), slot([2], [cube(0.5)], [CHAIR]),
              slot([2], [cube(1.0)], [SOFA])]
    entropy = math.log2(3) - 2 / 3
    assert total_mutual_diversity([sample]) == pytest.approx((1 + entropy) * (1 + 4 / 3))


def test_tmd_pairs_corners_by_index():
    # A 2 x 1 x 1 box turned by pi covers the same space, but each corner lands on the opposite
    # footprint corner, sqrt(2^2 + 1^2) away: d = sqrt 5 both ways, shape_var = sqrt 5.
    sample = [slot([0], [cube(size=(2.0, 1.0, 1.0))], [CHAIR]),
              slot([0], [cube(size=(2.0, 1.0, 1.0), yaw=math.pi)], [CHAIR])]
    assert total_mutual_diversity([sample]) == pytest.approx(1 + math.sqrt(5))


def test_tmd_is_the_mean_over_slots_of_all_samples():
    # Sample 0: slot 0 with two labels (2), slot 1 unchanged (1); sample 1: slot 0 moved by
    # (0.3, 0.4) -> corners 0.5 m apart, shape_var 0.5 -> 1.5. Mean (2 + 1 + 1.5) / 3.
    first = [slot([0, 1], [cube(), cube(4)], [CHAIR, BED]),
             slot([1, 0], [cube(4), cube()], [BED, SOFA])]
    second = [slot([0], [cube()], [CHAIR]), slot([0], [cube(0.3, 0.4)], [CHAIR])]
    assert total_mutual_diversity([first, second]) == pytest.approx(4.5 / 3)


def test_bad_tmd_inputs_raise():
    one = slot([0], [cube()], [CHAIR])
    with pytest.raises(ValueError, match='samples is empty'):
        total_mutual_diversity([])
    with pytest.raises(ValueError, match='empty hypothesis list'):
        total_mutual_diversity([[]])
    with pytest.raises(ValueError, match='sample 1 has 1 hypotheses, sample 0 has 2'):
        total_mutual_diversity([[one, one], [one]])
    with pytest.raises(ValueError, match='no proposal slot survived'):
        total_mutual_diversity([[slot([], np.zeros((0, 7)), [])]])
    with pytest.raises(ValueError, match='slot ids repeat'):
        slot([3, 3], [cube(), cube(1)], [CHAIR, CHAIR])
    with pytest.raises(ValueError, match='slot ids must be non-negative'):
        slot([-1], [cube()], [CHAIR])
    with pytest.raises(ValueError, match='slot labels'):
        slot([0], [cube()], [99])
    with pytest.raises(ValueError, match='must be a SlotPrediction'):
        total_mutual_diversity([[(np.array([0]), np.array([cube()]), np.array([CHAIR]))]])
