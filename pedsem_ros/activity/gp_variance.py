"""Local posterior variance of an activity GP in one window of data (paper III-C.1).

See :class:`VarianceWindow`; positions in ``map`` (m), variances of the latent ``f``.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import linalg, ndimage

from .gp_kernel import GPHyperparameters, se_kernel

__all__ = ['VarianceWindow', 'KEEP_RADIUS']

#: Inducing lattice points are kept within this many length scales of a window's data.
KEEP_RADIUS = 3.0


class VarianceWindow:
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
        """Factor the window's covariance.

        Args:
            X: the window's data positions (n, 2), m. hp: the GP's hyperparameters.
            lo, hi: the window's corners (2,), m. density: lattice nodes per length scale.
            keep_radius: nodes are kept within this many length scales of the data.
            jitter: diagonal jitter of ``K_uu``, relative to ``sigma_y^2``.
        """
        self.hp = hp
        ell, sy2, sn = hp.length_scale, hp.signal_std ** 2, hp.noise_std
        self.signal_var = sy2
        self.spacing = ell / density
        self.i0 = np.ceil(lo / self.spacing).astype(np.int64)
        i1 = np.floor(hi / self.spacing).astype(np.int64)
        self.n_lat = np.maximum(i1 - self.i0 + 1, 0)                  # (nx, ny)
        self.kept = self._kept_nodes(X, keep_radius * ell)            # flat iy * nx + ix
        self.exact = len(X) <= len(self.kept)
        self.chol_b: np.ndarray | None = None                        # DTC only: L_B
        self.gram: np.ndarray | None = None                          # DTC only: A A' = B - I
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
        self.gram = A @ A.T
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
        result: np.ndarray = np.clip(var, 0.0, self.signal_var)
        return result

    def _dtc_quadratic_form(self) -> np.ndarray:
        """``D = K_uu^-1 - P^-1 = L_u^-T (I - B^-1) L_u^-1`` on the kept nodes, by triangular solves.

        ``I - B^-1 = B^-1 (B - I)`` is a Cholesky solve with ``B``, whose eigenvalues are >= 1, so
        no large matrices are subtracted (the explicit ``K_uu^-1 - P^-1`` cancels badly).
        """
        if self.chol_b is None or self.gram is None:
            raise ValueError('the quadratic form is of a DTC window, this one is exact')
        C = linalg.cho_solve((self.chol_b, True), self.gram, check_finite=False)
        C = 0.5 * (C + C.T)
        half = linalg.solve_triangular(self.chol, C, trans='T', lower=True, check_finite=False)   # L_u^-T C
        D = linalg.solve_triangular(self.chol, half.T, trans='T', lower=True, check_finite=False)
        result: np.ndarray = 0.5 * (D + D.T)
        return result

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
        result: np.ndarray = np.clip(sy2 - quad, 0.0, sy2)
        return result

