"""Quality of the activity model: classification, clustering, directions, speeds and calibration.

Used by ``bench/bench_activity_quality.py`` on simulator ground truth and on the real ETH/UCY
trajectories. Angles in rad unless a name ends in ``_deg``; positions in ``map`` (m).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree
from scipy.special import logsumexp

from ..activity.circular import abs_angle_difference, axial_angle_difference, wrap_angle
from ..activity.clustering import CLUSTER_B
from ..core.grid import GridGeometry, GridMap
from ..core.tracks import Track

__all__ = ['CLASS_NAMES', 'confusion_matrix', 'classification_scores', 'best_flip_error',
           'local_clustering_error', 'calibration', 'gaussian_logpdf_2d', 'bidirectional_logpdf',
           'CellHistogramBaseline', 'load_obsmat_tracks', 'split_tracks', 'oriented_velocities',
           'direction_errors_deg', 'way_direction_cells', 'evaluate_activity_against_dataset']

#: Order of the rows/columns of the confusion matrices (the TrackClass values).
CLASS_NAMES = ('moving', 'static', 'noisy')


def confusion_matrix(true: np.ndarray, predicted: np.ndarray, n_classes: int = 3) -> np.ndarray:
    """Counts ``[true class, predicted class]`` (int labels in ``[0, n_classes)``)."""
    true = np.asarray(true, dtype=np.int64)
    predicted = np.asarray(predicted, dtype=np.int64)
    if true.shape != predicted.shape:
        raise ValueError('true and predicted labels differ in shape')
    out = np.zeros((n_classes, n_classes), dtype=np.int64)
    np.add.at(out, (true, predicted), 1)
    return out


def classification_scores(cm: np.ndarray) -> dict[str, object]:
    """Accuracy and per-class precision / recall of a confusion matrix ``[true, predicted]``."""
    cm = np.asarray(cm, dtype=np.float64)
    with np.errstate(invalid='ignore', divide='ignore'):
        precision = np.diag(cm) / cm.sum(axis=0)
        recall = np.diag(cm) / cm.sum(axis=1)
    return {'accuracy': float(np.trace(cm) / cm.sum()) if cm.sum() else float('nan'),
            'precision': precision.tolist(), 'recall': recall.tolist()}


def best_flip_error(clusters: np.ndarray, groups: np.ndarray, strata: np.ndarray | None = None) -> float:
    """Fraction of tracks whose cluster disagrees with their true direction group.

    The names A/B and 0/1 are arbitrary, so within each stratum (all tracks if None) the
    better of the two correspondences is used. Tracks with a negative group are ignored.
    """
    clusters, groups = np.asarray(clusters), np.asarray(groups)
    strata = np.zeros(len(clusters), dtype=np.int64) if strata is None else np.asarray(strata)
    use = groups >= 0
    errors = 0
    for s in np.unique(strata[use]):
        sel = use & (strata == s)
        wrong = int(np.sum(clusters[sel] != groups[sel]))
        errors += min(wrong, int(sel.sum()) - wrong)
    return errors / max(1, int(use.sum()))


def local_clustering_error(tracks: Sequence[Track], clusters: np.ndarray, groups: np.ndarray,
                           strata: np.ndarray, radius: float = 3.0) -> tuple[float, int]:
    """Fraction of tracks whose cluster is inconsistent with their neighbours' (and how many were scored).

    Two tracks are neighbours when they are in the same stratum (e.g. the same road link and
    the same along/across class, where the true groups share one convention) and pass within
    ``radius`` m of each other. A pair is consistent when "same cluster" equals "same true
    group". A track is in error when most of its neighbour pairs are inconsistent; tracks with
    no neighbour are not scored. This is invariant to the arbitrary naming of the clusters and
    to their (legitimate) flips between regions that no track connects.
    """
    clusters, groups, strata = np.asarray(clusters), np.asarray(groups), np.asarray(strata)
    points = np.concatenate([t.xy for t in tracks])
    owner = np.repeat(np.arange(len(tracks)), [len(t) for t in tracks])
    tree = cKDTree(points)
    pairs = tree.query_pairs(radius, output_type='ndarray')
    a, b = owner[pairs[:, 0]], owner[pairs[:, 1]]
    keep = (a != b) & (strata[a] == strata[b]) & (groups[a] >= 0) & (groups[b] >= 0)
    a, b = a[keep], b[keep]
    pair_ids = np.unique(np.minimum(a, b) * len(tracks) + np.maximum(a, b))
    a, b = pair_ids // len(tracks), pair_ids % len(tracks)
    consistent = (clusters[a] == clusters[b]) == (groups[a] == groups[b])
    n_pairs = np.bincount(np.r_[a, b], minlength=len(tracks))
    n_bad = np.bincount(np.r_[a, b], weights=np.r_[~consistent, ~consistent].astype(float), minlength=len(tracks))
    scored = n_pairs > 0
    wrong = scored & (n_bad > 0.5 * n_pairs)
    return float(wrong.sum() / max(1, scored.sum())), int(scored.sum())


def calibration(z: np.ndarray) -> dict[str, float]:
    """Summary of standardised residuals: mean, std and the shares within 1 and 2 (ideal 0.683, 0.954)."""
    z = np.asarray(z, dtype=np.float64)
    z = z[np.isfinite(z)]
    return {'n': int(z.size), 'mean': float(np.mean(z)), 'std': float(np.std(z)),
            'within_1': float(np.mean(np.abs(z) < 1.0)), 'within_2': float(np.mean(np.abs(z) < 2.0))}


def gaussian_logpdf_2d(v: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Log density of velocities ``v`` (n, 2) under independent normals (per-axis ``mean``, ``var``)."""
    d = v - mean
    return -0.5 * np.sum(d * d / var + np.log(2.0 * math.pi * var), axis=1)


def bidirectional_logpdf(v: np.ndarray, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Log density under the bidirectional model ``0.5 N(mean, var) + 0.5 N(-mean, var)``."""
    return logsumexp(np.stack([gaussian_logpdf_2d(v, mean, var), gaussian_logpdf_2d(v, -mean, var)]),
                     axis=0) - math.log(2.0)


class CellHistogramBaseline:
    """Per-cell histogram of velocities in polar bins: the simple baseline of the held-out tests.

    Each cell of side ``cell_size`` (m) holds counts of the training velocities in
    ``n_directions`` direction bins x ``speed_edges`` speed bins, with ``pseudo_count`` added to
    every bin, mixed with the global histogram of all training velocities (the same smoothing).
    The density of a velocity is its bin's probability divided by the bin's area in velocity
    space (``0.5 (r1^2 - r0^2) dtheta``); velocities faster than the last edge fall in the
    last bin. The modal direction of a cell is the centre of its most frequent direction bin.
    """

    def __init__(self, cell_size: float = 1.0, n_directions: int = 16,
                 speed_edges: Sequence[float] = (0.0, 0.4, 0.8, 1.2, 1.6, 2.0, 3.0),
                 pseudo_count: float = 0.5, global_weight: float = 1.0) -> None:
        self.cell_size = cell_size
        self.n_directions = n_directions
        self.speed_edges = speed_edges
        self.pseudo_count = pseudo_count
        self.global_weight = global_weight

    def _bins(self, v: np.ndarray) -> np.ndarray:
        edges = np.asarray(self.speed_edges, dtype=float)
        speed = np.hypot(v[:, 0], v[:, 1])
        s = np.clip(np.searchsorted(edges, speed, side='right') - 1, 0, len(edges) - 2)
        d = np.floor((wrap_angle(np.arctan2(v[:, 1], v[:, 0])) + math.pi) / (2 * math.pi / self.n_directions))
        d = np.clip(d.astype(np.int64), 0, self.n_directions - 1)
        return d * (len(edges) - 1) + s

    def _cells(self, xy: np.ndarray) -> np.ndarray:
        ij = np.floor(np.asarray(xy) / self.cell_size).astype(np.int64)
        return ij[:, 0] * 1_000_003 + ij[:, 1]

    def fit(self, xy: np.ndarray, v: np.ndarray) -> CellHistogramBaseline:
        """Count training velocities (m/s) at positions ``xy`` (m)."""
        edges = np.asarray(self.speed_edges, dtype=float)
        self.n_bins_ = self.n_directions * (len(edges) - 1)
        dtheta = 2 * math.pi / self.n_directions
        area = 0.5 * (edges[1:] ** 2 - edges[:-1] ** 2) * dtheta
        self.bin_area_ = np.tile(area, self.n_directions)
        bins = self._bins(np.asarray(v, dtype=float))
        cells = self._cells(xy)
        self.cell_keys_, inverse = np.unique(cells, return_inverse=True)
        self.counts_ = np.zeros((len(self.cell_keys_), self.n_bins_))
        np.add.at(self.counts_, (inverse.reshape(-1), bins), 1.0)
        self.global_ = np.bincount(bins, minlength=self.n_bins_).astype(float)
        return self

    def _probabilities(self, xy: np.ndarray) -> np.ndarray:
        g = (self.global_ + self.pseudo_count) / (self.global_.sum() + self.pseudo_count * self.n_bins_)
        cells = self._cells(xy)
        pos = np.searchsorted(self.cell_keys_, cells)
        pos = np.minimum(pos, len(self.cell_keys_) - 1)
        known = self.cell_keys_[pos] == cells
        counts = np.where(known[:, None], self.counts_[pos], 0.0)
        counts = counts + self.pseudo_count + self.global_weight * g
        return counts / counts.sum(axis=1, keepdims=True)

    def logpdf(self, xy: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Log density (per (m/s)^2) of velocities ``v`` at positions ``xy``."""
        p = self._probabilities(xy)
        bins = self._bins(np.asarray(v, dtype=float))
        return np.log(p[np.arange(len(bins)), bins] / self.bin_area_[bins])

    def modal_direction(self, xy: np.ndarray) -> np.ndarray:
        """Centre (rad) of the most probable direction bin of each position's cell."""
        p = self._probabilities(xy).reshape(len(xy), self.n_directions, -1).sum(axis=2)
        d = np.argmax(p, axis=1)
        return wrap_angle(-math.pi + (d + 0.5) * 2 * math.pi / self.n_directions)


def load_obsmat_tracks(path: str | Path, period: float = 0.4, min_points: int = 2) -> list[Track]:
    """Tracks (m, m/s) of an ETH/UCY ``obsmat.txt`` (rows ``frame ped_id x z y vx vz vy``).

    The annotation is every ``period`` s; the frame numbers step by a scene-specific amount
    (the smallest difference of distinct frame numbers), which sets the time of each row.
    """
    rows = np.loadtxt(path, ndmin=2)
    if rows.shape[1] < 8:
        raise ValueError(f'{path}: expected 8 columns, got {rows.shape[1]}')
    frames = np.unique(rows[:, 0])
    step = float(np.min(np.diff(frames))) if len(frames) > 1 else 1.0
    t = period * (rows[:, 0] - frames[0]) / step
    order = np.lexsort((t, rows[:, 1]))
    rows, t = rows[order], t[order]
    ids = rows[:, 1].astype(np.int64)
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    ends = np.r_[starts[1:], len(ids)]
    tracks = []
    for a, b in zip(starts, ends):
        if b - a >= min_points:
            tracks.append(Track(int(ids[a]), t[a:b], rows[a:b][:, [2, 4]], rows[a:b][:, [5, 7]]))
    return tracks


def split_tracks(tracks: Sequence[Track], every: int = 5, offset: int = 0) -> tuple[list[Track], list[Track]]:
    """(train, held out): every ``every``-th track (from ``offset``) is held out.

    Walking groups have consecutive ids, so this split puts partners on both sides (a leak); the
    held-out benchmarks use :func:`pedsem_ros.evaluation.heldout.time_block_folds` instead.
    """
    held = [t for k, t in enumerate(tracks) if k % every == offset % every]
    train = [t for k, t in enumerate(tracks) if k % every != offset % every]
    return train, held


def oriented_velocities(tracks: Sequence[Track], clusters: np.ndarray) -> np.ndarray:
    """Velocities (n, 2) of the tracks' tuples, turned by 180 deg for tracks in cluster B."""
    return np.concatenate([t.v * (-1.0 if c == CLUSTER_B else 1.0) for t, c in zip(tracks, clusters)])


def direction_errors_deg(predicted: np.ndarray, observed: np.ndarray, axial: bool = False) -> np.ndarray:
    """Angle between directions, degrees: in [0, 180], or [0, 90] for undirected lines."""
    err = axial_angle_difference(predicted, observed) if axial else abs_angle_difference(predicted, observed)
    return np.degrees(err)



def way_direction_cells(world, geometry: GridGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Flat indices of the cells on a pedestrian way of a simulator ``World`` (walkways, crossings,
    footpaths: within half the way's width of its line) and the way's direction there (rad)."""
    points, angles, half = [], [], []
    for _, _, line, width in world.pedestrian_ways():
        seg = np.diff(line, axis=0)
        length = np.hypot(seg[:, 0], seg[:, 1])
        for a, d, n in zip(line[:-1][length > 1e-9], seg[length > 1e-9], length[length > 1e-9]):
            t = np.linspace(0.0, 1.0, max(2, int(math.ceil(n / 0.2)) + 1))
            points.append(a + t[:, None] * d)
            angles.append(np.full(t.size, math.atan2(d[1], d[0])))
            half.append(np.full(t.size, 0.5 * width))
    if not points:
        return np.zeros(0, dtype=np.int64), np.zeros(0)
    points, angles, half = np.concatenate(points), np.concatenate(angles), np.concatenate(half)
    dist, idx = cKDTree(points).query(geometry.cell_centres_flat(), distance_upper_bound=float(half.max()) + 1e-9)
    on = np.isfinite(dist)
    on[on] = dist[on] <= half[idx[on]]
    return np.flatnonzero(on), angles[idx[on]]


def evaluate_activity_against_dataset(learner, layers: GridMap, dataset_root: str | Path) -> dict:
    """Activity layers against a simulator dataset's world (``ground_truth/world.yaml``).

    Returns, for the cells on pedestrian ways: how many there are, the share observed, the axial
    error of ``direction_mean`` against the way's direction (deg) and ``speed_mean`` there (m/s).
    ``learner`` (the activity learner node or None) only contributes its summary, if any. Empty
    when the dataset has no world file.
    """
    from ..sim.world import load_world
    path = Path(dataset_root) / 'ground_truth' / 'world.yaml'
    if not path.exists():
        return {}
    world = load_world(path)
    cells, direction = way_direction_cells(world, layers.geometry)
    observed = layers['observed'].ravel()[cells] > 0
    errors = direction_errors_deg(layers['direction_mean'].ravel()[cells][observed], direction[observed], axial=True)
    speed = layers['speed_mean'].ravel()[cells][observed]

    def stats(values: np.ndarray) -> dict[str, float]:
        if values.size == 0:
            return {}
        return {'median': float(np.median(values)), 'mean': float(np.mean(values)),
                'p90': float(np.percentile(values, 90))}

    out = {'way_cells': int(cells.size), 'observed_fraction': float(observed.mean()) if cells.size else 0.0,
           'axial_direction_error_deg': stats(errors), 'speed_mean_on_ways': stats(speed)}
    summary = getattr(learner, 'summary', None)
    if summary:
        out['moving_tracks'] = summary.get('moving')
    return out
