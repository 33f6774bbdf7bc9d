"""Fair held-out evaluation of velocity densities: time-block splits, damping, baselines, strata.

Protocol (issue 21, issue 17 item 4), the same for every method:

* **Split** (:func:`time_block_folds`): tracks sorted by start time are cut into five contiguous
  blocks; each fold trains on four and tests on the fifth. Walking groups have consecutive ids
  and overlap in time, so an every-k-th-track split puts one partner in training and the other
  in the test set (a leak); a time block keeps a group together (except at a block edge).
* **Points**: held-out tuples moving faster than :data:`MIN_SPEED` (0.3 m/s; slower "velocities"
  are dominated by position noise and have no meaningful direction).
* **Score**: log density per held-out Cartesian velocity (nats, per (m/s)^2), each method's
  density mixed with :data:`GLOBAL_WEIGHT` (1 %) of a global velocity histogram of the fold's
  training points (:class:`GlobalVelocityHistogram`, :func:`damped_logpdf`), so a zero density
  (an empty cell, a mode too sharp) costs the same for every method.
* **Tuning**: a baseline's settings are chosen on a validation split carved out of the training
  blocks (:func:`validation_split`: the latest quarter of the training tracks by start time),
  never on the test block, and it is then refitted on all training blocks.

Baselines: :class:`AxialMeanBaseline` (per-cell axial mean with circular variance, as a density)
and the per-cell histogram of :mod:`.activity_metrics`; CLiFF-map is in :mod:`.cliff_map`.
Positions in ``map`` (m), velocities m/s, angles rad. Never imports rclpy.
"""
from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy.special import i0e

from ..core.geometry import wrap_angle
from ..core.tracks import Track

__all__ = ['MIN_SPEED', 'GLOBAL_WEIGHT', 'time_block_folds', 'validation_split', 'moving_points',
           'GlobalVelocityHistogram', 'damped_logpdf', 'axial_concentration', 'AxialMeanBaseline',
           'tune_on_validation', 'cell_strata', 'signed_direction_error']

#: Held-out tuples slower than this (m/s) are not scored.
MIN_SPEED = 0.3
#: Share of the global velocity histogram mixed into every method's density.
GLOBAL_WEIGHT = 0.01


def time_block_folds(tracks: Sequence[Track], n_blocks: int = 5) -> list[tuple[list[Track], list[Track]]]:
    """``(train, test)`` per fold: tracks by start time in ``n_blocks`` contiguous blocks of (nearly)
    equal numbers of tracks; fold ``k`` tests on block ``k`` and trains on the others."""
    if n_blocks < 2 or len(tracks) < n_blocks:
        raise ValueError(f'need at least 2 blocks and one track per block ({len(tracks)} tracks, {n_blocks} blocks)')
    order = sorted(range(len(tracks)), key=lambda k: (float(tracks[k].t[0]), k))
    blocks = [[tracks[k] for k in block] for block in np.array_split(np.asarray(order), n_blocks)]
    return [([t for j, b in enumerate(blocks) if j != k for t in b], blocks[k]) for k in range(n_blocks)]


def validation_split(train: Sequence[Track], share: float = 0.25) -> tuple[list[Track], list[Track]]:
    """``(inner train, validation)``: the latest ``share`` of ``train`` by start time is the validation set."""
    order = sorted(range(len(train)), key=lambda k: (float(train[k].t[0]), k))
    n_val = max(1, int(round(share * len(train))))
    return [train[k] for k in order[:-n_val]], [train[k] for k in order[-n_val:]]


def moving_points(tracks: Iterable[Track], min_speed: float = MIN_SPEED) -> tuple[np.ndarray, np.ndarray]:
    """Positions (n, 2) and velocities (n, 2) of the tracks' tuples faster than ``min_speed`` (m/s)."""
    tracks = list(tracks)
    if not tracks:
        return np.zeros((0, 2)), np.zeros((0, 2))
    xy = np.concatenate([t.xy for t in tracks])
    v = np.concatenate([t.v for t in tracks])
    fast = np.hypot(v[:, 0], v[:, 1]) > min_speed
    return xy[fast], v[fast]


class GlobalVelocityHistogram:
    """Density (per (m/s)^2) of all training velocities in polar bins, add-one smoothed.

    ``n_directions`` equal direction bins; speed edges at ``n_speeds``-quantiles of the training
    speeds (so every speed bin holds data), the first at 0 and the last at twice the fastest.
    """

    def __init__(self, n_directions: int = 16, n_speeds: int = 8) -> None:
        self.n_directions = n_directions
        self.n_speeds = n_speeds

    def fit(self, v: np.ndarray) -> GlobalVelocityHistogram:
        v = np.asarray(v, dtype=np.float64).reshape(-1, 2)
        if len(v) == 0:
            raise ValueError('no velocity to build the global histogram from')
        speed = np.hypot(v[:, 0], v[:, 1])
        inner = np.quantile(speed, np.linspace(0, 1, self.n_speeds + 1)[1:-1])
        self.speed_edges_ = np.unique(np.r_[0.0, inner, 2.0 * speed.max() + 1e-9])
        counts = np.bincount(self._bins(v), minlength=self._n_bins()).astype(float) + 1.0
        dtheta = 2.0 * math.pi / self.n_directions
        ring = 0.5 * (self.speed_edges_[1:] ** 2 - self.speed_edges_[:-1] ** 2) * dtheta
        self.log_density_ = np.log(counts / counts.sum()) - np.log(np.tile(ring, self.n_directions))
        return self

    def _n_bins(self) -> int:
        return self.n_directions * (len(self.speed_edges_) - 1)

    def _bins(self, v: np.ndarray) -> np.ndarray:
        n_s = len(self.speed_edges_) - 1
        s = np.clip(np.searchsorted(self.speed_edges_, np.hypot(v[:, 0], v[:, 1]), side='right') - 1, 0, n_s - 1)
        d = np.floor((np.arctan2(v[:, 1], v[:, 0]) + math.pi) / (2 * math.pi / self.n_directions)).astype(np.int64)
        return np.clip(d, 0, self.n_directions - 1) * n_s + s

    def logpdf(self, v: np.ndarray) -> np.ndarray:
        """Log density of velocities ``v`` (n, 2)."""
        return self.log_density_[self._bins(np.asarray(v, dtype=np.float64).reshape(-1, 2))]


def damped_logpdf(method_logpdf: np.ndarray, global_logpdf: np.ndarray, weight: float = GLOBAL_WEIGHT) -> np.ndarray:
    """``log((1 - weight) p_method + weight p_global)``; ``method_logpdf`` may be ``-inf``."""
    return np.logaddexp(math.log1p(-weight) + np.asarray(method_logpdf, float),
                        math.log(weight) + np.asarray(global_logpdf, float))


def axial_concentration(r: np.ndarray) -> np.ndarray:
    """Maximum-likelihood von Mises concentration for mean resultant length ``r`` (Fisher 1993, A1 inverse)."""
    r = np.clip(np.asarray(r, dtype=np.float64), 0.0, 1.0 - 1e-9)
    low = 2 * r + r ** 3 + 5 * r ** 5 / 6
    mid = -0.4 + 1.39 * r + 0.43 / (1 - r)
    high = 1.0 / (r ** 3 - 4 * r ** 2 + 3 * r)
    return np.where(r < 0.53, low, np.where(r < 0.85, mid, high))


class AxialMeanBaseline:
    """Per-cell axial mean and circular variance of the direction, as a density.

    In each square cell of side ``cell_size`` (m): the doubled directions' mean resultant
    ``R_2 = |sum exp(2 i theta)| / (n + prior_count)`` (the prior count shrinks a cell of few
    samples towards "no preferred axis") gives the axis ``m`` and the circular variance
    ``1 - R_2``; the direction density is the axial von Mises
    ``exp(kappa cos 2(theta - m)) / (2 pi I0(kappa))`` with ``kappa`` the ML concentration for
    ``R_2`` (the same density for ``theta`` and ``theta + pi``). The speed is a Gaussian with the
    cell's mean and a variance shrunk to the global one by ``prior_count`` pseudo-samples. The
    Cartesian density is ``p(theta) p(s) / s``. Cells without training data hold no density.
    """

    def __init__(self, cell_size: float = 1.0, prior_count: float = 1.0) -> None:
        self.cell_size = cell_size
        self.prior_count = prior_count

    def _keys(self, xy: np.ndarray) -> np.ndarray:
        ij = np.floor(np.asarray(xy, dtype=np.float64) / self.cell_size).astype(np.int64)
        return ij[:, 0] * 1_000_003 + ij[:, 1]

    def fit(self, xy: np.ndarray, v: np.ndarray) -> AxialMeanBaseline:
        """Learn from velocities ``v`` (n, 2) at positions ``xy`` (n, 2)."""
        if not (self.cell_size > 0 and self.prior_count > 0):
            raise ValueError('cell_size and prior_count must be positive')
        v = np.asarray(v, dtype=np.float64)
        theta, speed = np.arctan2(v[:, 1], v[:, 0]), np.hypot(v[:, 0], v[:, 1])
        self.keys_, inverse = np.unique(self._keys(xy), return_inverse=True)
        inverse = inverse.reshape(-1)
        n = np.bincount(inverse, minlength=len(self.keys_)).astype(float)
        resultant = np.bincount(inverse, np.cos(2 * theta)) + 1j * np.bincount(inverse, np.sin(2 * theta))
        r2 = np.abs(resultant) / (n + self.prior_count)
        self.axis_ = 0.5 * np.angle(resultant)
        self.circular_variance_ = 1.0 - r2
        self.kappa_ = axial_concentration(r2)
        self.speed_mean_ = np.bincount(inverse, speed) / n
        global_var = float(np.var(speed)) if len(speed) > 1 else 0.1
        sq = np.bincount(inverse, (speed - self.speed_mean_[inverse]) ** 2)
        self.speed_var_ = (sq + self.prior_count * global_var) / (n + self.prior_count)
        self.n_ = n
        return self

    def cell_index(self, xy: np.ndarray) -> np.ndarray:
        """Index of the cell of each position among the fitted cells; -1 where it has no data."""
        keys = self._keys(xy)
        pos = np.minimum(np.searchsorted(self.keys_, keys), len(self.keys_) - 1)
        return np.where(self.keys_[pos] == keys, pos, -1)

    def logpdf(self, xy: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Log density per (m/s)^2 of velocities ``v`` at ``xy``; ``-inf`` in cells without data."""
        v = np.asarray(v, dtype=np.float64)
        cell = self.cell_index(xy)
        out = np.full(len(cell), -np.inf)
        k = cell[cell >= 0]
        theta = np.arctan2(v[cell >= 0, 1], v[cell >= 0, 0])
        speed = np.hypot(v[cell >= 0, 0], v[cell >= 0, 1])
        kappa = self.kappa_[k]
        log_dir = kappa * (np.cos(2 * (theta - self.axis_[k])) - 1.0) - np.log(2 * math.pi * i0e(kappa))
        log_speed = -0.5 * ((speed - self.speed_mean_[k]) ** 2 / self.speed_var_[k]
                            + np.log(2 * math.pi * self.speed_var_[k]))
        out[cell >= 0] = log_dir + log_speed - np.log(speed)
        return out

    def direction(self, xy: np.ndarray) -> np.ndarray:
        """The cell's axis (rad, an undirected line); NaN in cells without data."""
        cell = self.cell_index(xy)
        return np.where(cell >= 0, self.axis_[np.maximum(cell, 0)], np.nan)


def tune_on_validation(make: Callable[..., Any], grid: Mapping[str, Sequence[Any]], train: Sequence[Track],
                       min_speed: float = MIN_SPEED) -> tuple[dict[str, Any], Any]:
    """Choose the settings of ``make(**settings)`` (an estimator with ``fit(xy, v)`` and
    ``logpdf(xy, v)``) by the damped held-out likelihood on :func:`validation_split` of ``train``,
    then refit on all of ``train``. Returns ``(best settings, fitted estimator)``."""
    inner, validation = validation_split(train)
    xy_in, v_in = moving_points(inner, min_speed)
    xy_val, v_val = moving_points(validation, min_speed)
    glob = GlobalVelocityHistogram().fit(v_in).logpdf(v_val)
    best, best_score = None, -np.inf
    names = list(grid)
    for values in itertools.product(*(grid[name] for name in names)):
        settings = dict(zip(names, values))
        score = float(np.mean(damped_logpdf(make(**settings).fit(xy_in, v_in).logpdf(xy_val, v_val), glob)))
        if score > best_score:
            best, best_score = settings, score
    xy, v = moving_points(train, min_speed)
    return best, make(**best).fit(xy, v)


def cell_strata(train_xy: np.ndarray, train_v: np.ndarray, query_xy: np.ndarray, cell_size: float = 1.0,
                sparse_below: int = 25, dense_from: int = 100, one_way_share: float = 0.8) -> dict[str, np.ndarray]:
    """Masks of the query points by their cell's training data (method-independent).

    ``sparse``: fewer than ``sparse_below`` training points in the cell; ``dense``: at least
    ``dense_from``; ``one_way``: not sparse, and at least ``one_way_share`` of the cell's
    training velocities point to the same side of the cell's axial mean direction.
    """
    base = AxialMeanBaseline(cell_size=cell_size).fit(train_xy, train_v)
    cell = base.cell_index(query_xy)
    train_cell = base.cell_index(train_xy)
    along = np.cos(np.arctan2(train_v[:, 1], train_v[:, 0]) - base.axis_[train_cell]) > 0
    forward = np.bincount(train_cell, along.astype(float), minlength=len(base.keys_)) / np.maximum(base.n_, 1)
    n = np.where(cell >= 0, base.n_[np.maximum(cell, 0)], 0.0)
    share = np.where(cell >= 0, forward[np.maximum(cell, 0)], 0.5)
    return {'sparse': n < sparse_below, 'dense': n >= dense_from,
            'one_way': (n >= sparse_below) & (np.maximum(share, 1 - share) >= one_way_share)}


def signed_direction_error(predicted: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Absolute signed-direction error in degrees, [0, 180]; NaN where ``predicted`` is NaN."""
    return np.degrees(np.abs(wrap_angle(np.asarray(predicted, float) - np.asarray(observed, float))))
