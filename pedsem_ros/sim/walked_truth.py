"""Ground truth from where pedestrians actually walk, and from what the vehicle's sensors covered.

The designed truth of :mod:`pedsem_ros.sim.world_truth` labels every walkway strip whether or
not anyone uses it, and counts only crossing ends and footpaths as entrances/exits. This module
derives the truth from the true trajectories instead (simulated ones, or real tracks):

* **walked path**: the trajectories rasterised with a body width. A cell is walked when its centre
  lies within ``half_width`` of a trajectory; the default :data:`BODY_HALF_WIDTH` (0.25 m) is half
  an adult's shoulder breadth (bideltoid breadth about 0.43 m for women and 0.49 m for men in the
  ANSUR II anthropometric survey, so ≈ 0.5 m across with clothes). Per cell: how many distinct
  walkers passed, and their axial walking direction (mean of the doubled heading).
* **walked entrances/exits**: every place where the flow crosses the road boundary. Each
  trajectory's road/non-road transitions (sign changes of the signed distance to the boundary)
  are clustered by single linkage within a merge radius (the world's ``entrance_merge_radius``);
  a cluster used by at least ``min_walkers`` distinct walkers is one entrance/exit, at the mean of
  its transitions.
* **observed cells**: cells within the sensor's range and field of view from some vehicle pose.

Pure numpy/scipy; no ROS.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..core.grid import GridGeometry

__all__ = ['BODY_HALF_WIDTH', 'WalkedTruth', 'WalkedTruthBuilder', 'boundary_transitions', 'cluster_transitions',
           'observed_cells', 'sample_grid']

#: Half a pedestrian's body width, m: half the adult shoulder breadth of ≈ 0.5 m (see the module docstring).
BODY_HALF_WIDTH = 0.25


@dataclasses.dataclass
class WalkedTruth:
    """What the walkers did, on one grid.

    walkers: int32 (height, width) distinct walkers whose body covered the cell; direction: float32
    axial mean heading (rad in (-pi/2, pi/2], NaN where nobody walked); ee_points: (k, 2) m,
    ee_support: (k,) distinct walkers per entrance/exit; transitions: (m, 2) m, every transition.
    """

    geometry: GridGeometry
    walkers: np.ndarray
    direction: np.ndarray
    ee_points: np.ndarray
    ee_support: np.ndarray
    transitions: np.ndarray

    @property
    def path(self) -> np.ndarray:
        """Bool (height, width): cells at least one walker's body covered."""
        return self.walkers > 0


def sample_grid(geometry: GridGeometry, values: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of a cell-centred grid at points ``(n, 2)`` (m); edges are clamped."""
    col = (xy[:, 0] - geometry.origin_x) / geometry.resolution - 0.5
    row = (xy[:, 1] - geometry.origin_y) / geometry.resolution - 0.5
    return ndimage.map_coordinates(np.asarray(values, dtype=np.float64), [row, col], order=1, mode='nearest')


def _segments(walker: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Indices ``i`` of the segments ``i -> i + 1`` inside one walker's run of kept samples."""
    return np.flatnonzero((walker[1:] == walker[:-1]) & keep[1:] & keep[:-1])


def boundary_transitions(xy: np.ndarray, walker: np.ndarray, signed_distance: np.ndarray,
                         keep: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Where trajectories cross the road boundary: ``(points (m, 2), walker (m,))``.

    ``xy`` (n, 2) are samples ordered by walker then time, ``signed_distance`` (n,) their signed
    distance to the road boundary (m, negative on the road); ``keep`` drops samples (and the
    segments that touch them). A transition is a segment whose ends lie on either side; its point
    is where the linear interpolation of the distance is zero.
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    keep = np.ones(len(xy), dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
    seg = _segments(np.asarray(walker), keep)
    a, b = signed_distance[seg], signed_distance[seg + 1]
    cross = (a <= 0.0) != (b <= 0.0)
    seg, a, b = seg[cross], a[cross], b[cross]
    f = np.clip(a / np.where(a != b, a - b, 1.0), 0.0, 1.0)
    points = xy[seg] + f[:, None] * (xy[seg + 1] - xy[seg])
    return points, np.asarray(walker)[seg]


def cluster_transitions(points: np.ndarray, walker: np.ndarray, radius: float,
                        min_walkers: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Entrances/exits from transitions: single-linkage clusters within ``radius`` m.

    Returns ``(centres (k, 2), support (k,))``: the mean transition of every cluster that at
    least ``min_walkers`` distinct walkers use, and that number, most used first.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(points) == 0:
        return np.zeros((0, 2)), np.zeros(0, dtype=np.int64)
    pairs = cKDTree(points).query_pairs(radius, output_type='ndarray')
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n)) if len(pairs) else \
        coo_matrix((n, n))
    n_clusters, label = connected_components(graph, directed=False)
    walker = np.asarray(walker)
    centres, support = [], []
    for k in range(n_clusters):
        members = label == k
        users = len(np.unique(walker[members]))
        if users >= min_walkers:
            centres.append(points[members].mean(axis=0))
            support.append(users)
    order = np.argsort(support)[::-1]
    return np.asarray(centres).reshape(-1, 2)[order], np.asarray(support, dtype=np.int64)[order]


class WalkedTruthBuilder:
    """Accumulates trajectories batch by batch (every walker's samples within one batch).

    ``signed_distance`` is the signed distance to the road boundary on ``geometry`` (m, negative on
    the road; +inf far away is clamped), used for the transitions.
    """

    def __init__(self, geometry: GridGeometry, signed_distance: np.ndarray, half_width: float = BODY_HALF_WIDTH,
                 step: float = 0.1) -> None:
        if not half_width > 0.0 or not step > 0.0:
            raise ValueError(f'half_width and step must be positive, got {half_width}, {step}')
        self.geometry = geometry
        finite = np.isfinite(signed_distance)
        far = float(np.max(signed_distance[finite])) if np.any(finite) else 1.0
        self._sd = np.where(finite, signed_distance, far)
        self.half_width = float(half_width)
        self.step = float(step)
        self._walkers = np.zeros(geometry.size, dtype=np.int32)
        self._c2 = np.zeros(geometry.size)
        self._s2 = np.zeros(geometry.size)
        self._points: list[np.ndarray] = []
        self._owner: list[np.ndarray] = []

    def add(self, xy: np.ndarray, walker: np.ndarray, keep: np.ndarray | None = None) -> None:
        """Add samples ``(n, 2)`` (m) ordered by walker then time; ``keep`` (bool) drops samples."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        walker = np.asarray(walker, dtype=np.int64)
        keep = np.ones(len(xy), dtype=bool) if keep is None else np.asarray(keep, dtype=bool)
        if len(xy) < 2:
            return
        points, owner = boundary_transitions(xy, walker, sample_grid(self.geometry, self._sd, xy), keep)
        self._points.append(points)
        self._owner.append(owner)
        seg = _segments(walker, keep)
        if len(seg) == 0:
            return
        # densify every segment to ``step`` so that a body-wide band is covered without gaps
        d = xy[seg + 1] - xy[seg]
        length = np.hypot(d[:, 0], d[:, 1])
        n_sub = np.maximum(1, np.ceil(length / self.step).astype(np.int64))
        rep = np.repeat(np.arange(len(seg)), n_sub)
        frac = (np.arange(len(rep)) - np.repeat(np.cumsum(n_sub) - n_sub, n_sub)) / np.repeat(n_sub, n_sub)
        start, d_rep = xy[seg][rep], d[rep]
        dense = start + frac[:, None] * d_rep
        inv_len2 = 1.0 / np.maximum(length[rep] ** 2, 1e-18)
        owner = walker[seg][rep]
        heading2 = 2.0 * np.arctan2(d[rep, 1], d[rep, 0])
        moving = (length / n_sub)[rep] > 1e-3
        g = self.geometry
        reach = int(math.ceil(self.half_width / g.resolution))
        row0, col0 = g.world_to_cell(dense[:, 0], dense[:, 1])
        cells, who, c2, s2 = [], [], [], []
        for dr in range(-reach, reach + 1):
            for dc in range(-reach, reach + 1):
                r, c = row0 + dr, col0 + dc
                cx, cy = g.cell_to_world(r, c)
                # exact distance from the cell centre to the segment the dense point lies on;
                # 1 µm of slack so that a centre exactly half a body away (a float tie) counts
                u = np.clip(((cx - start[:, 0]) * d_rep[:, 0] + (cy - start[:, 1]) * d_rep[:, 1]) * inv_len2, 0.0, 1.0)
                gap = np.hypot(cx - start[:, 0] - u * d_rep[:, 0], cy - start[:, 1] - u * d_rep[:, 1])
                hit = (gap <= self.half_width + 1e-6) & (r >= 0) & (r < g.height) & (c >= 0) & (c < g.width)
                flat = r[hit] * g.width + c[hit]
                cells.append(flat)
                who.append(owner[hit])
                c2.append(np.where(moving[hit], np.cos(heading2[hit]), 0.0))
                s2.append(np.where(moving[hit], np.sin(heading2[hit]), 0.0))
        cells_all = np.concatenate(cells)
        self._c2 += np.bincount(cells_all, np.concatenate(c2), minlength=g.size)
        self._s2 += np.bincount(cells_all, np.concatenate(s2), minlength=g.size)
        # distinct walkers per cell: each (walker, cell) pair once
        key = np.unique(np.concatenate(who) * np.int64(g.size) + cells_all)
        self._walkers += np.bincount(key % np.int64(g.size), minlength=g.size).astype(np.int32)

    def finish(self, merge_radius: float, min_walkers: int = 2) -> WalkedTruth:
        """The walked truth so far; entrances/exits clustered within ``merge_radius`` m."""
        points = np.vstack(self._points) if self._points else np.zeros((0, 2))
        owner = np.concatenate(self._owner) if self._owner else np.zeros(0, dtype=np.int64)
        centres, support = cluster_transitions(points, owner, merge_radius, min_walkers)
        g = self.geometry
        walkers = self._walkers.reshape(g.shape).copy()
        direction = (0.5 * np.arctan2(self._s2, self._c2)).reshape(g.shape).astype(np.float32)
        strength = np.hypot(self._s2, self._c2).reshape(g.shape)
        direction[(walkers == 0) | (strength <= 0.0)] = np.nan
        return WalkedTruth(g, walkers, direction, centres, support, points)


def observed_cells(geometry: GridGeometry, sensor_xy: np.ndarray, yaw: np.ndarray, sensor_range: float,
                   fov: float = 2.0 * math.pi, min_range: float = 0.0) -> np.ndarray:
    """Bool (height, width): cells whose centre was within range and field of view of a sensor pose.

    ``sensor_xy`` (n, 2) m and ``yaw`` (n,) rad in ``map``; ``fov`` (rad) is centred on the yaw.
    Poses are first reduced to distinct ones (to one cell and two degrees of yaw), since a route
    is driven lap after lap: the coverage's edge is exact to about a cell. Occlusion by walls is
    ignored (an upper bound of what was seen).
    """
    g = geometry
    sensor_xy = np.asarray(sensor_xy, dtype=np.float64).reshape(-1, 2)
    yaw = np.asarray(yaw, dtype=np.float64).reshape(-1)
    seen = np.zeros(g.shape, dtype=bool)
    if len(sensor_xy) == 0:
        return seen
    key = np.column_stack([np.round(sensor_xy / g.resolution), np.round(np.degrees(yaw) % 360.0 / 2.0) % 180])
    _, first = np.unique(key, axis=0, return_index=True)
    half_fov = 0.5 * fov
    reach = int(math.ceil(sensor_range / g.resolution)) + 1
    offsets = np.arange(-reach, reach + 1)
    for (x, y), heading in zip(sensor_xy[first], yaw[first]):
        r0, c0 = g.world_to_cell(x, y)
        rows = np.clip(int(r0) + offsets, 0, g.height - 1)
        cols = np.clip(int(c0) + offsets, 0, g.width - 1)
        rows, cols = np.unique(rows), np.unique(cols)
        cx, cy = g.cell_to_world(rows[:, None], cols[None, :])
        dx, dy = cx - x, cy - y
        dist = np.hypot(dx, dy)
        bearing = np.abs(np.angle(np.exp(1j * (np.arctan2(dy, dx) - heading))))
        inside = (dist <= sensor_range) & (dist >= min_range) & (bearing <= half_fov + 1e-12)
        seen[np.ix_(rows, cols)] |= inside
    return seen
