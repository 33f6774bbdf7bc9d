"""Distinct-track counts per grid cell: the pedestrian-intensity input ``N_ij`` (paper IV-A).

``N_ij`` is the number of distinct tracks whose polyline passes through cell ``(i, j)``: each track
is rasterised once, so a slow or standing pedestrian, who leaves many observations in one cell,
counts once (method notes). The rasterisation is exact: a segment visits the cells between
consecutive crossings of grid lines (the cell of each crossing interval's midpoint; the
Amanatides-Woo traversal, vectorised over all segments). A segment that only touches a cell
corner does not count for the cells it merely touches.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from ..core.grid import GridGeometry
from ..core.tracks import Track

__all__ = ['polyline_cells', 'polyline_counts', 'track_counts']

_MIN_INTERVAL = 1e-12


def _segment_cells(p0: np.ndarray, p1: np.ndarray, seg_owner: np.ndarray,
                   geometry: GridGeometry) -> tuple[np.ndarray, np.ndarray]:
    """(owner, flat cell) of every cell visited by segments ``p0 -> p1`` (m, in the grid frame)."""
    res = geometry.resolution
    u0 = (p0 - [geometry.origin_x, geometry.origin_y]) / res
    u1 = (p1 - [geometry.origin_x, geometry.origin_y]) / res
    lo = np.floor(np.minimum(u0, u1)).astype(np.int64)
    hi = np.floor(np.maximum(u0, u1)).astype(np.int64)
    n_cross = hi - lo                                   # grid lines crossed, per axis
    delta = u1 - u0
    parts_seg, parts_t = [np.arange(len(p0)), np.arange(len(p0))], [np.zeros(len(p0)), np.ones(len(p0))]
    for axis in (0, 1):
        counts = n_cross[:, axis]
        seg = np.repeat(np.arange(len(p0)), counts)
        if seg.size == 0:
            continue
        first = np.repeat(np.cumsum(counts) - counts, counts)
        line = lo[seg, axis] + 1 + (np.arange(seg.size) - first)
        t = (line - u0[seg, axis]) / delta[seg, axis]
        parts_seg.append(seg)
        parts_t.append(np.clip(t, 0.0, 1.0))
    seg = np.concatenate(parts_seg)
    t = np.concatenate(parts_t)
    order = np.lexsort((t, seg))
    seg, t = seg[order], t[order]
    same = seg[1:] == seg[:-1]
    length = t[1:] - t[:-1]
    # Intervals between consecutive crossings; a degenerate segment keeps its one cell.
    degenerate = np.all(np.abs(delta) < _MIN_INTERVAL, axis=1)
    use = same & ((length > _MIN_INTERVAL) | degenerate[seg[1:]])
    s = seg[1:][use]
    mid = 0.5 * (t[1:][use] + t[:-1][use])
    point = u0[s] + mid[:, None] * delta[s]
    col = np.floor(point[:, 0]).astype(np.int64)
    row = np.floor(point[:, 1]).astype(np.int64)
    inside = (row >= 0) & (row < geometry.height) & (col >= 0) & (col < geometry.width)
    return seg_owner[s[inside]], row[inside] * geometry.width + col[inside]


def polyline_cells(xy: np.ndarray, geometry: GridGeometry) -> np.ndarray:
    """Sorted flat (row-major) indices of the cells a polyline (n, 2) in m passes through."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(xy) == 0:
        return np.zeros(0, dtype=np.int64)
    if len(xy) == 1:
        xy = np.vstack([xy, xy])
    _, cells = _segment_cells(xy[:-1], xy[1:], np.zeros(len(xy) - 1, dtype=np.int64), geometry)
    return np.unique(cells)


def polyline_counts(polylines: Iterable[np.ndarray], geometry: GridGeometry) -> np.ndarray:
    """Number of distinct polylines ((n, 2) positions in the grid frame, m) through each cell, float32 (H, W)."""
    counts = np.zeros(geometry.size, dtype=np.float64)
    p0, p1, owner = [], [], []
    for k, xy in enumerate(polylines):
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        if len(xy) == 0:
            continue
        if len(xy) == 1:
            xy = np.vstack([xy, xy])
        p0.append(xy[:-1])
        p1.append(xy[1:])
        owner.append(np.full(len(xy) - 1, k, dtype=np.int64))
    if p0:
        who, cells = _segment_cells(np.concatenate(p0), np.concatenate(p1), np.concatenate(owner), geometry)
        pairs = np.unique(who * geometry.size + cells)
        counts += np.bincount(pairs % geometry.size, minlength=geometry.size)
    return counts.reshape(geometry.shape).astype(np.float32)


def track_counts(tracks: Sequence[Track], geometry: GridGeometry) -> np.ndarray:
    """Number of distinct tracks whose polyline passes through each cell, float32 (H, W)."""
    return polyline_counts((track.xy for track in tracks), geometry)
