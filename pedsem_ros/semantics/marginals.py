"""Per-cell marginals of the binary Potts MRF: the published path probability.

The minimum cut (:func:`pedsem_ros.semantics.mrf.minimise_binary_mrf`) gives the single most
probable labelling, so a layer made from it is only ever 0 or 1. The same energy defines a
distribution over labellings, ``p(x) ∝ exp(-E(x))`` (the unaries are negative log-likelihoods,
so the temperature is 1), and its per-cell marginals ``p(x_i = 1)`` are what a threshold on a
probability layer should mean. They are estimated by Gibbs sampling:

* the conditional of one cell given its neighbours is
  ``logit p(x_i = 1 | x_N) = U_i(0) - U_i(1) + sum_j w_ij (2 x_j - 1)``;
* cells are updated a colour class at a time (2 colours on the 4-neighbourhood, 4 on the
  8-neighbourhood), so that no two cells updated together are neighbours: each vectorised
  update is an exact Gibbs step;
* the chain starts from the minimum-cut labelling (a mode, so little burn-in is needed), and
  the estimate averages the *conditional probabilities* after burn-in rather than the sampled
  labels (Rao-Blackwellisation: lower variance, and exact when ``beta = 0``);
* cells whose conditional at the starting labelling is within ``exp(-tolerance)`` of 0 or 1,
  and whose neighbours' conditionals are too, out to ``reach`` cells, are left out of the chain:
  their neighbourhood is certain and stays put, so they get their conditional given the final
  sample of their neighbours. On a map where most cells have no tracks the chain runs on the
  cells near the walked ways only. The default ``tolerance`` of ln 200 keeps every left-out cell
  within 0.005 of its bound, half the resolution of the published ``round(100 p)``; the test
  suite checks the result against the chain over every cell.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.ndimage as ndi
from scipy.special import expit

from pedsem_ros.semantics.mrf import neighbour_offsets

__all__ = ['gibbs_marginals']


def _neighbours(shape: tuple[int, int], cells: np.ndarray, connectivity: int, beta: float,
                mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flat neighbour indices and edge weights ``(n, K)`` of flat ``cells`` (weight 0: no edge)."""
    height, width = shape
    rows, cols = np.divmod(cells, width)
    forward = neighbour_offsets(connectivity, beta)
    offsets = forward + [(-dr, -dc, w) for dr, dc, w in forward]
    index = np.zeros((cells.size, len(offsets)), dtype=np.int64)
    weight = np.zeros((cells.size, len(offsets)))
    flat_mask = mask.ravel()
    for k, (d_row, d_col, w) in enumerate(offsets):
        r, c = rows + d_row, cols + d_col
        inside = (r >= 0) & (r < height) & (c >= 0) & (c < width)
        flat = np.where(inside, r * width + c, cells)
        edge = inside & flat_mask[flat]
        index[:, k] = np.where(edge, flat, cells)
        weight[:, k] = np.where(edge, w, 0.0)
    return index, weight


def gibbs_marginals(unary0: np.ndarray, unary1: np.ndarray, beta: float, connectivity: int = 4,
                    mask: np.ndarray | None = None, init: np.ndarray | None = None, n_sweeps: int = 200,
                    burn_in: int | None = None, random_state: int = 0, tolerance: float = math.log(200.0),
                    reach: int = 2, return_sample: bool = False) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Marginals ``p(x_i = 1)`` of ``p(x) ∝ exp(-E(x))`` for the Potts energy of :mod:`.mrf`.

    Args:
        unary0, unary1: cost of label 0 / 1 per cell (nats), ``(height, width)``, finite in ``mask``.
        beta: Potts weight (>= 0), nats per unequal neighbour pair.
        connectivity: 4 or 8 (diagonals weigh ``beta / sqrt 2``, as in the cut).
        mask: cells of the field (default all); the result is NaN elsewhere.
        init: starting labelling (bool), e.g. the minimum cut; default the unary-only labels.
        n_sweeps: sweeps kept for the estimate (each updates every chain cell once).
        burn_in: sweeps discarded first; default ``n_sweeps // 5``.
        random_state: seed of the sampler.
        tolerance: nats beyond which a cell's conditional counts as certain (module docstring);
            ``inf`` runs the chain on every cell.
        reach: cells around an uncertain cell that stay in the chain.
        return_sample: also return the final sampled labelling (bool).
    """
    unary0 = np.asarray(unary0, dtype=np.float64)
    unary1 = np.asarray(unary1, dtype=np.float64)
    shape = unary0.shape
    if unary0.ndim != 2 or unary1.shape != shape:
        raise ValueError(f'unaries must be two 2-D arrays of one shape, got {unary0.shape} and {unary1.shape}')
    if not (math.isfinite(beta) and beta >= 0.0):
        raise ValueError(f'beta must be finite and >= 0, got {beta!r}')
    if n_sweeps < 1:
        raise ValueError(f'n_sweeps must be at least 1, got {n_sweeps!r}')
    mask = np.ones(shape, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if mask.shape != shape:
        raise ValueError(f'mask has shape {mask.shape}, unaries {shape}')
    if not (np.all(np.isfinite(unary0[mask])) and np.all(np.isfinite(unary1[mask]))):
        raise ValueError('unaries must be finite inside the mask')
    burn_in = n_sweeps // 5 if burn_in is None else int(burn_in)
    if reach < 0:
        raise ValueError(f'reach must be >= 0, got {reach!r}')
    rng = np.random.default_rng(random_state)
    field = np.flatnonzero(mask.ravel())
    evidence = (unary0 - unary1).ravel()[field]           # logit of label 1 from the unaries alone
    labels = np.zeros(unary0.size, dtype=bool)
    start = evidence > 0.0 if init is None else np.asarray(init, dtype=bool).ravel()[field]
    labels[field] = start
    neighbour, weight = _neighbours(shape, field, connectivity, beta, mask)
    spins = 2.0 * labels[neighbour] - 1.0
    uncertain = np.zeros(unary0.size, dtype=bool)
    uncertain[field] = np.abs(evidence + np.sum(weight * spins, axis=1)) < tolerance
    if reach > 0 and uncertain.any() and math.isfinite(tolerance):
        structure = np.ones((3, 3), dtype=bool) if connectivity == 8 else None
        uncertain = ndi.binary_dilation(uncertain.reshape(shape), structure=structure, iterations=reach).ravel()
    chain = uncertain[field] if math.isfinite(tolerance) else np.ones(field.size, dtype=bool)
    rows, cols = np.divmod(field, shape[1])
    colour = (rows + cols) % 2 if connectivity == 4 else (rows % 2) * 2 + (cols % 2)
    groups = [np.flatnonzero(chain & (colour == c)) for c in np.unique(colour)]
    total = np.zeros(field.size)

    def conditional(members: np.ndarray) -> np.ndarray:
        spins = 2.0 * labels[neighbour[members]] - 1.0
        return np.asarray(expit(evidence[members] + np.sum(weight[members] * spins, axis=1)))

    for sweep in range(burn_in + n_sweeps):
        for members in groups:
            if members.size == 0:
                continue
            p = conditional(members)
            labels[field[members]] = rng.random(members.size) < p
            if sweep >= burn_in:
                total[members] += p
    marginal = np.empty(field.size)
    marginal[chain] = total[chain] / n_sweeps
    outside = np.flatnonzero(~chain)
    marginal[outside] = conditional(outside)
    out: np.ndarray = np.full(unary0.size, np.nan)
    out[field] = marginal
    out = out.reshape(shape)
    if return_sample:
        return out, labels.reshape(shape) & mask
    return out
