"""Crossing (paper Section IV-B.3): naive Bayes per cell, then the MRF for a coherent layer.

A crossing is where pedestrians move across the road: on the path, direction perpendicular to
the nearest road link, low direction variance, and, from the position view, the sum of the
distances to its two nearest entrance/exit objects close to what a crossing between them would
measure (a crossing joins an EE object on each side). The posterior is smoothed by the binary
MRF (:func:`pedsem_ros.semantics.mrf.smooth_probability`) and, optionally, fragments smaller
than a size are removed (the paper's step from 80.3 % to 100 % accuracy; off by default).

**Position model against the local road geometry.** On a straight crossing between objects
``a`` and ``b`` the distance sum ``d1 + d2`` is the distance between them, which is the local
road width ``w`` less how far each object sits inside the road surface. So the expected sum is
``s = w - o_a - o_b`` with ``o`` each object's *measured* signed offset from the road boundary
(positive inside the road, negative outside: :func:`object_road_offsets`), not a fixed campus
offset. By default (``sigma <= 0``) the spread of the excess ``d1 + d2 - s`` comes from the two
objects' own measured spreads: a crossing of half-width ``h`` (along the kerb) meets each kerb
in an EE object whose cells spread uniformly over ``2 h``, so ``h = sqrt(3) sigma_obj`` with
``sigma_obj`` the standard deviation of its cells along its major axis; a cell of the crossing
has an excess between 0 (on the line between the objects) and about ``h`` (at a corner), which
puts ``h`` at two standard deviations of the excess: ``sigma = h / 2``, averaged over the two
objects, plus the quantisation of positions to cell centres:
``sigma^2 = 3/8 (sigma_a^2 + sigma_b^2) + res^2 / 6``. The non-class density of the
excess is flat over ``span``, by default (``span <= 0``) twice the local road width: a cell that
is not on a crossing has an excess anywhere between about minus and plus a road width.

**Which two objects.** The paper takes the two *nearest* objects of each cell. Where objects are
few and large, or a crossing ends near a junction, the two nearest are often not the two ends of
the crossing the cell lies on (on the real SDD scene they rarely are). By default
(``pairing='across'``) the pair is chosen among the objects that face each other *across the
road*: the straight segment between them runs mostly over road surface (at least half of it),
passes the middle of the road (a chord along one kerb of a bend does not) and is at most twice
the widest road it crosses long (a crossing at up to 60 degrees from the perpendicular). For each cell the pair with the smallest excess ``d1 + d2 - L`` (``L`` the
objects' distance, the measured length of that crossing) is taken, and the expected sum is ``L``.
A map with no such pair falls back to the two nearest objects.
``pairing='nearest'`` is the paper's rule throughout.

With fewer than two EE objects no cell can satisfy the position model, and the crossing
probability is 0 on every valid cell.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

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

__all__ = ['CrossingClassifier', 'two_nearest_distance_sum', 'two_nearest_objects', 'object_road_offsets',
           'crossing_pairs', 'best_crossing_pair']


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
    return np.asarray(two.sum(axis=0))


def two_nearest_objects(points: np.ndarray, objects: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distances (m) to and indices of the two nearest of ``(k, 2)`` objects, for ``(n, 2)`` points.

    Returns ``(distance_sum, nearest, second)``; needs at least two objects.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    objects = np.asarray(objects, dtype=np.float64).reshape(-1, 2)
    if objects.shape[0] < 2:
        raise ValueError(f'two nearest objects need at least two objects, got {objects.shape[0]}')
    distance, index = cKDTree(objects).query(points, k=2)
    return distance.sum(axis=1), index[:, 0], index[:, 1]


def object_road_offsets(positions: np.ndarray, geometry: GridGeometry, road: np.ndarray,
                        boundary_distance: np.ndarray) -> np.ndarray:
    """Signed distance (m) of each ``(k, 2)`` object position from the road boundary: positive
    inside the road surface, negative outside, 0 off the map."""
    positions = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    rows, cols = geometry.world_to_cell(positions[:, 0], positions[:, 1])
    inside = geometry.in_bounds(rows, cols)
    offsets = np.zeros(positions.shape[0])
    r, c = rows[inside], cols[inside]
    offsets[inside] = np.where(np.asarray(road)[r, c], 1.0, -1.0) * np.asarray(boundary_distance)[r, c]
    return offsets


def crossing_pairs(objects: np.ndarray, geometry: GridGeometry, road: np.ndarray,
                   road_width: np.ndarray, boundary_distance: np.ndarray) -> np.ndarray:
    """Pairs ``(m, 2)`` of indices of ``(k, 2)`` objects (``map``, m) that face each other across
    the road: the segment between them lies at least half on road cells, passes the middle of the
    road (a cell at least 0.4 of the local width from the boundary: a chord along one kerb does
    not) and is at most twice as long as the widest road width (m) on it (module docstring)."""
    objects = np.asarray(objects, dtype=np.float64).reshape(-1, 2)
    road = np.asarray(road, dtype=bool)
    pairs = []
    for i in range(objects.shape[0]):
        for j in range(i + 1, objects.shape[0]):
            length = float(np.hypot(*(objects[j] - objects[i])))
            n = max(2, int(np.ceil(length / geometry.resolution)) + 1)
            t = np.linspace(0.0, 1.0, n)[:, None]
            samples = objects[i] + t * (objects[j] - objects[i])
            rows, cols = geometry.world_to_cell(samples[:, 0], samples[:, 1])
            inside = geometry.in_bounds(rows, cols)
            on_road = np.zeros(n, dtype=bool)
            on_road[inside] = road[rows[inside], cols[inside]]
            if on_road.mean() < 0.5:
                continue
            r, c = rows[inside][on_road[inside]], cols[inside][on_road[inside]]
            widths = np.asarray(road_width)[r, c]
            middle = np.asarray(boundary_distance)[r, c] >= 0.4 * widths
            finite = np.isfinite(widths)
            if finite.any() and middle.any() and length <= 2.0 * float(widths[finite].max()):
                pairs.append((i, j))
    return np.array(pairs, dtype=np.intp).reshape(-1, 2)


def best_crossing_pair(points: np.ndarray, objects: np.ndarray, pairs: np.ndarray,
                       chunk: int = 20_000) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For ``(n, 2)`` points, the pair of ``pairs`` with the smallest excess ``d1 + d2 - L``.

    Returns ``(distance_sum, length, pair_index)`` per point (m, m, index into ``pairs``); needs
    at least one pair.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    objects = np.asarray(objects, dtype=np.float64).reshape(-1, 2)
    a, b = objects[pairs[:, 0]], objects[pairs[:, 1]]
    lengths = np.hypot(*(b - a).T)
    best = np.empty(points.shape[0], dtype=np.intp)
    total = np.empty(points.shape[0])
    for start in range(0, points.shape[0], chunk):
        p = points[start:start + chunk, None, :]
        sums = np.hypot(*(p - a[None]).transpose(2, 0, 1)) + np.hypot(*(p - b[None]).transpose(2, 0, 1))
        k = np.argmin(sums - lengths[None, :], axis=1)
        best[start:start + chunk] = k
        total[start:start + chunk] = sums[np.arange(k.size), k]
    return total, lengths[best], best


class CrossingClassifier:
    """Naive Bayes ``p(CR | F_pp, F_d, F_dv, F_p)``; ``F_p`` = distance sum to the two nearest EE objects.

    Args:
        prior: class prior ``p(CR)``.
        epsilon: ``p(non-PP | CR)``.
        k: ``p(PP | non-CR)``; ``None`` or <= 0 uses the extracted path area / road area.
        sigma: standard deviation of ``d1 + d2 - s`` on a crossing, m; ``<= 0``: from the two
            objects' measured spreads (module docstring).
        span: the non-class density of that excess is ``1 / span``, m; ``<= 0``: twice the local
            road width.
        pairing: ``'across'`` (the objects facing each other across the road, module docstring)
            or ``'nearest'`` (the paper's two nearest objects).
    """

    def __init__(self, prior: float = 0.1, epsilon: float = 0.01, k: float | None = None,
                 sigma: float = 0.0, span: float = 0.0, pairing: str = 'across') -> None:
        if pairing not in ('across', 'nearest'):
            raise ValueError(f"pairing must be 'across' or 'nearest', got {pairing!r}")
        self.prior = prior
        self.epsilon = epsilon
        self.k = k
        self.sigma = sigma
        self.span = span
        self.pairing = pairing

    def posterior(self, features: CellFeatures, geometry: GridGeometry, ee_positions: np.ndarray,
                  ee_offsets: np.ndarray | None = None, ee_spreads: np.ndarray | None = None,
                  road: np.ndarray | None = None) -> np.ndarray:
        """``p(CR | F)`` per cell (NaN where the features are not valid).

        Args:
            features: the cell features.
            geometry: the map geometry.
            ee_positions: ``(k, 2)`` entrance/exit object positions in ``map``, m.
            ee_offsets: ``(k,)`` each object's signed offset inside the road surface, m
                (:func:`object_road_offsets`); ``None``: 0, the paper's plain road width.
            ee_spreads: ``(k,)`` each object's position standard deviation along its major
                axis, m (used when ``sigma <= 0``); ``None``: 0, only the cell quantisation.
            road: the road surface (bool grid), needed by ``pairing='across'``; ``None``: the
                two nearest objects.
        """
        out = np.full(geometry.shape, np.nan)
        valid = features.valid
        if not valid.any():
            return out
        ee_positions = np.asarray(ee_positions, dtype=np.float64).reshape(-1, 2)
        n_objects = ee_positions.shape[0]
        if n_objects < 2:
            out[valid] = 0.0
            return out
        offsets = np.zeros(n_objects) if ee_offsets is None else np.asarray(ee_offsets, dtype=np.float64)
        spreads = np.zeros(n_objects) if ee_spreads is None else np.asarray(ee_spreads, dtype=np.float64)
        if offsets.shape != (n_objects,) or spreads.shape != (n_objects,):
            raise ValueError(f'ee_offsets and ee_spreads need one value per object ({n_objects})')
        rows, cols = np.nonzero(valid)
        x, y = geometry.cell_to_world(rows, cols)
        points = np.column_stack([x, y])
        width = features.road_width[valid].astype(np.float64)
        res = geometry.resolution
        pairs = (crossing_pairs(ee_positions, geometry, road, features.road_width, features.boundary_distance)
                 if self.pairing == 'across' and road is not None else np.zeros((0, 2), dtype=np.intp))
        self.pairs_ = pairs
        if pairs.shape[0]:      # the pair across the road that best explains each cell
            distance_sum, length, best = best_crossing_pair(points, ee_positions, pairs)
            expected = np.maximum(length, res)
            first, second = pairs[best, 0], pairs[best, 1]
        else:                   # the paper's two nearest objects
            distance_sum, first, second = two_nearest_objects(points, ee_positions)
            expected = np.maximum(width - offsets[first] - offsets[second], res)
        if self.sigma is not None and self.sigma > 0.0:
            sigma = np.float64(self.sigma)
        else:
            sigma = np.sqrt(0.375 * (spreads[first] ** 2 + spreads[second] ** 2) + res * res / 6.0)
        span = np.float64(self.span) if self.span is not None and self.span > 0.0 else np.maximum(2.0 * width, res)
        k = features.path_k(self.k, self.epsilon)
        pp_class, pp_other = path_feature_likelihoods(features.path[valid], self.epsilon, k)
        v_min, v_max = features.variance_range()
        dv_class, dv_other = direction_variance_densities(features.direction_variance[valid], v_min, v_max)
        pos_class, pos_other = crossing_position_densities(distance_sum, expected, sigma, span)
        delta = features.delta[valid]
        out[valid] = naive_bayes_posterior(
            self.prior,
            [pp_class, perpendicular_direction_density(delta), dv_class, pos_class],
            [pp_other, uniform_direction_density(delta), dv_other, pos_other])
        return out
