"""Binary pairwise MRF on the grid (paper Section IV-A.2), minimised exactly by one s-t minimum cut.

Energy of a labelling ``x`` (``x_i = 1`` the class: path, crossing or sidewalk)::

    E(x) = sum_i U_i(x_i) + sum_{(i, j) neighbours} w_ij * [x_i != x_j]

with ``w_ij = beta`` on the 4-neighbourhood and, for ``connectivity=8``, ``beta / sqrt(2)`` on
the diagonals (so that the boundary cost approximates its Euclidean length). The Potts term is
submodular, so the global minimum is one minimum cut (Kolmogorov & Zabih, PAMI 2004) of the graph

* source ``s`` -> cell ``i`` with capacity ``U_i(0) - U_i(1)`` where that is positive (paid when
  ``i`` takes label 0), cell ``i`` -> sink ``t`` with ``U_i(1) - U_i(0)`` where positive (paid
  for label 1) — a per-cell constant was subtracted, which does not move the minimum;
* ``i <-> j`` with ``w_ij`` both ways (paid when the labels differ).

Label 1 is the source side of the cut: the cells reachable from ``s`` in the residual graph of a
maximum flow (``scipy.sparse.csgraph.maximum_flow``, Dinic).

**Integer capacities and precision.** maximum_flow needs integer (int32) capacities, so every
unary difference and every edge weight is multiplied by ``scale`` and rounded. The labelling is
exactly optimal for the rounded energy; each rounded term is within ``0.5 / scale`` of the true
one, so its true energy exceeds the true minimum by at most ``(n_cells + n_edges) / scale``
(reported as :attr:`MinCutResult.suboptimality_bound`). ``scale`` defaults to ``1e6`` (each term
resolved to 5e-7) and is lowered automatically if a capacity would exceed ``max_capacity``
(2^30, below the int32 limit of scipy's capacities; the flow value itself is int64).

**Exact reduction (persistency).** A cell whose unary preference for one label exceeds the sum
of its edge weights takes that label in *every* minimum (flipping it could only lower the energy),
so it is fixed before the cut and its edges become unary terms of its free neighbours. On a map
where most cells have no tracks this leaves a small graph, and the result is still exact.

:func:`icm` (iterated conditional modes, Besag 1986) is the simple local baseline used in tests
and benchmarks. :class:`TwoClassGaussian` provides the paper's Gaussian unaries
``log(sqrt(2 pi) sigma_c) + (I - mu_c)^2 / (2 sigma_c^2)`` with class parameters learned from
labelled cells or by EM.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.ndimage as ndi
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, maximum_flow
from scipy.special import expit, logsumexp

__all__ = [
    'MinCutResult', 'neighbour_offsets', 'potts_energy', 'minimise_binary_mrf', 'icm',
    'probability_unaries', 'TwoClassGaussian', 'gaussian_cost', 'smooth_probability',
    'remove_small_fragments',
]

_INT32_MAX = 2**31 - 1


def neighbour_offsets(connectivity: int, beta: float) -> list[tuple[int, int, float]]:
    """Forward neighbour offsets ``(d_row, d_col, weight)``: each undirected edge appears once."""
    if connectivity == 4:
        return [(0, 1, beta), (1, 0, beta)]
    if connectivity == 8:
        diagonal = beta / math.sqrt(2.0)
        return [(0, 1, beta), (1, 0, beta), (1, 1, diagonal), (1, -1, diagonal)]
    raise ValueError(f'connectivity must be 4 or 8, got {connectivity!r}')


def _pairs(shape: tuple[int, int], d_row: int, d_col: int) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices ``(a, b)`` of every in-grid pair with ``b = a + (d_row, d_col)``."""
    height, width = shape
    index = np.arange(height * width).reshape(shape)
    r0, r1 = (0, height - d_row) if d_row >= 0 else (-d_row, height)
    c0, c1 = (0, width - d_col) if d_col >= 0 else (-d_col, width)
    a = index[r0:r1, c0:c1]
    b = index[r0 + d_row:r1 + d_row, c0 + d_col:c1 + d_col]
    return a.ravel(), b.ravel()


def _edges(shape: tuple[int, int], connectivity: int, beta: float,
           mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All undirected edges between cells of ``mask``: flat ``a``, ``b`` and float weight."""
    flat_mask = mask.ravel()
    parts_a, parts_b, parts_w = [], [], []
    for d_row, d_col, weight in neighbour_offsets(connectivity, beta):
        a, b = _pairs(shape, d_row, d_col)
        keep = flat_mask[a] & flat_mask[b]
        parts_a.append(a[keep])
        parts_b.append(b[keep])
        parts_w.append(np.full(int(keep.sum()), weight))
    return np.concatenate(parts_a), np.concatenate(parts_b), np.concatenate(parts_w)


def _check_unaries(unary0: np.ndarray, unary1: np.ndarray, beta: float,
                   mask: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    unary0 = np.asarray(unary0, dtype=np.float64)
    unary1 = np.asarray(unary1, dtype=np.float64)
    if unary0.ndim != 2 or unary0.shape != unary1.shape:
        raise ValueError(f'unaries must be two 2-D arrays of one shape, got {unary0.shape} and {unary1.shape}')
    if not (math.isfinite(beta) and beta >= 0.0):
        raise ValueError(f'beta must be finite and >= 0, got {beta!r}')
    mask = np.ones(unary0.shape, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
    if mask.shape != unary0.shape:
        raise ValueError(f'mask has shape {mask.shape}, unaries {unary0.shape}')
    if not (np.all(np.isfinite(unary0[mask])) and np.all(np.isfinite(unary1[mask]))):
        raise ValueError('unaries must be finite inside the mask (clip log-probabilities first)')
    return unary0, unary1, mask


def potts_energy(labels: np.ndarray, unary0: np.ndarray, unary1: np.ndarray, beta: float,
                 connectivity: int = 4, mask: np.ndarray | None = None) -> float:
    """Energy ``E(x)`` of a bool labelling (cells outside ``mask`` are not part of the field)."""
    unary0, unary1, mask = _check_unaries(unary0, unary1, beta, mask)
    labels = np.asarray(labels, dtype=bool)
    energy = float(np.sum(np.where(labels, unary1, unary0)[mask]))
    flat = labels.ravel()
    a, b, w = _edges(labels.shape, connectivity, beta, mask)
    return energy + float(np.sum(w[flat[a] != flat[b]]))


@dataclasses.dataclass
class MinCutResult:
    """Outcome of :func:`minimise_binary_mrf`."""

    labels: np.ndarray          # bool (height, width); False outside the mask
    energy: float               # true (unrounded) energy of ``labels``
    scale: float                # energy units -> integer capacity units
    suboptimality_bound: float  # energy(labels) - min energy <= this (rounding), energy units
    n_cells: int                # cells in the field (the mask)
    n_free: int                 # cells left in the graph after the persistency reduction
    flow_value: int             # maximum flow of the rounded graph, capacity units


def minimise_binary_mrf(unary0: np.ndarray, unary1: np.ndarray, beta: float, connectivity: int = 4,
                        mask: np.ndarray | None = None, scale: float = 1e6,
                        max_capacity: int = 2**30, reduce: bool = True) -> MinCutResult:
    """Exact minimum of the binary Potts energy by one s-t minimum cut.

    Args:
        unary0, unary1: cost of label 0 / label 1 per cell, ``(height, width)``, finite in ``mask``.
        beta: Potts weight (>= 0), energy units per unequal neighbour pair.
        connectivity: 4 or 8.
        mask: cells that belong to the field (default all); others get label 0 and no edges.
        scale: capacity units per energy unit (precision ``0.5 / scale`` per term).
        max_capacity: upper bound on any integer capacity (int32 range); lowers ``scale`` if needed.
        reduce: fix persistent cells before the cut (exact; see the module docstring).
    """
    unary0, unary1, mask = _check_unaries(unary0, unary1, beta, mask)
    if not (scale > 0.0):
        raise ValueError(f'scale must be positive, got {scale!r}')
    shape = unary0.shape
    n = unary0.size
    a, b, w = _edges(shape, connectivity, beta, mask)
    diff = (unary0 - unary1).ravel()
    diff[~mask.ravel()] = 0.0
    # Largest possible terminal capacity: |U0 - U1| plus every incident edge (at most 8 beta).
    largest = float(np.max(np.abs(diff))) + 8.0 * beta if n else 0.0
    if largest * scale > min(max_capacity, _INT32_MAX):
        scale = min(max_capacity, _INT32_MAX) / max(largest, 1e-300)
    diff_q = np.rint(diff * scale).astype(np.int64)
    w_q = np.rint(w * scale).astype(np.int64)

    labels = np.zeros(n, dtype=bool)
    free = mask.ravel().copy()
    if reduce and a.size:
        incident = np.bincount(a, weights=w_q, minlength=n) + np.bincount(b, weights=w_q, minlength=n)
        fixed_one = free & (diff_q > incident)
        fixed_zero = free & (-diff_q > incident)
        labels[fixed_one] = True
        free &= ~(fixed_one | fixed_zero)
    elif reduce:
        labels[free & (diff_q > 0)] = True
        free[:] = False
    n_free = int(free.sum())
    flow_value = 0
    if n_free:
        # Edges to fixed neighbours become unary terms of the free cell.
        term = diff_q.copy()
        for src, dst in ((a, b), (b, a)):
            boundary = free[src] & ~free[dst]
            sign = np.where(labels[dst[boundary]], 1, -1)  # fixed 1: label 0 pays w (d += w)
            np.add.at(term, src[boundary], sign * w_q[boundary])
        inner = free[a] & free[b] & (w_q > 0)
        node = np.full(n, -1, dtype=np.int64)
        node[free] = np.arange(n_free)
        term_f = term[free]
        source, sink = n_free, n_free + 1
        pos = np.flatnonzero(term_f > 0)
        neg = np.flatnonzero(term_f < 0)
        ia, ib, iw = node[a[inner]], node[b[inner]], w_q[inner]
        rows = np.concatenate([np.full(pos.size, source), neg, ia, ib])
        cols = np.concatenate([pos, np.full(neg.size, sink), ib, ia])
        caps = np.concatenate([term_f[pos], -term_f[neg], iw, iw])
        if caps.size and caps.max() > _INT32_MAX:
            raise OverflowError('a capacity exceeds int32 after the reduction; lower scale')
        graph = sp.csr_array((caps.astype(np.int32), (rows, cols)), shape=(n_free + 2, n_free + 2))
        graph.sum_duplicates()
        result = maximum_flow(graph, source, sink)
        flow_value = int(result.flow_value)
        residual = (graph - result.flow).tocsr()
        residual.data[residual.data < 0] = 0  # cannot happen for a valid flow; guards the BFS
        residual.eliminate_zeros()
        reached = breadth_first_order(residual, source, directed=True, return_predecessors=False)
        on_source = np.zeros(n_free + 2, dtype=bool)
        on_source[reached] = True
        labels[np.flatnonzero(free)] = on_source[:n_free]
    labels = labels.reshape(shape) & mask
    n_cells = int(mask.sum())
    return MinCutResult(
        labels=labels,
        energy=potts_energy(labels, unary0, unary1, beta, connectivity, mask),
        scale=float(scale),
        suboptimality_bound=float((n_cells + a.size) / scale),
        n_cells=n_cells, n_free=n_free, flow_value=flow_value,
    )


def _shift(field: np.ndarray, d_row: int, d_col: int) -> np.ndarray:
    """``out[r, c] = field[r + d_row, c + d_col]`` (0 beyond the grid)."""
    out = np.zeros_like(field)
    height, width = field.shape
    src_r = slice(max(d_row, 0), height + min(d_row, 0))
    dst_r = slice(max(-d_row, 0), height + min(-d_row, 0))
    src_c = slice(max(d_col, 0), width + min(d_col, 0))
    dst_c = slice(max(-d_col, 0), width + min(-d_col, 0))
    out[dst_r, dst_c] = field[src_r, src_c]
    return out


def icm(unary0: np.ndarray, unary1: np.ndarray, beta: float, connectivity: int = 4,
        mask: np.ndarray | None = None, init: np.ndarray | None = None,
        max_iterations: int = 100) -> np.ndarray:
    """Iterated conditional modes: a local minimum of the same energy (the simple baseline).

    Starts from the unary-only labelling (or ``init``) and sets each cell to its best label given
    its neighbours, a colour class at a time (2 colours for 4-connectivity, 4 for 8) so that the
    vectorised updates are exactly sequential ICM. Stops when no cell changes.
    """
    unary0, unary1, mask = _check_unaries(unary0, unary1, beta, mask)
    labels = (unary1 < unary0) if init is None else np.asarray(init, dtype=bool).copy()
    labels &= mask
    forward = neighbour_offsets(connectivity, beta)
    offsets = forward + [(-dr, -dc, wt) for dr, dc, wt in forward]
    rows, cols = np.indices(unary0.shape)
    if connectivity == 4:
        colours = [((rows + cols) % 2) == k for k in (0, 1)]
    else:
        colours = [((rows % 2) * 2 + (cols % 2)) == k for k in range(4)]
    in_field = mask.astype(np.float64)
    for _ in range(max_iterations):
        changed = False
        for colour in colours:
            ones = (labels & mask).astype(np.float64)
            cost_if_zero = unary0.copy()
            cost_if_one = unary1.copy()
            for d_row, d_col, weight in offsets:
                n_ones = _shift(ones, d_row, d_col)
                n_field = _shift(in_field, d_row, d_col)
                cost_if_zero += weight * n_ones
                cost_if_one += weight * (n_field - n_ones)
            update = colour & mask
            new = cost_if_one < cost_if_zero
            if np.any(new[update] != labels[update]):
                changed = True
                labels[update] = new[update]
        if not changed:
            break
    return labels


def probability_unaries(probability: np.ndarray, floor: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Unaries ``(-log(1 - p), -log p)`` of a class probability (clipped to [floor, 1 - floor]).

    Used to smooth the naive Bayes posteriors of crossing and sidewalk with the same MRF
    (paper IV-B.3: "a place's probability of crossing as a feature"). NaN gives 0 for both.
    """
    p = np.asarray(probability, dtype=np.float64)
    known = np.isfinite(p)
    p = np.clip(np.where(known, p, 0.5), floor, 1.0 - floor)
    unary0 = np.where(known, -np.log1p(-p), 0.0)
    unary1 = np.where(known, -np.log(p), 0.0)
    return unary0, unary1


def gaussian_cost(values: np.ndarray, mean: float, std: float) -> np.ndarray:
    """Negative log of the normal density: ``log(sqrt(2 pi) std) + (v - mean)^2 / (2 std^2)``."""
    values = np.asarray(values, dtype=np.float64)
    return math.log(math.sqrt(2.0 * math.pi) * std) + (values - mean) ** 2 / (2.0 * std * std)


class TwoClassGaussian:
    """Gaussian class-conditional model of a scalar feature (the path MRF's intensity unaries).

    ``fit(values, labels)`` takes the class means and standard deviations from labelled cells
    (the paper's "learned through training data"); ``fit(values)`` without labels runs EM on a
    two-component 1-D Gaussian mixture, initialised from the lower and upper quartiles, the
    upper component being the class. Standard deviations are floored at ``min_std``.

    Attributes after fit: ``mean_``, ``std_`` (arrays ``[non-class, class]``), ``weight_`` (class
    share), ``n_iter_`` (EM iterations, 0 when supervised), ``converged_``.
    """

    def __init__(self, min_std: float = 0.02, max_iter: int = 200, tol: float = 1e-8) -> None:
        self.min_std = min_std
        self.max_iter = max_iter
        self.tol = tol

    def set_params(self, mean: tuple[float, float], std: tuple[float, float],
                   weight: float = 0.5) -> TwoClassGaussian:
        """Use fixed parameters ``[non-class, class]`` (e.g. from a configuration file)."""
        if min(std) <= 0.0:
            raise ValueError(f'standard deviations must be positive, got {std!r}')
        self.mean_ = np.asarray(mean, dtype=np.float64)
        self.std_ = np.asarray(std, dtype=np.float64)
        self.weight_ = float(weight)
        self.n_iter_ = 0
        self.converged_ = True
        return self

    def fit(self, values: np.ndarray, labels: np.ndarray | None = None) -> TwoClassGaussian:
        values = np.asarray(values, dtype=np.float64).ravel()
        if labels is not None:
            labels = np.asarray(labels, dtype=bool).ravel()
            if labels.shape != values.shape:
                raise ValueError('labels and values differ in size')
            keep = np.isfinite(values)
            values, labels = values[keep], labels[keep]
            if labels.sum() < 2 or (~labels).sum() < 2:
                raise ValueError('supervised fit needs at least two cells of each class')
            mean = np.array([values[~labels].mean(), values[labels].mean()])
            std = np.array([values[~labels].std(), values[labels].std()])
            return self.set_params(tuple(mean), tuple(np.maximum(std, self.min_std)), float(labels.mean()))
        values = values[np.isfinite(values)]
        if values.size < 4:
            raise ValueError(f'EM needs at least 4 finite values, got {values.size}')
        low, high = np.quantile(values, [0.25, 0.75])
        if high - low < self.min_std:
            low, high = values.min(), values.max()
        mean = np.array([low, high], dtype=np.float64)
        std = np.full(2, max(values.std() / 2.0, self.min_std))
        weight = np.array([0.5, 0.5])
        previous = -np.inf
        converged = False
        iteration = 0
        for iteration in range(1, self.max_iter + 1):  # noqa: B007 - the count is kept after the loop
            # E step in log space.
            log_joint = np.log(weight)[None, :] - np.stack([gaussian_cost(values, m, s) for m, s in zip(mean, std)],
                                                           axis=1)
            log_norm = logsumexp(log_joint, axis=1)
            responsibility = np.exp(log_joint - log_norm[:, None])
            # M step.
            mass = responsibility.sum(axis=0) + 1e-12
            weight = mass / mass.sum()
            mean = (responsibility * values[:, None]).sum(axis=0) / mass
            std = np.sqrt((responsibility * (values[:, None] - mean[None, :]) ** 2).sum(axis=0) / mass)
            std = np.maximum(std, self.min_std)
            log_likelihood = float(log_norm.mean())
            if abs(log_likelihood - previous) < self.tol:
                converged = True
                break
            previous = log_likelihood
        order = np.argsort(mean)  # component 1 = the class = the higher mean
        self.set_params(tuple(mean[order]), tuple(std[order]), float(weight[order][1]))
        self.n_iter_ = iteration
        self.converged_ = converged
        return self

    def unaries(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-cell costs ``(U(non-class), U(class))`` of the paper's Gaussian energy."""
        return (gaussian_cost(values, self.mean_[0], self.std_[0]),
                gaussian_cost(values, self.mean_[1], self.std_[1]))

    def posterior(self, values: np.ndarray, prior: float = 0.5) -> np.ndarray:
        """``p(class | value)`` with class prior ``prior`` (the per-cell, unsmoothed probability)."""
        cost0, cost1 = self.unaries(values)
        return np.asarray(expit(cost0 - cost1 + math.log(prior / (1.0 - prior))))


def smooth_probability(probability: np.ndarray, beta: float, connectivity: int = 4,
                       valid: np.ndarray | None = None, floor: float = 1e-6,
                       scale: float = 1e6) -> MinCutResult:
    """Spatially coherent labels from a per-cell class probability: the MRF with
    :func:`probability_unaries` on the ``valid`` cells (default: where ``probability`` is finite)."""
    probability = np.asarray(probability, dtype=np.float64)
    valid = np.isfinite(probability) if valid is None else (np.asarray(valid, dtype=bool) & np.isfinite(probability))
    unary0, unary1 = probability_unaries(probability, floor)
    return minimise_binary_mrf(unary0, unary1, beta, connectivity, mask=valid, scale=scale)


def remove_small_fragments(labels: np.ndarray, min_cells: int, connectivity: int = 8) -> np.ndarray:
    """Drop the connected components of a bool layer with fewer than ``min_cells`` cells."""
    labels = np.asarray(labels, dtype=bool)
    if min_cells <= 1 or not labels.any():
        return labels.copy()
    structure = np.ones((3, 3), dtype=bool) if connectivity == 8 else None
    components, count = ndi.label(labels, structure=structure)
    sizes = np.bincount(components.ravel(), minlength=count + 1)
    keep = sizes >= min_cells
    keep[0] = False
    return np.asarray(keep[components])
