"""JSON tree-ensemble export and numpy prediction (pedsem_ros.perception.leg_classifier)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pedsem_ros.perception.features import CLUSTER_FEATURE_NAMES, GROUP_FEATURE_NAMES
from pedsem_ros.perception.leg_classifier import (
    ModelFormatError,
    TreeEnsembleClassifier,
    export_model,
    model_to_dict,
    train_gradient_boosting,
)
from pedsem_ros.perception.train_detector import (
    BODY_MODEL_FILE,
    LEG_MODEL_FEATURES,
    LEG_MODEL_FILE,
    balanced_weights,
    label_clusters,
)

MODELS = Path(__file__).resolve().parents[1] / 'models'


def toy_data(seed: int, n: int = 1500, f: int = 6):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, f))
    y = ((x[:, 0] + 0.5 * x[:, 1] ** 2 - x[:, 2] * x[:, 3] + rng.normal(0, 0.5, n)) > 0.3).astype(int)
    return x, y


@pytest.mark.parametrize('depth', [1, 3, 5])
def test_json_predictor_equals_sklearn(tmp_path, depth):
    x, y = toy_data(depth)
    weights = np.where(y == 1, 2.0, 1.0)
    model = train_gradient_boosting(x, y, weights, n_estimators=40, max_depth=depth, min_samples_leaf=30,
                                    random_state=depth)
    names = [f'f{i}' for i in range(x.shape[1])]
    path = export_model(model, names, tmp_path / 'm.json', {'note': 'test'})
    clf = TreeEnsembleClassifier.load(path)
    assert clf.feature_names == tuple(names) and clf.n_trees == 40 and clf.metadata == {'note': 'test'}
    x_test = np.random.default_rng(100 + depth).normal(size=(700, x.shape[1])) * 2.0
    np.testing.assert_allclose(clf.predict_proba(x_test), model.predict_proba(x_test)[:, 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(clf.decision_function(x_test), model.decision_function(x_test), atol=1e-12)
    # Ties: inputs exactly at split thresholds go the same way as in scikit-learn.
    thr = np.array([t for t, f in zip(clf.threshold, clf._leaf_mask) if not f])[:x.shape[1]]
    x_tie = np.tile(thr.astype(np.float32).astype(np.float64), (1, 1))
    np.testing.assert_allclose(clf.predict_proba(x_tie), model.predict_proba(x_tie)[:, 1], atol=1e-12)


def test_model_file_is_plain_json_with_arrays(tmp_path):
    x, y = toy_data(0)
    model = train_gradient_boosting(x, y, n_estimators=5, max_depth=2)
    path = export_model(model, [f'f{i}' for i in range(6)], tmp_path / 'm.json')
    data = json.loads(path.read_text())
    assert data['format'] == 'pedsem_ros.tree_ensemble' and data['version'] == 1
    assert all(isinstance(data[k], list) for k in ('feature', 'threshold', 'left', 'right', 'value', 'roots'))
    assert len(data['roots']) == 5


def test_malformed_models_are_rejected(tmp_path):
    x, y = toy_data(0)
    good = model_to_dict(train_gradient_boosting(x, y, n_estimators=3, max_depth=2), [f'f{i}' for i in range(6)])
    cases = []
    for key, value in [('format', 'pickle'), ('version', 2), ('kind', 'random_forest'),
                       ('left', good['left'][:-1]), ('threshold', [float('nan')] * len(good['threshold'])),
                       ('roots', [len(good['feature']) + 5])]:
        bad = dict(good)
        bad[key] = value
        cases.append(bad)
    bad = dict(good)
    bad['feature'] = [99 if f >= 0 else f for f in good['feature']]
    cases.append(bad)
    for case in cases:
        with pytest.raises(ModelFormatError):
            TreeEnsembleClassifier(case)
    (tmp_path / 'x.json').write_text('not json')
    with pytest.raises(ModelFormatError):
        TreeEnsembleClassifier.load(tmp_path / 'x.json')
    with pytest.raises(ModelFormatError):
        TreeEnsembleClassifier([1, 2, 3])


def test_prediction_input_checks():
    x, y = toy_data(0)
    clf = TreeEnsembleClassifier(model_to_dict(train_gradient_boosting(x, y, n_estimators=3, max_depth=2),
                                               [f'f{i}' for i in range(6)]))
    assert clf.predict_proba(np.zeros((0, 6))).shape == (0,)
    with pytest.raises(ValueError):
        clf.predict_proba(np.zeros((3, 5)))
    bad = np.zeros((2, 6))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError):
        clf.predict_proba(bad)


def test_training_rejects_single_class_and_nonfinite():
    x, y = toy_data(0)
    with pytest.raises(ValueError):
        train_gradient_boosting(x, np.zeros_like(y))
    x[0, 0] = np.inf
    with pytest.raises(ValueError):
        train_gradient_boosting(x, y)


def test_label_clusters_and_balanced_weights():
    centroids = np.array([[1.0, 0.0], [1.05, 0.0], [1.5, 0.0], [5.0, 5.0]])
    legs = np.array([[1.04, 0.0]])
    np.testing.assert_array_equal(label_clusters(centroids, legs), [-1, 1, -1, 0])
    np.testing.assert_array_equal(label_clusters(centroids, None), [0, 0, 0, 0])
    labels = np.array([1] * 10 + [0] * 90)
    keep, w = balanced_weights(labels, negative_fraction=0.5, seed=0)
    assert (labels[keep] == 0).sum() == 45
    assert w[labels[keep] == 1].sum() == pytest.approx(w[labels[keep] == 0].sum())


def test_shipped_models_load_and_use_known_features():
    leg = TreeEnsembleClassifier.load(MODELS / LEG_MODEL_FILE)
    assert leg.feature_names == LEG_MODEL_FEATURES
    assert set(leg.feature_names) <= set(CLUSTER_FEATURE_NAMES)
    assert leg.metadata['model'] == 'leg'
    body_path = MODELS / BODY_MODEL_FILE
    if body_path.exists():
        body = TreeEnsembleClassifier.load(body_path)
        assert set(body.feature_names) <= set(GROUP_FEATURE_NAMES)
    size_kib = (MODELS / LEG_MODEL_FILE).stat().st_size / 1024
    assert size_kib < 500
