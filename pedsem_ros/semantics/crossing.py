"""Crossing (paper Section IV-B.3): naive Bayes per cell, then the MRF for a coherent layer.

A crossing is where pedestrians move across the road: on the path, direction perpendicular to
the nearest road link, low direction variance, and, from the position view, the sum of the
distances to its two nearest entrance/exit objects close to the local road width (a crossing
joins an EE object on each side). The posterior is smoothed by the binary MRF
(:func:`pedsem_ros.semantics.mrf.smooth_probability`) and, optionally, fragments smaller than a
size are removed (the paper's step from 80.3 % to 100 % accuracy; off by default).

With fewer than two EE objects no cell can satisfy the position model, and the crossing
probability is 0 on every valid cell.
"""
from __future__ import annotations

import numpy as np

from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.semantics.feature_models import (
    CellFeatures,
    crossing_position_densities,
    direction_variance_densities,
    naive_bayes_posterior,
    path_feature_likelihoods,
    perpendicular_direction_density,
    uniform_direction_density,
)

__all__ = ['CrossingClassifier', 'two_nearest_distance_sum']


def two_nearest_distance_sum(points: np.ndarray, objects: np.ndarray) -> np.ndarray:
    """For ``(n, 2)`` points, the sum of the distances to the two nearest of ``(k, 2)`` objects, m.

    NaN for every point when there are fewer than two objects.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    objects = np.asarray(objects, dtype=np.float64).reshape(-1, 2)
    if objects.shape[0] < 2:
        return np.full(points.shape[0], np.nan)
    distances = np.hypot(points[None, :, 0] - objects[:, None, 0], points[None, :, 1] - objects[:, None, 1])
    two = np.partition(distances, 1, axis=0)[:2]
    return two.sum(axis=0)


class CrossingClassifier:
    """Naive Bayes ``p(CR | F_pp, F_d, F_dv, F_p)``; ``F_p`` = distance sum to the two nearest EE objects.

    Args:
        prior: class prior ``p(CR)``.
        epsilon: ``p(non-PP | CR)``.
        k: ``p(PP | non-CR)``; ``None`` or <= 0 uses the extracted path area / road area.
        sigma: standard deviation of ``d1 + d2 - road_width`` on a crossing, m.
        span: the non-class density of that excess is ``1 / span``, m.
    """

    def __init__(self, prior: float = 0.1, epsilon: float = 0.01, k: float | None = None,
                 sigma: float = 1.0, span: float = 20.0) -> None:
        self.prior = prior
        self.epsilon = epsilon
        self.k = k
        self.sigma = sigma
        self.span = span

    def posterior(self, features: CellFeatures, geometry: GridGeometry,
                  ee_positions: np.ndarray) -> np.ndarray:
        """``p(CR | F)`` per cell (NaN where the features are not valid).

        ``ee_positions``: ``(k, 2)`` entrance/exit object positions in ``map``, m.
        """
        out = np.full(geometry.shape, np.nan)
        valid = features.valid
        if not valid.any():
            return out
        ee_positions = np.asarray(ee_positions, dtype=np.float64).reshape(-1, 2)
        if ee_positions.shape[0] < 2:
            out[valid] = 0.0
            return out
        rows, cols = np.nonzero(valid)
        x, y = geometry.cell_to_world(rows, cols)
        distance_sum = two_nearest_distance_sum(np.column_stack([x, y]), ee_positions)
        k = features.path_k(self.k, self.epsilon)
        pp_class, pp_other = path_feature_likelihoods(features.path[valid], self.epsilon, k)
        v_min, v_max = features.variance_range()
        dv_class, dv_other = direction_variance_densities(features.direction_variance[valid], v_min, v_max)
        pos_class, pos_other = crossing_position_densities(distance_sum, features.road_width[valid],
                                                           self.sigma, self.span)
        delta = features.delta[valid]
        out[valid] = naive_bayes_posterior(
            self.prior,
            [pp_class, perpendicular_direction_density(delta), dv_class, pos_class],
            [pp_other, uniform_direction_density(delta), dv_other, pos_other])
        return out
