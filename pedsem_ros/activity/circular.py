"""Circular statistics and the projected normal distribution of pedestrian moving directions (paper III-C.2).

Angles are radians; wrapped angles lie in (-pi, pi]. The difference between 1 deg and 359 deg is
2 deg, not 358 deg. The angle helpers (``wrap_angle``, ``angle_difference``,
``axial_angle_difference``) are those of :mod:`pedsem_ros.core.geometry`, re-exported here.

The activity layer needs, per grid cell, the circular mean and circular variance of the moving
direction ``theta = atan2(v_y, v_x)`` when the velocity vector is bivariate normal,
``v ~ N((mu_x, mu_y), diag(var_x, var_y))`` (the paper's projected normal ``PN_2``). Both follow
from the first trigonometric moment ``E[e^{i theta}] = E[v / |v|]`` (``v`` read as a complex
number): the circular mean is its argument and the circular variance is ``1 - |E[e^{i theta}]|``.

The moment is computed here from the identity ``1/|v| = (2/sqrt(pi)) * int_0^inf exp(-t^2 |v|^2) dt``.
Exchanging expectation and integral (Fubini; the integrand is absolutely integrable) and using,
for ``X ~ N(mu, s^2)`` and ``a >= 0``,

    E[exp(-a X^2)]     = (1 + 2 a s^2)^(-1/2) exp(-a mu^2 / (1 + 2 a s^2))
    E[X exp(-a X^2)]   = mu / (1 + 2 a s^2) * E[exp(-a X^2)]

turns ``E[v/|v|]`` into a one-dimensional integral over ``t`` of closed-form terms, for any
diagonal covariance (including a zero variance in one axis). The integral is taken on a
logarithmic ``t`` scale with the trapezoidal rule, whose error falls exponentially with the node
count for such smooth, fast-decaying integrands (about 80-110 nodes give 1e-6). A quadrature of
the PN density over ``theta`` with a fixed angular grid would fail exactly where the model is
best informed: near data the direction is concentrated into a spike narrower than the grid,
and with very different variances in x and y the density has two narrow peaks. When
``|mu| >> sigma`` (``kappa = |mu|/sigma_max >= 40``) the second-order delta-method expansion is
used instead (error O(kappa^-4)), which is also the cheap common case on a path. Both are
checked in the tests against Monte Carlo sampling, against a fine quadrature of the PN density
over ``theta`` (:func:`projected_normal_density`) and against the isotropic closed form
(:func:`isotropic_mean_resultant_length`).
"""
from __future__ import annotations

import math
from typing import cast

import numpy as np
from scipy import special

from ..core.geometry import angle_difference, axial_angle_difference, wrap_angle

__all__ = [
    'wrap_angle', 'angle_difference', 'abs_angle_difference', 'axial_angle_difference',
    'circular_mean', 'circular_variance', 'mean_resultant',
    'projected_normal_moment', 'projected_normal_direction', 'isotropic_mean_resultant_length',
    'projected_normal_density',
]

_TWO_OVER_SQRT_PI = 2.0 / math.sqrt(math.pi)


def abs_angle_difference(a: np.ndarray | float, b: np.ndarray | float) -> np.ndarray:
    """Absolute angle between two directions, in [0, pi] (rad)."""
    return np.abs(angle_difference(a, b))


def mean_resultant(angles: np.ndarray, weights: np.ndarray | None = None, axis: int | None = None) -> np.ndarray:
    """Complex mean resultant ``sum w e^{i a} / sum w`` of angles (rad)."""
    z = np.exp(1j * np.asarray(angles, dtype=np.float64))
    result: np.ndarray
    if weights is None:
        result = np.mean(z, axis=axis)
    else:
        w = np.asarray(weights, dtype=np.float64)
        result = np.sum(w * z, axis=axis) / np.sum(w, axis=axis)
    return result


def circular_mean(angles: np.ndarray, weights: np.ndarray | None = None, axis: int | None = None) -> np.ndarray:
    """Circular mean of angles (rad), in (-pi, pi]; 0 when the resultant vanishes."""
    r = mean_resultant(angles, weights, axis)
    # r is numpy (never a Python float), so wrap_angle takes its array path.
    return cast(np.ndarray, wrap_angle(np.arctan2(np.imag(r), np.real(r))))


def circular_variance(angles: np.ndarray, weights: np.ndarray | None = None, axis: int | None = None) -> np.ndarray:
    """Circular variance ``1 - |mean resultant|`` of angles, in [0, 1]."""
    result: np.ndarray = 1.0 - np.abs(mean_resultant(angles, weights, axis))
    return result


def isotropic_mean_resultant_length(rho: np.ndarray | float) -> np.ndarray:
    """Mean resultant length ``|E[e^{i theta}]|`` of the isotropic projected normal.

    For ``v ~ N(mu, s^2 I)`` and ``rho = |mu| / s`` the direction has mean resultant length
    ``sqrt(pi/2) * (rho/2) * exp(-rho^2/4) * (I_0(rho^2/4) + I_1(rho^2/4))`` (modified Bessel
    functions), evaluated with exponentially scaled Bessel functions so that large ``rho`` does
    not overflow. It tends to 0 as ``rho -> 0`` and to 1 as ``rho -> inf``.
    """
    rho = np.asarray(rho, dtype=np.float64)
    x = 0.25 * rho * rho
    result: np.ndarray = math.sqrt(math.pi / 2.0) * 0.5 * rho * (special.ive(0, x) + special.ive(1, x))
    return result


def projected_normal_moment(mu_x: np.ndarray, mu_y: np.ndarray, var_x: np.ndarray, var_y: np.ndarray,
                            step: float = 0.35, concentrated_kappa: float = 40.0) -> np.ndarray:
    """First trigonometric moment ``E[e^{i theta}]`` of ``theta = arg(v)``, ``v ~ N(mu, diag(var))``.

    Args:
        mu_x, mu_y: mean velocity components (m/s), any broadcastable shapes.
        var_x, var_y: their variances (m^2/s^2), >= 0.
        step: trapezoidal step on the ``log t`` scale (0.35 gives an absolute error below ~1e-6).
        concentrated_kappa: above this ``|mu| / sqrt(max var)`` the second-order expansion
            ``E ~ u + (3 u (u'Su) - 2 S u - tr(S) u) / (2 |mu|^2)`` (``u = mu/|mu|``) is used; its
            error is O(kappa^-4).

    Returns:
        Complex array of the broadcast shape. ``E = 0`` where ``mu = 0`` (any variance), and
        ``E = mu / |mu|`` where both variances are 0.
    """
    mx, my, vx, vy = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (mu_x, mu_y, var_x, var_y)))
    if np.any(vx < 0.0) or np.any(vy < 0.0):
        raise ValueError('projected_normal_moment: variances must be non-negative')
    shape = mx.shape
    mx, my, vx, vy = (a.reshape(-1) for a in (mx, my, vx, vy))
    out = np.zeros(mx.shape, dtype=np.complex128)
    m2 = mx * mx + my * my
    v_max = np.maximum(vx, vy)
    nonzero = m2 > 0.0
    concentrated = nonzero & (m2 >= concentrated_kappa ** 2 * v_max)
    if np.any(concentrated):
        out[concentrated] = _concentrated_moment(mx[concentrated], my[concentrated],
                                                 vx[concentrated], vy[concentrated])
    spread = nonzero & ~concentrated
    if np.any(spread):
        out[spread] = _integral_moment(mx[spread], my[spread], vx[spread], vy[spread], step)
    return out.reshape(shape)


def _concentrated_moment(mx: np.ndarray, my: np.ndarray, vx: np.ndarray, vy: np.ndarray) -> np.ndarray:
    """Second-order (delta-method) expansion of ``E[v/|v|]`` for ``|mu| >> sigma``."""
    m2 = mx * mx + my * my
    r = np.sqrt(m2)
    ux, uy = mx / r, my / r
    quad = ux * ux * vx + uy * uy * vy          # u' S u
    trace = vx + vy
    ex = ux + (3.0 * ux * quad - 2.0 * vx * ux - trace * ux) / (2.0 * m2)
    ey = uy + (3.0 * uy * quad - 2.0 * vy * uy - trace * uy) / (2.0 * m2)
    result: np.ndarray = ex + 1j * ey
    return result


def _integral_moment(mx: np.ndarray, my: np.ndarray, vx: np.ndarray, vy: np.ndarray, step: float) -> np.ndarray:
    """``E[v/|v|]`` by the trapezoidal rule on ``u = log t`` (module docstring)."""
    m2 = mx * mx + my * my
    r0 = np.sqrt(m2 + vx + vy)                  # scale of |v|
    s_min = np.sqrt(np.minimum(vx, vy))
    # Below t = 1e-6/r0 the integrand (~ t mu in du) holds a relative 1e-6 of the mass; above
    # t = 300/s_min its t^-3 tail holds less than 1e-7.
    u_lo = np.log(1e-6 / r0)
    u_hi = np.log(300.0 / np.maximum(s_min, 1e-9 * r0))
    n_nodes = max(3, int(math.ceil(float(np.max(u_hi - u_lo)) / step)) + 1)
    h = (u_hi - u_lo) / (n_nodes - 1)           # per element, <= step
    u = u_lo[:, None] + h[:, None] * np.arange(n_nodes)[None, :]
    t2 = np.exp(2.0 * u)
    dx = 1.0 + 2.0 * t2 * vx[:, None]
    dy = 1.0 + 2.0 * t2 * vy[:, None]
    common = np.exp(u - t2 * (mx[:, None] ** 2 / dx + my[:, None] ** 2 / dy)) / np.sqrt(dx * dy)
    common[:, 0] *= 0.5
    common[:, -1] *= 0.5
    scale = _TWO_OVER_SQRT_PI * h
    re = scale * np.sum(common / dx, axis=1) * mx
    im = scale * np.sum(common / dy, axis=1) * my
    result: np.ndarray = re + 1j * im
    return result


def projected_normal_direction(mu_x: np.ndarray, mu_y: np.ndarray, var_x: np.ndarray, var_y: np.ndarray,
                               chunk_size: int = 32768) -> tuple[np.ndarray, np.ndarray]:
    """Circular mean (rad, (-pi, pi]) and circular variance ([0, 1]) of the projected normal.

    Vectorised over arrays of any shape, processed in chunks of ``chunk_size`` elements to bound
    memory (about ``chunk_size * 100 * 40`` bytes per chunk). Where the mean velocity is exactly
    zero the direction is undefined: the mean is reported as 0 and the variance as 1.
    """
    mx, my, vx, vy = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (mu_x, mu_y, var_x, var_y)))
    shape = mx.shape
    flat = [a.reshape(-1) for a in (mx, my, vx, vy)]
    n = flat[0].size
    mean = np.empty(n, dtype=np.float64)
    var = np.empty(n, dtype=np.float64)
    for start in range(0, n, chunk_size):
        sl = slice(start, min(n, start + chunk_size))
        moment = projected_normal_moment(flat[0][sl], flat[1][sl], flat[2][sl], flat[3][sl])
        mean[sl] = wrap_angle(np.arctan2(moment.imag, moment.real))
        var[sl] = np.clip(1.0 - np.abs(moment), 0.0, 1.0)
    return mean.reshape(shape), var.reshape(shape)


def projected_normal_density(theta: np.ndarray, mu: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """Density (1/rad) of the projected normal ``PN_2(mu, cov)`` at angles ``theta`` (rad).

    With ``u = (cos theta, sin theta)``, ``A = u' S^-1 u``, ``B = u' S^-1 mu``, ``C = mu' S^-1 mu``
    and ``D = B / sqrt(A)``: ``p(theta) = exp(-C/2) / (2 pi sqrt|S| A) * (1 + D Phi(D) / phi(D))``,
    the standard form of the paper's III-C.2 expression. ``mu`` is ``(2,)`` and ``cov`` ``(2, 2)``
    (positive definite) or broadcastable stacks ``(..., 2)`` / ``(..., 2, 2)`` against ``theta``.
    """
    theta = np.asarray(theta, dtype=np.float64)
    mu = np.asarray(mu, dtype=np.float64)
    cov = np.asarray(cov, dtype=np.float64)
    det = cov[..., 0, 0] * cov[..., 1, 1] - cov[..., 0, 1] * cov[..., 1, 0]
    if np.any(det <= 0.0):
        raise ValueError('projected_normal_density: covariance must be positive definite')
    inv00 = cov[..., 1, 1] / det
    inv11 = cov[..., 0, 0] / det
    inv01 = -cov[..., 0, 1] / det
    c, s = np.cos(theta), np.sin(theta)
    a = inv00 * c * c + 2.0 * inv01 * c * s + inv11 * s * s
    b = (inv00 * mu[..., 0] + inv01 * mu[..., 1]) * c + (inv01 * mu[..., 0] + inv11 * mu[..., 1]) * s
    cc = inv00 * mu[..., 0] ** 2 + 2.0 * inv01 * mu[..., 0] * mu[..., 1] + inv11 * mu[..., 1] ** 2
    d = b / np.sqrt(a)
    sqrt_det = np.sqrt(det)
    # p = exp(-C/2) / (2 pi sqrt|S| A) + D Phi(D) exp(-(C - D^2)/2) / (sqrt(2 pi) sqrt|S| A);
    # C - D^2 >= 0 (Cauchy-Schwarz in the S^-1 metric), so neither term overflows.
    gap = np.maximum(cc - d * d, 0.0)
    first = np.exp(-0.5 * cc) / (2.0 * math.pi * sqrt_det * a)
    second = d * special.ndtr(d) * np.exp(-0.5 * gap) / (math.sqrt(2.0 * math.pi) * sqrt_det * a)
    result: np.ndarray = first + second
    return result
