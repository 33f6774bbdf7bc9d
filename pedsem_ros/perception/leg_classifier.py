"""Pedestrian/leg cluster classifier: scikit-learn training, JSON export, numpy prediction.

The classifier is a scikit-learn ``GradientBoostingClassifier`` (binary, log-loss) on the
features of :mod:`pedsem_ros.perception.features`. Training needs scikit-learn; running the
detector does not: the fitted ensemble is exported to a JSON file of plain arrays (no pickle, so
loading a model file cannot run code) and evaluated by :class:`TreeEnsembleClassifier`, a
vectorised numpy re-implementation that gives the same probabilities as
``GradientBoostingClassifier.predict_proba`` (tested to 1e-12).

Prediction follows scikit-learn exactly: features are cast to float32 before being compared with
the float64 split thresholds (``x <= threshold`` goes left), the raw score is
``init + learning_rate * sum(tree leaf values)``, and the probability is its logistic sigmoid.

JSON layout (``format = "pedsem_ros.tree_ensemble"``, ``version = 1``)::

    {"format", "version", "kind": "gradient_boosting", "feature_names": [...],
     "init_raw": float, "learning_rate": float, "max_depth": int,
     "roots": [node index of each tree's root],
     "feature": [...], "threshold": [...], "left": [...], "right": [...], "value": [...],
     "metadata": {...}, "calibration": {...} (optional)}

``calibration`` (leg models only) is the per-kind Platt scaling of the person score,
:class:`pedsem_ros.perception.score_calibration.PersonScoreCalibration`; a model without it
scores hypotheses the uncalibrated way (docs/perception_detection.md).

All node arrays are concatenated over trees with global child indices; a leaf has
``feature = -1`` and ``left = right = -1``.
"""
from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy.special import expit

from pedsem_ros.perception.score_calibration import CalibrationError, PersonScoreCalibration

FORMAT_NAME = 'pedsem_ros.tree_ensemble'
FORMAT_VERSION = 1


class ModelFormatError(ValueError):
    """A model file or dictionary that does not follow the tree-ensemble JSON layout."""


def train_gradient_boosting(features: np.ndarray, labels: np.ndarray,
                            sample_weight: np.ndarray | None = None, *,
                            n_estimators: int = 200, max_depth: int = 3,
                            learning_rate: float = 0.1, subsample: float = 0.8,
                            min_samples_leaf: int = 5, random_state: int = 0) -> Any:
    """Fit a binary ``GradientBoostingClassifier`` (labels 0/1) and return it.

    Features must be finite; scikit-learn is imported here only.
    """
    from sklearn.ensemble import GradientBoostingClassifier

    features = np.asarray(features, dtype=np.float64)
    labels = np.asarray(labels).astype(np.int64)
    if features.ndim != 2 or labels.shape != (features.shape[0],):
        raise ValueError('features must be (N, F) and labels (N,)')
    if not np.all(np.isfinite(features)):
        raise ValueError('training features must be finite')
    if set(np.unique(labels).tolist()) != {0, 1}:
        raise ValueError('labels must contain both classes 0 and 1')
    model = GradientBoostingClassifier(n_estimators=n_estimators, max_depth=max_depth,
                                       learning_rate=learning_rate, subsample=subsample,
                                       min_samples_leaf=min_samples_leaf,
                                       random_state=random_state)
    return model.fit(features, labels, sample_weight=sample_weight)


def model_to_dict(model: Any, feature_names: Sequence[str],
                  metadata: dict[str, Any] | None = None) -> dict[str, Any]:
    """Plain-array dictionary of a fitted binary ``GradientBoostingClassifier``."""
    from sklearn.ensemble import GradientBoostingClassifier

    if not isinstance(model, GradientBoostingClassifier):
        raise TypeError(f'expected a GradientBoostingClassifier, got {type(model).__name__}')
    if list(model.classes_) != [0, 1]:
        raise ValueError(f'expected classes [0, 1], got {list(model.classes_)}')
    if model.n_features_in_ != len(feature_names):
        raise ValueError(f'model has {model.n_features_in_} features, {len(feature_names)} names given')
    feature, threshold, left, right, value, roots = [], [], [], [], [], []
    offset = 0
    max_depth = 0
    for estimator in model.estimators_[:, 0]:
        tree = estimator.tree_
        is_leaf = tree.children_left < 0
        roots.append(offset)
        feature.append(np.where(is_leaf, -1, tree.feature))
        threshold.append(np.where(is_leaf, 0.0, tree.threshold))
        left.append(np.where(is_leaf, -1, tree.children_left + offset))
        right.append(np.where(is_leaf, -1, tree.children_right + offset))
        value.append(tree.value[:, 0, 0])
        max_depth = max(max_depth, int(tree.max_depth))
        offset += tree.node_count
    # The raw score before the trees (log-odds of the prior); read through the public API as
    # decision_function minus the trees' contribution, on one sample.
    probe = np.zeros((1, model.n_features_in_))
    trees_sum = sum(est.predict(probe.astype(np.float32))[0] for est in model.estimators_[:, 0])
    init_raw = float(model.decision_function(probe)[0] - model.learning_rate * trees_sum)
    cat = np.concatenate
    return {
        'format': FORMAT_NAME,
        'version': FORMAT_VERSION,
        'kind': 'gradient_boosting',
        'feature_names': list(feature_names),
        'init_raw': init_raw,
        'learning_rate': float(model.learning_rate),
        'max_depth': max_depth,
        'roots': roots,
        'feature': cat(feature).astype(int).tolist(),
        'threshold': cat(threshold).astype(float).tolist(),
        'left': cat(left).astype(int).tolist(),
        'right': cat(right).astype(int).tolist(),
        'value': cat(value).astype(float).tolist(),
        'metadata': dict(metadata or {}),
    }


def export_model(model: Any, feature_names: Sequence[str], path: str | Path,
                 metadata: dict[str, Any] | None = None) -> Path:
    """Write a fitted ``GradientBoostingClassifier`` to a JSON model file; returns the path."""
    return write_model_dict(model_to_dict(model, feature_names, metadata), path)


def write_model_dict(data: dict[str, Any], path: str | Path) -> Path:
    """Write a model dictionary (:func:`model_to_dict`'s layout) as a JSON model file; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, separators=(',', ':')) + '\n', encoding='utf-8')
    return path


class TreeEnsembleClassifier:
    """Numpy predictor of an exported gradient-boosted tree ensemble (binary)."""

    def __init__(self, data: dict[str, Any]) -> None:
        if not isinstance(data, dict) or data.get('format') != FORMAT_NAME:
            raise ModelFormatError(f'not a {FORMAT_NAME} model')
        if data.get('version') != FORMAT_VERSION or data.get('kind') != 'gradient_boosting':
            raise ModelFormatError(f"unsupported model version/kind: {data.get('version')}/{data.get('kind')}")
        try:
            self.feature_names: tuple[str, ...] = tuple(str(n) for n in data['feature_names'])
            self.init_raw = float(data['init_raw'])
            self.learning_rate = float(data['learning_rate'])
            self.max_depth = int(data['max_depth'])
            self.roots = np.asarray(data['roots'], dtype=np.int64)
            feature = np.asarray(data['feature'], dtype=np.int64)
            self.threshold = np.asarray(data['threshold'], dtype=np.float64)
            left = np.asarray(data['left'], dtype=np.int64)
            right = np.asarray(data['right'], dtype=np.int64)
            self.value = np.asarray(data['value'], dtype=np.float64)
        except (KeyError, TypeError, ValueError) as err:
            raise ModelFormatError(f'malformed model: {err}') from err
        self.metadata: dict[str, Any] = dict(data.get('metadata', {}))
        self.calibration: PersonScoreCalibration | None = None
        if data.get('calibration') is not None:
            try:
                self.calibration = PersonScoreCalibration.from_dict(data['calibration'])
            except CalibrationError as err:
                raise ModelFormatError(f'model calibration: {err}') from err
        n_nodes = feature.shape[0]
        shapes_ok = all(a.shape == (n_nodes,) for a in (self.threshold, left, right, self.value))
        if not shapes_ok or n_nodes == 0 or self.roots.ndim != 1 or self.roots.size == 0:
            raise ModelFormatError('node arrays must be 1-D, non-empty and of equal length')
        leaf = feature < 0
        if np.any(feature >= len(self.feature_names)) or np.any(leaf != (left < 0)) or np.any(leaf != (right < 0)):
            raise ModelFormatError('inconsistent tree structure')
        inner_children = np.concatenate((left[~leaf], right[~leaf], self.roots))
        if np.any(inner_children < 0) or np.any(inner_children >= n_nodes):
            raise ModelFormatError('child index out of range')
        if not (np.all(np.isfinite(self.threshold)) and np.all(np.isfinite(self.value))):
            raise ModelFormatError('thresholds and values must be finite')
        if not (0 <= self.max_depth <= 64):
            raise ModelFormatError(f'max_depth out of range: {self.max_depth}')
        self._leaf_mask = leaf
        self._build_heap(feature, left, right)

    def _build_heap(self, feature: np.ndarray, left: np.ndarray, right: np.ndarray) -> None:
        """Re-lay every tree as a perfect binary tree of depth max_depth (heap order).

        Node h has children 2h+1 (left) and 2h+2 (right). A leaf above the last level becomes a
        split with threshold +inf on feature 0 (finite inputs always go left) whose descendants
        all carry the leaf's value, so prediction is the same index arithmetic for every tree.
        """
        depth = max(self.max_depth, 0)
        if depth > 12:
            raise ModelFormatError(f'trees deeper than 12 are not supported (got {depth})')
        n_inner, n_leaves = 2 ** depth - 1, 2 ** depth
        n_trees = self.n_trees
        heap_feature = np.zeros((n_trees, max(n_inner, 1)), dtype=np.int64)
        heap_threshold = np.full((n_trees, max(n_inner, 1)), np.inf)
        heap_value = np.zeros((n_trees, n_leaves))
        for t, root in enumerate(self.roots):  # model loading only: a loop over trees and nodes
            level = [int(root)]
            for d in range(depth):
                nxt = []
                for k, node in enumerate(level):
                    h = 2 ** d - 1 + k
                    if feature[node] >= 0:
                        heap_feature[t, h] = feature[node]
                        heap_threshold[t, h] = self.threshold[node]
                        nxt.extend((int(left[node]), int(right[node])))
                    else:
                        nxt.extend((node, node))
                level = nxt
            if any(feature[node] >= 0 for node in level):
                raise ModelFormatError(f'tree {t} is deeper than max_depth={depth}')
            heap_value[t] = self.value[np.asarray(level, dtype=np.int64)]
        self._heap_feature = heap_feature.ravel()
        self._heap_threshold = heap_threshold.ravel()
        self._heap_value = heap_value.ravel()
        self._inner_offset = np.arange(n_trees, dtype=np.int64) * max(n_inner, 1)
        self._leaf_offset = np.arange(n_trees, dtype=np.int64) * n_leaves - n_inner

    @classmethod
    def load(cls, path: str | Path) -> TreeEnsembleClassifier:
        """Read a JSON model file (plain json, no code execution)."""
        try:
            data = json.loads(Path(path).read_text(encoding='utf-8'))
        except json.JSONDecodeError as err:
            raise ModelFormatError(f'{path}: not valid JSON: {err}') from err
        return cls(data)

    @property
    def n_features(self) -> int:
        """Number of input features."""
        return len(self.feature_names)

    @property
    def n_trees(self) -> int:
        """Number of trees in the ensemble."""
        return int(self.roots.size)

    def decision_function(self, features: np.ndarray) -> np.ndarray:
        """(N,) raw log-odds scores of (N, F) finite features."""
        x = np.asarray(features, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.n_features:
            raise ValueError(f'expected features of shape (N, {self.n_features}), got {x.shape}')
        if not np.all(np.isfinite(x)):
            raise ValueError('features must be finite')
        n = x.shape[0]
        if n == 0:
            return np.zeros(0)
        x = x.astype(np.float32).astype(np.float64).ravel()  # scikit-learn compares in float32
        # Walk every tree at once, one level per step: h (N, trees) is the heap index of the
        # current node of each (sample, tree); only the splits on the path are evaluated.
        row = (np.arange(n, dtype=np.int64) * self.n_features)[:, None]
        h = np.zeros((n, self.n_trees), dtype=np.int64)
        for _ in range(self.max_depth):
            node = self._inner_offset + h
            goes_right = x[row + self._heap_feature[node]] > self._heap_threshold[node]
            h *= 2
            h += 1
            h += goes_right
        leaf_values = self._heap_value[self._leaf_offset + h]
        return self.init_raw + self.learning_rate * leaf_values.sum(axis=1)

    def predict_proba(self, features: np.ndarray) -> np.ndarray:
        """(N,) probability of the positive class for (N, F) features."""
        return expit(self.decision_function(features))
