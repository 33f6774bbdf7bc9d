"""Sidewalk (paper Section IV-B.4): naive Bayes per cell, then the MRF for a coherent layer.

A sidewalk is where pedestrians walk alongside the road: on the path, near the road boundary,
direction parallel to the nearest road link, low direction variance. As for crossing, the
posterior is smoothed by the binary MRF and small fragments can optionally be removed (off by
default: the paper keeps the disconnected pieces, which do have the sidewalk property, and only
mentions filtering them to find sidewalk objects).

**Position scale from the data.** The paper's ``SW_r`` is a fixed distance. By default
(``radius <= 0``) it is derived instead: the *measured walking band* ``b`` is the 90th
percentile of the boundary distance of the path cells whose flow runs along the road (acute
angle to the reference under pi/4, i.e. nearer parallel than perpendicular) and that lie within
one local road width of the boundary (a walkway serving a road is not further from it than the
road is wide); then, per cell, ``r`` is chosen so that the position likelihood ratio is 1 exactly
at ``b`` for the local road width (:func:`~.feature_models.walking_band_radius`). Without such
cells (fewer than :data:`MIN_BAND_CELLS`) the band is a quarter of the local road width, which
gives ``r = w/2``, the paper's non-class support.
"""
from __future__ import annotations

import math

import numpy as np

from pedsem_ros.semantics.feature_models import (
    BoundaryCellClassifier,
    CellFeatures,
    parallel_direction_density,
    walking_band_radius,
)

__all__ = ['SidewalkClassifier', 'measured_walking_band', 'MIN_BAND_CELLS', 'BAND_QUANTILE']

#: Fewest along-road path cells for a measured band (below it the band is w/4).
MIN_BAND_CELLS = 10
#: Quantile of their boundary distances taken as the band's outer edge (robust to stray cells).
BAND_QUANTILE = 0.9


def measured_walking_band(features: CellFeatures, reference: str = 'link') -> float | None:
    """Outer edge (m from the road boundary) of the band where the flow runs along the road.

    ``None`` when fewer than :data:`MIN_BAND_CELLS` cells qualify (see the module docstring).
    """
    along = (features.valid & features.path & (features.angle(reference) < 0.25 * math.pi)
             & (features.boundary_distance <= features.road_width))
    values = features.boundary_distance[along]
    if values.size < MIN_BAND_CELLS:
        return None
    band = float(np.quantile(values, BAND_QUANTILE))
    return band if band > 0.0 else None


class SidewalkClassifier(BoundaryCellClassifier):
    """Naive Bayes ``p(SW | F_pp, F_d, F_dv, F_p)`` per cell.

    Args:
        prior: class prior ``p(SW)``.
        epsilon: ``p(non-PP | SW)``.
        k: ``p(PP | non-SW)``; ``None`` or <= 0 uses the extracted path area / road area.
        radius: ``SW_r``, distance from the road boundary within which sidewalk cells lie, m;
            ``<= 0`` derives it per cell from the measured walking band (module docstring).
        direction_reference: ``'link'`` (the paper) or ``'boundary'`` (see the EE classifier).

    After :meth:`posterior`, ``band_`` is the measured band (m, ``None`` if not measured).
    """

    def __init__(self, prior: float = 0.3, epsilon: float = 0.01, k: float | None = None,
                 radius: float = 0.0, direction_reference: str = 'link') -> None:
        super().__init__(prior, epsilon, k, radius, direction_reference)
        self.band_: float | None = None

    @staticmethod
    def direction_density(delta: np.ndarray) -> np.ndarray:
        """Sidewalk pedestrians walk alongside the road: parallel to the reference."""
        return parallel_direction_density(delta)

    def position_radius(self, features: CellFeatures) -> float | np.ndarray:
        """``radius`` if positive, else per cell from the measured walking band, m."""
        if self.radius is not None and self.radius > 0.0:
            self.band_ = None
            return self.radius
        self.band_ = measured_walking_band(features, self.direction_reference)
        width = np.maximum(features.road_width, 1e-3)
        band = 0.25 * width if self.band_ is None else self.band_
        return walking_band_radius(band, width)
