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
  (:class:`_ProcessConvolutionMean`): ``f(x) = sum_j g(x - z_j) w_j`` on a regular lattice of
  spacing ``l / mean_density`` with i.i.d. Gaussian weights reproduces the SE kernel to ~3e-9
  (Poisson summation). The weights' posterior mean solves a sparse, well-conditioned system
  ``(I/c + G'G/sigma_n^2) w = G'y/sigma_n^2`` by conjugate gradients with an additive-Schwarz
  preconditioner (~15 iterations); predictions on a grid are a separable Gaussian filter of the
  weight image. No truncation of the data: the mean agrees with the exact GP to ~1e-5 sigma_y.
  (A mean computed from local windows alone converges only slowly with the window margin:
  with dense data and a high signal-to-noise ratio the equivalent kernel has long tails.)
* **Posterior variance**, locally (:class:`_VarianceWindow`): the plane is cut into tiles of
  ``tile_size * l``; the variance in a tile is that of the GP given the data within
  ``variance_margin * l`` of it (data farther away reduce the variance by ~exp(-margin^2)),
  by the exact GP when the window has few data, else by DTC on a lattice of inducing points at
  ``l / variance_density`` (Nystrom error ~1.6e-5) kept within ``3 l`` of the window's data. On a
  grid block, ``k(x)' D k(x)`` is evaluated through the Kronecker structure of the SE kernel
  between two rectangular lattices, so the per-cell cost is tiny. Tiles with no data within the
  margin keep the prior variance ``sigma_y^2``: far from data the model returns mean 0 and the
  prior variance, the signal the semantic stage reads as "unobserved". Variances agree with the
  exact GP to a few 1e-3 sigma_y^2 (max), ~1e-4 (RMS).

Everything is produced tile by tile or row band by row band, so memory stays bounded on any grid.
Variances are of the latent ``f`` (without the observation noise). scikit-learn's exact
``GaussianProcessRegressor`` is the reference in ``test/test_activity_gp.py``.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import linalg, ndimage, optimize, sparse
from scipy.linalg import lapack
from scipy.sparse import linalg as sparse_linalg

from ..core.grid import GridGeometry

__all__ = ['GPError', 'GPHyperparameters', 'se_kernel', 'block_log_marginal_likelihood',
           'spatial_blocks', 'SparseGPRegressor']

_LOG_2PI = math.log(2.0 * math.pi)
#: Inducing lattice points are kept within this many length scales of a window's data.
_KEEP_RADIUS = 3.0
#: The process-convolution basis g is cut at this many widths a = l/sqrt(2) (weight exp(-18)).
_PC_CUTOFF = 6.0
#: Mean systems with at most this many lattice nodes are solved directly (dense Cholesky).
_DENSE_NODES = 2500


class GPError(ValueError):
    """Bad input to the GP (shapes, non-finite values, bounds)."""


@dataclasses.dataclass(frozen=True)
class GPHyperparameters:
    """``length_scale`` (m), ``signal_std`` and ``noise_std`` (units of the target)."""

    length_scale: float
    signal_std: float
    noise_std: float

    def as_dict(self) -> dict[str, float]:
        return {'length_scale': float(self.length_scale), 'signal_std': float(self.signal_std),
                'noise_std': float(self.noise_std)}


def _sqdist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Squared Euclidean distances between rows of ``a`` (n, 2) and ``b`` (m, 2)."""
    dx = a[:, 0][:, None] - b[:, 0][None, :]
    dy = a[:, 1][:, None] - b[:, 1][None, :]
    return dx * dx + dy * dy


def se_kernel(a: np.ndarray, b: np.ndarray, length_scale: float, signal_var: float) -> np.ndarray:
    """Squared-exponential kernel matrix ``signal_var * exp(-|a_i - b_j|^2 / (2 l^2))``."""
    return signal_var * np.exp(_sqdist(a, b) * (-0.5 / (length_scale * length_scale)))


def block_log_marginal_likelihood(X: np.ndarray, y: np.ndarray, log_params: np.ndarray, eval_gradient: bool = True,
                                  sqdist: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """Exact log marginal likelihood of one block and its gradient.

    Args:
        X: positions (n, 2), m. y: targets (n,).
        log_params: ``(log l, log sigma_y, log sigma_n)``.
        sqdist: ``_sqdist(X, X)`` if the caller keeps it between evaluations (the optimiser does).

    Returns:
        ``(lml, d lml / d log_params)``; ``(-inf, zeros)`` if the covariance is not positive
        definite at these parameters.
    """
    ell, sy, sn = np.exp(log_params)
    n = len(y)
    d2 = _sqdist(X, X) if sqdist is None else sqdist
    kf = np.exp(d2 * (-0.5 / (ell * ell)))
    kf *= sy * sy
    K = kf.copy()
    K[np.diag_indices_from(K)] += sn * sn
    try:
        L = linalg.cholesky(K, lower=True, check_finite=False)
    except linalg.LinAlgError:
        return -np.inf, np.zeros(3)
    # Rasmussen & Williams (2006), Algorithm 2.1: alpha = L' \ (L \ y).
    alpha = linalg.cho_solve((L, True), y, check_finite=False)
    lml = -0.5 * float(y @ alpha) - float(np.log(np.diag(L)).sum()) - 0.5 * n * _LOG_2PI
    if not eval_gradient:
        return lml, np.zeros(3)
    # Eq. (5.9): d lml / d theta = 0.5 tr((alpha alpha' - K^-1) dK/dtheta), with
    # dK/dlog l = kf * d2 / l^2, dK/dlog sigma_y = 2 kf, dK/dlog sigma_n = 2 sigma_n^2 I.
    # For a symmetric S, tr(alpha alpha' S) = alpha' S alpha and tr(K^-1 S) = 2 <low, S> - <diag, diag S>,
    # with ``low`` the lower triangle of K^-1 that potri leaves (the factor's upper triangle is zero).
    low, info = lapack.dpotri(L, lower=1)
    if info != 0:
        return -np.inf, np.zeros(3)
    kd = kf * d2                                  # its diagonal is 0
    low_flat = low.reshape(-1)
    trace_inv = float(np.trace(low))
    grad = np.array([
        0.5 * (float(alpha @ (kd @ alpha)) - 2.0 * float(low_flat @ kd.reshape(-1))) / (ell * ell),
        float(alpha @ (kf @ alpha)) - (2.0 * float(low_flat @ kf.reshape(-1)) - trace_inv * sy * sy),
        (sn * sn) * (float(alpha @ alpha) - trace_inv),
    ])
    return lml, grad


def spatial_blocks(X: np.ndarray, max_size: int) -> list[np.ndarray]:
    """Indices of ``X`` (n, 2) cut by k-d median splits (longer side first) into blocks <= ``max_size``."""
    if max_size < 1:
        raise GPError('max block size must be >= 1')
    out: list[np.ndarray] = []
    stack = [np.arange(len(X))]
    while stack:
        idx = stack.pop()
        if len(idx) <= max_size:
            if len(idx):
                out.append(idx)
            continue
        pts = X[idx]
        axis = int(np.argmax(pts.max(axis=0) - pts.min(axis=0)))
        order = np.argsort(pts[:, axis], kind='stable')
        half = len(idx) // 2
        stack.append(idx[order[half:]])
        stack.append(idx[order[:half]])
    return out


class _TileIndex:
    """Training points bucketed by square tiles of side ``tile`` (m) anchored at ``origin``."""

    def __init__(self, X: np.ndarray, origin: np.ndarray, tile: float) -> None:
        self.origin = origin
        self.tile = tile
        ij = np.floor((X - origin) / tile).astype(np.int64)
        self.ij_min = ij.min(axis=0)
        self.ij_max = ij.max(axis=0)
        shape = self.ij_max - self.ij_min + 1
        flat = (ij[:, 1] - self.ij_min[1]) * shape[0] + (ij[:, 0] - self.ij_min[0])
        self.order = np.argsort(flat, kind='stable')
        counts = np.bincount(flat, minlength=int(shape[0] * shape[1]))
        self.starts = np.r_[0, np.cumsum(counts)]
        self.shape = shape

    def points_in_box(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Indices of the training points in tiles overlapping the box [lo, hi] (a superset)."""
        a = np.maximum(np.floor((lo - self.origin) / self.tile).astype(np.int64), self.ij_min)
        b = np.minimum(np.floor((hi - self.origin) / self.tile).astype(np.int64), self.ij_max)
        if np.any(b < a):
            return np.zeros(0, dtype=np.int64)
        parts = []
        for j in range(int(a[1]), int(b[1]) + 1):
            row = (j - self.ij_min[1]) * self.shape[0]
            s = self.starts[row + a[0] - self.ij_min[0]]
            e = self.starts[row + b[0] - self.ij_min[0] + 1]
            if e > s:
                parts.append(self.order[s:e])
        return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)


def _gauss_1d(d: np.ndarray, width: float, cutoff: float) -> np.ndarray:
    """``exp(-d^2 / (2 width^2))``, zero where ``|d| > cutoff``."""
    return np.where(np.abs(d) <= cutoff, np.exp(d * d * (-0.5 / (width * width))), 0.0)


class _ProcessConvolutionMean:
    """Global posterior mean by the weight-space (process-convolution) form of the SE kernel.

    ``f(x) = sum_j g(x - z_j) w_j`` on a lattice ``z_j`` of spacing ``s = l / density`` with
    ``g(r) = exp(-|r|^2 / l^2)`` (a Gaussian of width ``a = l / sqrt 2``) and i.i.d. weights
    ``w_j ~ N(0, c)``, ``c = 2 sigma_y^2 / (pi density^2)``: then
    ``cov(f(x), f(x')) = c sum_j g(x - z_j) g(x' - z_j) -> sigma_y^2 exp(-|x - x'|^2 / (2 l^2))``
    (Higdon 2002); by Poisson summation the lattice sum differs from the integral by
    ``~exp(-pi^2 density^2 / 2)`` (3e-9 at density 2), and ``g`` is cut at ``|dx|, |dy| <= 6 a``
    (weight 1.5e-8). The posterior mean of the weights solves the sparse system
    ``(I/c + G'G/sigma_n^2) w = G'y / sigma_n^2`` (``G`` the data-by-lattice matrix of ``g``) on the
    lattice nodes within reach of data (the others keep their prior mean 0), by conjugate
    gradients preconditioned with an additive Schwarz method: dense Cholesky factors of the
    system restricted to overlapping square blocks of nodes. That brings the iteration count
    from hundreds (Jacobi) to ~15. Mean predictions are ``G_* w``; on a grid they are a
    separable Gaussian filter of the weight image.
    """

    def __init__(self, X: np.ndarray, y: np.ndarray, hp: GPHyperparameters, density: float,
                 rtol: float, maxiter: int, block: int = 12, overlap: int = 2) -> None:
        ell, sy, sn = hp.length_scale, hp.signal_std, hp.noise_std
        self.spacing = ell / density
        self.width = ell / math.sqrt(2.0)
        self.cutoff = _PC_CUTOFF * self.width
        self.prior_var = 2.0 * sy * sy / (math.pi * density * density)
        reach = int(math.ceil(self.cutoff / self.spacing)) + 1
        base = np.floor(X / self.spacing).astype(np.int64)
        self.lattice0 = base.min(axis=0) - reach
        self.shape = base.max(axis=0) + reach + 2 - self.lattice0      # (nx, ny)
        nx = int(self.shape[0])
        G = self._design(X)
        counts = np.bincount(G.indices, minlength=int(self.shape[0] * self.shape[1]))
        active = np.flatnonzero(counts > 0)
        lookup = np.full(counts.size, -1, dtype=np.int32)
        lookup[active] = np.arange(active.size, dtype=np.int32)
        G = sparse.csr_matrix((G.data, lookup[G.indices], G.indptr), shape=(len(X), active.size))
        inv_noise = 1.0 / (sn * sn)
        rhs = (G.T @ y) * inv_noise
        Gt = G.T                                   # CSC view, no copy
        n = active.size
        self.n_nodes = n
        if n <= _DENSE_NODES:
            # Small system: form it densely and solve directly.
            A = np.zeros((n, n))
            for start in range(0, G.shape[0], 8192):
                rows = G[start:start + 8192].toarray()
                A += rows.T @ rows
            A *= inv_noise
            A[np.diag_indices_from(A)] += 1.0 / self.prior_var
            weights = linalg.cho_solve(linalg.cho_factor(A, lower=True, check_finite=False), rhs, check_finite=False)
            self.converged, self.iterations = True, 0
            self._store(weights, active, nx)
            return
        factors = self._schwarz_blocks(X, active % nx, active // nx, inv_noise, block, overlap)

        def matvec(v: np.ndarray) -> np.ndarray:
            return v / self.prior_var + (Gt @ (G @ v)) * inv_noise

        def precondition(r: np.ndarray) -> np.ndarray:
            z = np.zeros(n)
            for nodes, factor in factors:
                z[nodes] += linalg.cho_solve(factor, r[nodes], check_finite=False)
            return z

        op = sparse_linalg.LinearOperator((n, n), matvec=matvec, dtype=np.float64)
        precond = sparse_linalg.LinearOperator((n, n), matvec=precondition, dtype=np.float64)
        iterations = [0]

        def count(_: np.ndarray) -> None:
            iterations[0] += 1

        weights, info = sparse_linalg.cg(op, rhs, rtol=rtol, atol=0.0, maxiter=maxiter, M=precond, callback=count)
        if info < 0:
            raise GPError(f'conjugate gradients failed (info {info})')
        self.converged = info == 0
        self.iterations = iterations[0]
        self._store(weights, active, nx)

    def _store(self, weights: np.ndarray, active: np.ndarray, nx: int) -> None:
        image = np.zeros(int(self.shape[0] * self.shape[1]))
        image[active] = weights
        self.image = image.reshape(int(self.shape[1]), nx)             # (ny, nx)

    def _stencil(self, coord: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
        """Lattice node indices (relative to ``lattice0``) and 1D weights around each coordinate."""
        reach = int(math.ceil(self.cutoff / self.spacing))
        base = np.floor(coord / self.spacing).astype(np.int64)
        nodes = base[:, None] + np.arange(-reach, reach + 2)[None, :]
        weights = _gauss_1d(coord[:, None] - nodes * self.spacing, self.width, self.cutoff)
        return nodes - self.lattice0[axis], weights

    def _axis_matrix(self, coord: np.ndarray, axis: int) -> sparse.csr_matrix:
        """Sparse ``(len(coord), n_lattice)`` matrix of the 1D weights of :meth:`_stencil` along ``axis``."""
        nodes, weights = self._stencil(coord, axis)
        n_lattice = int(self.shape[axis])
        keep = (weights > 0.0) & (nodes >= 0) & (nodes < n_lattice)
        rows = np.broadcast_to(np.arange(len(coord))[:, None], nodes.shape)
        return sparse.csr_matrix((weights[keep], (rows[keep], nodes[keep])), shape=(len(coord), n_lattice))

    def _design(self, X: np.ndarray, chunk: int = 8192) -> sparse.csr_matrix:
        """``G`` (n, nx * ny): ``g(x_i - z_j)`` for every node within the cut-off of each point.

        Built in row chunks so that the dense per-point stencils never exist for all points at once.
        """
        nx, ny = int(self.shape[0]), int(self.shape[1])
        data, indices, counts = [], [], []
        for start in range(0, len(X), chunk):
            part = X[start:start + chunk]
            ix, wx = self._stencil(part[:, 0], 0)
            iy, wy = self._stencil(part[:, 1], 1)
            values = (wy[:, :, None] * wx[:, None, :]).reshape(len(part), -1)
            inside = ((ix >= 0) & (ix < nx))[:, None, :] & ((iy >= 0) & (iy < ny))[:, :, None]
            keep = (values > 0.0) & inside.reshape(len(part), -1)
            cols = (iy[:, :, None] * nx + ix[:, None, :]).reshape(len(part), -1)
            data.append(values[keep])
            indices.append(cols[keep].astype(np.int32))
            counts.append(keep.sum(axis=1))
        indptr = np.r_[0, np.cumsum(np.concatenate(counts))]
        return sparse.csr_matrix((np.concatenate(data), np.concatenate(indices), indptr), shape=(len(X), nx * ny))

    def _schwarz_blocks(self, X: np.ndarray, ax: np.ndarray, ay: np.ndarray, inv_noise: float,
                        block: int, overlap: int) -> list[tuple[np.ndarray, tuple[np.ndarray, bool]]]:
        """Cholesky factors of ``I/c + G_W'G_W / sigma_n^2`` on overlapping node blocks ``W``."""
        s, a, cut = self.spacing, self.width, self.cutoff
        zx = (ax + self.lattice0[0]) * s
        zy = (ay + self.lattice0[1]) * s
        bx, by = ax // block, ay // block
        keys = by * (int(bx.max()) + 1) + bx
        index = _TileIndex(X, np.array([self.lattice0[0] * s, self.lattice0[1] * s]), block * s)
        out = []
        for key in np.unique(keys):
            kx, ky = int(key % (int(bx.max()) + 1)), int(key // (int(bx.max()) + 1))
            nodes = np.flatnonzero((ax >= kx * block - overlap) & (ax < (kx + 1) * block + overlap)
                                   & (ay >= ky * block - overlap) & (ay < (ky + 1) * block + overlap))
            lo = np.array([zx[nodes].min() - cut, zy[nodes].min() - cut])
            hi = np.array([zx[nodes].max() + cut, zy[nodes].max() + cut])
            rows = index.points_in_box(lo, hi)
            pts = X[rows]
            rows = rows[np.all((pts >= lo) & (pts <= hi), axis=1)]
            # Separable: evaluate the 1D factors on the block's distinct node columns / rows only.
            cols, col_of = np.unique(ax[nodes], return_inverse=True)
            lines, line_of = np.unique(ay[nodes], return_inverse=True)
            ex = _gauss_1d(X[rows, 0][:, None] - ((cols + self.lattice0[0]) * s)[None, :], a, cut)
            ey = _gauss_1d(X[rows, 1][:, None] - ((lines + self.lattice0[1]) * s)[None, :], a, cut)
            gw = ex[:, col_of.ravel()] * ey[:, line_of.ravel()]
            A = (gw.T @ gw) * inv_noise
            A[np.diag_indices_from(A)] += 1.0 / self.prior_var
            out.append((nodes, linalg.cho_factor(A, lower=True, check_finite=False)))
        return out

    def predict(self, X: np.ndarray, chunk: int = 4096) -> np.ndarray:
        """Posterior mean at points ``X`` (n, 2), m."""
        out = np.empty(len(X))
        nx, ny = int(self.shape[0]), int(self.shape[1])
        padded = np.pad(self.image, 1)                  # zero ring: nodes outside the lattice
        for start in range(0, len(X), chunk):
            part = X[start:start + chunk]
            ix, wx = self._stencil(part[:, 0], 0)
            iy, wy = self._stencil(part[:, 1], 1)
            ix = np.clip(ix + 1, 0, nx + 1)
            iy = np.clip(iy + 1, 0, ny + 1)
            # mean_i = sum_{a, b} wy[i, a] image[iy[i, a], ix[i, b]] wx[i, b]
            block = padded[iy[:, :, None], ix[:, None, :]]
            out[start:start + chunk] = np.einsum('ia,iab,ib->i', wy, block, wx)
        return out

    def predict_grid(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Posterior mean on the grid of column centres ``xs`` and row centres ``ys`` -> (len(ys), len(xs))."""
        Gx = self._axis_matrix(xs, 0)
        Gy = self._axis_matrix(ys, 1)
        rows = np.asarray(Gy @ self.image)               # (R, nx)
        return np.asarray(Gx @ rows.T).T


class _VarianceWindow:
    """Latent posterior variance from the data of one window: exact GP or DTC on a lattice.

    Exact (few data): ``L = chol(K_ff + sigma_n^2 I)``, ``v = L^-1 k(x)``, ``var = sigma_y^2 - v'v``
    (Rasmussen & Williams, Algorithm 2.1). DTC on lattice nodes (Quinonero-Candela & Rasmussen
    2005): ``var = sigma_y^2 - k' K_uu^-1 k + k' P^-1 k`` with ``P = K_uu + K_uf K_fu / sigma_n^2``;
    with ``L_u = chol(K_uu)``, ``A = L_u^-1 K_uf / sigma_n`` and ``L_B = chol(I + A A')`` (so that
    ``P = L_u L_B L_B' L_u'``) it is ``sigma_y^2 - v'v + w'w`` with ``v = L_u^-1 k`` and
    ``w = L_B^-1 v``: two triangular solves, no inverse. On a grid block the quadratic form is
    evaluated through the Kronecker structure of the SE kernel between two rectangular lattices,
    which needs its matrix ``D = L_u^-T (I - B^-1) L_u^-1`` (:meth:`_dtc_quadratic_form`), formed
    by triangular solves from the factors.
    """

    def __init__(self, X: np.ndarray, hp: GPHyperparameters, lo: np.ndarray, hi: np.ndarray,
                 density: float, keep_radius: float, jitter: float) -> None:
        self.hp = hp
        ell, sy2, sn = hp.length_scale, hp.signal_std ** 2, hp.noise_std
        self.signal_var = sy2
        self.spacing = ell / density
        self.i0 = np.ceil(lo / self.spacing).astype(np.int64)
        i1 = np.floor(hi / self.spacing).astype(np.int64)
        self.n_lat = np.maximum(i1 - self.i0 + 1, 0)                  # (nx, ny)
        self.kept = self._kept_nodes(X, keep_radius * ell)            # flat iy * nx + ix
        self.exact = len(X) <= len(self.kept)
        self.chol_b: np.ndarray | None = None
        if self.exact:
            K = se_kernel(X, X, ell, sy2)
            K[np.diag_indices_from(K)] += sn * sn
            self.support = X
            self.chol = linalg.cholesky(K, lower=True, check_finite=False)
            return
        nx = int(self.n_lat[0])
        kept = self.kept
        Z = np.column_stack([(kept % nx + self.i0[0]) * self.spacing, (kept // nx + self.i0[1]) * self.spacing])
        Kuu = se_kernel(Z, Z, ell, sy2)
        Kuu[np.diag_indices_from(Kuu)] += jitter * sy2
        self.support = Z
        self.chol = linalg.cholesky(Kuu, lower=True, check_finite=False)
        A = linalg.solve_triangular(self.chol, se_kernel(Z, X, ell, sy2), lower=True, check_finite=False) / sn
        self.gram = A @ A.T                                            # B - I
        B = self.gram.copy()
        B[np.diag_indices_from(B)] += 1.0                              # eigenvalues >= 1: well conditioned
        self.chol_b = linalg.cholesky(B, lower=True, check_finite=False)

    def _kept_nodes(self, X: np.ndarray, keep: float) -> np.ndarray:
        nx, ny = int(self.n_lat[0]), int(self.n_lat[1])
        if nx < 1 or ny < 1:
            return np.zeros(0, dtype=np.int64)
        cx = np.clip(np.rint(X[:, 0] / self.spacing).astype(np.int64) - self.i0[0], 0, nx - 1)
        cy = np.clip(np.rint(X[:, 1] / self.spacing).astype(np.int64) - self.i0[1], 0, ny - 1)
        occupied = np.zeros((ny, nx), dtype=bool)
        occupied[cy, cx] = True
        r = keep / self.spacing
        k = int(math.ceil(r))
        yy, xx = np.mgrid[-k:k + 1, -k:k + 1]
        near = ndimage.binary_dilation(occupied, structure=(xx * xx + yy * yy) <= r * r + 1e-9)
        return np.flatnonzero(near.ravel())

    def predict(self, Xs: np.ndarray) -> np.ndarray:
        """Latent variance at points ``Xs`` (n, 2), m; clipped to [0, sigma_y^2] against rounding."""
        Ks = se_kernel(self.support, Xs, self.hp.length_scale, self.signal_var)
        v = linalg.solve_triangular(self.chol, Ks, lower=True, check_finite=False)
        var = self.signal_var - np.einsum('ij,ij->j', v, v)
        if self.chol_b is not None:
            w = linalg.solve_triangular(self.chol_b, v, lower=True, check_finite=False)
            var += np.einsum('ij,ij->j', w, w)
        return np.clip(var, 0.0, self.signal_var)

    def _dtc_quadratic_form(self) -> np.ndarray:
        """``D = K_uu^-1 - P^-1 = L_u^-T (I - B^-1) L_u^-1`` on the kept nodes, by triangular solves.

        ``I - B^-1 = B^-1 (B - I)`` is a Cholesky solve with ``B``, whose eigenvalues are >= 1, so
        no large matrices are subtracted (the explicit ``K_uu^-1 - P^-1`` cancels badly).
        """
        assert self.chol_b is not None
        C = linalg.cho_solve((self.chol_b, True), self.gram, check_finite=False)
        C = 0.5 * (C + C.T)
        half = linalg.solve_triangular(self.chol, C, trans='T', lower=True, check_finite=False)   # L_u^-T C
        D = linalg.solve_triangular(self.chol, half.T, trans='T', lower=True, check_finite=False)
        return 0.5 * (D + D.T)

    def predict_block(self, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
        """Latent variance on the grid block of column centres ``xs`` and row centres ``ys`` (m) -> (len(ys), len(xs))."""
        if self.exact:
            gx, gy = np.meshgrid(xs, ys)
            return self.predict(np.column_stack([gx.ravel(), gy.ravel()])).reshape(len(ys), len(xs))
        ell, sy2 = self.hp.length_scale, self.signal_var
        nx, ny = int(self.n_lat[0]), int(self.n_lat[1])
        zx = (np.arange(nx) + self.i0[0]) * self.spacing
        zy = (np.arange(ny) + self.i0[1]) * self.spacing
        ex = np.exp((xs[:, None] - zx[None, :]) ** 2 * (-0.5 / (ell * ell)))   # (C, nx)
        ey = np.exp((ys[:, None] - zy[None, :]) ** 2 * (-0.5 / (ell * ell)))   # (R, ny)
        # k(x)' D k(x) with k = sy2 * ey[r, iy] ex[c, ix]; D embedded in the full lattice.
        full = np.zeros((ny * nx, ny * nx))
        full[np.ix_(self.kept, self.kept)] = self._dtc_quadratic_form()
        d4 = full.reshape(ny, nx, ny, nx).transpose(0, 2, 1, 3).reshape(ny * ny, nx * nx)
        ay = np.einsum('ri,rj->rij', ey, ey).reshape(len(ys), ny * ny)
        ax = np.einsum('ci,cj->cij', ex, ex).reshape(len(xs), nx * nx)
        quad = (ay @ d4) @ ax.T * (sy2 * sy2)
        return np.clip(sy2 - quad, 0.0, sy2)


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
    def _check_xy(X: np.ndarray, y: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != 2:
            raise GPError(f'X must have shape (n, 2) (positions in m), got {X.shape}')
        if not np.all(np.isfinite(X)):
            raise GPError('X contains non-finite values')
        if y is None:
            return X, None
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
        return b

    def _objective_blocks(self, X: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
        n = len(X)
        if n > self.max_hyper_points:
            subset = np.sort(rng.choice(n, size=int(self.max_hyper_points), replace=False))
        else:
            subset = np.arange(n)
        return [subset[b] for b in spatial_blocks(X[subset], int(self.hyper_block_size))]

    @staticmethod
    def composite_log_marginal_likelihood(log_params: np.ndarray, X: np.ndarray, y: np.ndarray,
                                          blocks: list[np.ndarray], eval_gradient: bool = True,
                                          sqdists: list[np.ndarray] | None = None) -> tuple[float, np.ndarray]:
        """Sum over ``blocks`` of :func:`block_log_marginal_likelihood` (and of the gradients).

        ``sqdists``: the blocks' squared-distance matrices, kept by the caller between evaluations.
        """
        total, grad = 0.0, np.zeros(3)
        for k, idx in enumerate(blocks):
            value, g = block_log_marginal_likelihood(X[idx], y[idx], log_params, eval_gradient,
                                                     None if sqdists is None else sqdists[k])
            if not np.isfinite(value):
                return -np.inf, np.zeros(3)
            total += value
            grad += g
        return total, grad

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
            sqdists = [_sqdist(X[idx], X[idx]) for idx in blocks]   # fixed while the optimiser runs

            def negative(theta: np.ndarray) -> tuple[float, np.ndarray]:
                value, grad = self.composite_log_marginal_likelihood(theta, X, y, blocks, sqdists=sqdists)
                if not np.isfinite(value):
                    return 1e300, np.zeros(3)
                return -value, -grad

            starts = [start] + [rng.uniform(bounds[:, 0], bounds[:, 1]) for _ in range(int(self.n_restarts))]
            best = None
            for theta0 in starts:
                res = optimize.minimize(negative, theta0, jac=True, method='L-BFGS-B', bounds=bounds)
                if best is None or res.fun < best.fun:
                    best = res
            theta = best.x
            self.log_marginal_likelihood_value_ = float(-best.fun)
        else:
            theta = start
            self.log_marginal_likelihood_value_ = float(
                self.composite_log_marginal_likelihood(theta, X, y, blocks, eval_gradient=False)[0])
        ell, sy, sn = (float(v) for v in np.exp(theta))
        self.hyperparameters_ = GPHyperparameters(ell, sy, sn)
        self.X_train_ = X
        self.y_train_ = y
        self._mean_model = _ProcessConvolutionMean(X, y, self.hyperparameters_, float(self.mean_density),
                                                   float(self.cg_rtol), int(self.cg_maxiter))
        self.cg_iterations_ = self._mean_model.iterations
        self.cg_converged_ = self._mean_model.converged
        return self

    # ---- prediction --------------------------------------------------------------------------
    def _tiles(self) -> tuple[_TileIndex, float, float]:
        ell = self.hyperparameters_.length_scale
        tile = float(self.tile_size) * ell
        margin = float(self.variance_margin) * ell
        origin = np.floor(self.X_train_.min(axis=0) / tile) * tile
        return _TileIndex(self.X_train_, origin, tile), tile, margin

    def _variance_window(self, index: _TileIndex, tile_ij: np.ndarray, tile: float,
                         margin: float) -> _VarianceWindow | None:
        lo = index.origin + tile_ij * tile - margin
        hi = lo + tile + 2.0 * margin
        idx = index.points_in_box(lo, hi)
        if idx.size:
            pts = self.X_train_[idx]
            idx = idx[np.all((pts >= lo) & (pts <= hi), axis=1)]
        if idx.size == 0:
            return None
        return _VarianceWindow(self.X_train_[idx], self.hyperparameters_, lo, hi,
                               float(self.variance_density), _KEEP_RADIUS, float(self.jitter))

    def predict(self, X: np.ndarray, return_var: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Posterior mean and latent variance at positions ``X`` (n, 2) in ``map``, m."""
        X, _ = self._check_xy(X)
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

    def predict_grid(self, geometry: GridGeometry, return_var: bool = True,
                     dtype: np.dtype = np.float32) -> tuple[np.ndarray, np.ndarray | None]:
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
