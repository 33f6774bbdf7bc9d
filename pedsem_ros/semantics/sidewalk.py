"""Sidewalk (paper Section IV-B.4): naive Bayes per cell, then the MRF for a coherent layer.

A sidewalk is where pedestrians walk alongside the road: on the path, near the road boundary
(unsigned distance within ``radius``), direction parallel to the nearest road link, low
direction variance. As for crossing, the posterior is smoothed by the binary MRF and small
fragments can optionally be removed (off by default: the paper keeps the disconnected pieces,
which do have the sidewalk property, and only mentions filtering them to find sidewalk objects).
"""
from __future__ import annotations

import numpy as np

from pedsem_ros.semantics.feature_models import BoundaryCellClassifier, parallel_direction_density

__all__ = ['SidewalkClassifier']


class SidewalkClassifier(BoundaryCellClassifier):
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
        super().__init__(prior, epsilon, k, radius, direction_reference)

    @staticmethod
    def direction_density(delta: np.ndarray) -> np.ndarray:
        """Sidewalk pedestrians walk alongside the road: parallel to the reference."""
        return parallel_direction_density(delta)
