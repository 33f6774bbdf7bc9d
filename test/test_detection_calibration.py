"""Calibrated person scores (pedsem_ros.perception.score_calibration, calibrate_detector) without ROS."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.special import expit, logit

from pedsem_ros.perception.calibrate_detector import time_block_split
from pedsem_ros.perception.detector import LaserDetectorParams, LaserPersonDetector
from pedsem_ros.perception.leg_classifier import ModelFormatError, TreeEnsembleClassifier
from pedsem_ros.perception.score_calibration import (
    KIND_NAMES,
    KIND_PAIR,
    KIND_SINGLE_NARROW,
    KIND_SINGLE_WIDE,
    CalibrationError,
    PersonScoreCalibration,
    PlattCalibrator,
    pair_log_odds,
)
from test_detection_detector import ANGLE_MIN, INC, MODELS, person_scan

CAL = PersonScoreCalibration(slope=(0.8, 1.1, 1.7), intercept=(0.9, -1.2, -0.3), f1_log_odds=1.4,
                             wide_cluster_width=0.2)


def test_platt_recovers_a_known_logistic_law():
    rng = np.random.default_rng(0)
    s = rng.normal(0.0, 2.0, 200_000)
    y = (rng.random(s.size) < expit(1.5 * s - 0.7)).astype(int)
    platt = PlattCalibrator().fit(s, y)
    assert platt.coef_ == pytest.approx(1.5, abs=0.03)
    assert platt.intercept_ == pytest.approx(-0.7, abs=0.03)
    assert 1 <= platt.n_iter_ < 30


def test_platt_without_smoothing_is_the_maximum_likelihood_logistic_fit():
    from sklearn.linear_model import LogisticRegression

    rng = np.random.default_rng(1)
    s = rng.normal(0.0, 1.0, 3000)
    y = (rng.random(s.size) < expit(2.0 * s + 0.5)).astype(int)
    ours = PlattCalibrator(smooth_targets=False).fit(s, y)
    ref = LogisticRegression(C=np.inf, tol=1e-12, max_iter=10_000).fit(s[:, None], y)
    assert ours.coef_ == pytest.approx(ref.coef_[0, 0], rel=1e-5)
    assert ours.intercept_ == pytest.approx(ref.intercept_[0], rel=1e-5)
    # The mean log-loss at the optimum matches a direct evaluation.
    p = ours.predict_proba(s)
    assert ours.loss_ == pytest.approx(-np.mean(y * np.log(p) + (1 - y) * np.log(1 - p)), rel=1e-9)


def test_platt_stays_finite_on_separable_scores_and_needs_both_classes():
    s = np.concatenate((np.linspace(-3, -1, 50), np.linspace(1, 3, 50)))
    y = (s > 0).astype(int)
    platt = PlattCalibrator().fit(s, y)  # smoothed targets: no infinite slope
    assert np.isfinite(platt.coef_) and 0.0 < platt.coef_ < 50.0
    assert platt.predict_proba(np.array([-3.0]))[0] < 0.05 < 0.95 < platt.predict_proba(np.array([3.0]))[0]
    with pytest.raises(CalibrationError, match='both classes'):
        PlattCalibrator().fit(s, np.ones_like(y))


def test_calibrated_scores_are_monotone_in_the_raw_score_and_in_0_1():
    raw = np.linspace(-800.0, 800.0, 20001)
    for kind in range(len(KIND_NAMES)):
        score = CAL.score(np.full(raw.size, kind), raw)
        assert np.all(np.isfinite(score)) and score.min() >= 0.0 and score.max() <= 1.0
        assert np.all(np.diff(score) >= 0.0)
        assert score[0] < 1e-200 and score[-1] == 1.0
        # 0.5 exactly where the calibrated probability is the best-F1 threshold
        at = (CAL.f1_log_odds - CAL.intercept[kind]) / CAL.slope[kind]
        assert CAL.score(np.array([kind]), np.array([at]))[0] == pytest.approx(0.5, abs=1e-12)
        q = CAL.probability(np.array([kind]), np.array([at]))[0]
        assert q == pytest.approx(expit(CAL.f1_log_odds))
    np.testing.assert_array_equal(CAL.kind_of_single(np.array([0.1, 0.2, 0.21])),
                                  [KIND_SINGLE_NARROW, KIND_SINGLE_NARROW, KIND_SINGLE_WIDE])


def test_pair_log_odds_is_the_log_odds_of_the_geometric_mean():
    p1, p2 = np.array([0.9, 0.5, 1e-9, 0.999999]), np.array([0.8, 0.5, 0.7, 0.999999])
    np.testing.assert_allclose(pair_log_odds(np.log(p1), np.log(p2)), logit(np.sqrt(p1 * p2)), rtol=1e-6)
    assert np.isfinite(pair_log_odds(np.array([0.0]), np.array([0.0])))[0]  # p = 1 stays finite


def test_calibration_round_trips_through_json_and_rejects_bad_blocks():
    back = PersonScoreCalibration.from_dict(json.loads(json.dumps(CAL.to_dict())))
    assert back.slope == CAL.slope and back.intercept == CAL.intercept
    assert back.f1_log_odds == CAL.f1_log_odds and back.wide_cluster_width == CAL.wide_cluster_width
    with pytest.raises(CalibrationError, match='> 0'):
        PersonScoreCalibration(slope=(1.0, -0.1, 1.0), intercept=(0.0, 0.0, 0.0))
    bad = CAL.to_dict()
    bad['slope'] = [1.0, 'x', 1.0]
    with pytest.raises(CalibrationError, match='malformed'):
        PersonScoreCalibration.from_dict(bad)
    with pytest.raises(CalibrationError):
        PersonScoreCalibration.from_dict({'format': 'something else'})


def test_a_model_file_carries_its_calibration(tmp_path):
    data = json.loads((MODELS / 'leg_detector.json').read_text())
    data['calibration'] = CAL.to_dict()
    path = tmp_path / 'leg.json'
    path.write_text(json.dumps(data))
    model = TreeEnsembleClassifier.load(path)
    assert model.calibration is not None and model.calibration.slope == CAL.slope
    data['calibration']['slope'] = [0.0, 1.0, 1.0]
    path.write_text(json.dumps(data))
    with pytest.raises(ModelFormatError, match='calibration'):
        TreeEnsembleClassifier.load(path)


def test_the_detector_scores_each_kind_with_its_calibration():
    data = json.loads((MODELS / 'leg_detector.json').read_text())
    data.pop('calibration', None)
    plain = TreeEnsembleClassifier(data)
    data['calibration'] = CAL.to_dict()
    calibrated = TreeEnsembleClassifier(data)
    rng = np.random.default_rng(4)
    r = person_scan(np.array([[2.0, 0.5], [3.0, -1.5]]), rng)
    det = LaserPersonDetector(calibrated, LaserDetectorParams())
    seg = det.segment(r, ANGLE_MIN, INC, 0.05, 30.0)
    xy, kind, raw, width, _ = det.candidates(seg)
    assert {KIND_PAIR, KIND_SINGLE_NARROW} <= set(kind.tolist())
    np.testing.assert_array_equal(kind[kind != KIND_PAIR], CAL.kind_of_single(width[kind != KIND_PAIR]))
    np.testing.assert_allclose(det.scores(kind, raw), CAL.score(kind, raw))
    # Uncalibrated: a pair scores sqrt(p1 p2) and a single 0.6 p (the legacy rule).
    legacy = LaserPersonDetector(plain, LaserDetectorParams())
    _, kind0, raw0, _, _ = legacy.candidates(seg)
    single = kind0 != KIND_PAIR
    np.testing.assert_allclose(legacy.scores(kind0, raw0)[single], 0.6 * expit(raw0[single]))
    np.testing.assert_allclose(legacy.scores(kind0, raw0)[~single], expit(raw0[~single]))
    # The hypotheses are the suppressed candidates with those scores.
    hyp = det.detect(r, ANGLE_MIN, INC, 0.05, 30.0)
    assert set(np.round(hyp.score, 12)) <= set(np.round(CAL.score(kind, raw), 12))


def test_time_blocks_alternate_between_calibration_and_held_out():
    stamps = 1000.0 + np.array([0.0, 59.9, 60.0, 119.0, 120.0, 185.0, 240.5])
    np.testing.assert_array_equal(time_block_split(stamps, 60.0), [True, True, False, False, True, False, True])
    with pytest.raises(ValueError):
        time_block_split(stamps, 0.0)


def test_calibrate_cli_bad_input_is_one_line_and_leaves_the_model_alone(tmp_path, capsys):
    from pedsem_ros.perception.calibrate_detector import main

    model = tmp_path / 'leg.json'
    model.write_text((MODELS / 'leg_detector.json').read_text())
    before = model.read_bytes()
    assert main(['--data', str(tmp_path / 'no_such_dir'), '--model', str(model)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith('calibrate_detector: error:') and '\n' not in err
    assert model.read_bytes() == before
    (tmp_path / 'broken.json').write_text('{not json')
    assert main(['--data', str(tmp_path), '--model', str(tmp_path / 'broken.json')]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith('calibrate_detector: error:') and '\n' not in err
