"""Gaussian-process regression on map positions at campus scale (paper III-C.1).

Model (the paper's): ``y = f(x) + eps``, ``f ~ GP(0, k)``, ``eps ~ N(0, sigma_n^2)`` with the
squared-exponential kernel ``k(x, x') = sigma_y^2 exp(-|x - x'|^2 / (2 l^2))`` on positions
``x = (x, y)`` in ``map`` (m). Three such regressions (speed, v_x, v_y) make the activity layer.

Why not the textbook algorithm, and why not a global inducing-point method. Exact regression
costs O(n^3) time and O(n^2) memory; the paper's scale is ~2e4 tuples and a 1099 x 973 grid with
variances. Pedestrian velocity fields vary over a few metres (length scales of 1-5 m on the
ETH/UCY and simulator data) while a campus is hundreds of metres across, so the data are dense
*relative to the length scale* (many tuples per l^2): an inducing-point method (SoR, DTC, FITC,
VFE) stays accurate only with about one inducing point per (l/1.5)^2 of walked area, i.e.
thousands to tens of thousands of them, and its dense M x M algebra is then as costly as the
exact GP (a small M silently over-smooths: the bound favours a longer l). What the SE kernel does
offer is locality (correlations below 1e-4 beyond 4.3 l), and separability. This module uses both:

* **Hyperparameters** maximise the exact log marginal likelihood of a *block-diagonal
  (composite) approximation*: a seeded random subsample of at most ``max_hyper_points``
  tuples is cut by k-d median splits into spatial blocks of at most ``hyper_block_size``, and
  the objective is the sum of the blocks' exact log marginal likelihoods, each with its
  analytic gradient (Rasmussen & Williams eq. 5.9), by L-BFGS-B in log space. Each term is a
  genuine marginal likelihood of its block, so the estimate is consistent (blocks should span
  a few length scales); with one block (n <= block size) it *is* scikit-learn's objective.
* **Posterior mean**, globally, in the weight-space (process-convolution) form of the SE kernel
  (:class:`.gp_mean.ProcessConvolutionMean`): ``f(x) = sum_j g(x - z_j) w_j`` on a regular lattice of
  spacing ``l / mean_density`` with i.i.d. Gaussian weights reproduces the SE kernel to ~3e-9
  (Poisson summation). The weights' posterior mean solves a sparse, well-conditioned system
  ``(I/c + G'G/sigma_n^2) w = G'y/sigma_n^2`` by conjugate gradients with an additive-Schwarz
  preconditioner (~15 iterations); predictions on a grid are a separable Gaussian filter of the
  weight image. No truncation of the data: the mean agrees with the exact GP to ~1e-5 sigma_y.
  (A mean computed from local windows alone converges only slowly with the window margin:
  with dense data and a high signal-to-noise ratio the equivalent kernel has long tails.)
* **Posterior variance**, locally (:class:`.gp_variance.VarianceWindow`): the plane is cut into tiles of
  ``tile_size * l``; the variance in a tile is that of the GP given the data within
  ``variance_margin * l`` of it (data farther away reduce the variance by ~exp(-margin^2)),
  by the exact GP when the window has few data, else by DTC on a lattice of inducing points at
  ``l / variance_density`` (Nystrom error ~1.6e-5) kept within ``3 l`` of the window's data, both
  from Cholesky factors by triangular solves (no explicit inverse). On a grid block the DTC
  quadratic form ``k(x)' D k(x)`` is evaluated through the Kronecker structure of the SE kernel
  between two rectangular lattices, so the per-cell cost is tiny. Tiles with no data within the
  margin keep the prior variance ``sigma_y^2``: far from data the model returns mean 0 and the
  prior variance, the signal the semantic stage reads as "unobserved". Variances agree with the
  exact GP to a few 1e-3 sigma_y^2 (max), ~1e-4 (RMS).

Everything is produced tile by tile or row band by row band, so memory stays bounded on any grid.
Variances are of the latent ``f`` (without the observation noise). scikit-learn's exact
``GaussianProcessRegressor`` is the reference in ``test/test_activity_gp.py`` and
``test/test_activity_gp_variance.py``.

Modules: :mod:`.gp_kernel` (hyperparameters, kernel, spatial indexing), :mod:`.gp_likelihood`
(hyperparameter objective and its optimisation), :mod:`.gp_mean` (global mean), :mod:`.gp_variance`
(local variances); this one holds the estimator and the tiling of predictions.
"""
from __future__ import annotations

import math
from typing import Literal, overload

import numpy as np
import numpy.typing as npt

from ..core.grid import GridGeometry
from .gp_kernel import GPError, GPHyperparameters, TileIndex, se_kernel, spatial_blocks
from .gp_likelihood import block_log_marginal_likelihood, composite_log_marginal_likelihood, maximise_likelihood
from .gp_mean import ProcessConvolutionMean
from .gp_variance import KEEP_RADIUS, VarianceWindow

__all__ = ['GPError', 'GPHyperparameters', 'se_kernel', 'block_log_marginal_likelihood',
           'spatial_blocks', 'SparseGPRegressor']


class SparseGPRegressor:
    """Zero-mean SE-kernel GP on 2D positions for campus-scale data (module docstring).

    Args:
        length_scale, signal_std, noise_std: initial hyperparameters (m; target units). ``None``
            for the stds means: ``signal_std`` = RMS of ``y``, ``noise_std`` = 0.3 x that.
        length_scale_bounds, signal_std_bounds, noise_std_bounds: search bounds (same units).
        optimize: learn the hyperparameters by maximum (composite) marginal likelihood.
        n_restarts: extra optimiser starts, log-uniform within the bounds (seeded).
        max_hyper_points: subsample size for the hyperparameter objective.
        hyper_block_size: largest block of the composite likelihood (exact if n is below it).
        mean_density: lattice nodes per length scale of the global mean solve.
        cg_rtol, cg_maxiter: conjugate-gradient tolerance and iteration cap of the mean solve.
        tile_size, variance_margin: variance tile side and data margin, in length scales.
        variance_density: DTC lattice nodes per length scale in variance windows.
        jitter: relative diagonal jitter of ``K_uu``.
        random_state: seed of the subsample and of the restarts.

    Attributes set by :meth:`fit`: ``hyperparameters_`` (:class:`GPHyperparameters`),
    ``log_marginal_likelihood_value_`` (of the objective at the optimum), ``n_hyper_points_``,
    ``n_hyper_blocks_``, ``cg_iterations_``, ``X_train_``, ``y_train_``.
    """

    def __init__(self, length_scale: float = 2.0, signal_std: float | None = None, noise_std: float | None = None,
                 length_scale_bounds: tuple[float, float] = (0.25, 50.0),
                 signal_std_bounds: tuple[float, float] = (1e-3, 10.0),
                 noise_std_bounds: tuple[float, float] = (1e-3, 10.0),
                 optimize: bool = True, n_restarts: int = 0, max_hyper_points: int = 3000,
                 hyper_block_size: int = 600, mean_density: float = 2.0, cg_rtol: float = 1e-9,
                 cg_maxiter: int = 5000, tile_size: float = 4.0, variance_margin: float = 4.0,
                 variance_density: float = 1.5, jitter: float = 1e-8, random_state: int = 0) -> None:
        self.length_scale = length_scale
        self.signal_std = signal_std
        self.noise_std = noise_std
        self.length_scale_bounds = length_scale_bounds
        self.signal_std_bounds = signal_std_bounds
        self.noise_std_bounds = noise_std_bounds
        self.optimize = optimize
        self.n_restarts = n_restarts
        self.max_hyper_points = max_hyper_points
        self.hyper_block_size = hyper_block_size
        self.mean_density = mean_density
        self.cg_rtol = cg_rtol
        self.cg_maxiter = cg_maxiter
        self.tile_size = tile_size
        self.variance_margin = variance_margin
        self.variance_density = variance_density
        self.jitter = jitter
        self.random_state = random_state

    # ---- fitting -----------------------------------------------------------------------------
    @staticmethod
    def _check_x(X: np.ndarray) -> np.ndarray:
        """``X`` as float64 (n, 2) positions, m; GPError otherwise."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != 2:
            raise GPError(f'X must have shape (n, 2) (positions in m), got {X.shape}')
        if not np.all(np.isfinite(X)):
            raise GPError('X contains non-finite values')
        return X

    @classmethod
    def _check_xy(cls, X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``X`` as in :meth:`_check_x` and ``y`` as float64 (n,); GPError otherwise."""
        X = cls._check_x(X)
        y = np.asarray(y, dtype=np.float64).reshape(-1)
        if len(y) != len(X):
            raise GPError(f'X has {len(X)} rows but y has {len(y)} values')
        if not np.all(np.isfinite(y)):
            raise GPError('y contains non-finite values')
        return X, y

    def _bounds(self) -> np.ndarray:
        b = np.log(np.array([self.length_scale_bounds, self.signal_std_bounds, self.noise_std_bounds], dtype=float))
        if not (np.all(np.isfinite(b)) and np.all(b[:, 0] < b[:, 1])):
            raise GPError('hyperparameter bounds must be positive, finite and increasing')
        bounds: np.ndarray = b
        return bounds

    def _objective_blocks(self, X: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
        n = len(X)
        if n > self.max_hyper_points:
            subset = np.sort(rng.choice(n, size=int(self.max_hyper_points), replace=False))
        else:
            subset = np.arange(n)
        return [subset[b] for b in spatial_blocks(X[subset], int(self.hyper_block_size))]

    def fit(self, X: np.ndarray, y: np.ndarray) -> SparseGPRegressor:
        """Learn hyperparameters (if ``optimize``) and solve for the posterior mean weights.

        Args:
            X: training positions (n, 2) in ``map``, m. y: targets (n,).
        """
        X, y = self._check_xy(X, y)
        if len(X) == 0:
            raise GPError('cannot fit a GP to no data')
        for name in ('mean_density', 'variance_density', 'tile_size'):
            if not getattr(self, name) > 0.0:
                raise GPError(f'{name} must be > 0')
        if not self.variance_margin >= 0.0:
            raise GPError('variance_margin must be >= 0')
        rng = np.random.default_rng(self.random_state)
        bounds = self._bounds()
        rms = float(np.sqrt(np.mean(y * y)))
        sy0 = self.signal_std if self.signal_std is not None else max(rms, 10.0 * self.signal_std_bounds[0])
        sn0 = self.noise_std if self.noise_std is not None else 0.3 * sy0
        start = np.clip(np.log([self.length_scale, sy0, sn0]), bounds[:, 0], bounds[:, 1])
        blocks = self._objective_blocks(X, rng)
        self.n_hyper_points_ = int(sum(len(b) for b in blocks))
        self.n_hyper_blocks_ = len(blocks)
        if self.optimize:
            starts = [start] + [rng.uniform(bounds[:, 0], bounds[:, 1]) for _ in range(int(self.n_restarts))]
            theta, self.log_marginal_likelihood_value_ = maximise_likelihood(X, y, blocks, starts, bounds)
        else:
            theta = start
            self.log_marginal_likelihood_value_ = float(
                composite_log_marginal_likelihood(theta, X, y, blocks, eval_gradient=False)[0])
        ell, sy, sn = (float(v) for v in np.exp(theta))
        self.hyperparameters_ = GPHyperparameters(ell, sy, sn)
        self.X_train_ = X
        self.y_train_ = y
        self._mean_model = ProcessConvolutionMean(X, y, self.hyperparameters_, float(self.mean_density),
                                                   float(self.cg_rtol), int(self.cg_maxiter))
        self.cg_iterations_ = self._mean_model.iterations
        self.cg_converged_ = self._mean_model.converged
        return self

    # ---- prediction --------------------------------------------------------------------------
    def _tiles(self) -> tuple[TileIndex, float, float]:
        ell = self.hyperparameters_.length_scale
        tile = float(self.tile_size) * ell
        margin = float(self.variance_margin) * ell
        origin = np.floor(self.X_train_.min(axis=0) / tile) * tile
        return TileIndex(self.X_train_, origin, tile), tile, margin

    def _variance_window(self, index: TileIndex, tile_ij: np.ndarray, tile: float,
                         margin: float) -> VarianceWindow | None:
        lo = index.origin + tile_ij * tile - margin
        hi = lo + tile + 2.0 * margin
        idx = index.points_in_box(lo, hi)
        if idx.size:
            pts = self.X_train_[idx]
            idx = idx[np.all((pts >= lo) & (pts <= hi), axis=1)]
        if idx.size == 0:
            return None
        return VarianceWindow(self.X_train_[idx], self.hyperparameters_, lo, hi,
                               float(self.variance_density), KEEP_RADIUS, float(self.jitter))

    @overload
    def predict(self, X: np.ndarray, return_var: Literal[True] = ...) -> tuple[np.ndarray, np.ndarray]: ...

    @overload
    def predict(self, X: np.ndarray, return_var: Literal[False]) -> tuple[np.ndarray, None]: ...

    def predict(self, X: np.ndarray, return_var: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Posterior mean and latent variance at positions ``X`` (n, 2) in ``map``, m."""
        X = self._check_x(X)
        hp = self.hyperparameters_
        if len(X) == 0:
            return np.zeros(0), (np.zeros(0) if return_var else None)
        mean = self._mean_model.predict(X)
        if not return_var:
            return mean, None
        var = np.full(len(X), hp.signal_std ** 2)
        index, tile, margin = self._tiles()
        ij = np.floor((X - index.origin) / tile).astype(np.int64)
        keys, inverse = np.unique(ij, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        order = np.argsort(inverse, kind='stable')
        bounds = np.r_[0, np.cumsum(np.bincount(inverse, minlength=len(keys)))]
        for k, key in enumerate(keys):
            window = self._variance_window(index, key, tile, margin)
            if window is None:
                continue
            rows = order[bounds[k]:bounds[k + 1]]
            var[rows] = window.predict(X[rows])
        return mean, var

    @overload
    def predict_grid(self, geometry: GridGeometry, return_var: Literal[True] = ...,
                     dtype: npt.DTypeLike = ...) -> tuple[np.ndarray, np.ndarray]: ...

    @overload
    def predict_grid(self, geometry: GridGeometry, return_var: Literal[False],
                     dtype: npt.DTypeLike = ...) -> tuple[np.ndarray, None]: ...

    def predict_grid(self, geometry: GridGeometry, return_var: bool = True,
                     dtype: npt.DTypeLike = np.float32) -> tuple[np.ndarray, np.ndarray | None]:
        """Posterior mean and latent variance at every cell centre of ``geometry`` (arrays (H, W)).

        The mean is a separable filter of the weight image (row blocks bound the memory); the
        variance is computed tile by tile, and tiles with no data within the margin keep the
        prior variance.
        """
        hp = self.hyperparameters_
        xs, ys = geometry.cell_to_world(np.arange(geometry.height), np.arange(geometry.width))  # centres
        mean = np.empty(geometry.shape, dtype=dtype)
        rows_per_block = max(1, 2_000_000 // max(1, geometry.width))
        for r0 in range(0, geometry.height, rows_per_block):
            r1 = min(geometry.height, r0 + rows_per_block)
            mean[r0:r1] = self._mean_model.predict_grid(xs, ys[r0:r1])
        if not return_var:
            return mean, None
        var = np.full(geometry.shape, hp.signal_std ** 2, dtype=dtype)
        index, tile, margin = self._tiles()
        tx = np.floor((xs - index.origin[0]) / tile).astype(np.int64)
        ty = np.floor((ys - index.origin[1]) / tile).astype(np.int64)
        reach = int(math.ceil(margin / tile))
        lo_t = index.ij_min - reach
        hi_t = index.ij_max + reach
        for j in range(int(max(ty[0], lo_t[1])), int(min(ty[-1], hi_t[1])) + 1):
            r0, r1 = int(np.searchsorted(ty, j, 'left')), int(np.searchsorted(ty, j, 'right'))
            if r1 <= r0:
                continue
            for i in range(int(max(tx[0], lo_t[0])), int(min(tx[-1], hi_t[0])) + 1):
                c0, c1 = int(np.searchsorted(tx, i, 'left')), int(np.searchsorted(tx, i, 'right'))
                if c1 <= c0:
                    continue
                window = self._variance_window(index, np.array([i, j]), tile, margin)
                if window is not None:
                    var[r0:r1, c0:c1] = window.predict_block(xs[c0:c1], ys[r0:r1])
        return mean, var
