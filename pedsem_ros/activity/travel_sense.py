"""Per-cell travel-sense weights: the local proportion ``p_A(x)`` of cluster-A flow (issue 21).

The GP fields of :mod:`.gp` describe the velocity of cluster A, with cluster B turned by 180 deg,
so a cell's velocity density is ``p_A N(mu, S) + (1 - p_A) N(-mu, S)``: ``p_A`` says which way
people go there. It is estimated by a smoothed count ratio with a Beta posterior:

* every tuple ``i`` of a moving track carries the length of path it stands for, ``ds_i`` (half
  the distance to each neighbour on its track, m), so that a straight track crossing a Gaussian
  window of width ``h`` adds about 1 to that window's count whatever its speed or sampling rate:
  ``n_A(x) = sum_{i in A} ds_i exp(-|x - x_i|^2 / 2h^2) / (sqrt(2 pi) h)``, the *effective
  number of cluster-A tracks* near ``x``, and likewise ``n_B``;
* with a uniform prior on ``p_A`` (Beta(1, 1): nothing known about the sense of an unwalked cell),
  the posterior is ``Beta(1 + d n_A, 1 + d n_B)`` (``d`` the discount below): mean
  ``m = (1 + d n_A) / (2 + d n_A + d n_B)`` and variance ``m (1 - m) / (3 + d n_A + d n_B)``. Far
  from data it is ``1/2`` with variance ``1/12``;
* flows change over time and walking groups share a sense, so ``n`` tracks are worth less than
  ``n`` independent votes: the counts are multiplied by a *discount* ``d`` in [0, 1] (``d = 0``:
  the data say nothing about the sense, ``p_A = 1/2`` everywhere);
* the bandwidth ``h`` and the discount ``d`` maximise the cross-validated likelihood of the
  tuples' cluster labels with the tracks cut into five contiguous blocks by start time (each
  block predicted from the other four, so a walking group never votes for itself), ``h`` over a
  geometric series from the tracks' median step length (the data's spatial resolution) to a
  quarter of the data's extent, ``d`` over ``1, 1/2, ..., 1/16, 0``: no length or weight is
  fixed in advance.

Counts are kernel sums evaluated on a lattice of spacing ``h / 4`` (tuples deposited bilinearly
on the lattice, then a separable Gaussian filter, then bilinear interpolation): within about 1 %
of the exact sums.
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

__all__ = ['TravelSenseError', 'TravelSense', 'path_lengths', 'weighted_bidirectional_logpdf',
           'dominant_direction', 'ONE_WAY_SHARE']

#: A cell's flow is "one-way" when the posterior mean share of one sense is at least this: four
#: of every five people go the same way (a definition of the word, not a fitted value).
ONE_WAY_SHARE = 0.8
#: Kernel sums are cut at this many bandwidths (weight exp(-8) = 3e-4 of the peak).
_CUTOFF = 4.0
#: Lattice spacing of the kernel sums, in bandwidths.
_LATTICE_STEP = 0.25
#: The largest lattice (cells); a finer one is coarsened to this size.
_MAX_LATTICE = 4_000_000
#: Candidate bandwidths in the cross-validated search.
_N_CANDIDATES = 8
#: Candidate discounts of the effective counts (1: every track counts fully; 0: no sense is learned, p_A = 1/2).
_DISCOUNTS = (1.0, 0.5, 0.25, 0.125, 0.0625, 0.0)
#: Contiguous time blocks of the cross-validation.
_CV_BLOCKS = 5


class TravelSenseError(ValueError):
    """Bad input to the travel-sense model (shapes, no tracks)."""


def path_lengths(track: Track) -> np.ndarray:
    """Length of path (m) each tuple of ``track`` stands for: half the distance to each neighbour."""
    if len(track) < 2:
        return np.zeros(len(track))
    step = np.hypot(*np.diff(track.xy, axis=0).T)
    return 0.5 * (np.r_[0.0, step] + np.r_[step, 0.0])


class _Lattice:
    """Kernel sums of weighted points on a regular lattice (spacing ``step``) of a box."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, bandwidth: float) -> None:
        step = _LATTICE_STEP * bandwidth
        extent = np.maximum(hi - lo, step)
        cells = float(np.prod(np.ceil(extent / step) + 1))
        if cells > _MAX_LATTICE:
            step *= math.sqrt(cells / _MAX_LATTICE)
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
    """Beta posterior of the local share of cluster-A flow (module docstring).

    Args:
        bandwidth: kernel width ``h`` (m); None chooses it by cross-validation.
        discount: factor on the effective counts, in [0, 1]; None chooses it by cross-validation.
        prior_count: ``a`` of the symmetric Beta(a, a) prior (1: uniform).

    Attributes set by :meth:`fit`: ``bandwidth_`` (m), ``discount_``, ``candidates_`` (m) and
    ``cv_log_likelihood_`` (candidate bandwidth x candidate discount, nats per tuple), ``n_tracks_``.
    """

    def __init__(self, bandwidth: float | None = None, discount: float | None = None,
                 prior_count: float = 1.0) -> None:
        self.bandwidth = bandwidth
        self.discount = discount
        self.prior_count = prior_count

    def fit(self, tracks: Sequence[Track], clusters: np.ndarray) -> TravelSense:
        """Learn from moving ``tracks`` (in ``map``) and their clusters (A or B, one per track)."""
        clusters = np.asarray(clusters)
        if len(tracks) == 0:
            raise TravelSenseError('no track to learn the travel sense from')
        if len(clusters) != len(tracks):
            raise TravelSenseError(f'{len(tracks)} tracks but {len(clusters)} cluster labels')
        if not self.prior_count > 0.0:
            raise TravelSenseError('prior_count must be positive')
        if self.discount is not None and not 0.0 <= self.discount <= 1.0:
            raise TravelSenseError('discount must be in [0, 1]')
        discounts = _DISCOUNTS if self.discount is None else (float(self.discount),)
        xy = np.concatenate([t.xy for t in tracks])
        ds = np.concatenate([path_lengths(t) for t in tracks])
        is_a = np.concatenate([np.full(len(t), c == CLUSTER_A) for t, c in zip(tracks, clusters)])
        owner = np.repeat(np.arange(len(tracks)), [len(t) for t in tracks])
        self._xy, self._weights = xy, np.column_stack([ds * is_a, ds * ~is_a])
        self.n_tracks_ = len(tracks)
        starts = np.array([float(t.t[0]) for t in tracks])
        n_blocks = min(_CV_BLOCKS, len(tracks))
        order = np.argsort(starts, kind='stable')
        track_block = np.empty(len(tracks), dtype=np.int64)
        for k, members in enumerate(np.array_split(order, n_blocks)):
            track_block[members] = k
        block = track_block[owner]
        if self.bandwidth is not None:
            if not self.bandwidth > 0.0:
                raise TravelSenseError('bandwidth must be positive')
            self.candidates_ = np.array([float(self.bandwidth)])
        else:
            self.candidates_ = self._candidates(tracks, xy)
        if n_blocks >= 2:
            self.cv_log_likelihood_ = np.array([self._block_scores(h, block, is_a, discounts)
                                                for h in self.candidates_])
            best_h, best_d = np.unravel_index(int(np.argmax(self.cv_log_likelihood_)), self.cv_log_likelihood_.shape)
        else:
            self.cv_log_likelihood_ = np.full((len(self.candidates_), len(discounts)), np.nan)
            best_h, best_d = 0, 0
        self.bandwidth_ = float(self.candidates_[best_h])
        self.discount_ = float(discounts[best_d])
        self._lattice = self._make_lattice(self.bandwidth_)
        self._counts = self._lattice.sums(xy, self._weights) / (math.sqrt(2.0 * math.pi) * self.bandwidth_)
        return self

    @staticmethod
    def _candidates(tracks: Sequence[Track], xy: np.ndarray) -> np.ndarray:
        steps = np.concatenate([np.hypot(*np.diff(t.xy, axis=0).T) for t in tracks if len(t) > 1] or [np.zeros(0)])
        steps = steps[steps > 0]
        low = float(np.median(steps)) if steps.size else 0.1
        high = max(0.25 * float(np.max(np.ptp(xy, axis=0))), 2.0 * low)
        return np.geomspace(low, high, _N_CANDIDATES)

    def _make_lattice(self, h: float) -> _Lattice:
        margin = _CUTOFF * h
        return _Lattice(self._xy.min(axis=0) - margin, self._xy.max(axis=0) + margin, h)

    def _block_scores(self, h: float, block: np.ndarray, is_a: np.ndarray,
                      discounts: Sequence[float]) -> np.ndarray:
        """Mean log-likelihood of the tuples' labels, each time block's counts from the other blocks
        only, for every candidate discount."""
        lattice = self._make_lattice(h)
        total = np.zeros((len(block), 2))
        own = np.zeros((len(block), 2))
        for k in range(int(block.max()) + 1):
            inside = block == k
            at_points = lattice.at(lattice.sums(self._xy[inside], self._weights[inside]), self._xy)
            total += at_points
            own[inside] = at_points[inside]
        counts = np.clip(total - own, 0.0, None) / (math.sqrt(2.0 * math.pi) * h)
        scores = []
        for discount in discounts:
            mean, _ = self._posterior(discount * counts)
            scores.append(float(np.mean(np.log(np.where(is_a, mean, 1.0 - mean)))))
        return np.array(scores)

    def _posterior(self, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a = self.prior_count + counts[..., 0]
        b = self.prior_count + counts[..., 1]
        mean = a / (a + b)
        return mean, mean * (1.0 - mean) / (a + b + 1.0)

    def effective_counts(self, xy: np.ndarray) -> np.ndarray:
        """Effective numbers of cluster-A and cluster-B tracks near positions ``xy`` (n, 2) -> (n, 2)."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        return self.discount_ * np.clip(self._lattice.at(self._counts, xy), 0.0, None)

    def predict(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and variance of ``p_A`` at positions ``xy`` (n, 2) in ``map``."""
        return self._posterior(self.effective_counts(xy))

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


def weighted_bidirectional_logpdf(v: np.ndarray, mean: np.ndarray, var: np.ndarray, p_a: np.ndarray) -> np.ndarray:
    """Log density (per (m/s)^2) of velocities ``v`` (n, 2) under ``p_A N(mean, var) + (1 - p_A) N(-mean, var)``
    with independent axes (``var`` (n, 2), m^2/s^2)."""
    v, mean, var = np.asarray(v, float), np.asarray(mean, float), np.asarray(var, float)
    p_a = np.clip(np.asarray(p_a, float), 0.0, 1.0)
    norm = -0.5 * np.sum(np.log(2.0 * math.pi * var), axis=1)
    forward = norm - 0.5 * np.sum((v - mean) ** 2 / var, axis=1)
    backward = norm - 0.5 * np.sum((v + mean) ** 2 / var, axis=1)
    with np.errstate(divide='ignore'):
        return np.logaddexp(np.log(p_a) + forward, np.log1p(-p_a) + backward)


def dominant_direction(direction_mean: np.ndarray, p_a: np.ndarray, share: float = ONE_WAY_SHARE) -> np.ndarray:
    """Signed direction of travel (rad in (-pi, pi]) where the flow is one-way, NaN elsewhere.

    ``direction_mean`` is the direction of cluster A: it is kept where ``p_A >= share``, turned by
    180 deg where ``p_A <= 1 - share``, and NaN (two-way, or unknown) in between.
    """
    direction_mean = np.asarray(direction_mean, dtype=np.float64)
    p_a = np.asarray(p_a, dtype=np.float64)
    turned = wrap_angle(direction_mean + math.pi)
    return np.where(p_a >= share, direction_mean, np.where(p_a <= 1.0 - share, turned, np.nan))
