"""Local spread of pedestrian velocities about the learned field: a 2 x 2 covariance per place.

The GP regressions have one noise variance per velocity component for the whole map, but the
spread of velocities about the flow differs from place to place (a narrow doorway, a crowd at a
crossing, a lone jogger) and is anisotropic (people vary their speed more than their heading). The
velocity density of the activity model therefore uses, at position ``x``,
``S(x) = diag(var_vx(x), var_vy(x)) + C(x)``: the GPs' latent variances plus a local covariance of
the residuals ``r_i = v_i - s_i mu(x_i)`` of the training tuples about the field (``s_i = +-1``,
the tuple's travel sense, :mod:`.travel_sense`), smoothed in space and shrunk to the map-wide one:

    C(x) = (sum_i w_i K(x - x_i) r_i r_i' + c C_global) / (sum_i w_i K(x - x_i) + c),

``w_i`` the path length of tuple ``i`` (:func:`.travel_sense.path_lengths`: each passing track
weighs about 1 per kernel width), ``K`` a unit-peak Gaussian of width ``h`` and ``C_global`` the
weighted covariance of all residuals. ``h`` and the prior weight ``c`` (in tracks) maximise the
Gaussian likelihood of the residuals cross-validated over five contiguous time blocks (each
block's residuals scored under the covariance of the others), ``h`` over the same data-derived
series as the travel sense. Far from data ``C = C_global``. Positions ``map`` (m), velocities m/s.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..core.tracks import Track
from .travel_sense import MAX_CV_LATTICE, KernelLattice, bandwidth_candidates, path_lengths, time_blocks

__all__ = ['LocalSpreadError', 'LocalVelocitySpread', 'gaussian_logpdf_cov', 'weighted_bidirectional_logpdf_cov']

#: Candidate prior weights ``c`` (tracks) of the map-wide covariance.
_PRIORS = (0.5, 2.0, 8.0, 32.0)
_CV_BLOCKS = 5
_CUTOFF = 4.0


class LocalSpreadError(ValueError):
    """Bad input to the local spread model."""


def _moments(r: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Columns ``w, w r_x^2, w r_x r_y, w r_y^2``."""
    return np.column_stack([w, w * r[:, 0] ** 2, w * r[:, 0] * r[:, 1], w * r[:, 1] ** 2])


def _covariance(sums: np.ndarray, prior: np.ndarray, c: float) -> np.ndarray:
    """(..., 3) covariance entries ``xx, xy, yy`` from moment sums (..., 4) and the prior."""
    den = sums[..., 0] + c
    return np.stack([(sums[..., 1] + c * prior[0]) / den, (sums[..., 2] + c * prior[1]) / den,
                     (sums[..., 3] + c * prior[2]) / den], axis=-1)


def _regularised(cov: np.ndarray) -> np.ndarray:
    """``cov`` (n, 3) ``xx, xy, yy``, (m/s)^2, in place: variances >= 1e-6, correlation within +-0.999."""
    cov[:, 0] = np.maximum(cov[:, 0], 1e-6)
    cov[:, 2] = np.maximum(cov[:, 2], 1e-6)
    limit = 0.999 * np.sqrt(cov[:, 0] * cov[:, 2])
    cov[:, 1] = np.clip(cov[:, 1], -limit, limit)
    return cov


def gaussian_logpdf_cov(d: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Log density of offsets ``d`` (n, 2) under N(0, cov), ``cov`` given as (n, 3) ``xx, xy, yy``."""
    a, b, c = cov[:, 0], cov[:, 1], cov[:, 2]
    det = a * c - b * b
    maha = (c * d[:, 0] ** 2 - 2 * b * d[:, 0] * d[:, 1] + a * d[:, 1] ** 2) / det
    result: np.ndarray = -0.5 * (maha + np.log(det)) - math.log(2.0 * math.pi)
    return result


def weighted_bidirectional_logpdf_cov(v: np.ndarray, mean: np.ndarray, cov: np.ndarray, p_a: np.ndarray) -> np.ndarray:
    """Log density (per (m/s)^2) of ``v`` (n, 2) under ``p_A N(mean, cov) + (1 - p_A) N(-mean, cov)``,
    ``cov`` (n, 3) as ``xx, xy, yy``."""
    v, mean = np.asarray(v, float), np.asarray(mean, float)
    p_a = np.clip(np.asarray(p_a, float), 0.0, 1.0)
    with np.errstate(divide='ignore'):
        result: np.ndarray = np.logaddexp(np.log(p_a) + gaussian_logpdf_cov(v - mean, cov),
                                          np.log1p(-p_a) + gaussian_logpdf_cov(v + mean, cov))
    return result


class LocalVelocitySpread:
    """Smoothed local covariance of velocity residuals (module docstring); scikit-learn style.

    Args:
        bandwidth: kernel width ``h`` (m); None chooses it by cross-validation.
        prior_count: weight ``c`` (tracks) of the map-wide covariance; None chooses it likewise.

    Attributes set by :meth:`fit`: ``bandwidth_``, ``prior_count_``, ``global_cov_`` (``xx, xy,
    yy``, (m/s)^2), ``cv_log_likelihood_`` (bandwidth x prior, nats per tuple).
    """

    def __init__(self, bandwidth: float | None = None, prior_count: float | None = None) -> None:
        self.bandwidth = bandwidth
        self.prior_count = prior_count

    def fit(self, tracks: Sequence[Track], residuals: np.ndarray) -> LocalVelocitySpread:
        """Learn from the residuals (n, 2, m/s; concatenated over ``tracks``) of the tracks' tuples."""
        if len(tracks) == 0:
            raise LocalSpreadError('no track to learn the velocity spread from')
        r = np.asarray(residuals, dtype=np.float64).reshape(-1, 2)
        if len(r) != sum(len(t) for t in tracks):
            raise LocalSpreadError(f'{sum(len(t) for t in tracks)} tuples but {len(r)} residuals')
        for name, value in (('bandwidth', self.bandwidth), ('prior_count', self.prior_count)):
            if value is not None and not value > 0:
                raise LocalSpreadError(f'{name} must be positive')
        xy = np.concatenate([t.xy for t in tracks])
        w = np.concatenate([path_lengths(t) for t in tracks])
        if not w.sum() > 0:
            w = np.ones(len(r))
        moments = _moments(r, w)
        self.global_cov_ = moments[:, 1:].sum(axis=0) / moments[:, 0].sum()
        self.global_cov_ = self.global_cov_ + np.array([1e-6, 0.0, 1e-6])   # never singular
        self._xy = xy
        candidates = [float(self.bandwidth)] if self.bandwidth is not None else list(bandwidth_candidates(tracks, xy))
        priors = _PRIORS if self.prior_count is None else (float(self.prior_count),)
        n_blocks = min(_CV_BLOCKS, len(tracks))
        if n_blocks >= 2 and (len(candidates), len(priors)) != (1, 1):
            block = time_blocks(tracks, n_blocks)
            self.cv_log_likelihood_ = np.array([self._cv_scores(h, moments, r, block, n_blocks, priors)
                                                for h in candidates])
            best = tuple(int(i) for i in np.unravel_index(int(np.argmax(self.cv_log_likelihood_)),
                                                          self.cv_log_likelihood_.shape))
        else:
            self.cv_log_likelihood_ = np.full((len(candidates), len(priors)), np.nan)
            best = (0, 0)
        self.bandwidth_ = float(candidates[best[0]])
        self.prior_count_ = float(priors[best[1]])
        self._lattice = self._make_lattice(self.bandwidth_)
        self._sums = (self._lattice.sums(xy, moments) / (math.sqrt(2.0 * math.pi) * self.bandwidth_)).astype(np.float32)
        return self

    def _make_lattice(self, h: float, max_cells: int | None = None) -> KernelLattice:
        lo, hi = self._xy.min(axis=0) - _CUTOFF * h, self._xy.max(axis=0) + _CUTOFF * h
        return KernelLattice(lo, hi, h) if max_cells is None else KernelLattice(lo, hi, h, max_cells)

    def _cv_scores(self, h: float, moments: np.ndarray, r: np.ndarray, block: np.ndarray, n_blocks: int,
                   priors: Sequence[float]) -> np.ndarray:
        lattice = self._make_lattice(h, MAX_CV_LATTICE)
        total = np.zeros((len(r), 4))
        own = np.zeros((len(r), 4))
        for k in range(n_blocks):
            inside = block == k
            at = lattice.at(lattice.sums(self._xy[inside], moments[inside]), self._xy)
            total += at
            own[inside] = at[inside]
        sums = (total - own) / (math.sqrt(2.0 * math.pi) * h)
        sums[:, 0] = np.clip(sums[:, 0], 0.0, None)
        out = []
        for c in priors:
            cov = _regularised(_covariance(sums, self.global_cov_, c))
            out.append(float(np.mean(gaussian_logpdf_cov(r, cov))))
        return np.array(out)

    def predict(self, xy: np.ndarray) -> np.ndarray:
        """Covariance entries ``xx, xy, yy`` ((m/s)^2) at positions ``xy`` (n, 2) -> (n, 3)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        sums = self._lattice.at(self._sums, xy).astype(np.float64) / 1.0
        sums[:, 0] = np.clip(sums[:, 0], 0.0, None)
        return _regularised(_covariance(sums, self.global_cov_, self.prior_count_))
