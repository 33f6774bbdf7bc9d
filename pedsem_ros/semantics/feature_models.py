"""Naive Bayes feature models (paper Section IV-B), normalised as the method notes require.

Features of a cell (``F_ij``):

* ``F_pp`` – the path label from the MRF (bool);
* ``F_d``  – the pedestrian direction ``theta`` (rad), used through ``Delta``, the acute angle in
  [0, pi/2] between it and the nearest road link (both undirected lines);
* ``F_dv`` – the circular variance of that direction, in [0, 1];
* ``F_p``  – the unsigned distance to the road boundary (m); for crossing, the sum of the
  distances to the two nearest entrance/exit objects compared with the local road width.

Every density here is a proper density on its stated support (tests integrate them):

=================  ==============================================  ===========================
feature            class                                           non-class
=================  ==============================================  ===========================
path (binary)      P(PP) = 1 - eps                                 P(PP) = k
Delta, EE and CR   8 Delta / pi^2 on [0, pi/2] (paper: 4 Delta/pi)  2 / pi
Delta, SW          8 (pi/2 - Delta) / pi^2                         2 / pi
F_dv               2 (max - F) / (max - min)^2 on [min, max]       1 / (max - min)
F_p, EE and SW     2 (1 - F/r) / r on [0, r] (paper: 1 - F/r)      1 / max(w/2, r) on [0, max(w/2, r)]
CR position        N(d1 + d2 - w; 0, sigma)                        1 / span (flat)
=================  ==============================================  ===========================

Departures from the paper (docs/semantics.md): the two densities it leaves unnormalised are
normalised; the non-class position model is uniform on ``[0, max(w/2, r)]`` rather than
``[0, w/2]`` so that it covers the class model's support (otherwise a cell with
``w/2 < F_p < r`` would have a zero non-class likelihood and a posterior of 1 whatever its
other features say); and the crossing position model, which the paper only describes in words,
is a Gaussian on the excess ``d1 + d2 - w`` against a flat non-class density.

Posteriors are combined in log space (:func:`naive_bayes_posterior`).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from pedsem_ros.core.geometry import axial_angle_difference

__all__ = [
    'acute_angle', 'perpendicular_direction_density', 'parallel_direction_density',
    'uniform_direction_density', 'direction_variance_densities', 'boundary_position_density',
    'uniform_position_density', 'walking_band_radius', 'path_feature_likelihoods',
    'crossing_position_densities',
    'naive_bayes_posterior', 'CellFeatures', 'BoundaryCellClassifier',
]

_HALF_PI = 0.5 * math.pi


#: Acute angle between two undirected lines given by their angles (rad), in [0, pi/2].
acute_angle = axial_angle_difference


def _in_range(values: np.ndarray, low: float | np.ndarray, high: float | np.ndarray) -> np.ndarray:
    return (values >= low) & (values <= high)


def perpendicular_direction_density(delta: np.ndarray) -> np.ndarray:
    """``8 Delta / pi^2`` on [0, pi/2]: flow across the road (entrance/exit, crossing)."""
    delta = np.asarray(delta, dtype=np.float64)
    return np.where(_in_range(delta, 0.0, _HALF_PI), 8.0 * delta / math.pi**2, 0.0)


def parallel_direction_density(delta: np.ndarray) -> np.ndarray:
    """``8 (pi/2 - Delta) / pi^2`` on [0, pi/2]: flow along the road (sidewalk)."""
    delta = np.asarray(delta, dtype=np.float64)
    return np.where(_in_range(delta, 0.0, _HALF_PI), 8.0 * (_HALF_PI - delta) / math.pi**2, 0.0)


def uniform_direction_density(delta: np.ndarray) -> np.ndarray:
    """``2 / pi`` on [0, pi/2]: the non-class direction model."""
    delta = np.asarray(delta, dtype=np.float64)
    return np.where(_in_range(delta, 0.0, _HALF_PI), 2.0 / math.pi, 0.0)


def direction_variance_densities(variance: np.ndarray, v_min: float, v_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Class ``2 (max - F) / (max - min)^2`` and non-class ``1 / (max - min)`` on [min, max].

    ``v_min``/``v_max`` are the extremes over the map. If they coincide the feature carries no
    information and both densities are returned as 1 (likelihood ratio 1).
    """
    variance = np.asarray(variance, dtype=np.float64)
    span = float(v_max) - float(v_min)
    if not (span > 1e-12):
        ones = np.ones_like(variance)
        return ones, ones
    inside = _in_range(variance, v_min, v_max)
    class_density = np.where(inside, 2.0 * (v_max - variance) / span**2, 0.0)
    nonclass_density = np.where(inside, 1.0 / span, 0.0)
    return class_density, nonclass_density


def boundary_position_density(distance: np.ndarray, radius: float | np.ndarray) -> np.ndarray:
    """``2 (1 - F/r) / r`` on [0, r], 0 beyond: near the road boundary (entrance/exit, sidewalk).

    ``radius`` (m) is a scalar or a per-cell array of the shape of ``distance``.
    """
    radius = np.asarray(radius, dtype=np.float64)
    if not np.all(radius > 0.0):
        raise ValueError(f'radius must be positive, got {radius.min() if radius.size else radius!r}')
    distance = np.asarray(distance, dtype=np.float64)
    return np.where(_in_range(distance, 0.0, radius), 2.0 * (1.0 - distance / radius) / radius, 0.0)


def walking_band_radius(band: float | np.ndarray, road_width: np.ndarray) -> np.ndarray:
    """Radius ``r`` (m) of the boundary position model whose likelihood ratio is 1 at ``band``.

    The class density ``2 (1 - F/r) / r`` against the non-class ``1 / max(w/2, r)`` exceeds it for
    ``F < r (1 - r / (2 max(w/2, r)))``; this returns the ``r`` for which that limit is the
    measured outer edge ``band`` of the walking band (m) at the local road width ``w`` (m):
    ``r = (w - sqrt(w^2 - 4 w b)) / 2`` when ``4 b <= w`` (then ``r <= w/2``), else ``r = 2 b``.
    Both branches meet at ``b = w/4``. So cells inside the measured band are favoured by
    position and cells beyond it are not, whatever the road width.
    """
    band = np.asarray(band, dtype=np.float64)
    width = np.asarray(road_width, dtype=np.float64)
    if not np.all(band > 0.0):
        raise ValueError('the walking band must be positive')
    narrow = 4.0 * band <= width
    root = np.sqrt(np.maximum(width * width - 4.0 * width * band, 0.0))
    return np.where(narrow, 0.5 * (width - root), 2.0 * band)


def uniform_position_density(distance: np.ndarray, road_width: np.ndarray, radius: float | np.ndarray) -> np.ndarray:
    """Non-class position model: uniform on [0, max(w/2, r)] (m), ``w`` the local road width."""
    distance = np.asarray(distance, dtype=np.float64)
    support = np.maximum(0.5 * np.asarray(road_width, dtype=np.float64), radius)
    return np.where((distance >= 0.0) & (distance <= support), 1.0 / support, 0.0)


def path_feature_likelihoods(path: np.ndarray, epsilon: float, k: float) -> tuple[np.ndarray, np.ndarray]:
    """``p(F_pp | C)`` and ``p(F_pp | non-C)``: 1 - eps / eps and k / 1 - k for PP / non-PP."""
    if not (0.0 < epsilon < 1.0 and 0.0 < k < 1.0):
        raise ValueError(f'epsilon and k must lie in (0, 1), got {epsilon!r} and {k!r}')
    path = np.asarray(path, dtype=bool)
    return np.where(path, 1.0 - epsilon, epsilon), np.where(path, k, 1.0 - k)


def crossing_position_densities(distance_sum: np.ndarray, expected_sum: np.ndarray, sigma: float | np.ndarray,
                                span: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Crossing position: class ``N(d1 + d2 - s; 0, sigma)``, non-class flat ``1 / span`` (m^-1).

    ``expected_sum`` ``s`` is the distance sum expected on a crossing (the paper: the local road
    width; :class:`~pedsem_ros.semantics.crossing.CrossingClassifier` takes the width less the
    two objects' measured offsets inside the road). ``sigma`` and ``span`` (m) are scalars or
    per-cell arrays.
    """
    sigma = np.asarray(sigma, dtype=np.float64)
    span = np.asarray(span, dtype=np.float64)
    if not (np.all(sigma > 0.0) and np.all(span > 0.0)):
        raise ValueError(f'sigma and span must be positive, got {sigma!r} and {span!r}')
    excess = np.asarray(distance_sum, dtype=np.float64) - np.asarray(expected_sum, dtype=np.float64)
    class_density = np.exp(-0.5 * (excess / sigma) ** 2) / (math.sqrt(2.0 * math.pi) * sigma)
    return class_density, np.broadcast_to(1.0 / span, class_density.shape).copy()


def naive_bayes_posterior(prior: float, class_likelihoods: list[np.ndarray],
                          nonclass_likelihoods: list[np.ndarray]) -> np.ndarray:
    """``p(C | F) = p(C) prod p(F_i|C) / Z`` in log space.

    Where the class likelihood is zero the posterior is 0 (even if the non-class one is zero
    too: the class is impossible there); where only the non-class one is zero it is 1.
    """
    if not (0.0 < prior < 1.0):
        raise ValueError(f'class prior must lie in (0, 1), got {prior!r}')
    with np.errstate(divide='ignore'):
        log_class = math.log(prior) + sum(np.log(np.asarray(f, dtype=np.float64)) for f in class_likelihoods)
        log_other = math.log(1.0 - prior) + sum(np.log(np.asarray(f, dtype=np.float64)) for f in nonclass_likelihoods)
    log_class = np.asarray(log_class, dtype=np.float64)
    log_other = np.broadcast_to(np.asarray(log_other, dtype=np.float64), log_class.shape)
    with np.errstate(invalid='ignore'):
        posterior = np.exp(log_class - np.logaddexp(log_class, log_other))
    return np.where(np.isneginf(log_class), 0.0, np.nan_to_num(posterior, nan=0.0))


@dataclasses.dataclass
class CellFeatures:
    """The features of every cell, ``(height, width)`` arrays on the map geometry.

    ``valid`` marks the cells where the classifiers run (the activity model observed them and
    every feature is finite); elsewhere the refined layers are unknown.
    """

    path: np.ndarray                # bool, F_pp
    delta: np.ndarray               # rad in [0, pi/2], acute angle to the nearest road link
    delta_boundary: np.ndarray      # rad in [0, pi/2], acute angle to the nearest road boundary
    direction_variance: np.ndarray  # [0, 1], F_dv
    boundary_distance: np.ndarray   # m, F_p
    road_width: np.ndarray          # m
    valid: np.ndarray               # bool
    path_ratio: float               # extracted path area / road surface area

    @classmethod
    def build(cls, path: np.ndarray, direction: np.ndarray, direction_variance: np.ndarray,
              observed: np.ndarray, road_direction: np.ndarray, boundary_distance: np.ndarray,
              road_width: np.ndarray, road: np.ndarray,
              boundary_direction: np.ndarray | None = None) -> CellFeatures:
        """Assemble the features from the path labels, activity layers and road prior arrays.

        ``boundary_direction`` defaults to ``road_direction`` (then both angles coincide).
        """
        direction = np.asarray(direction, dtype=np.float64)
        variance = np.asarray(direction_variance, dtype=np.float64)
        valid = (np.asarray(observed) > 0.5) & np.isfinite(direction) & np.isfinite(variance)
        road_cells = int(np.count_nonzero(road))
        ratio = float(np.count_nonzero(path)) / road_cells if road_cells else 0.0
        boundary_direction = road_direction if boundary_direction is None else boundary_direction
        return cls(path=np.asarray(path, dtype=bool),
                   delta=acute_angle(np.nan_to_num(direction), road_direction),
                   delta_boundary=acute_angle(np.nan_to_num(direction), boundary_direction),
                   direction_variance=np.clip(np.nan_to_num(variance, nan=1.0), 0.0, 1.0),
                   boundary_distance=np.asarray(boundary_distance, dtype=np.float64),
                   road_width=np.asarray(road_width, dtype=np.float64),
                   valid=valid, path_ratio=ratio)

    def angle(self, reference: str) -> np.ndarray:
        """``Delta`` against the nearest road ``'link'`` or the nearest road ``'boundary'``."""
        if reference == 'link':
            return self.delta
        if reference == 'boundary':
            return self.delta_boundary
        raise ValueError(f"direction reference must be 'link' or 'boundary', got {reference!r}")

    def variance_range(self) -> tuple[float, float]:
        """Extremes of ``F_dv`` over the valid cells (the map's min and max)."""
        values = self.direction_variance[self.valid]
        if values.size == 0:
            return 0.0, 0.0
        return float(values.min()), float(values.max())

    def path_k(self, k: float | None, epsilon: float) -> float:
        """``k`` for the path feature: the given value, or the path / road area ratio clipped to (eps, 1-eps)."""
        value = self.path_ratio if k is None or k <= 0.0 else float(k)
        return float(np.clip(value, epsilon, 1.0 - epsilon))


class BoundaryCellClassifier:
    """Naive Bayes ``p(C | F_pp, F_d, F_dv, F_p)`` for a class of path cells near the road boundary.

    The entrance/exit and sidewalk classifiers share every feature model but the direction:
    subclasses set :meth:`direction_density` (perpendicular or parallel to the reference).

    Args:
        prior: class prior ``p(C)``.
        epsilon: ``p(non-PP | C)``.
        k: ``p(PP | non-C)``; ``None`` or <= 0 uses the extracted path area / road area.
        radius: distance from the road boundary within which class cells lie, m.
        direction_reference: ``'boundary'`` (angle to the nearest road boundary, which follows
            corners) or ``'link'`` (the paper: angle to the nearest road link).
    """

    def __init__(self, prior: float, epsilon: float = 0.01, k: float | None = None, radius: float = 2.0,
                 direction_reference: str = 'link') -> None:
        self.prior = prior
        self.epsilon = epsilon
        self.k = k
        self.radius = radius
        self.direction_reference = direction_reference

    @staticmethod
    def direction_density(delta: np.ndarray) -> np.ndarray:
        """``p(F_d | C)`` of the acute angle to the reference (rad)."""
        raise NotImplementedError

    def position_radius(self, features: CellFeatures) -> float | np.ndarray:
        """Radius of the boundary position model, m (scalar or per cell): ``radius`` here."""
        return self.radius

    def posterior(self, features: CellFeatures) -> np.ndarray:
        """``p(C | F)`` per cell, NaN where the features are not valid."""
        k = features.path_k(self.k, self.epsilon)
        pp_class, pp_other = path_feature_likelihoods(features.path, self.epsilon, k)
        v_min, v_max = features.variance_range()
        dv_class, dv_other = direction_variance_densities(features.direction_variance, v_min, v_max)
        delta = features.angle(self.direction_reference)
        radius = self.position_radius(features)
        posterior = naive_bayes_posterior(
            self.prior,
            [pp_class, self.direction_density(delta), dv_class,
             boundary_position_density(features.boundary_distance, radius)],
            [pp_other, uniform_direction_density(delta), dv_other,
             uniform_position_density(features.boundary_distance, features.road_width, radius)])
        return np.where(features.valid, posterior, np.nan)
