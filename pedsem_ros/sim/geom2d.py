"""Planar geometry helpers for the simulator: polylines, polygons and distances (metres, vectorised).

Everything takes and returns numpy arrays of points ``(n, 2)`` in one frame (``map`` in the
simulator). No ROS, no loops over points.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    'polyline_lengths', 'resample_polyline', 'polyline_tangents', 'point_segment_distance',
    'points_in_polygon', 'polygon_edges', 'segments_intersect', 'DensePolyline',
]


def polyline_lengths(points: np.ndarray) -> np.ndarray:
    """Cumulative arc length (m) at each vertex of a polyline ``(n, 2)``; starts at 0."""
    points = np.asarray(points, dtype=np.float64)
    steps = np.hypot(*np.diff(points, axis=0).T) if len(points) > 1 else np.zeros(0)
    return np.concatenate([[0.0], np.cumsum(steps)])


def resample_polyline(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` metres (at most) along a polyline, keeping both ends."""
    points = np.asarray(points, dtype=np.float64)
    s = polyline_lengths(points)
    if s[-1] <= 0.0:
        return points[:1].copy()
    n = max(2, int(np.ceil(s[-1] / spacing)) + 1)
    si = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(si, s, points[:, 0]), np.interp(si, s, points[:, 1])])


def polyline_tangents(points: np.ndarray) -> np.ndarray:
    """Unit tangents ``(n, 2)`` at the vertices of a dense polyline (central differences)."""
    points = np.asarray(points, dtype=np.float64)
    d = np.gradient(points, axis=0)
    norm = np.hypot(d[:, 0], d[:, 1])
    norm[norm == 0.0] = 1.0
    return d / norm[:, None]


def point_segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances ``(n, m)`` from points ``(n, 2)`` to segments ``a[m] -> b[m]``, m."""
    p = np.asarray(points, dtype=np.float64)[:, None, :]
    a = np.asarray(a, dtype=np.float64)[None, :, :]
    ab = np.asarray(b, dtype=np.float64)[None, :, :] - a
    denom = np.einsum('ijk,ijk->ij', ab, ab)
    denom = np.where(denom > 0.0, denom, 1.0)
    u = np.clip(np.einsum('ijk,ijk->ij', p - a, ab) / denom, 0.0, 1.0)
    closest = a + u[..., None] * ab
    return np.hypot(p[..., 0] - closest[..., 0], p[..., 1] - closest[..., 1])


def polygon_edges(polygon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Edges of a closed polygon ``(n, 2)`` as start and end points, each ``(n, 2)``."""
    polygon = np.asarray(polygon, dtype=np.float64)
    return polygon, np.roll(polygon, -1, axis=0)


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd rule: boolean ``(n,)``, True where a point lies strictly inside the polygon."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    a, b = polygon_edges(polygon)
    px = p[:, 0:1]
    py = p[:, 1:2]
    ay, by = a[None, :, 1], b[None, :, 1]
    ax, bx = a[None, :, 0], b[None, :, 0]
    straddles = (ay > py) != (by > py)
    with np.errstate(divide='ignore', invalid='ignore'):
        x_cross = ax + (py - ay) * (bx - ax) / (by - ay)
    crossings = straddles & (px < x_cross)
    return (np.count_nonzero(crossings, axis=1) % 2) == 1


def segments_intersect(p0: np.ndarray, p1: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Boolean ``(n, m)``: does segment ``p0[i]->p1[i]`` properly cross segment ``a[j]->b[j]``?"""
    p0 = np.asarray(p0, dtype=np.float64)[:, None, :]
    r = np.asarray(p1, dtype=np.float64)[:, None, :] - p0
    a = np.asarray(a, dtype=np.float64)[None, :, :]
    s = np.asarray(b, dtype=np.float64)[None, :, :] - a
    denom = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
    qp = a - p0
    with np.errstate(divide='ignore', invalid='ignore'):
        t = (qp[..., 0] * s[..., 1] - qp[..., 1] * s[..., 0]) / denom
        u = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / denom
    return (np.abs(denom) > 1e-12) & (t > 0.0) & (t < 1.0) & (u > 0.0) & (u < 1.0)


class DensePolyline:
    """A curve sampled densely (every ``spacing`` m) with stations, tangents and a k-d tree.

    ``distance`` is exact for the sampled polyline (nearest sample, then its two segments);
    ``station_and_offset`` gives, for any points, the arc length of the nearest sample (m from
    the first point, so within ``spacing / 2``) and the signed lateral offset (m, positive to
    the left of the direction of travel).
    """

    def __init__(self, points: np.ndarray, spacing: float = 0.05) -> None:
        self.points = resample_polyline(points, spacing)
        self.s = polyline_lengths(self.points)
        self.length = float(self.s[-1])
        self.tangents = polyline_tangents(self.points)
        self.normals = np.column_stack([-self.tangents[:, 1], self.tangents[:, 0]])
        self._tree = cKDTree(self.points)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Unsigned distance (m) from points ``(n, 2)`` to the curve (exact for the sampled polyline)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        d, idx = self._tree.query(p)
        if len(self.points) < 2:
            return d
        # refine with the two segments that meet at the nearest sample
        for lo in (np.maximum(idx - 1, 0), np.minimum(idx, len(self.points) - 2)):
            a, b = self.points[lo], self.points[lo + 1]
            ab = b - a
            denom = np.einsum('ij,ij->i', ab, ab)
            u = np.clip(np.einsum('ij,ij->i', p - a, ab) / np.where(denom > 0.0, denom, 1.0), 0.0, 1.0)
            np.minimum(d, np.hypot(*(a + u[:, None] * ab - p).T), out=d)
        return d

    def station_and_offset(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(station m, lateral offset m (left positive), unsigned distance m)`` of points ``(n, 2)``."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        d, idx = self._tree.query(p)
        rel = p - self.points[idx]
        lateral = np.einsum('ij,ij->i', rel, self.normals[idx])
        return self.s[idx], lateral, d

    def at(self, station: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Point ``(n, 2)``, unit tangent and left normal at stations along the curve (clamped)."""
        st = np.clip(np.atleast_1d(np.asarray(station, dtype=np.float64)), 0.0, self.length)
        x = np.interp(st, self.s, self.points[:, 0])
        y = np.interp(st, self.s, self.points[:, 1])
        idx = np.clip(np.searchsorted(self.s, st), 0, len(self.s) - 1)
        return np.column_stack([x, y]), self.tangents[idx], self.normals[idx]
