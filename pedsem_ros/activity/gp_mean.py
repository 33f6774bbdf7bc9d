"""Global posterior mean of an activity GP in the weight-space form of the SE kernel (paper III-C.1).

See :class:`ProcessConvolutionMean`; positions in ``map`` (m).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import linalg, sparse
from scipy.sparse import linalg as sparse_linalg

from .gp_kernel import GPError, GPHyperparameters, TileIndex

__all__ = ['ProcessConvolutionMean', 'DENSE_NODES']

#: The process-convolution basis g is cut at this many widths a = l/sqrt(2) (weight exp(-18)).
_PC_CUTOFF = 6.0
#: Mean systems with at most this many lattice nodes are solved directly (dense Cholesky).
DENSE_NODES = 2500


def gauss_1d(d: np.ndarray, width: float, cutoff: float) -> np.ndarray:
    """``exp(-d^2 / (2 width^2))``, zero where ``|d| > cutoff``."""
    return np.where(np.abs(d) <= cutoff, np.exp(d * d * (-0.5 / (width * width))), 0.0)


class ProcessConvolutionMean:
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
                 rtol: float, maxiter: int, block: int = 12, overlap: int = 2,
                 dense_nodes: int = DENSE_NODES) -> None:
        """Solve for the weights given data ``X`` (n, 2), m, and ``y`` (n,) at hyperparameters ``hp``.

        ``density``: lattice nodes per length scale; ``rtol``, ``maxiter``: CG tolerance and cap;
        ``block``, ``overlap``: Schwarz blocks in nodes; systems of at most ``dense_nodes`` active
        nodes are solved directly.
        """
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
        if n <= dense_nodes:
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
            result: np.ndarray = v / self.prior_var + (Gt @ (G @ v)) * inv_noise
            return result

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
        weights = gauss_1d(coord[:, None] - nodes * self.spacing, self.width, self.cutoff)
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
        index = TileIndex(X, np.array([self.lattice0[0] * s, self.lattice0[1] * s]), block * s)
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
            ex = gauss_1d(X[rows, 0][:, None] - ((cols + self.lattice0[0]) * s)[None, :], a, cut)
            ey = gauss_1d(X[rows, 1][:, None] - ((lines + self.lattice0[1]) * s)[None, :], a, cut)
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

