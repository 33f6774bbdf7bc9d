"""Per-cell travel-sense weights: the local proportion ``p_A(x)`` of cluster-A flow (issue 21).

The GP fields of :mod:`.gp` describe the velocity of cluster A, with cluster B turned by 180 deg,
so a cell's velocity density is ``p_A N(mu, S) + (1 - p_A) N(-mu, S)``: ``p_A`` says which way
people go there. Each training tuple has a *sense*: along the cluster-A direction or against it.
By default (:class:`~.activity_model.ActivityModel` ``sense_labels='field'``) that is the sign of
``v . mu(x)``, the tuple's velocity against the learned field at its position: it is what the
density needs, and it stays right where Algorithm 1 puts tracks of the same way into both clusters
(it then equals the cluster label wherever the clustering is locally consistent). With
``'clusters'`` it is the track's cluster label. The share is estimated by a smoothed count ratio
with a Beta posterior:

* every tuple ``i`` of a moving track carries the length of path it stands for, ``ds_i`` (half
  the distance to each neighbour on its track, m), so that a straight track crossing a Gaussian
  window of width ``h`` adds about 1 to that window's count whatever its speed or sampling rate:
  ``n_A(x) = sum_{i in A} ds_i exp(-|x - x_i|^2 / 2h^2) / (sqrt(2 pi) h)``, the *effective
  number of cluster-A tracks* near ``x``, and likewise ``n_B``;
* flows change over time and walking groups share a sense, so at one place ``n`` tracks in one
  burst are worth far fewer than ``n`` independent votes. The tracks are cut into five contiguous
  time blocks by start time; each block ``b`` casts one vote for its local share
  ``m_b = n_A,b / n_b`` with weight ``w_b = n_b / (1 + n_b / k)`` (about ``n_b`` for a few
  tracks, at most ``k``): a place that kept one sense in every block is one-way with confidence,
  one whose sense flipped between blocks stays near 1/2;
* with a symmetric prior Beta(c, c) the posterior is ``Beta(c + V_A, c + V - V_A)``,
  ``V_A = sum_b w_b m_b``, ``V = sum_b w_b``: mean ``m = (c + V_A) / (2c + V)`` and variance
  ``m (1 - m) / (2c + V + 1)``. Far from data it is ``1/2`` with variance ``1 / (4 (2c + 1))``;
* the bandwidth ``h``, the saturation ``k`` and the prior ``c`` maximise the cross-validated
  likelihood of the tuples' senses, each block predicted from the votes of the others (so a
  walking group never votes for itself): ``h`` over a geometric series from the tracks' median
  step length (the data's spatial resolution) to a quarter of the data's extent, ``k`` over
  ``1, 4, 16, 64, inf`` tracks, ``c`` over ``1/4 .. 64`` (where the senses do not carry over
  between blocks, the largest ``c`` wins and ``p_A`` stays near 1/2): no length or weight is
  fixed in advance.

Counts are kernel sums evaluated on a lattice of spacing ``h / 4`` (tuples deposited bilinearly
on the lattice, then a separable Gaussian filter, then bilinear interpolation): within about 1 %
of the exact sums. The lattice is coarsened to at most 2 M nodes (400 k while cross-validating,
where it only ranks the candidates), so time and memory stay bounded on a campus.
Positions in ``map`` (m). Never imports rclpy.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import ndimage

from ..core.geometry import wrap_angle
from ..core.grid import GridGeometry
from ..core.tracks import Track
from .clustering import CLUSTER_A

__all__ = ['TravelSenseError', 'TravelSense', 'KernelLattice', 'time_blocks', 'bandwidth_candidates',
           'path_lengths', 'cluster_senses', 'field_senses',
           'weighted_bidirectional_logpdf',
           'dominant_direction', 'ONE_WAY_SHARE', 'SENSE_LABELS', 'MAX_CV_LATTICE']

#: Sources of the per-tuple sense (see the module docstring).
SENSE_LABELS = ('field', 'clusters')
#: A cell's flow is "one-way" when the posterior mean share of one sense is at least this: four
#: of every five people go the same way (a definition of the word, not a fitted value).
ONE_WAY_SHARE = 0.8
#: Kernel sums are cut at this many bandwidths (weight exp(-8) = 3e-4 of the peak).
_CUTOFF = 4.0
#: Lattice spacing of the kernel sums, in bandwidths.
_LATTICE_STEP = 0.25
#: The largest lattice (cells); a finer one is coarsened to this size.
_MAX_LATTICE = 2_000_000
#: The largest lattice of the cross-validation (a coarser one only ranks the candidates).
MAX_CV_LATTICE = 400_000
#: Candidate bandwidths in the cross-validated search.
_N_CANDIDATES = 8
#: Candidate saturations (tracks per full block vote; inf: votes grow with every track).
_SATURATIONS = (1.0, 4.0, 16.0, 64.0, math.inf)
#: Candidate prior counts ``c`` of the Beta(c, c) prior (the largest all but ignores the data).
_PRIORS = (0.25, 1.0, 4.0, 16.0, 64.0)
#: Contiguous time blocks of the cross-validation.
_CV_BLOCKS = 5


class TravelSenseError(ValueError):
    """Bad input to the travel-sense model (shapes, no tracks)."""


def path_lengths(track: Track) -> np.ndarray:
    """Length of path (m) each tuple of ``track`` stands for: half the distance to each neighbour."""
    if len(track) < 2:
        return np.zeros(len(track))
    step = np.hypot(*np.diff(track.xy, axis=0).T)
    result: np.ndarray = 0.5 * (np.r_[0.0, step] + np.r_[step, 0.0])
    return result


def time_blocks(tracks: Sequence[Track], n_blocks: int) -> np.ndarray:
    """Per tuple (concatenated over ``tracks``), the index of its track's contiguous time block:
    tracks by start time cut into ``n_blocks`` blocks of (nearly) equal numbers of tracks."""
    order = np.argsort([float(t.t[0]) for t in tracks], kind='stable')
    track_block = np.empty(len(tracks), dtype=np.int64)
    for k, members in enumerate(np.array_split(order, n_blocks)):
        track_block[members] = k
    return np.repeat(track_block, [len(t) for t in tracks])


def bandwidth_candidates(tracks: Sequence[Track], xy: np.ndarray, n: int = _N_CANDIDATES) -> np.ndarray:
    """Kernel widths (m) to search: geometric from the tracks' median step length (the data's
    spatial resolution) to a quarter of the data's extent."""
    steps = np.concatenate([np.hypot(*np.diff(t.xy, axis=0).T) for t in tracks if len(t) > 1] or [np.zeros(0)])
    steps = steps[steps > 0]
    low = float(np.median(steps)) if steps.size else 0.1
    high = max(0.25 * float(np.max(np.ptp(xy, axis=0))), 2.0 * low)
    return np.geomspace(low, high, n)


class KernelLattice:
    """Kernel sums of weighted points on a regular lattice (spacing ``step``) of a box."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, bandwidth: float, max_cells: int = _MAX_LATTICE) -> None:
        step = _LATTICE_STEP * bandwidth
        extent = np.maximum(hi - lo, step)
        cells = float(np.prod(np.ceil(extent / step) + 1))
        if cells > max_cells:
            step *= math.sqrt(cells / max_cells)
        self.step = step
        self.lo = lo
        self.shape = tuple(int(n) for n in np.ceil(extent / step).astype(int) + 1)
        self.bandwidth = bandwidth

    def sums(self, xy: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum_i w_i exp(-|x - x_i|^2 / 2h^2)`` at every lattice node, ``weights`` (n, k) -> (nx, ny, k)."""
        # Cloud-in-cell deposit: each weight split bilinearly over its 4 nodes (keeps the first
        # moment, so the kernel sums are right to second order in step / h).
        u = np.clip((xy - self.lo) / self.step, 0.0, np.array(self.shape) - 1.000001)
        i0 = np.floor(u).astype(np.int64)
        f = u - i0
        out = np.zeros(self.shape + (weights.shape[1],))
        for di, dj in ((0, 0), (1, 0), (0, 1), (1, 1)):
            share = (f[:, 0] if di else 1.0 - f[:, 0]) * (f[:, 1] if dj else 1.0 - f[:, 1])
            for k in range(weights.shape[1]):
                np.add.at(out[..., k], (i0[:, 0] + di, i0[:, 1] + dj), share * weights[:, k])
        sigma = self.bandwidth / self.step
        # gaussian_filter's kernel sums to 1: multiply by 2 pi sigma^2 for a unit-peak kernel.
        for k in range(weights.shape[1]):
            out[..., k] = ndimage.gaussian_filter(out[..., k], sigma, mode='constant', truncate=_CUTOFF)
        return out * (2.0 * math.pi * sigma * sigma)

    def at(self, grid: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Bilinear interpolation of ``grid`` (nx, ny, k) at positions ``xy`` (n, 2); 0 outside."""
        coords = ((xy - self.lo) / self.step).T
        return np.stack([ndimage.map_coordinates(grid[..., k], coords, order=1, mode='constant', cval=0.0)
                         for k in range(grid.shape[-1])], axis=-1)


class TravelSense:
    """Posterior of the local share of cluster-A flow from time-block votes (module docstring).

    Args:
        bandwidth: kernel width ``h`` (m); None chooses it by cross-validation.
        saturation: ``k``, the tracks that make one block's vote count fully (``inf``: every track
            counts); None chooses it by cross-validation.
        prior_count: ``c`` of the symmetric Beta(c, c) prior; None chooses it by cross-validation.
        n_blocks: contiguous time blocks of the tracks (by start time).

    Attributes set by :meth:`fit`: ``bandwidth_`` (m), ``saturation_``, ``prior_count_``,
    ``candidates_`` (m), ``cv_log_likelihood_`` (bandwidth x saturation x prior, nats per tuple),
    ``n_blocks_``, ``n_tracks_``.
    """

    def __init__(self, bandwidth: float | None = None, saturation: float | None = None,
                 prior_count: float | None = None, n_blocks: int = _CV_BLOCKS) -> None:
        self.bandwidth = bandwidth
        self.saturation = saturation
        self.prior_count = prior_count
        self.n_blocks = n_blocks

    def fit(self, tracks: Sequence[Track], along: np.ndarray) -> TravelSense:
        """Learn from moving ``tracks`` (in ``map``) and the sense of each of their tuples
        (``along``, bool, concatenated over the tracks: True where the tuple goes the cluster-A way)."""
        if len(tracks) == 0:
            raise TravelSenseError('no track to learn the travel sense from')
        is_a = np.asarray(along, dtype=bool).reshape(-1)
        if len(is_a) != sum(len(t) for t in tracks):
            raise TravelSenseError(f'{sum(len(t) for t in tracks)} tuples but {len(is_a)} senses')
        for name, value, low in (('bandwidth', self.bandwidth, 0.0), ('saturation', self.saturation, 0.0),
                                 ('prior_count', self.prior_count, 0.0)):
            if value is not None and not value > low:
                raise TravelSenseError(f'{name} must be positive')
        if int(self.n_blocks) < 1:
            raise TravelSenseError('n_blocks must be at least 1')
        xy = np.concatenate([t.xy for t in tracks])
        ds = np.concatenate([path_lengths(t) for t in tracks])
        self.n_blocks_ = min(int(self.n_blocks), len(tracks))
        block = time_blocks(tracks, self.n_blocks_)
        self._xy = xy
        # Per block, the path lengths of its A and B tuples: columns (A_0, B_0, A_1, B_1, ...).
        self._weights = np.zeros((len(xy), 2 * self.n_blocks_))
        self._weights[np.arange(len(xy)), 2 * block + (~is_a)] = ds
        self.n_tracks_ = len(tracks)
        self.candidates_ = (np.array([float(self.bandwidth)]) if self.bandwidth is not None
                            else bandwidth_candidates(tracks, xy))
        saturations = _SATURATIONS if self.saturation is None else (float(self.saturation),)
        priors = _PRIORS if self.prior_count is None else (float(self.prior_count),)
        if self.n_blocks_ >= 2 and (len(self.candidates_), len(saturations), len(priors)) != (1, 1, 1):
            self.cv_log_likelihood_ = np.array([self._cv_scores(h, block, is_a, saturations, priors)
                                                for h in self.candidates_])
            best = tuple(int(i) for i in np.unravel_index(int(np.argmax(self.cv_log_likelihood_)),
                                                          self.cv_log_likelihood_.shape))
        else:
            self.cv_log_likelihood_ = np.full((len(self.candidates_), len(saturations), len(priors)), np.nan)
            best = (0, 0, 0)
        self.bandwidth_ = float(self.candidates_[best[0]])
        self.saturation_ = float(saturations[best[1]])
        self.prior_count_ = float(priors[best[2]])
        self._lattice = self._make_lattice(self.bandwidth_)
        self._counts = (self._lattice.sums(xy, self._weights)
                        / (math.sqrt(2.0 * math.pi) * self.bandwidth_)).astype(np.float32)
        return self

    def _make_lattice(self, h: float, max_cells: int = _MAX_LATTICE) -> KernelLattice:
        margin = _CUTOFF * h
        return KernelLattice(self._xy.min(axis=0) - margin, self._xy.max(axis=0) + margin, h, max_cells)

    def _cv_scores(self, h: float, block: np.ndarray, is_a: np.ndarray, saturations: Sequence[float],
                   priors: Sequence[float]) -> np.ndarray:
        """Mean log-likelihood of the tuples' senses, each block's tuples predicted from the other
        blocks' votes only, for every (saturation, prior) pair."""
        lattice = self._make_lattice(h, MAX_CV_LATTICE)
        counts = np.empty((len(block), self.n_blocks_, 2))
        for k in range(self.n_blocks_):     # one block's lattice at a time: memory of two channels
            counts[:, k] = lattice.at(lattice.sums(self._xy, self._weights[:, 2 * k:2 * k + 2]), self._xy)
        counts = np.clip(counts, 0.0, None) / (math.sqrt(2.0 * math.pi) * h)
        counts[np.arange(len(block)), block] = 0.0          # a tuple's own block does not vote
        scores = np.empty((len(saturations), len(priors)))
        for i, saturation in enumerate(saturations):
            votes_a, votes = self._votes(counts, saturation)
            for j, c in enumerate(priors):
                mean = (c + votes_a) / (2.0 * c + votes)
                scores[i, j] = float(np.mean(np.log(np.where(is_a, mean, 1.0 - mean))))
        return scores

    @staticmethod
    def _votes(counts: np.ndarray, saturation: float) -> tuple[np.ndarray, np.ndarray]:
        """Cluster-A votes and all votes from per-block counts ``(..., blocks, 2)``."""
        n = counts[..., 0] + counts[..., 1]
        weight = n / (1.0 + n / saturation)
        with np.errstate(invalid='ignore', divide='ignore'):
            share = np.where(n > 0, counts[..., 0] / n, 0.5)
        return np.sum(weight * share, axis=-1), np.sum(weight, axis=-1)

    def block_counts(self, xy: np.ndarray) -> np.ndarray:
        """Effective numbers of cluster-A and cluster-B tracks near positions ``xy`` (n, 2), per
        time block: shape (n, blocks, 2)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        out = self._lattice.at(self._counts, xy).reshape(len(xy), self.n_blocks_, 2)
        return np.clip(out.astype(np.float64), 0.0, None)

    def effective_counts(self, xy: np.ndarray) -> np.ndarray:
        """Effective numbers of cluster-A and cluster-B tracks near positions ``xy`` (n, 2) -> (n, 2)."""
        result: np.ndarray = self.block_counts(xy).sum(axis=1)
        return result

    def predict(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and variance of ``p_A`` at positions ``xy`` (n, 2) in ``map``."""
        votes_a, votes = self._votes(self.block_counts(xy), self.saturation_)
        c = self.prior_count_
        mean = (c + votes_a) / (2.0 * c + votes)
        return mean, mean * (1.0 - mean) / (2.0 * c + votes + 1.0)

    def predict_grid(self, geometry: GridGeometry, band_rows: int = 256) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and variance of ``p_A`` at the cell centres of ``geometry``, (height, width)."""
        mean = np.empty(geometry.shape, dtype=np.float64)
        var = np.empty(geometry.shape, dtype=np.float64)
        xs = geometry.origin_x + (np.arange(geometry.width) + 0.5) * geometry.resolution
        for r0 in range(0, geometry.height, band_rows):
            ys = geometry.origin_y + (np.arange(r0, min(r0 + band_rows, geometry.height)) + 0.5) * geometry.resolution
            gx, gy = np.meshgrid(xs, ys)
            m, v = self.predict(np.column_stack([gx.ravel(), gy.ravel()]))
            mean[r0:r0 + len(ys)] = m.reshape(len(ys), -1)
            var[r0:r0 + len(ys)] = v.reshape(len(ys), -1)
        return mean, var


def cluster_senses(tracks: Sequence[Track], clusters: np.ndarray) -> np.ndarray:
    """Per-tuple sense from the clustering: True for the tuples of cluster-A tracks."""
    clusters = np.asarray(clusters)
    if len(clusters) != len(tracks):
        raise TravelSenseError(f'{len(tracks)} tracks but {len(clusters)} cluster labels')
    if len(tracks) == 0:
        return np.zeros(0, dtype=bool)
    return np.concatenate([np.full(len(t), c == CLUSTER_A) for t, c in zip(tracks, clusters)])


def field_senses(v: np.ndarray, field: np.ndarray) -> np.ndarray:
    """Per-tuple sense from the learned field: True where the velocity ``v`` (n, 2) goes along the
    cluster-A field ``field`` (n, 2) at its position (``v . field >= 0``)."""
    result: np.ndarray = np.einsum('ij,ij->i', np.asarray(v, float), np.asarray(field, float)) >= 0.0
    return result


def weighted_bidirectional_logpdf(v: np.ndarray, mean: np.ndarray, var: np.ndarray, p_a: np.ndarray) -> np.ndarray:
    """Log density (per (m/s)^2) of velocities ``v`` (n, 2) under ``p_A N(mean, var) + (1 - p_A) N(-mean, var)``
    with independent axes (``var`` (n, 2), m^2/s^2)."""
    v, mean, var = np.asarray(v, float), np.asarray(mean, float), np.asarray(var, float)
    p_a = np.clip(np.asarray(p_a, float), 0.0, 1.0)
    norm = -0.5 * np.sum(np.log(2.0 * math.pi * var), axis=1)
    forward = norm - 0.5 * np.sum((v - mean) ** 2 / var, axis=1)
    backward = norm - 0.5 * np.sum((v + mean) ** 2 / var, axis=1)
    with np.errstate(divide='ignore'):
        result: np.ndarray = np.logaddexp(np.log(p_a) + forward, np.log1p(-p_a) + backward)
        return result


def dominant_direction(direction_mean: np.ndarray, p_a: np.ndarray, share: float = ONE_WAY_SHARE) -> np.ndarray:
    """Signed direction of travel (rad in (-pi, pi]) where the flow is one-way, NaN elsewhere.

    ``direction_mean`` is the direction of cluster A: it is kept where ``p_A >= share``, turned by
    180 deg where ``p_A <= 1 - share``, and NaN (two-way, or unknown) in between.
    """
    direction_mean = np.asarray(direction_mean, dtype=np.float64)
    p_a = np.asarray(p_a, dtype=np.float64)
    turned = wrap_angle(direction_mean + math.pi)
    return np.where(p_a >= share, direction_mean, np.where(p_a <= 1.0 - share, turned, np.nan))
