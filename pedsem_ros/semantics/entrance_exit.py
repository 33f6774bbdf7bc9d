"""Entrance/exit (paper Section IV-B.2): naive Bayes cells, then objects by GMM with BIC.

An entrance/exit is where pedestrian flow crosses the road boundary: a footpath meeting the
road, or either end of a crossing. The classifier combines four feature models
(:mod:`pedsem_ros.semantics.feature_models`): on the path, direction perpendicular to the
nearest road link, low direction variance, close to the road boundary (within ``radius``).
Cells with ``p(EE | F) > threshold`` (0.5 in the paper) are EE cells; they are clustered into
EE objects by a Gaussian mixture (``sklearn.mixture.GaussianMixture``, full covariances) whose
number of components is the one of lowest BIC. EE fragments smaller than ``min_cells`` are
removed first, and the mixture is fitted group by group of nearby fragments, which leaves the
map's BIC minimum unchanged when no component spans two groups (see
:func:`cluster_entrance_exits`) and keeps every fit small.

The mixture sees every EE cell as a point at its centre; its covariance is regularised by
``res^2 / 12`` (the variance of a position uniform within one cell), which keeps one-cell-wide
clusters from collapsing. Each object reports its mean position (``map``, m), its covariance
(m^2), an extent radius (two standard deviations along its major axis, m) and its cell count.
"""
from __future__ import annotations

import contextlib
import dataclasses
import math

import numpy as np
import scipy.ndimage as ndi
import scipy.sparse as sp
from scipy.sparse import csgraph

try:  # threadpoolctl comes with scikit-learn
    from threadpoolctl import threadpool_limits
except ImportError:  # pragma: no cover
    threadpool_limits = None

from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.semantics.feature_models import BoundaryCellClassifier, perpendicular_direction_density
from pedsem_ros.semantics.mrf import remove_small_fragments

__all__ = ['EntranceExitClassifier', 'EntranceExitObject', 'GaussianMixture2D', 'cluster_entrance_exits',
           'select_components_bic']


class EntranceExitClassifier(BoundaryCellClassifier):
    """Naive Bayes ``p(EE | F_pp, F_d, F_dv, F_p)`` per cell.

    Args:
        prior: class prior ``p(EE)``.
        epsilon: ``p(non-PP | EE)``.
        k: ``p(PP | non-EE)``; ``None`` or <= 0 uses the extracted path area / road area.
        radius: ``EE_r``, the distance from the road boundary within which EE cells lie, m.
        direction_reference: ``'boundary'`` (default: angle to the nearest road boundary, which
            follows corners) or ``'link'`` (the paper: angle to the nearest road link).
    """

    def __init__(self, prior: float = 0.15, epsilon: float = 0.01, k: float | None = None,
                 radius: float = 2.0, direction_reference: str = 'boundary') -> None:
        super().__init__(prior, epsilon, k, radius, direction_reference)

    @staticmethod
    def direction_density(delta: np.ndarray) -> np.ndarray:
        """Entrances and exits lead across the boundary: perpendicular to it."""
        return perpendicular_direction_density(delta)


@dataclasses.dataclass(frozen=True)
class EntranceExitObject:
    """One entrance/exit object: a Gaussian component of the EE cells (``map``, m)."""

    index: int
    x: float
    y: float
    covariance: tuple[tuple[float, float], tuple[float, float]]  # m^2
    radius: float   # two standard deviations along the major axis, m
    n_cells: int    # EE cells assigned to this component

    @property
    def position(self) -> np.ndarray:
        return np.array([self.x, self.y])


class GaussianMixture2D:
    """Gaussian mixture with full 2x2 covariances, fitted by EM, vectorised over components.

    The same model as ``sklearn.mixture.GaussianMixture(covariance_type='full')`` (k-means++
    seeding, ``reg_covar`` added to the diagonals, tolerance on the mean log-likelihood per
    point), written for the two-dimensional case so that every E and M step is a handful of
    numpy operations over all components at once: sklearn loops over the components in Python
    and validates its parameters on every call, which dominated the EE clustering with tens of
    components (about 10x slower on the bookstore scene). The
    Cholesky factor of a 2x2 covariance is closed-form; Mahalanobis distances use the
    triangular solve, never an inverse. Tests compare it with sklearn.

    Attributes after fit: ``weights_`` (k,), ``means_`` (k, 2), ``covariances_`` (k, 2, 2),
    ``converged_``, ``n_iter_``, ``lower_bound_`` (mean log-likelihood per point).
    """

    def __init__(self, n_components: int, reg_covar: float = 1e-6, max_iter: int = 100, tol: float = 1e-3,
                 n_init: int = 1, random_state: int = 0) -> None:
        self.n_components = n_components
        self.reg_covar = reg_covar
        self.max_iter = max_iter
        self.tol = tol
        self.n_init = n_init
        self.random_state = random_state

    @staticmethod
    def _cholesky(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        l11 = np.sqrt(cov[:, 0, 0])
        l21 = cov[:, 1, 0] / l11
        l22 = np.sqrt(np.maximum(cov[:, 1, 1] - l21 * l21, 1e-300))
        return l11, l21, l22

    def _log_joint(self, points: np.ndarray, weights: np.ndarray, means: np.ndarray,
                   cov: np.ndarray) -> np.ndarray:
        """``log w_k + log N(x_i; mu_k, Sigma_k)``, shape (n, k)."""
        l11, l21, l22 = self._cholesky(cov)
        d0 = points[:, None, 0] - means[None, :, 0]
        d1 = points[:, None, 1] - means[None, :, 1]
        z0 = d0 / l11
        z1 = (d1 - l21 * z0) / l22
        log_det = 2.0 * (np.log(l11) + np.log(l22))
        return np.asarray(np.log(weights)[None, :] - 0.5 * (z0 * z0 + z1 * z1) - 0.5 * log_det - math.log(2.0 * math.pi))

    def _m_step(self, points: np.ndarray, resp: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        mass = resp.sum(axis=0) + 10.0 * np.finfo(np.float64).eps
        means = resp.T @ points / mass[:, None]
        # Weighted second moments about the new means: E[xx], E[xy], E[yy] per component.
        second = np.stack([resp.T @ (points[:, 0] * points[:, 0]), resp.T @ (points[:, 0] * points[:, 1]),
                           resp.T @ (points[:, 1] * points[:, 1])], axis=1) / mass[:, None]
        cov = np.empty((means.shape[0], 2, 2))
        cov[:, 0, 0] = second[:, 0] - means[:, 0] ** 2 + self.reg_covar
        cov[:, 0, 1] = cov[:, 1, 0] = second[:, 1] - means[:, 0] * means[:, 1]
        cov[:, 1, 1] = second[:, 2] - means[:, 1] ** 2 + self.reg_covar
        return mass / points.shape[0], means, cov

    @staticmethod
    def _log_sum(log_joint: np.ndarray) -> np.ndarray:
        top = log_joint.max(axis=1)
        return np.asarray(top + np.log(np.exp(log_joint - top[:, None]).sum(axis=1)))

    @staticmethod
    def _kmeans_plusplus(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
        """Greedy k-means++ seeding (Arthur & Vassilvitskii 2007; 2 + ln k trials per centre, as sklearn)."""
        trials = 2 + int(math.log(k))
        centres = np.empty((k, 2))
        centres[0] = points[rng.integers(points.shape[0])]
        closest = ((points - centres[0]) ** 2).sum(axis=1)
        for index in range(1, k):
            total = closest.sum()
            if total <= 0.0:  # every point coincides with a centre already
                centres[index] = points[rng.integers(points.shape[0])]
                continue
            candidates = np.searchsorted(np.cumsum(closest), rng.random(trials) * total)
            candidates = np.minimum(candidates, points.shape[0] - 1)
            distance = ((points[None, :, :] - points[candidates][:, None, :]) ** 2).sum(axis=2)
            potential = np.minimum(closest[None, :], distance)
            best = int(np.argmin(potential.sum(axis=1)))
            centres[index] = points[candidates[best]]
            closest = potential[best]
        return centres

    def fit(self, points: np.ndarray) -> GaussianMixture2D:
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 2:
            raise ValueError(f'points must be (n, 2), got {points.shape}')
        k = int(self.n_components)
        if not (1 <= k <= points.shape[0]):
            raise ValueError(f'need 1 <= n_components <= n points, got {k} for {points.shape[0]}')
        rng = np.random.default_rng(self.random_state)
        best = None
        for _ in range(max(1, self.n_init)):
            centres = self._kmeans_plusplus(points, k, rng)
            nearest = np.argmin(((points[:, None, :] - centres[None]) ** 2).sum(axis=2), axis=1)
            resp = np.zeros((points.shape[0], k))
            resp[np.arange(points.shape[0]), nearest] = 1.0
            weights, means, cov = self._m_step(points, resp)
            previous = -np.inf
            converged = False
            iteration = 0
            for iteration in range(1, self.max_iter + 1):  # noqa: B007 - the count is kept after the loop
                log_joint = self._log_joint(points, weights, means, cov)
                log_norm = self._log_sum(log_joint)
                resp = np.exp(log_joint - log_norm[:, None])
                weights, means, cov = self._m_step(points, resp)
                bound = float(log_norm.mean())
                if abs(bound - previous) < self.tol:
                    converged = True
                    break
                previous = bound
            bound = float(self._log_sum(self._log_joint(points, weights, means, cov)).mean())
            if best is None or bound > best[0]:
                best = (bound, weights, means, cov, converged, iteration)
        if best is None:   # cannot happen: at least one initialisation runs
            raise ValueError('no initialisation was run')
        self.lower_bound_, self.weights_, self.means_, self.covariances_, self.converged_, self.n_iter_ = best
        return self

    def score(self, points: np.ndarray) -> float:
        """Mean log-likelihood per point."""
        return float(self._log_sum(self._log_joint(np.asarray(points, dtype=np.float64), self.weights_,
                                                   self.means_, self.covariances_)).mean())

    def predict(self, points: np.ndarray) -> np.ndarray:
        """Most probable component of every point."""
        return np.asarray(np.argmax(self._log_joint(np.asarray(points, dtype=np.float64), self.weights_, self.means_,
                                         self.covariances_), axis=1))

    def n_parameters(self) -> int:
        """Free parameters: 2 mean + 3 covariance values per component, and k - 1 weights."""
        return 6 * int(self.n_components) - 1

    def bic(self, points: np.ndarray, penalty_samples: int | None = None) -> float:
        """``-2 log L + p ln(n)``; ``n`` is the number of points unless ``penalty_samples`` is given."""
        points = np.asarray(points, dtype=np.float64)
        n = points.shape[0] if penalty_samples is None else int(penalty_samples)
        return float(-2.0 * self.score(points) * points.shape[0] + self.n_parameters() * math.log(n))


def select_components_bic(points: np.ndarray, max_components: int, reg_covar: float,
                          random_state: int = 0, n_init: int = 2, min_components: int = 1,
                          penalty_samples: int | None = None) -> tuple[GaussianMixture2D, np.ndarray]:
    """Fit mixtures with min..max components; return the lowest-BIC one and all BICs.

    ``bics[k - 1]`` is the BIC with ``k`` components (inf where not fitted); the penalty uses
    ``ln(penalty_samples)`` (default: the number of points). The search stops early once BIC
    has risen three times in a row.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[0] == 0:
        raise ValueError('need a non-empty (n, d) array of points')
    upper = max(1, min(int(max_components), points.shape[0]))
    lower = max(1, min(int(min_components), upper))
    # Small fits: BLAS worker threads only add start-up and spinning cost (many times slower than
    # one thread on a busy 2-core machine).
    with (threadpool_limits(limits=1) if threadpool_limits is not None else contextlib.nullcontext()):
        best: GaussianMixture2D | None = None
        bics = np.full(upper, np.inf)
        for count in range(lower, upper + 1):
            model = GaussianMixture2D(count, reg_covar=reg_covar, n_init=n_init, random_state=random_state)
            model.fit(points)
            bics[count - 1] = model.bic(points, penalty_samples)
            if best is None or bics[count - 1] < bics[best.n_components - 1]:
                best = model
            # BIC rises almost linearly once the clusters are resolved: stop after three rises.
            if count >= lower + 3 and np.all(np.diff(bics[count - 4:count]) > 0):
                break
    assert best is not None
    return best, bics


def _merge_close_components(points: np.ndarray, assignment: np.ndarray, distance: float) -> np.ndarray:
    """Relabel components whose cell means are closer than ``distance`` (single linkage) as one."""
    labels = np.unique(assignment)
    if distance <= 0.0 or labels.size < 2:
        return assignment
    means = np.array([points[assignment == label].mean(axis=0) for label in labels])
    close = np.hypot(means[:, None, 0] - means[None, :, 0], means[:, None, 1] - means[None, :, 1]) < distance
    _, merged = csgraph.connected_components(sp.csr_array(close), directed=False)
    return np.asarray(merged[np.searchsorted(labels, assignment)])


def cluster_entrance_exits(ee_cells: np.ndarray, geometry: GridGeometry, max_components: int = 40,
                           min_cells: int = 1, group_distance: float = 5.0, merge_distance: float = 0.0,
                           max_points: int = 4000, random_state: int = 0,
                           n_init: int = 2) -> list[EntranceExitObject]:
    """Cluster EE cells (bool ``(height, width)``) into EE objects by GMM with BIC.

    1. Connected fragments (8-neighbourhood) of fewer than ``min_cells`` cells are removed.
    2. Fragments closer than ``group_distance`` m to each other form a group. The mixture of the
       whole map is fitted group by group: when no component spans two groups (they are
       ``group_distance`` apart, several standard deviations of an entrance), the log-likelihood
       and the parameter count of the whole mixture are the sums over the groups, so minimising
       the map's BIC is minimising each group's BIC with the map's ``ln(n)`` penalty. Each group
       tries ``max(1, F // 2)`` .. ``2 F + 1`` components (``F`` its fragments, at most
       ``max_components``): BIC can merge neighbouring fragments or split one holding two entrances.
       ``group_distance = 0`` fits every cell in one mixture (the paper's plain form, slower).
    3. Every EE cell goes to its most probable component. Components whose cell means are
       closer than ``merge_distance`` m are one object (an entrance's cells are not Gaussian: an
       L-shaped blob where a footpath meets a walking margin can take two components; 0 keeps
       every component). Objects with fewer than ``min_cells`` cells are dropped. At most
       ``max_points`` cells of a group are used to fit (an evenly spaced deterministic subset).

    Each object's position is the mean of its cells and its covariance theirs (plus the
    ``res^2 / 12`` of a position uniform within a cell).

    Objects are returned ordered by x, then y.
    """
    ee_cells = np.asarray(ee_cells, dtype=bool)
    if ee_cells.shape != geometry.shape:
        raise ValueError(f'EE mask has shape {ee_cells.shape}, the map is {geometry.shape}')
    # Isolated EE cells (a few jaywalkers, a noisy direction) are not entrances; left in, each
    # would either cost a component or drag a broad one across the map.
    ee_cells = remove_small_fragments(ee_cells, min_cells)
    n_total = int(np.count_nonzero(ee_cells))
    if n_total == 0:
        return []
    eight = np.ones((3, 3), dtype=bool)
    fragment_label, _ = ndi.label(ee_cells, structure=eight)
    if group_distance > 0.0:
        reach = max(1, int(math.ceil(0.5 * group_distance / geometry.resolution)))
        grown = ndi.binary_dilation(ee_cells, structure=eight, iterations=reach)
        group_label, n_groups = ndi.label(grown, structure=eight)
        group_label = np.where(ee_cells, group_label, 0)
    else:
        group_label, n_groups = ee_cells.astype(np.int32), 1
    reg = geometry.resolution**2 / 12.0
    objects = []
    budget = int(max_components)
    for group in range(1, n_groups + 1):
        rows, cols = np.nonzero(group_label == group)
        if rows.size == 0:
            continue
        x, y = geometry.cell_to_world(rows, cols)
        points = np.column_stack([x, y])
        fragments = np.unique(fragment_label[rows, cols]).size
        if points.shape[0] == 1:
            objects.append((float(x[0]), float(y[0]), ((reg, 0.0), (0.0, reg)), geometry.resolution, 1))
            continue
        fit_points = points
        if points.shape[0] > max_points:
            fit_points = points[np.linspace(0, points.shape[0] - 1, max_points).astype(np.int64)]
        upper = max(1, min(budget, 2 * fragments + 1))
        model, _ = select_components_bic(fit_points, upper, reg, random_state, n_init,
                                         min_components=max(1, fragments // 2), penalty_samples=n_total)
        assignment = _merge_close_components(points, model.predict(points), merge_distance)
        for component in np.unique(assignment):
            members = points[assignment == component]
            if len(members) < max(1, min_cells):
                continue
            mean = members.mean(axis=0)
            centred = members - mean
            cov = centred.T @ centred / len(members) + reg * np.eye(2)
            radius = 2.0 * math.sqrt(float(np.max(np.linalg.eigvalsh(cov))))
            objects.append((float(mean[0]), float(mean[1]),
                            ((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1]))),
                            radius, int(len(members))))
    objects.sort(key=lambda item: (item[0], item[1]))
    return [EntranceExitObject(i, *item) for i, item in enumerate(objects)]
