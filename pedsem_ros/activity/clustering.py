"""Bidirectional track clustering: the paper's Algorithm 1 (Section III-B), exact and scalable.

Each moving track ``s`` is a set of tuples ``t_i = <x_i, y_i, v_i, theta_i>`` in ``map``
(m, m/s, rad). The similarity of two tuples and of a track to a cluster's tuple set are

    sim(p, q)    = (1 - 2 |theta_p - theta_q| / pi) / (||(x_p - x_q, y_p - y_q)|| + c)
    SIM(s, gamma) = sum_i ( max_{p in gamma} sim(t_i, p) + min_{q in gamma} sim(t_i, q) )

with the angle difference wrapped into [0, pi] (1 deg and 359 deg are 2 deg apart), so the
numerator lies in [-1, 1]. Algorithm 1: the longest track (greatest polyline length, ties to the
lower index) seeds cluster A; the remaining track with the lowest ``SIM`` to A seeds B; then, while
tracks remain, the track with the highest ``SIM`` to A and the one with the highest ``SIM`` to B
are found, and the better of the two joins its cluster (A on a tie). ``argmax``/``argmin`` ties
go to the lower track index.

:func:`reference_clustering` is that procedure written plainly: every iteration recomputes all
similarities, ``O(m^2 * n * |gamma|)``. :class:`BidirectionalClustering` returns *identical*
clusters (the same floating-point similarities, maxima and sums; see the tests) much faster:

* **Incremental extrema.** A cluster only grows, so each remaining tuple keeps its running
  ``max`` and ``min`` of ``sim`` against each cluster; when a track joins a cluster, only the
  similarities to the new tuples are needed, and ``SIM`` is re-summed only for the tracks whose
  extrema changed.
* **Exact pruning with bounds.** Tracks are cut into segments of consecutive tuples, each with
  an enclosing circle and an angular interval, and segments are grouped by heading and Morton
  order into groups with enclosing bounds. For a (group or segment, new segment) pair, the
  interval of possible distances and angle differences bounds ``sim`` from above and below;
  if the upper bound cannot raise the smallest running maximum in the group, and the lower
  bound cannot lower its largest running minimum, the pair is skipped. This is exact: no pair
  that could change an extremum is ever skipped (bounds are inflated by a small safety margin
  for rounding). No approximation radius is used.

The ``SIM`` per track is accumulated with ``numpy.bincount`` in tuple order in both
implementations, so the sums, and hence every comparison, are bitwise the same.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..core.tracks import Track

__all__ = ['CLUSTER_A', 'CLUSTER_B', 'ClusteringError', 'pair_similarity', 'track_tuples',
           'reference_clustering', 'BidirectionalClustering', 'similarity_to_tuples']

CLUSTER_A = 0
CLUSTER_B = 1
_HALF_PI = 0.5 * math.pi
_TWO_PI = 2.0 * math.pi
#: Tuple pairs evaluated per vectorised block (bounds the working memory to ~100 MB).
_PAIRS_PER_CHUNK = 2_000_000


class ClusteringError(ValueError):
    """Invalid input to the clustering (empty tracks, bad constant)."""


def pair_similarity(x1: np.ndarray, y1: np.ndarray, th1: np.ndarray,
                    x2: np.ndarray, y2: np.ndarray, th2: np.ndarray, c: float) -> np.ndarray:
    """``sim`` of tuple pairs (broadcasting): positions in m, headings in rad (-pi, pi], ``c`` in m.

    Symmetric bit for bit (``sim(p, q) == sim(q, p)``), which the exactness of the fast
    clustering relies on.
    """
    d_theta = np.abs(th1 - th2)
    d_theta = np.minimum(d_theta, _TWO_PI - d_theta)
    result: np.ndarray = (1.0 - d_theta / _HALF_PI) / (np.hypot(x1 - x2, y1 - y2) + c)
    return result


def track_tuples(tracks: Sequence[Track]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Concatenate ``(x, y, theta)`` of all tuples and the track index of each tuple."""
    if any(len(t) == 0 for t in tracks):
        raise ClusteringError('every track must have at least one observation')
    xy = np.concatenate([t.xy for t in tracks]) if tracks else np.zeros((0, 2))
    theta = np.concatenate([t.heading for t in tracks]) if tracks else np.zeros(0)
    owner = np.repeat(np.arange(len(tracks)), [len(t) for t in tracks])
    return xy[:, 0].copy(), xy[:, 1].copy(), theta, owner


def _polyline_lengths(tracks: Sequence[Track]) -> np.ndarray:
    return np.array([float(np.sum(np.hypot(*np.diff(t.xy, axis=0).T))) if len(t) > 1 else 0.0
                     for t in tracks])


def _check(tracks: Sequence[Track], c: float) -> None:
    if not (math.isfinite(c) and c > 0.0):
        raise ClusteringError(f'the distance constant must be positive and finite, got {c!r}')
    for t in tracks:
        if len(t) == 0:
            raise ClusteringError(f'track {t.track_id} has no observations')
        if not (np.all(np.isfinite(t.xy)) and np.all(np.isfinite(t.v))):
            raise ClusteringError(f'track {t.track_id} has non-finite positions or velocities')


def reference_clustering(tracks: Sequence[Track], distance_const: float = 1.0,
                         max_iterations: int | None = None) -> np.ndarray:
    """Algorithm 1 written plainly (the reference for :class:`BidirectionalClustering`).

    Returns the cluster of each track (``CLUSTER_A`` or ``CLUSTER_B``). Cost
    ``O(m^2 * n * |gamma|)``: use it on small inputs only. With ``max_iterations`` it stops after
    that many loop iterations (after the two seeds) and leaves the other tracks at -1 (to time it).
    """
    _check(tracks, distance_const)
    m = len(tracks)
    labels = np.full(m, -1, dtype=np.int64)
    if m == 0:
        return labels
    x, y, th, owner = track_tuples(tracks)
    members: list[list[int]] = [[], []]

    def sim_scores(cluster: int, candidates: np.ndarray) -> np.ndarray:
        gamma = np.flatnonzero(np.isin(owner, members[cluster]))
        rows = np.flatnonzero(np.isin(owner, candidates))
        per_tuple = np.empty(rows.size)
        step = max(1, _PAIRS_PER_CHUNK // gamma.size)       # bounded memory, same values
        for start in range(0, rows.size, step):
            r = rows[start:start + step]
            s = pair_similarity(x[r, None], y[r, None], th[r, None],
                                x[None, gamma], y[None, gamma], th[None, gamma], distance_const)
            per_tuple[start:start + step] = s.max(axis=1) + s.min(axis=1)
        local = np.searchsorted(candidates, owner[rows])
        return np.bincount(local, weights=per_tuple, minlength=len(candidates))

    longest = int(np.argmax(_polyline_lengths(tracks)))
    labels[longest] = CLUSTER_A
    members[CLUSTER_A].append(longest)
    remaining = np.flatnonzero(labels < 0)
    if remaining.size == 0:
        return labels
    seed_b = int(remaining[np.argmin(sim_scores(CLUSTER_A, remaining))])
    labels[seed_b] = CLUSTER_B
    members[CLUSTER_B].append(seed_b)
    iteration = 0
    while max_iterations is None or iteration < max_iterations:
        iteration += 1
        remaining = np.flatnonzero(labels < 0)
        if remaining.size == 0:
            return labels
        score_a = sim_scores(CLUSTER_A, remaining)
        score_b = sim_scores(CLUSTER_B, remaining)
        best_a, best_b = int(np.argmax(score_a)), int(np.argmax(score_b))
        if score_a[best_a] >= score_b[best_b]:
            chosen, cluster = int(remaining[best_a]), CLUSTER_A
        else:
            chosen, cluster = int(remaining[best_b]), CLUSTER_B
        labels[chosen] = cluster
        members[cluster].append(chosen)
    return labels


def similarity_to_tuples(tracks: Sequence[Track], gamma_x: np.ndarray, gamma_y: np.ndarray,
                         gamma_theta: np.ndarray, distance_const: float = 1.0,
                         chunk_size: int = 4_000_000) -> np.ndarray:
    """``SIM(s, gamma)`` of each track against a fixed tuple set (m, m, rad), by brute force in chunks.

    Used to assign held-out tracks to the learned clusters.
    """
    _check(tracks, distance_const)
    if len(tracks) == 0:
        return np.zeros(0)
    if len(gamma_x) == 0:
        raise ClusteringError('the tuple set gamma is empty')
    x, y, th, owner = track_tuples(tracks)
    per_tuple = np.empty(len(x))
    rows_per_chunk = max(1, chunk_size // len(gamma_x))
    for start in range(0, len(x), rows_per_chunk):
        sl = slice(start, start + rows_per_chunk)
        s = pair_similarity(x[sl, None], y[sl, None], th[sl, None],
                            gamma_x[None, :], gamma_y[None, :], gamma_theta[None, :], distance_const)
        per_tuple[sl] = s.max(axis=1) + s.min(axis=1)
    return np.bincount(owner, weights=per_tuple, minlength=len(tracks))


def _morton_code(ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
    """Interleave the bits of two non-negative integer arrays (< 2^21) into a Z-order key."""
    def spread(v: np.ndarray) -> np.ndarray:
        v = v.astype(np.uint64) & np.uint64(0x1FFFFF)
        v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
        v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
        v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
        v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
        v = (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)
        return v
    result: np.ndarray = spread(ix) | (spread(iy) << np.uint64(1))
    return result


def _distinct(values: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """Sorted distinct values of a non-negative int array, using a zeroed boolean ``scratch``
    array of the value range (O(len + range) instead of a sort; ``scratch`` is left zeroed)."""
    scratch[values] = True
    out = np.flatnonzero(scratch)
    scratch[out] = False
    return out


class _Bounds:
    """Enclosing circles (centre, radius, m) and angular intervals (centre, half-width, rad)."""

    def __init__(self, cx: np.ndarray, cy: np.ndarray, radius: np.ndarray,
                 phi: np.ndarray, half_width: np.ndarray) -> None:
        self.cx, self.cy, self.radius, self.phi, self.half_width = cx, cy, radius, phi, half_width

    def take(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(cx, cy, radius, phi, half_width) of the sets ``index``."""
        return (self.cx[index], self.cy[index], self.radius[index], self.phi[index], self.half_width[index])


def _sim_bounds(cx: np.ndarray, cy: np.ndarray, radius: np.ndarray | float, phi: np.ndarray,
                half_width: np.ndarray | float, b: _Bounds, ib: np.ndarray, c: float) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of ``sim`` between any tuple of the sets (cx, cy, radius, phi,
    half_width; m, rad; a single tuple is a set of radius and half-width 0) and any of ``b[ib]``."""
    centre = np.hypot(cx - b.cx[ib], cy - b.cy[ib])
    reach = radius + b.radius[ib]
    d_lo = np.maximum(centre - reach, 0.0)
    d_hi = centre + reach
    d_phi = np.abs(phi - b.phi[ib])
    d_phi = np.minimum(d_phi, _TWO_PI - d_phi)
    spread = half_width + b.half_width[ib]
    a_hi = 1.0 - np.maximum(d_phi - spread, 0.0) / _HALF_PI
    a_lo = 1.0 - np.minimum(d_phi + spread, math.pi) / _HALF_PI
    upper = np.where(a_hi >= 0.0, a_hi / (d_lo + c), a_hi / (d_hi + c))
    lower = np.where(a_lo <= 0.0, a_lo / (d_lo + c), a_lo / (d_hi + c))
    # Safety margin against rounding in the bounds themselves (relative 1e-9 of the largest sim);
    # the sets' radii and half-widths are inflated when they are built.
    slack = 1e-9 / c
    return lower - slack, upper + slack


class BidirectionalClustering:
    """Algorithm 1 with incremental extrema and exact bound pruning (module docstring).

    Args:
        distance_const: the constant ``c`` of ``sim``, m (> 0).
        segment_size: tuples per track segment (the unit of exact evaluation).
        group_size: segments per bounding group (the unit of the first pruning pass).

    Attributes set by :meth:`fit`:
        labels_: ``CLUSTER_A``/``CLUSTER_B`` per track, in input order.
        order_: track indices in the order they joined (seed A, seed B, then the loop).
        seed_a_, seed_b_: the seed tracks (``seed_b_`` is -1 with fewer than 2 tracks).
        pairs_evaluated_: tuple-pair similarities computed (the work done).
        pairs_naive_: tuple-pair similarities the plain algorithm would compute.
    """

    def __init__(self, distance_const: float = 1.0, segment_size: int = 8, group_size: int = 16) -> None:
        self.distance_const = distance_const
        self.segment_size = segment_size
        self.group_size = group_size

    # ---- set-up ------------------------------------------------------------------------------
    def _build(self, tracks: Sequence[Track]) -> None:
        c = self.distance_const
        x, y, th, owner = track_tuples(tracks)
        self._x, self._y, self._th, self._owner = x, y, th, owner
        lengths = np.array([len(t) for t in tracks], dtype=np.int64)
        self._track_start = np.r_[0, np.cumsum(lengths)[:-1]].astype(np.int64)
        self._track_len = lengths
        L = int(self.segment_size)
        # Segments: consecutive runs of <= L tuples within a track.
        n_segs_per_track = (lengths + L - 1) // L
        seg_track = np.repeat(np.arange(len(tracks)), n_segs_per_track)
        first_seg = np.r_[0, np.cumsum(n_segs_per_track)[:-1]]
        seg_rank = np.arange(len(seg_track)) - first_seg[seg_track]
        seg_start = self._track_start[seg_track] + seg_rank * L
        seg_len = np.minimum(L, self._track_start[seg_track] + lengths[seg_track] - seg_start)
        self._seg_track, self._seg_start, self._seg_len = seg_track, seg_start, seg_len
        self._track_first_seg = first_seg
        self._track_n_segs = n_segs_per_track
        n_seg = len(seg_track)
        # Padded tuple indices per segment (-1 = padding) -> (n_seg, L).
        offsets = np.arange(L)[None, :]
        idx = seg_start[:, None] + offsets
        valid = offsets < seg_len[:, None]
        self._seg_idx = np.where(valid, idx, -1)
        self._seg_valid = valid
        safe = np.where(valid, idx, seg_start[:, None])
        sx, sy, sth = x[safe], y[safe], th[safe]
        cx = 0.5 * (sx.min(axis=1) + sx.max(axis=1))
        cy = 0.5 * (sy.min(axis=1) + sy.max(axis=1))
        scale = 1e-12 * (np.abs(cx) + np.abs(cy)) + 1e-9
        radius = np.hypot(sx - cx[:, None], sy - cy[:, None]).max(axis=1) * (1.0 + 1e-12) + scale
        z = np.where(valid, np.exp(1j * sth), 0.0).sum(axis=1)
        phi = np.arctan2(z.imag, z.real)
        dev = np.abs(sth - phi[:, None])
        dev = np.minimum(dev, _TWO_PI - dev)
        half = np.minimum(np.where(valid, dev, 0.0).max(axis=1) + 1e-9, math.pi)
        self._seg_bounds = _Bounds(cx, cy, radius, phi, half)
        self._tuple_segment = np.repeat(np.arange(n_seg), seg_len)
        # Groups of segments: sort by heading octant, then Morton order of the centre.
        cell = max(4.0 * c, 1e-3)
        ix = np.floor((cx - cx.min()) / cell).astype(np.int64)
        iy = np.floor((cy - cy.min()) / cell).astype(np.int64)
        octant = np.floor((phi + math.pi) / (math.pi / 4.0)).astype(np.int64) % 8
        key_order = np.lexsort((_morton_code(np.minimum(ix, 2**21 - 1), np.minimum(iy, 2**21 - 1)), octant))
        G = int(self.group_size)
        n_grp = (n_seg + G - 1) // G
        self._grp_members = np.full((n_grp, G), -1, dtype=np.int64)
        self._grp_members.reshape(-1)[:n_seg] = key_order
        self._seg_group = np.empty(n_seg, dtype=np.int64)
        self._seg_group[key_order] = np.arange(n_seg) // G
        mem = self._grp_members
        mvalid = mem >= 0
        msafe = np.where(mvalid, mem, mem[:, :1])
        gz = np.where(mvalid, np.exp(1j * phi[msafe]), 0.0).sum(axis=1)
        gphi = np.arctan2(gz.imag, gz.real)
        gcx = np.where(mvalid, cx[msafe], np.nan)
        gcy = np.where(mvalid, cy[msafe], np.nan)
        gx = 0.5 * (np.nanmin(gcx, axis=1) + np.nanmax(gcx, axis=1))
        gy = 0.5 * (np.nanmin(gcy, axis=1) + np.nanmax(gcy, axis=1))
        grad = np.where(mvalid, np.hypot(cx[msafe] - gx[:, None], cy[msafe] - gy[:, None]) + radius[msafe], 0.0)
        gdev = np.abs(phi[msafe] - gphi[:, None])
        gdev = np.minimum(gdev, _TWO_PI - gdev) + half[msafe]
        ghalf = np.minimum(np.where(mvalid, gdev, 0.0).max(axis=1) + 1e-9, math.pi)
        self._grp_bounds = _Bounds(gx, gy, grad.max(axis=1) * (1.0 + 1e-12) + 1e-9, gphi, ghalf)
        # Running extrema per cluster and their aggregates.
        n = len(x)
        self._max = np.full((2, n), -np.inf)
        self._min = np.full((2, n), np.inf)
        self._seg_min_of_max = np.full((2, n_seg), -np.inf)
        self._seg_max_of_min = np.full((2, n_seg), np.inf)
        self._grp_min_of_max = np.full((2, n_grp), -np.inf)
        self._grp_max_of_min = np.full((2, n_grp), np.inf)
        self._seg_alive = np.ones(n_seg, dtype=bool)
        self._seg_mark = np.zeros(n_seg, dtype=bool)
        self._grp_mark = np.zeros(n_grp, dtype=bool)
        self._track_mark = np.zeros(len(tracks), dtype=bool)
        self._score = np.full((2, len(tracks)), -np.inf)
        self._remaining = np.ones(len(tracks), dtype=bool)

    # ---- one step --------------------------------------------------------------------------
    def _refresh_groups(self, cluster: int, groups: np.ndarray) -> None:
        if groups.size == 0:
            return
        mem = self._grp_members[groups]
        ok = mem >= 0
        safe = np.where(ok, mem, 0)
        alive = ok & self._seg_alive[safe]
        smax = np.where(alive, self._seg_min_of_max[cluster][safe], np.inf)
        smin = np.where(alive, self._seg_max_of_min[cluster][safe], -np.inf)
        self._grp_min_of_max[cluster, groups] = smax.min(axis=1)
        self._grp_max_of_min[cluster, groups] = smin.max(axis=1)

    def _remove_track(self, k: int) -> None:
        self._remaining[k] = False
        self._score[:, k] = -np.inf
        segs = np.arange(self._track_first_seg[k], self._track_first_seg[k] + self._track_n_segs[k])
        self._seg_alive[segs] = False
        self._seg_min_of_max[:, segs] = np.inf
        self._seg_max_of_min[:, segs] = -np.inf
        groups = np.unique(self._seg_group[segs])
        self._refresh_groups(0, groups)
        self._refresh_groups(1, groups)

    def _add_to_cluster(self, k: int, cluster: int) -> None:
        """Track ``k`` joins ``cluster``: update the extrema of every remaining tuple it can change."""
        c = self.distance_const
        self._remove_track(k)
        new_segs = np.arange(self._track_first_seg[k], self._track_first_seg[k] + self._track_n_segs[k])
        sb, gb = self._seg_bounds, self._grp_bounds
        # Pass 1: groups x new segments.
        n_grp = len(self._grp_min_of_max[cluster])
        gi = np.repeat(np.arange(n_grp), len(new_segs))
        pi = np.tile(new_segs, n_grp)
        lower, upper = _sim_bounds(*gb.take(gi), sb, pi, c)
        hit = (upper > self._grp_min_of_max[cluster][gi]) | (lower < self._grp_max_of_min[cluster][gi])
        if not np.any(hit):
            return
        gi, pi = gi[hit], pi[hit]
        # Pass 2: member segments of the hit groups x the same new segment.
        mem = self._grp_members[gi]
        si = mem.reshape(-1)
        pi = np.repeat(pi, mem.shape[1])
        keep = si >= 0
        si, pi = si[keep], pi[keep]
        keep = self._seg_alive[si]
        si, pi = si[keep], pi[keep]
        if si.size == 0:
            return
        lower, upper = _sim_bounds(*sb.take(si), sb, pi, c)
        hit = (upper > self._seg_min_of_max[cluster][si]) | (lower < self._seg_max_of_min[cluster][si])
        si, pi = si[hit], pi[hit]
        if si.size == 0:
            return
        # Pass 3: each tuple of those segments x the new segment, against its own extrema.
        ti = self._seg_idx[si].reshape(-1)
        pi = np.repeat(pi, self._seg_idx.shape[1])
        keep = ti >= 0
        ti, pi = ti[keep], pi[keep]
        cur_max = self._max[cluster]
        cur_min = self._min[cluster]
        lower, upper = _sim_bounds(self._x[ti], self._y[ti], 0.0, self._th[ti], 0.0, sb, pi, c)
        hit = (upper > cur_max[ti]) | (lower < cur_min[ti])
        ti, pi = ti[hit], pi[hit]
        if ti.size == 0:
            return
        # Exact: each hit tuple x the tuples of the new segment, in chunks to bound memory
        # (max/min updates are associative, so duplicates across chunks are harmless).
        x, y, th = self._x, self._y, self._th
        width = self._seg_idx.shape[1]
        chunk = max(1, _PAIRS_PER_CHUNK // width)
        for start in range(0, ti.size, chunk):
            cti, cpi = ti[start:start + chunk], pi[start:start + chunk]
            b_idx = self._seg_idx[cpi]
            b_ok = b_idx >= 0
            b_safe = np.where(b_ok, b_idx, self._seg_start[cpi][:, None])
            sim = pair_similarity(x[cti][:, None], y[cti][:, None], th[cti][:, None],
                                  x[b_safe], y[b_safe], th[b_safe], c)
            self.pairs_evaluated_ += int(np.count_nonzero(b_ok))
            np.maximum.at(cur_max, cti, np.where(b_ok, sim, -np.inf).max(axis=1))
            np.minimum.at(cur_min, cti, np.where(b_ok, sim, np.inf).min(axis=1))
        segs = _distinct(self._tuple_segment[ti], self._seg_mark)
        idx = self._seg_idx[segs]
        ok = idx >= 0
        # Aggregates of the touched segments and groups.
        safe = np.where(ok, idx, idx[:, :1])
        self._seg_min_of_max[cluster, segs] = np.where(ok, cur_max[safe], np.inf).min(axis=1)
        self._seg_max_of_min[cluster, segs] = np.where(ok, cur_min[safe], -np.inf).max(axis=1)
        self._refresh_groups(cluster, _distinct(self._seg_group[segs], self._grp_mark))
        # SIM of the touched tracks, summed in tuple order (as the reference does).
        touched = _distinct(self._seg_track[segs], self._track_mark)
        touched = touched[self._remaining[touched]]
        if touched.size:
            lens = self._track_len[touched]
            rows = np.repeat(self._track_start[touched] - np.r_[0, np.cumsum(lens)[:-1]], lens) + np.arange(lens.sum())
            local = np.repeat(np.arange(touched.size), lens)
            self._score[cluster, touched] = np.bincount(local, weights=cur_max[rows] + cur_min[rows],
                                                        minlength=touched.size)

    # ---- public ----------------------------------------------------------------------------------
    def fit(self, tracks: Sequence[Track]) -> BidirectionalClustering:
        """Cluster ``tracks`` (moving tracks in ``map``) into A and B."""
        _check(tracks, self.distance_const)
        if int(self.segment_size) < 1 or int(self.group_size) < 1:
            raise ClusteringError('segment_size and group_size must be >= 1')
        m = len(tracks)
        self.labels_ = np.full(m, -1, dtype=np.int64)
        self.order_ = np.zeros(0, dtype=np.int64)
        self.seed_a_ = -1
        self.seed_b_ = -1
        self.pairs_evaluated_ = 0
        self.pairs_naive_ = 0
        if m == 0:
            return self
        self._build(tracks)
        order = []
        longest = int(np.argmax(_polyline_lengths(tracks)))
        self.seed_a_ = longest
        self.labels_[longest] = CLUSTER_A
        order.append(longest)
        self._add_to_cluster(longest, CLUSTER_A)
        sizes = [int(self._track_len[longest]), 0]
        n_total = int(self._track_len.sum())
        remaining_tuples = n_total - sizes[0]
        self.pairs_naive_ += remaining_tuples * sizes[0]
        if m >= 2:
            scores = np.where(self._remaining, self._score[CLUSTER_A], np.inf)
            seed_b = int(np.argmin(scores))
            self.seed_b_ = seed_b
            self.labels_[seed_b] = CLUSTER_B
            order.append(seed_b)
            self._add_to_cluster(seed_b, CLUSTER_B)
            sizes[1] = int(self._track_len[seed_b])
            remaining_tuples -= sizes[1]
        while remaining_tuples > 0:
            self.pairs_naive_ += remaining_tuples * (sizes[0] + sizes[1])
            best_a = int(np.argmax(self._score[CLUSTER_A]))
            best_b = int(np.argmax(self._score[CLUSTER_B]))
            if self._score[CLUSTER_A, best_a] >= self._score[CLUSTER_B, best_b]:
                chosen, cluster = best_a, CLUSTER_A
            else:
                chosen, cluster = best_b, CLUSTER_B
            self.labels_[chosen] = cluster
            order.append(chosen)
            self._add_to_cluster(chosen, cluster)
            sizes[cluster] += int(self._track_len[chosen])
            remaining_tuples -= int(self._track_len[chosen])
        self.order_ = np.asarray(order, dtype=np.int64)
        # Release the working arrays; keep the cluster tuple sets for assigning new tracks.
        a = self.labels_[self._owner] == CLUSTER_A
        self.tuples_a_ = np.column_stack([self._x[a], self._y[a], self._th[a]])
        self.tuples_b_ = np.column_stack([self._x[~a], self._y[~a], self._th[~a]])
        for name in list(vars(self)):
            if name.startswith('_'):
                delattr(self, name)
        return self

    def assign(self, tracks: Sequence[Track]) -> np.ndarray:
        """Assign new tracks to the cluster with the higher ``SIM`` (A on a tie)."""
        a, b = self.tuples_a_, self.tuples_b_       # (n, 3): x, y (m), theta (rad)
        sim_a = similarity_to_tuples(tracks, a[:, 0], a[:, 1], a[:, 2], distance_const=self.distance_const)
        if len(self.tuples_b_) == 0:
            return np.full(len(tracks), CLUSTER_A, dtype=np.int64)
        sim_b = similarity_to_tuples(tracks, b[:, 0], b[:, 1], b[:, 2], distance_const=self.distance_const)
        return np.where(sim_a >= sim_b, CLUSTER_A, CLUSTER_B).astype(np.int64)
