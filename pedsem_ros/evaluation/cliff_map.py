"""CLiFF-map (Kucner et al., "Enabling flow awareness for mobile robots in partially observable
environments", RA-L 2017), implemented from the paper as a peer of the activity model.

A map of dynamics on a regular lattice of locations (the authors' settings: 1 m spacing, samples
within a 1 m radius). At each location the velocities ``(theta, s)`` (direction in rad, speed in
m/s) of the samples in range are modelled by a *semi-wrapped* Gaussian mixture: direction wrapped
on the circle, speed linear,

    p(theta, s) = sum_j pi_j sum_k N((theta + 2 pi k, s); mu_j, Sigma_j),  k = -K..K,

with full 2 x 2 covariances. The number of components and their initial means come from mean
shift over the samples (Gaussian kernel, direction differences wrapped); expectation
maximisation (the wraps ``k`` are latent too) then fits weights, means and covariances.

Choices the paper leaves open, stated here:

* Mean-shift bandwidths ``(h_theta, h_s)``: the pooled robust spread of the data about each
  location's own flow (1.4826 x the median absolute deviation of the direction from the
  location's axial mean, and of the speed from the location's median), derived from the data.
  A kernel as wide as one flow's own spread keeps each flow one mode (a narrower one, e.g.
  Scott's rule, splits a flow of a few hundred samples into spurious modes).
* Modes closer than one bandwidth (in bandwidth units) are merged; a mode needs two samples.
* Locations with fewer than ``min_samples`` samples hold no model. The density at a query point is
  that of the nearest location; where it holds no model the density is 0 (the evaluation mixes a
  global histogram into every method, which handles such points for all of them alike).
* ``reg_covar`` is added to the covariances' diagonal as in scikit-learn's ``GaussianMixture``
  (a numerical floor, not a fitted value).

Densities are returned per (m/s)^2 of the Cartesian velocity (``p(theta, s) / s``) so that they
compare with the other methods of :mod:`.heldout`. Positions in ``map`` (m). Pure numpy/scipy.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ..core.geometry import wrap_angle

__all__ = ['CliffMapError', 'CliffMap', 'mean_shift_modes', 'fit_semi_wrapped_mixture', 'semi_wrapped_logpdf']

_LOG_2PI = math.log(2.0 * math.pi)


class CliffMapError(ValueError):
    """Bad input or settings of the CLiFF-map."""


def mean_shift_modes(theta: np.ndarray, speed: np.ndarray, bandwidth: tuple[float, float],
                     max_iter: int = 100, tol: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """Modes ``(m, 2)`` = (direction rad, speed m/s) of the samples by Gaussian-kernel mean shift,
    and the label of the mode each sample converged to (``-1`` for modes with a single sample)."""
    h_t, h_s = bandwidth
    points = np.column_stack([theta, speed]).astype(np.float64)
    for _ in range(max_iter):
        dt = wrap_angle(theta[None, :] - points[:, 0][:, None]) / h_t
        ds = (speed[None, :] - points[:, 1][:, None]) / h_s
        w = np.exp(-0.5 * (dt * dt + ds * ds))
        total = w.sum(axis=1)
        shift_t = (w * dt).sum(axis=1) / total * h_t
        new_s = (w @ speed) / total
        moved = np.max(np.abs(shift_t) / h_t + np.abs(new_s - points[:, 1]) / h_s)
        points[:, 0] = wrap_angle(points[:, 0] + shift_t)
        points[:, 1] = new_s
        if moved < tol:
            break
    modes: list[np.ndarray] = []
    labels = np.full(len(points), -1, dtype=np.int64)
    while np.any(labels < 0):
        first = points[int(np.flatnonzero(labels < 0)[0])]
        near = (wrap_angle(points[:, 0] - first[0]) / h_t) ** 2 + ((points[:, 1] - first[1]) / h_s) ** 2 < 1.0
        labels[near & (labels < 0)] = len(modes)
        modes.append(first)
    counts = np.bincount(labels, minlength=len(modes))
    keep = np.flatnonzero(counts >= 2)
    if keep.size == 0:
        keep = np.array([int(np.argmax(counts))])
    remap = np.full(len(modes), -1)
    remap[keep] = np.arange(keep.size)
    return np.asarray(modes)[keep], remap[labels]


def semi_wrapped_logpdf(theta: np.ndarray, speed: np.ndarray, weights: np.ndarray, means: np.ndarray,
                        covs: np.ndarray, wraps: int = 2) -> np.ndarray:
    """Log density of ``(theta, speed)`` (n,) under the semi-wrapped mixture (per rad * m/s)."""
    theta = np.asarray(theta, dtype=np.float64)
    speed = np.asarray(speed, dtype=np.float64)
    return _logsumexp_rows(_component_log_terms(theta, speed, weights, means, covs, wraps))


def _logsumexp_rows(a: np.ndarray) -> np.ndarray:
    a = a.reshape(a.shape[0], -1)
    top = np.max(a, axis=1)
    safe = np.where(np.isfinite(top), top, 0.0)
    return safe + np.log(np.sum(np.exp(a - safe[:, None]), axis=1))


def _component_log_terms(theta: np.ndarray, speed: np.ndarray, weights: np.ndarray, means: np.ndarray,
                         covs: np.ndarray, wraps: int) -> np.ndarray:
    """``log pi_j + log N((theta + 2 pi k, s); mu_j, Sigma_j)``, shape (n, components, 2K + 1)."""
    return _per_point_terms(theta, speed, weights[None], means[None], covs[None], wraps)


def fit_semi_wrapped_mixture(theta: np.ndarray, speed: np.ndarray, init_means: np.ndarray,
                             init_labels: np.ndarray, reg_covar: float = 1e-3, wraps: int = 2,
                             max_iter: int = 100, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """EM of a semi-wrapped Gaussian mixture from mean-shift modes: ``(weights, means, covs)``."""
    n, m = len(theta), len(init_means)
    means = np.asarray(init_means, dtype=np.float64).copy()
    weights = np.full(m, 1.0 / m)
    covs = np.empty((m, 2, 2))
    for j in range(m):
        members = init_labels == j
        if members.sum() >= 2:
            d = np.column_stack([wrap_angle(theta[members] - means[j, 0]), speed[members] - means[j, 1]])
            covs[j] = d.T @ d / members.sum()
            weights[j] = members.sum()
        else:
            covs[j] = np.diag([np.var(theta) + 1.0, np.var(speed) + 1.0])
            weights[j] = 1.0
    weights /= weights.sum()
    covs += reg_covar * np.eye(2)
    shifts = 2.0 * math.pi * np.arange(-wraps, wraps + 1)
    previous = -np.inf
    for _ in range(max_iter):
        terms = _component_log_terms(theta, speed, weights, means, covs, wraps)   # (n, m, k)
        log_norm = _logsumexp_rows(terms)
        resp = np.exp(terms - log_norm[:, None, None])
        total = resp.sum(axis=(0, 2))
        alive = total > 1e-9
        if not np.all(alive):
            weights, means, covs = weights[alive], means[alive], covs[alive]
            continue
        weights = total / n
        unwrapped = theta[:, None, None] + shifts[None, None, :]                  # (n, 1, k)
        mu_t = np.einsum('njk,njk->j', resp, np.broadcast_to(unwrapped, resp.shape)) / total
        mu_s = np.einsum('njk,n->j', resp, speed) / total
        dt = unwrapped - mu_t[None, :, None]
        ds = (speed[:, None] - mu_s[None, :])[:, :, None]
        covs = np.empty((len(weights), 2, 2))
        covs[:, 0, 0] = np.einsum('njk,njk->j', resp, dt * dt) / total + reg_covar
        covs[:, 1, 1] = np.einsum('njk,njk->j', resp, np.broadcast_to(ds * ds, resp.shape)) / total + reg_covar
        covs[:, 0, 1] = covs[:, 1, 0] = np.einsum('njk,njk->j', resp, dt * ds) / total
        means = np.column_stack([wrap_angle(mu_t), mu_s])
        mean_ll = float(np.mean(log_norm))
        if mean_ll - previous < tol:
            break
        previous = mean_ll
    return weights, means, covs


class CliffMap:
    """CLiFF-map on a lattice of locations (module docstring); scikit-learn style.

    Args:
        grid_spacing: spacing of the locations (m); the authors use 1 m.
        radius: samples within this distance of a location are its data (m); the authors use 1 m.
        min_samples: fewest samples for a location to hold a model.
        bandwidth: mean-shift bandwidths ``(rad, m/s)``; None derives them from the data.
        reg_covar: added to the covariances' diagonal (rad^2, (m/s)^2).
        wraps: ``K``, the wraps of the direction summed in the density.
        max_iter, tol: EM iteration cap and tolerance (nats per sample).

    Attributes set by :meth:`fit`: ``locations_`` (m, 2) in ``map``, ``n_samples_`` (m,),
    ``weights_``/``means_``/``covs_`` (m, c_max, ...; zero weight pads unused components),
    ``n_components_`` (m,), ``bandwidth_``, ``origin_``.
    """

    def __init__(self, grid_spacing: float = 1.0, radius: float = 1.0, min_samples: int = 3,
                 bandwidth: tuple[float, float] | None = None, reg_covar: float = 1e-3, wraps: int = 2,
                 max_iter: int = 100, tol: float = 1e-6) -> None:
        self.grid_spacing = grid_spacing
        self.radius = radius
        self.min_samples = min_samples
        self.bandwidth = bandwidth
        self.reg_covar = reg_covar
        self.wraps = wraps
        self.max_iter = max_iter
        self.tol = tol

    def _check(self, xy: np.ndarray, v: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        xy = np.asarray(xy, dtype=np.float64)
        if xy.ndim != 2 or xy.shape[1] != 2:
            raise CliffMapError(f'positions must have shape (n, 2), got {xy.shape}')
        if v is not None:
            v = np.asarray(v, dtype=np.float64)
            if v.shape != xy.shape:
                raise CliffMapError(f'velocities {v.shape} and positions {xy.shape} differ in shape')
        return xy, v

    def fit(self, xy: np.ndarray, v: np.ndarray) -> CliffMap:
        """Learn from velocities ``v`` (n, 2, m/s) observed at positions ``xy`` (n, 2, m)."""
        xy, v = self._check(xy, v)
        if not (self.grid_spacing > 0 and self.radius > 0 and self.min_samples >= 1):
            raise CliffMapError('grid_spacing and radius must be positive and min_samples at least 1')
        if len(xy) < self.min_samples:
            raise CliffMapError(f'{len(xy)} samples: fewer than min_samples={self.min_samples}')
        theta, speed = np.arctan2(v[:, 1], v[:, 0]), np.hypot(v[:, 0], v[:, 1])
        self.origin_ = np.floor(xy.min(axis=0) / self.grid_spacing) * self.grid_spacing
        top = np.ceil((xy.max(axis=0) - self.origin_) / self.grid_spacing).astype(int)
        gx, gy = np.meshgrid(np.arange(top[0] + 1), np.arange(top[1] + 1), indexing='ij')
        lattice = self.origin_ + self.grid_spacing * np.column_stack([gx.ravel(), gy.ravel()])
        members = cKDTree(xy).query_ball_point(lattice, self.radius)
        held = [k for k, idx in enumerate(members) if len(idx) >= self.min_samples]
        self._lattice_shape = (top[0] + 1, top[1] + 1)
        self._location_of_node = np.full(len(lattice), -1)
        self._location_of_node[held] = np.arange(len(held))
        self.locations_ = lattice[held]
        groups = [np.asarray(members[k]) for k in held]
        self.n_samples_ = np.array([len(g) for g in groups])
        self.bandwidth_ = tuple(self.bandwidth) if self.bandwidth is not None else self._data_bandwidth(theta, speed, groups)
        fitted = []
        for idx in groups:
            t, s = theta[idx], speed[idx]
            modes, labels = mean_shift_modes(t, s, self.bandwidth_)
            fitted.append(fit_semi_wrapped_mixture(t, s, modes, labels, self.reg_covar, self.wraps,
                                                   self.max_iter, self.tol))
        c_max = max((len(w) for w, _, _ in fitted), default=1)
        m = len(fitted)
        self.weights_ = np.zeros((m, c_max))
        self.means_ = np.zeros((m, c_max, 2))
        self.covs_ = np.tile(np.eye(2), (m, c_max, 1, 1))
        self.n_components_ = np.zeros(m, dtype=np.int64)
        for k, (w, mu, cov) in enumerate(fitted):
            self.weights_[k, :len(w)], self.means_[k, :len(w)], self.covs_[k, :len(w)] = w, mu, cov
            self.n_components_[k] = len(w)
        return self

    def _data_bandwidth(self, theta: np.ndarray, speed: np.ndarray, groups: list[np.ndarray]) -> tuple[float, float]:
        """The pooled robust spread about each location's own flow (module docstring)."""
        if not groups:
            return (0.5, 0.25)
        dev_t, dev_s = [], []
        for idx in groups:
            axis = 0.5 * np.angle(np.mean(np.exp(2j * theta[idx])))
            dev_t.append(0.5 * wrap_angle(2.0 * (theta[idx] - axis)))
            dev_s.append(speed[idx] - np.median(speed[idx]))
        mad = 1.4826
        sigma_t = mad * float(np.median(np.abs(np.concatenate(dev_t))))
        sigma_s = mad * float(np.median(np.abs(np.concatenate(dev_s))))
        return (max(sigma_t, 1e-3), max(sigma_s, 1e-3))

    def location_index(self, xy: np.ndarray) -> np.ndarray:
        """Index (into ``locations_``) of the nearest lattice location of each position; -1 where it holds no model."""
        xy, _ = self._check(xy)
        ij = np.rint((xy - self.origin_) / self.grid_spacing).astype(np.int64)
        inside = np.all((ij >= 0) & (ij < np.array(self._lattice_shape)), axis=1)
        node = ij[:, 0] * self._lattice_shape[1] + ij[:, 1]
        return np.where(inside, self._location_of_node[np.where(inside, node, 0)], -1)

    def polar_logpdf(self, xy: np.ndarray, theta: np.ndarray, speed: np.ndarray) -> np.ndarray:
        """Log density per (rad * m/s) of directions ``theta`` and speeds ``speed`` at ``xy``; -inf without a model."""
        loc = self.location_index(xy)
        out = np.full(len(loc), -np.inf)
        have = loc >= 0
        if np.any(have):
            k = loc[have]
            terms = _per_point_terms(np.asarray(theta, float)[have], np.asarray(speed, float)[have],
                                     self.weights_[k], self.means_[k], self.covs_[k], self.wraps)
            out[have] = _logsumexp_rows(terms)
        return out

    def logpdf(self, xy: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Log density per (m/s)^2 of Cartesian velocities ``v`` at ``xy`` (``p(theta, s) / s``); -inf without a model."""
        xy, v = self._check(xy, v)
        speed = np.hypot(v[:, 0], v[:, 1])
        with np.errstate(divide='ignore'):
            return self.polar_logpdf(xy, np.arctan2(v[:, 1], v[:, 0]), speed) - np.log(speed)

    def main_direction(self, xy: np.ndarray) -> np.ndarray:
        """Mean direction (rad) of the heaviest component at the nearest location; NaN without a model."""
        loc = self.location_index(xy)
        out = np.full(len(loc), np.nan)
        have = loc >= 0
        best = np.argmax(self.weights_[loc[have]], axis=1)
        out[have] = self.means_[loc[have], best, 0]
        return out


def _per_point_terms(theta: np.ndarray, speed: np.ndarray, weights: np.ndarray, means: np.ndarray,
                     covs: np.ndarray, wraps: int) -> np.ndarray:
    """Like :func:`_component_log_terms`, with each point's own mixture (``weights`` (n, c), ...)."""
    shifts = 2.0 * math.pi * np.arange(-wraps, wraps + 1)
    a, b, c = covs[..., 0, 0], covs[..., 0, 1], covs[..., 1, 1]
    det = a * c - b * b
    dt = (theta[:, None] - means[..., 0])[:, :, None] + shifts[None, None, :]
    ds = (speed[:, None] - means[..., 1])[:, :, None]
    maha = (c[..., None] * dt * dt - 2.0 * b[..., None] * dt * ds + a[..., None] * ds * ds) / det[..., None]
    with np.errstate(divide='ignore'):
        log_w = np.log(weights)
    return (log_w - _LOG_2PI - 0.5 * np.log(det))[..., None] - 0.5 * maha
