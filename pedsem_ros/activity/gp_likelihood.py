"""Hyperparameters of the activity GPs by maximum composite marginal likelihood (paper III-C.1).

The objective is the sum of the exact log marginal likelihoods of spatial blocks of a seeded
subsample (:func:`.gp_kernel.spatial_blocks`), each with its analytic gradient (Rasmussen &
Williams eq. 5.9), maximised by L-BFGS-B in log space ``(log l, log sigma_y, log sigma_n)``.
With one block it is scikit-learn's objective.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import linalg, optimize
from scipy.linalg import lapack

from .gp_kernel import squared_distances

__all__ = ['block_log_marginal_likelihood', 'composite_log_marginal_likelihood', 'maximise_likelihood']

_LOG_2PI = math.log(2.0 * math.pi)


def block_log_marginal_likelihood(X: np.ndarray, y: np.ndarray, log_params: np.ndarray, eval_gradient: bool = True,
                                  sqdist: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """Exact log marginal likelihood of one block and its gradient.

    Args:
        X: positions (n, 2), m. y: targets (n,).
        log_params: ``(log l, log sigma_y, log sigma_n)``.
        sqdist: ``squared_distances(X, X)`` if the caller keeps it between evaluations (the optimiser does).

    Returns:
        ``(lml, d lml / d log_params)``; ``(-inf, zeros)`` if the covariance is not positive
        definite at these parameters.
    """
    ell, sy, sn = np.exp(log_params)
    n = len(y)
    d2 = squared_distances(X, X) if sqdist is None else sqdist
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

def composite_log_marginal_likelihood(log_params: np.ndarray, X: np.ndarray, y: np.ndarray,
                                      blocks: list[np.ndarray], eval_gradient: bool = True,
                                      sqdists: list[np.ndarray] | None = None) -> tuple[float, np.ndarray]:
    """Sum over ``blocks`` (index arrays into ``X`` (n, 2), m, and ``y``) of
    :func:`block_log_marginal_likelihood` and of its gradients; ``(-inf, zeros)`` if any block's
    covariance is not positive definite.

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


def maximise_likelihood(X: np.ndarray, y: np.ndarray, blocks: list[np.ndarray],
                        starts: list[np.ndarray], bounds: np.ndarray) -> tuple[np.ndarray, float]:
    """Best L-BFGS-B optimum of the composite likelihood over ``starts`` (log parameters).

    Args:
        X: positions (n, 2), m. y: targets (n,). blocks: index arrays (:func:`composite_log_marginal_likelihood`).
        starts: initial ``(log l, log sigma_y, log sigma_n)``, at least one. bounds: (3, 2), log space.

    Returns:
        ``(log_params, lml)`` at the best optimum.
    """
    sqdists = [squared_distances(X[idx], X[idx]) for idx in blocks]   # fixed while the optimiser runs

    def negative(theta: np.ndarray) -> tuple[float, np.ndarray]:
        value, grad = composite_log_marginal_likelihood(theta, X, y, blocks, sqdists=sqdists)
        if not np.isfinite(value):
            return 1e300, np.zeros(3)
        return -value, -grad

    best_theta, best_value = starts[0], -np.inf
    for theta0 in starts:
        res = optimize.minimize(negative, theta0, jac=True, method='L-BFGS-B', bounds=bounds)
        if best_value == -np.inf or -float(res.fun) > best_value:
            best_theta, best_value = np.asarray(res.x, dtype=np.float64), -float(res.fun)
    return best_theta, best_value
