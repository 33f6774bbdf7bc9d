"""Segmentation of laser returns into clusters (paper III-A, hypothesis generation).

A scan layer is an ordered sequence of beams. Two consecutive *valid* returns of the same layer
belong to the same cluster when they are close in Euclidean distance and few beams apart; any
other pair starts a new cluster (jump-distance segmentation). The distance threshold grows with
range, ``jump_distance + jump_distance_per_m * r``, because the spacing of consecutive returns on
one surface grows as ``r * angle_increment``.

Invalid returns (NaN, +/-inf, zero, below ``range_min`` or at/above ``range_max``: a max-range
reading means "nothing hit") are dropped before segmentation; a run of more than
``max_beam_gap - 1`` invalid beams between two valid returns breaks the cluster.

For a multi-layer LIDAR every layer is segmented on its own, and the per-layer clusters are then
merged across layers when their centroids are close in the ground plane
(:func:`merge_layers`).

Everything is vectorised: the clusters are contiguous runs of the point arrays, described by
``starts`` and ``counts`` (suitable for ``np.add.reduceat``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pedsem_ros.core.geometry import close_pairs


class ScanError(ValueError):
    """A scan or point cloud that cannot be segmented (bad shape, bad geometry)."""


@dataclass(frozen=True)
class SegmentationParams:
    """Thresholds of jump-distance segmentation.

    jump_distance: base Euclidean break distance between consecutive returns, m.
    jump_distance_per_m: extra break distance per metre of range, m/m.
    max_beam_gap: consecutive valid returns more than this many beams apart start a new cluster.
    min_points: clusters with fewer returns are discarded.
    max_points: clusters with more returns are discarded (walls), 0 = no limit.
    """

    jump_distance: float = 0.13
    jump_distance_per_m: float = 0.0
    max_beam_gap: int = 2
    min_points: int = 3
    max_points: int = 0

    def __post_init__(self) -> None:
        if not (self.jump_distance > 0.0 and np.isfinite(self.jump_distance)):
            raise ValueError(f'jump_distance must be > 0, got {self.jump_distance}')
        if not (self.jump_distance_per_m >= 0.0 and np.isfinite(self.jump_distance_per_m)):
            raise ValueError(f'jump_distance_per_m must be >= 0, got {self.jump_distance_per_m}')
        if self.max_beam_gap < 1:
            raise ValueError(f'max_beam_gap must be >= 1, got {self.max_beam_gap}')
        if self.min_points < 1:
            raise ValueError(f'min_points must be >= 1, got {self.min_points}')
        if self.max_points < 0:
            raise ValueError(f'max_points must be >= 0, got {self.max_points}')


#: The default parameters (frozen: one shared instance).
DEFAULT_SEGMENTATION = SegmentationParams()


@dataclass
class Segmentation:
    """Clusters of valid returns, each one a contiguous run of the point arrays.

    xy: (M, 2) point positions in the sensor frame, m (only points kept in a cluster).
    z: (M,) point heights in the sensor frame, m (0 for a 2D scan).
    ranges: (M,) planar range of each point, m.
    beam: (M,) beam index of each point within its layer.
    layer: (M,) layer index of each point (0 for a 2D scan).
    starts, counts: (K,) first point index and number of points of each cluster.
    prev_range, next_range: (K,) range of the nearest valid return just outside the cluster on
        either side within ``max_beam_gap`` beams (np.inf where there is none: no return or
        max-range), m. They tell a foreground object (neighbours far) from an occluded one.
    source_index: (M,) index of each point in the input (the beam index of a LaserScan, the row
        of an input point cloud).
    """

    xy: np.ndarray
    z: np.ndarray
    ranges: np.ndarray
    beam: np.ndarray
    layer: np.ndarray
    starts: np.ndarray
    counts: np.ndarray
    prev_range: np.ndarray
    next_range: np.ndarray
    source_index: np.ndarray

    @property
    def n_clusters(self) -> int:
        """Number of clusters."""
        return int(self.starts.shape[0])

    def labels(self) -> np.ndarray:
        """(M,) cluster index of every point."""
        return np.repeat(np.arange(self.n_clusters), self.counts)

    def centroids(self) -> np.ndarray:
        """(K, 2) mean position of each cluster, m, sensor frame."""
        if self.n_clusters == 0:
            return np.zeros((0, 2))
        sums = np.add.reduceat(self.xy, self.starts, axis=0)
        return sums / self.counts[:, None]

    def widths(self) -> np.ndarray:
        """(K,) distance between the first and last return of each cluster, m."""
        if self.n_clusters == 0:
            return np.zeros(0)
        chord = self.xy[self.starts + self.counts - 1] - self.xy[self.starts]
        return np.sqrt(chord[:, 0] * chord[:, 0] + chord[:, 1] * chord[:, 1])

    def subset(self, keep: np.ndarray) -> Segmentation:
        """The clusters selected by a (K,) boolean mask, with their points (order kept)."""
        keep = np.asarray(keep, dtype=bool)
        if keep.all():
            return self
        point_keep = np.repeat(keep, self.counts)
        counts = self.counts[keep]
        starts = np.zeros(counts.shape[0], dtype=np.int64)
        if counts.size > 1:
            np.cumsum(counts[:-1], out=starts[1:])
        return Segmentation(xy=self.xy[point_keep], z=self.z[point_keep], ranges=self.ranges[point_keep],
                            beam=self.beam[point_keep], layer=self.layer[point_keep], starts=starts, counts=counts,
                            prev_range=self.prev_range[keep], next_range=self.next_range[keep],
                            source_index=self.source_index[point_keep])

    def cluster_layers(self) -> np.ndarray:
        """(K,) layer index of each cluster (clusters never span layers)."""
        return self.layer[self.starts] if self.n_clusters else np.zeros(0, dtype=np.int64)


def valid_return_mask(ranges: np.ndarray, range_min: float, range_max: float) -> np.ndarray:
    """Mask of usable returns: finite, > 0, >= range_min and < range_max (m).

    A return at or above ``range_max`` is the sensor saying "nothing within range", not an object.
    """
    ranges = np.asarray(ranges)
    with np.errstate(invalid='ignore'):
        return np.isfinite(ranges) & (ranges > 0.0) & (ranges >= range_min) & (ranges < range_max)


def _empty_segmentation() -> Segmentation:
    zf = np.zeros(0)
    zi = np.zeros(0, dtype=np.int64)
    return Segmentation(np.zeros((0, 2)), zf, zf.copy(), zi, zi.copy(), zi.copy(), zi.copy(),
                        zf.copy(), zf.copy(), zi.copy())


def segment_ordered_points(xy: np.ndarray, beam: np.ndarray, layer: np.ndarray,
                           params: SegmentationParams, z: np.ndarray | None = None,
                           wrap_layers: bool = False, source_index: np.ndarray | None = None) -> Segmentation:
    """Segment valid returns given in scan order (sorted by layer, then beam).

    xy: (M, 2) positions in the sensor frame, m; beam: (M,) integer beam index within the layer;
    layer: (M,) integer layer index; z: (M,) heights, m (default 0); source_index: (M,) index of
    each point in the caller's input (default 0..M-1).
    wrap_layers: the layers cover a full turn, so the last and first beams are neighbours.
    """
    xy = np.asarray(xy, dtype=np.float64)
    beam = np.asarray(beam, dtype=np.int64)
    layer = np.asarray(layer, dtype=np.int64)
    n = xy.shape[0]
    if xy.ndim != 2 or xy.shape[1] != 2 or beam.shape != (n,) or layer.shape != (n,):
        raise ScanError('xy must be (M, 2) with beam and layer of shape (M,)')
    z = np.zeros(n) if z is None else np.asarray(z, dtype=np.float64)
    src = np.arange(n, dtype=np.int64) if source_index is None else np.asarray(source_index, dtype=np.int64)
    if z.shape != (n,) or src.shape != (n,):
        raise ScanError('z and source_index must have shape (M,)')
    if n == 0:
        return _empty_segmentation()
    if not np.all(np.isfinite(xy)):
        raise ScanError('point coordinates must be finite (drop invalid returns first)')
    same_layer = layer[1:] == layer[:-1]
    if np.any(same_layer & (np.diff(beam) <= 0)):
        raise ScanError('points must be sorted by layer then strictly increasing beam index')
    ranges = np.sqrt(xy[:, 0] * xy[:, 0] + xy[:, 1] * xy[:, 1])
    return _segment(xy, ranges, beam, layer, z, src, params, wrap_layers, same_layer)


def _segment(xy: np.ndarray, ranges: np.ndarray, beam: np.ndarray, layer: np.ndarray | None, z: np.ndarray | None,
             src: np.ndarray, params: SegmentationParams, wrap_layers: bool,
             same_layer: np.ndarray | None, max_width: float = np.inf) -> Segmentation:
    """Segmentation of checked, sorted, finite points (layer None: a single layer, z None: all 0).

    max_width: clusters whose first and last returns are farther apart than this (m) are
    dropped as well (the leg detector never classifies them); their returns still count as
    the neighbours of the clusters next to them.
    """
    n = xy.shape[0]
    if n == 0:
        return _empty_segmentation()
    # This runs for every scan of every sensor: few, whole-array operations.
    x, y = xy[:, 0], xy[:, 1]
    dx = x[1:] - x[:-1]
    dy = y[1:] - y[:-1]
    step = np.sqrt(dx * dx + dy * dy)
    if params.jump_distance_per_m > 0.0:
        threshold = params.jump_distance + params.jump_distance_per_m * np.minimum(ranges[1:], ranges[:-1])
    else:
        threshold = params.jump_distance
    joined = (beam[1:] - beam[:-1] <= params.max_beam_gap) & (step <= threshold)
    if layer is not None:
        joined &= same_layer
    new_cluster = np.empty(n, dtype=bool)
    new_cluster[0] = True
    np.logical_not(joined, out=new_cluster[1:])

    if wrap_layers:
        if layer is None:
            layer = np.zeros(n, dtype=np.int64)
            same_layer = np.ones(n - 1, dtype=bool)
        if z is None:
            z = np.zeros(n)
        # A full-turn layer whose last and first points join: rotate that layer so it starts at
        # its first break, which puts the cluster spanning the seam into one contiguous run.
        order = np.arange(n)
        layer_start = np.flatnonzero(np.concatenate(([True], ~same_layer)))
        layer_end = np.concatenate((layer_start[1:], [n]))
        n_beams = beam.max() + 1
        for s, e in zip(layer_start, layer_end):  # loop over layers (at most a few)
            if e - s < 2:
                continue
            seam_gap = beam[s] + n_beams - beam[e - 1]
            seam_step = float(np.sqrt(((xy[s] - xy[e - 1]) ** 2).sum()))
            seam_thr = params.jump_distance + params.jump_distance_per_m * min(ranges[s], ranges[e - 1])
            breaks = np.flatnonzero(new_cluster[s + 1:e]) + s + 1
            if seam_gap <= params.max_beam_gap and seam_step <= seam_thr and breaks.size:
                first_break = breaks[0]
                order[s:e] = np.concatenate((np.arange(first_break, e), np.arange(s, first_break)))
                new_cluster[s] = False
                new_cluster[first_break] = True
        if not np.array_equal(order, np.arange(n)):
            new_cluster = new_cluster[order]
            xy, z, ranges, beam, layer, src = (xy[order], z[order], ranges[order], beam[order], layer[order],
                                               src[order])

    starts = new_cluster.nonzero()[0]
    ends = np.empty_like(starts)
    ends[:-1] = starts[1:] - 1
    ends[-1] = n - 1
    counts = ends - starts + 1

    # Range of the valid neighbour just outside each cluster (same layer, within max_beam_gap).
    # The first cluster has no predecessor and the last no successor: their indices wrap to a
    # point of the same cluster, and the flags below say "none".
    pi = starts - 1
    ni = ends + 1
    ni[-1] = 0
    has_prev = np.abs(beam[starts] - beam[pi]) <= params.max_beam_gap
    has_next = np.abs(beam[ni] - beam[ends]) <= params.max_beam_gap
    has_prev[0] = False
    has_next[-1] = False
    if layer is not None:
        has_prev &= layer[pi] == layer[starts]
        has_next &= layer[ni] == layer[ends]
    prev_range = np.where(has_prev, ranges[pi], np.inf)
    next_range = np.where(has_next, ranges[ni], np.inf)

    keep = counts >= params.min_points
    if params.max_points > 0:
        keep &= counts <= params.max_points
    if max_width < np.inf:
        cx = x[ends] - x[starts]
        cy = y[ends] - y[starts]
        keep &= np.sqrt(cx * cx + cy * cy) <= max_width
    if not keep.all():
        point_keep = np.repeat(keep, counts)
        xy, ranges, beam, src = xy[point_keep], ranges[point_keep], beam[point_keep], src[point_keep]
        if layer is not None:
            layer = layer[point_keep]
        if z is not None:
            z = z[point_keep]
        counts = counts[keep]
        starts = np.zeros_like(counts)
        np.cumsum(counts[:-1], out=starts[1:])
        prev_range, next_range = prev_range[keep], next_range[keep]
    m = xy.shape[0]
    return Segmentation(xy=xy, z=np.zeros(m) if z is None else z, ranges=ranges, beam=beam,
                        layer=np.zeros(m, dtype=np.int64) if layer is None else layer, starts=starts,
                        counts=counts, prev_range=prev_range, next_range=next_range, source_index=src)


_TINY = float(np.finfo(np.float64).tiny)
_DIRECTIONS: dict[tuple[int, float, float], tuple[np.ndarray, np.ndarray]] = {}


def _beam_directions(n_beams: int, angle_min: float, angle_increment: float) -> tuple[np.ndarray, np.ndarray]:
    """(cos, sin) of the beam angles, cached per scan geometry (a sensor keeps its geometry)."""
    key = (n_beams, angle_min, angle_increment)
    found = _DIRECTIONS.get(key)
    if found is None:
        if len(_DIRECTIONS) > 16:
            _DIRECTIONS.clear()
        theta = scan_angles(n_beams, angle_min, angle_increment)
        found = (np.cos(theta), np.sin(theta))
        _DIRECTIONS[key] = found
    return found


def scan_angles(n_beams: int, angle_min: float, angle_increment: float) -> np.ndarray:
    """Beam angles of a LaserScan, rad (angle_min + i * angle_increment)."""
    return angle_min + np.arange(n_beams) * angle_increment


def segment_scan(ranges: np.ndarray, angle_min: float, angle_increment: float,
                 range_min: float, range_max: float,
                 params: SegmentationParams = DEFAULT_SEGMENTATION, max_width: float = np.inf) -> Segmentation:
    """Segment one LaserScan (ranges in m, angles in rad, laser frame).

    max_width: also drop clusters wider than this (first-to-last return, m).

    Raises ScanError on a bad geometry (non-finite angles, zero increment, empty range interval).
    NaN, inf, zero and out-of-interval returns are dropped, never raised on.
    """
    ranges = np.asarray(ranges, dtype=np.float64)
    if ranges.ndim != 1:
        raise ScanError(f'ranges must be 1-D, got shape {ranges.shape}')
    if not (np.isfinite(angle_min) and np.isfinite(angle_increment) and angle_increment != 0.0):
        raise ScanError(f'bad scan angles: angle_min={angle_min}, angle_increment={angle_increment}')
    if not (np.isfinite(range_max) and range_max > 0.0 and np.isfinite(range_min) and range_min < range_max):
        raise ScanError(f'bad range interval [{range_min}, {range_max}]')
    n_beams = ranges.shape[0]
    # NaN fails both comparisons; +-inf, zero and max-range returns fail one (range_max is finite).
    with np.errstate(invalid='ignore'):
        valid = (ranges >= max(float(range_min), _TINY)) & (ranges < range_max)
    beam = valid.nonzero()[0]
    r = ranges[beam]
    cos_a, sin_a = _beam_directions(n_beams, float(angle_min), float(angle_increment))
    xy = np.empty((beam.shape[0], 2))
    np.multiply(r, cos_a[beam], out=xy[:, 0])
    np.multiply(r, sin_a[beam], out=xy[:, 1])
    source = beam
    if angle_increment < 0.0:  # keep beams in increasing-angle order
        source = beam[::-1]
        beam = (n_beams - 1 - beam)[::-1]
        xy = xy[::-1]
        r = r[::-1]
    full_turn = abs(angle_increment) * n_beams >= 2.0 * np.pi - 1.5 * abs(angle_increment)
    return _segment(xy, r, beam, None, None, source, params, full_turn, None, max_width)


def segment_layered_points(points_xyz: np.ndarray, layer: np.ndarray, angle_increment: float,
                           params: SegmentationParams) -> Segmentation:
    """Segment an (unorganised) multi-layer point cloud, sensor frame, m.

    points_xyz: (M, 3); layer: (M,) integer ring/layer index. Points are ordered by azimuth within
    each layer and given beam indices ``round((azimuth - min azimuth) / angle_increment)``
    (angle_increment in rad, the sensor's horizontal resolution). Non-finite points are dropped.
    """
    pts = np.asarray(points_xyz, dtype=np.float64)
    layer = np.asarray(layer)
    if pts.ndim != 2 or pts.shape[1] != 3 or layer.shape != (pts.shape[0],):
        raise ScanError('points must be (M, 3) with a layer index of shape (M,)')
    if not (np.isfinite(angle_increment) and angle_increment > 0.0):
        raise ScanError(f'angle_increment must be > 0, got {angle_increment}')
    x, y = pts[:, 0], pts[:, 1]
    with np.errstate(invalid='ignore'):
        planar = np.sqrt(x * x + y * y)
        finite = np.isfinite(pts).all(axis=1) & (planar > 0.0)
    if finite.all():
        src = np.arange(pts.shape[0])
        layer = layer.astype(np.int64)
    else:
        src = finite.nonzero()[0]
        pts, layer, planar = pts[src], layer[src].astype(np.int64), planar[src]
        x, y = pts[:, 0], pts[:, 1]
    if pts.shape[0] == 0:
        return _empty_segmentation()
    azimuth = np.arctan2(y, x)
    beam = np.rint((azimuth - azimuth.min()) / angle_increment).astype(np.int64)
    # (layer, beam) as one integer, lexicographic: 0 <= beam < n_bins.
    key = layer * (int(beam.max()) + 1) + beam
    if not (key[1:] > key[:-1]).all():
        # Not already in scan order (drivers usually publish it), or two returns share a beam bin
        # of one layer (duplicates, multi-echo): sort, and keep the nearest return of each bin.
        order = np.lexsort((planar, key))
        key = key[order]
        first = np.empty(key.shape[0], dtype=bool)
        first[0] = True
        np.not_equal(key[1:], key[:-1], out=first[1:])
        order = order[first]
        pts, layer, beam, src, planar = pts[order], layer[order], beam[order], src[order], planar[order]
    same_layer = layer[1:] == layer[:-1]
    return _segment(pts[:, :2], planar, beam, layer, pts[:, 2], src, params, False, same_layer)


def merge_layers(seg: Segmentation, merge_distance: float) -> tuple[np.ndarray, int]:
    """Group per-layer clusters whose centroids are within merge_distance (m) in the ground plane.

    Only clusters of *different* layers are linked; linking is transitive (connected components).
    Returns (group index of every cluster, number of groups); groups are numbered in the order
    of their first cluster.
    """
    k = seg.n_clusters
    if k == 0:
        return np.zeros(0, dtype=np.int64), 0
    lay = seg.cluster_layers()
    first, second, _ = close_pairs(seg.centroids(), merge_distance, inclusive=True,
                                   allowed=lay[:, None] != lay[None, :])
    # Union-find over the links (a few dozen per cloud); every root is its component's smallest index.
    parent = list(range(k))

    def root(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in zip(first.tolist(), second.tolist()):
        ra, rb = root(a), root(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    labels: dict[int, int] = {}
    group = [labels.setdefault(root(a), len(labels)) for a in range(k)]
    return np.array(group, dtype=np.int64), len(labels)
