"""Sidewalk (paper Section IV-B.4): naive Bayes per cell, then the MRF for a coherent layer.

A sidewalk is where pedestrians walk alongside the road: on the path, near the road boundary
(unsigned distance within ``radius``), direction parallel to the nearest road link, low
direction variance. As for crossing, the posterior is smoothed by the binary MRF and small
fragments can optionally be removed (off by default: the paper keeps the disconnected pieces,
which do have the sidewalk property, and only mentions filtering them to find sidewalk objects).
"""
from __future__ import annotations

import numpy as np

from pedsem_ros.semantics.feature_models import (
    CellFeatures, boundary_position_density, direction_variance_densities, naive_bayes_posterior,
    parallel_direction_density, path_feature_likelihoods, uniform_direction_density,
    uniform_position_density)

__all__ = ['SidewalkClassifier']


class SidewalkClassifier:
    """Naive Bayes ``p(SW | F_pp, F_d, F_dv, F_p)`` per cell.

    Args:
        prior: class prior ``p(SW)``.
        epsilon: ``p(non-PP | SW)``.
        k: ``p(PP | non-SW)``; ``None`` or <= 0 uses the extracted path area / road area.
        radius: ``SW_r``, distance from the road boundary within which sidewalk cells lie, m.
        direction_reference: ``'link'`` (the paper) or ``'boundary'`` (see the EE classifier).
    """

    def __init__(self, prior: float = 0.3, epsilon: float = 0.01, k: float | None = None,
                 radius: float = 4.0, direction_reference: str = 'link') -> None:
        self.prior = prior
        self.epsilon = epsilon
        self.k = k
        self.radius = radius
        self.direction_reference = direction_reference

    def posterior(self, features: CellFeatures) -> np.ndarray:
        """``p(SW | F)`` per cell, NaN where the features are not valid."""
        k = features.path_k(self.k, self.epsilon)
        pp_class, pp_other = path_feature_likelihoods(features.path, self.epsilon, k)
        v_min, v_max = features.variance_range()
        dv_class, dv_other = direction_variance_densities(features.direction_variance, v_min, v_max)
        delta = features.angle(self.direction_reference)
        posterior = naive_bayes_posterior(
            self.prior,
            [pp_class, parallel_direction_density(delta), dv_class,
             boundary_position_density(features.boundary_distance, self.radius)],
            [pp_other, uniform_direction_density(delta), dv_other,
             uniform_position_density(features.boundary_distance, features.road_width, self.radius)])
        return np.where(features.valid, posterior, np.nan)
