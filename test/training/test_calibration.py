"""Reliability tables and ECE on hand-made scores and boxes."""

import numpy as np
import pytest

from p2r_ros.model.decode import Detections, calibrate
from p2r_ros.training.calibration import box_hits, fit_calibration, mean_log_loss, reliability, slot_hits
from p2r_ros.training.metrics import GroundTruth, ScoredBoxes


def test_a_calibrated_score_has_no_error_and_an_overconfident_one_shows_its_gap():
    scores = np.array([0.15] * 20 + [0.85] * 20)
    calibrated = np.array([True] * 3 + [False] * 17 + [True] * 17 + [False] * 3)
    table = reliability(scores, calibrated)
    assert [(b.low, b.count, b.hit_rate) for b in table.bins] == [(0.1, 20, 0.15), (0.8, 20, 0.85)]
    assert table.ece == pytest.approx(0.0)
    overconfident = reliability(np.full(10, 0.95), np.array([True] * 2 + [False] * 8))
    assert overconfident.ece == pytest.approx(0.75)
    assert '| 0.9-1.0 | 10 | 0.950 | 0.200 |' in overconfident.markdown()


def test_a_score_of_one_falls_in_the_last_bin_and_bad_input_is_refused():
    assert reliability(np.array([1.0]), np.array([True])).bins[0].low == 0.9
    with pytest.raises(ValueError, match='in \\[0, 1\\]'):
        reliability(np.array([1.5]), np.array([True]))
    with pytest.raises(ValueError, match='no boxes'):
        reliability(np.zeros(0), np.zeros(0, bool))


def test_box_hits_match_of_the_class_or_of_any_object():
    cube = [0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]
    elsewhere = [5.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]
    found = [ScoredBoxes(np.array([cube, elsewhere]), np.array([4, 4]), np.array([0.9, 0.8]))]
    truth = [GroundTruth(np.array([cube]), np.array([13]))]  # a sofa where a chair was predicted
    scores, hits = box_hits(found, truth, 0.25)
    assert scores.tolist() == [0.9, 0.8] and hits.tolist() == [False, False]
    _, hits = box_hits(found, truth, 0.25, class_agnostic=True)
    assert hits.tolist() == [True, False]


def test_the_fitted_map_recovers_a_known_miscalibration():
    rng = np.random.default_rng(0)
    logit = rng.normal(1.0, 2.0, 20000)
    p = 1.0 / (1.0 + np.exp(-logit))
    real = rng.random(len(p)) < 1.0 / (1.0 + np.exp(-(0.5 * logit - 0.7)))  # over-confident
    scale, shift = fit_calibration(p, real)
    assert scale == pytest.approx(0.5, abs=0.03) and shift == pytest.approx(-0.7, abs=0.05)
    assert reliability(calibrate(p, scale, shift), real).ece < 0.02 < reliability(p, real).ece
    # What the fit minimises: the mean log loss, here below the identity's and any other map's.
    fitted = mean_log_loss(p, real, scale, shift)
    assert fitted < mean_log_loss(p, real) and fitted < mean_log_loss(p, real, scale * 1.1, shift)
    assert mean_log_loss(np.array([0.8, 0.25]), np.array([True, False])) == \
        pytest.approx(-(np.log(0.8) + np.log(0.75)) / 2)
    # Already calibrated scores keep their map: the identity.
    honest = rng.random(len(p)) < p
    scale, shift = fit_calibration(p, honest)
    assert scale == pytest.approx(1.0, abs=0.05) and shift == pytest.approx(0.0, abs=0.05)


def test_the_fit_refuses_what_it_cannot_calibrate():
    with pytest.raises(ValueError, match='real and boxes that are not'):
        fit_calibration(np.array([0.2, 0.9]), np.array([True, True]))
    with pytest.raises(ValueError, match='not positive'):
        fit_calibration(np.array([0.1, 0.2, 0.8, 0.9]), np.array([True, True, False, False]))
    np.testing.assert_array_equal(calibrate(np.array([0.0, 0.3, 1.0]), 1.0, 0.0), [0.0, 0.3, 1.0])


def test_slot_hits_count_each_kept_proposal_once_whatever_its_class():
    cube = [0.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]
    away = [5.0, 0.0, 0.5, 1.0, 1.0, 1.0, 0.0]
    # Evaluate mode: slot 3 (at the cube) emitted as two classes, slot 8 (away) as one.
    det = Detections(boxes=np.array([cube, cube, away]), labels=np.array([4, 13, 4]),
                     scores=np.array([0.6, 0.2, 0.5]), objectness=np.array([0.8, 0.8, 0.7]),
                     slots=np.array([3, 3, 8]))
    truth = GroundTruth(np.array([cube]), np.array([5]))  # a desk: neither label, still an object
    p, hits = slot_hits([det], [truth], 0.25)
    assert p.tolist() == [0.8, 0.7] and hits.tolist() == [True, False]
