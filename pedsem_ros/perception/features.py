"""Geometric features of laser clusters, for the pedestrian classifier (paper III-A).

Per-cluster features follow the classic set of Arras et al. (ICRA 2007) as used by leg_tracker
(Leigh et al., ICRA 2015): size, spread, fits to a line and to a circle, boundary shape, range
and the jumps to the neighbouring returns. All are in physical units (m, rad), computed in the
sensor frame, and vectorised over clusters with ``np.add.reduceat``.

For a multi-layer LIDAR the per-layer clusters of one object (merged across layers by
:func:`pedsem_ros.perception.segmentation.merge_layers`) are summarised by
:func:`group_features`: the union's extent, the number of layers hit, the height extent and
per-layer statistics.

Every feature is finite: undefined values (a circle through two points, no neighbour) are
replaced by documented bounded values, so that the classifier never sees NaN or inf.
"""
from __future__ import annotations

import numpy as np

from pedsem_ros.perception.segmentation import Segmentation

#: Bound used for jumps to a missing neighbour and for the radius of a degenerate circle fit, m.
JUMP_CLIP = 3.0
RADIUS_CLIP = 3.0

CLUSTER_FEATURE_NAMES: tuple[str, ...] = (
    'n_points',            # returns in the cluster
    'width',               # distance between first and last return, m
    'std',                 # rms distance of the returns from the centroid, m
    'line_residual',       # rms distance from the best-fit (total least squares) line, m
    'elongation',          # sqrt(minor / major eigenvalue of the scatter), [0, 1]
    'circle_radius',       # radius of the algebraic (Kasa) circle fit, m, clipped to RADIUS_CLIP
    'circle_residual',     # rms distance from that circle, m
    'boundary_length',     # sum of distances between consecutive returns, m
    'boundary_regularity', # std of those distances, m
    'mean_turn_angle',     # mean |turning angle| between consecutive chords, rad in [0, pi]
    'sagitta',             # signed distance of the centroid from the first-last chord, + towards the sensor, m
    'range',               # distance of the centroid from the sensor, m
    'jump_near',           # min of the range jumps to the two neighbours (neighbour - edge), m, clipped
    'jump_far',            # max of those jumps, m, clipped (missing neighbour = +JUMP_CLIP)
)

GROUP_FEATURE_NAMES: tuple[str, ...] = (
    'n_points',            # returns in all layers
    'n_layers',            # distinct layers with returns
    'width',               # extent of the union along its principal axis, m
    'depth',               # extent across the principal axis, m
    'z_extent',            # max z - min z, m
    'range',               # distance of the union centroid from the sensor, m
    'layer_width_max',     # widest per-layer cluster, m
    'layer_width_mean',    # mean per-layer width, m
    'layer_line_residual', # mean per-layer line residual, m
    'layer_circle_radius', # mean per-layer circle radius, m
    'layer_circle_residual',  # mean per-layer circle residual, m
    'layer_sagitta',       # mean per-layer sagitta, m
    'layer_offset',        # rms distance of the per-layer centroids from the union centroid, m
    'jump_near',           # min over layers of jump_near, m
    'jump_far',            # max over layers of jump_far, m
)


def _segment_sum(values: np.ndarray, starts: np.ndarray) -> np.ndarray:
    return np.add.reduceat(values, starts, axis=0)


def cluster_features(seg: Segmentation) -> np.ndarray:
    """(K, len(CLUSTER_FEATURE_NAMES)) float64 features of every cluster of ``seg``."""
    return cluster_features_and_centroids(seg)[0]


def cluster_features_and_centroids(seg: Segmentation) -> tuple[np.ndarray, np.ndarray]:
    """(features (K, len(CLUSTER_FEATURE_NAMES)), centroids (K, 2) m in the sensor frame)."""
    k = seg.n_clusters
    out = np.empty((k, len(CLUSTER_FEATURE_NAMES)))
    if k == 0:
        return out, np.zeros((0, 2))
    starts, counts = seg.starts, seg.counts
    n = counts.astype(np.float64)
    ends = starts + counts - 1
    labels = np.repeat(np.arange(k), counts)
    xy = seg.xy
    m = xy.shape[0]

    centroid = np.add.reduceat(xy, starts, axis=0) / n[:, None]
    d = xy - centroid[labels]
    dx, dy = d[:, 0], d[:, 1]
    w = dx * dx + dy * dy
    # Consecutive steps inside a cluster (0 across a cluster boundary), and turning angles.
    a = np.diff(xy, axis=0)
    step = np.sqrt(a[:, 0] * a[:, 0] + a[:, 1] * a[:, 1])
    inner = np.ones(m, dtype=bool)
    inner[ends] = False
    step_in = np.zeros(m)
    step_in[:-1] = np.where(inner[:-1], step, 0.0)
    turn_in = np.zeros(m)
    if m >= 3:
        cross = a[:-1, 0] * a[1:, 1] - a[:-1, 1] * a[1:, 0]
        dot = a[:-1, 0] * a[1:, 0] + a[:-1, 1] * a[1:, 1]
        # turn at point i+1 uses steps i and i+1, both inside the cluster
        turn_in[:-2] = np.where(inner[:-2] & inner[1:-1], np.abs(np.arctan2(cross, dot)), 0.0)
    sums = np.add.reduceat(np.column_stack((dx * dx, dy * dy, dx * dy, dx * w, dy * w,
                                            step_in, step_in * step_in, turn_in)), starts, axis=0)
    sxx, syy, sxy = sums[:, 0] / n, sums[:, 1] / n, sums[:, 2] / n
    m_uw, m_vw = sums[:, 3] / n, sums[:, 4] / n
    step_sum, step_sq, turn_sum = sums[:, 5], sums[:, 6], sums[:, 7]

    # Eigenvalues of the 2x2 scatter [[sxx, sxy], [sxy, syy]].
    half_trace = 0.5 * (sxx + syy)
    disc = np.sqrt(0.25 * (sxx - syy) ** 2 + sxy * sxy)
    lam_major = half_trace + disc
    lam_minor = np.maximum(half_trace - disc, 0.0)
    line_residual = np.sqrt(lam_minor)
    elongation = np.sqrt(np.divide(lam_minor, lam_major, out=np.zeros(k), where=lam_major > 1e-18))

    # Kasa circle fit in centred coordinates: minimise sum (u^2 + v^2 + D u + E v + F)^2.
    # Centred sums of u, v vanish, so F = -mean(w) and [[sxx, sxy], [sxy, syy]] [D, E] = -[m_uw, m_vw].
    det = sxx * syy - sxy * sxy
    scale = sxx + syy
    well_posed = (det > 1e-6 * scale * scale) & (counts >= 3) & (scale > 0.0)
    inv_det = np.divide(1.0, det, out=np.zeros(k), where=well_posed)
    cx = 0.5 * (syy * m_uw - sxy * m_vw) * inv_det
    cy = 0.5 * (sxx * m_vw - sxy * m_uw) * inv_det
    radius = np.sqrt(cx * cx + cy * cy + scale)
    ex, ey = dx - cx[labels], dy - cy[labels]
    resid = np.sqrt(ex * ex + ey * ey) - radius[labels]
    circle_residual = np.sqrt(np.add.reduceat(resid * resid, starts) / n)
    radius = np.where(well_posed, np.minimum(radius, RADIUS_CLIP), RADIUS_CLIP)
    circle_residual = np.where(well_posed, circle_residual, line_residual)

    n_steps = n - 1.0
    mean_step = np.divide(step_sum, n_steps, out=np.zeros(k), where=n_steps > 0)
    var_step = np.divide(step_sq, n_steps, out=np.zeros(k), where=n_steps > 0) - mean_step * mean_step
    n_turns = n - 2.0
    mean_turn = np.divide(turn_sum, n_turns, out=np.zeros(k), where=n_turns > 0)

    first, last = xy[starts], xy[ends]
    chord = last - first
    width = np.sqrt(chord[:, 0] * chord[:, 0] + chord[:, 1] * chord[:, 1])
    # Signed distance of the centroid from the chord, positive on the sensor's side
    # (the sensor is at the origin): cross products with the chord direction.
    side = chord[:, 0] * (centroid[:, 1] - first[:, 1]) - chord[:, 1] * (centroid[:, 0] - first[:, 0])
    sensor_side = chord[:, 0] * (-first[:, 1]) - chord[:, 1] * (-first[:, 0])
    sagitta = np.divide(side * np.where(sensor_side < 0.0, -1.0, 1.0), width, out=np.zeros(k),
                        where=width > 1e-9)

    r_first = seg.ranges[starts]
    r_last = seg.ranges[ends]
    jump_prev = np.minimum(seg.prev_range - r_first, JUMP_CLIP)  # inf (no neighbour) -> JUMP_CLIP
    jump_next = np.minimum(seg.next_range - r_last, JUMP_CLIP)

    out[:, 0] = n
    out[:, 1] = width
    out[:, 2] = np.sqrt(sxx + syy)
    out[:, 3] = line_residual
    out[:, 4] = elongation
    out[:, 5] = radius
    out[:, 6] = circle_residual
    out[:, 7] = step_sum
    out[:, 8] = np.sqrt(np.maximum(var_step, 0.0))
    out[:, 9] = mean_turn
    out[:, 10] = sagitta
    out[:, 11] = np.sqrt(centroid[:, 0] * centroid[:, 0] + centroid[:, 1] * centroid[:, 1])
    out[:, 12] = np.maximum(np.minimum(jump_prev, jump_next), -JUMP_CLIP)
    out[:, 13] = np.maximum(np.maximum(jump_prev, jump_next), -JUMP_CLIP)
    return out, centroid


def group_features(seg: Segmentation, features: np.ndarray, group: np.ndarray,
                   n_groups: int) -> tuple[np.ndarray, np.ndarray]:
    """Summarise per-layer clusters merged into objects (multi-layer LIDAR), sensor frame.

    seg: the per-layer segmentation; features: its :func:`cluster_features`; group: (K,) object
    index of every cluster, in [0, n_groups). Returns (features (G, len(GROUP_FEATURE_NAMES)),
    centroids (G, 3) m).
    """
    g = n_groups
    out = np.zeros((g, len(GROUP_FEATURE_NAMES)))
    centroids = np.zeros((g, 3))
    if g == 0:
        return out, centroids
    f = {name: features[:, i] for i, name in enumerate(CLUSTER_FEATURE_NAMES)}
    point_group = np.repeat(group, seg.counts)
    n_pts = np.bincount(point_group, minlength=g).astype(np.float64)
    cx = np.bincount(point_group, weights=seg.xy[:, 0], minlength=g) / n_pts
    cy = np.bincount(point_group, weights=seg.xy[:, 1], minlength=g) / n_pts
    cz = np.bincount(point_group, weights=seg.z, minlength=g) / n_pts
    centroids[:] = np.column_stack((cx, cy, cz))

    dx = seg.xy[:, 0] - cx[point_group]
    dy = seg.xy[:, 1] - cy[point_group]
    sxx = np.bincount(point_group, weights=dx * dx, minlength=g) / n_pts
    syy = np.bincount(point_group, weights=dy * dy, minlength=g) / n_pts
    sxy = np.bincount(point_group, weights=dx * dy, minlength=g) / n_pts
    theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # principal axis
    along = dx * np.cos(theta[point_group]) + dy * np.sin(theta[point_group])
    across = -dx * np.sin(theta[point_group]) + dy * np.cos(theta[point_group])

    # Points and clusters sorted by group, for per-group maxima and minima with reduceat
    # (every group has at least one cluster, hence at least one point).
    p_order = np.argsort(point_group, kind='stable')
    p_starts = np.searchsorted(point_group[p_order], np.arange(g))
    c_order = np.argsort(group, kind='stable')
    c_starts = np.searchsorted(group[c_order], np.arange(g))

    def extent(v: np.ndarray) -> np.ndarray:
        v = v[p_order]
        return np.maximum.reduceat(v, p_starts) - np.minimum.reduceat(v, p_starts)

    def cluster_max(v: np.ndarray) -> np.ndarray:
        return np.maximum.reduceat(v[c_order], c_starts)

    def cluster_min(v: np.ndarray) -> np.ndarray:
        return np.minimum.reduceat(v[c_order], c_starts)

    # Layers hit: count distinct (group, layer) pairs.
    cl_layer = seg.cluster_layers()
    pairs = np.unique(group * (cl_layer.max() + 1) + cl_layer)
    n_layers = np.bincount(pairs // (cl_layer.max() + 1), minlength=g)
    n_cl = np.bincount(group, minlength=g).astype(np.float64)

    def mean_of(name: str) -> np.ndarray:
        return np.bincount(group, weights=f[name], minlength=g) / n_cl

    layer_c = seg.centroids()
    off2 = (layer_c[:, 0] - cx[group]) ** 2 + (layer_c[:, 1] - cy[group]) ** 2
    width_max = cluster_max(f['width'])
    jump_near = cluster_min(f['jump_near'])
    jump_far = cluster_max(f['jump_far'])

    out[:, 0] = n_pts
    out[:, 1] = n_layers
    out[:, 2] = extent(along)
    out[:, 3] = extent(across)
    out[:, 4] = extent(seg.z)
    out[:, 5] = np.sqrt(cx * cx + cy * cy)
    out[:, 6] = width_max
    out[:, 7] = mean_of('width')
    out[:, 8] = mean_of('line_residual')
    out[:, 9] = mean_of('circle_radius')
    out[:, 10] = mean_of('circle_residual')
    out[:, 11] = mean_of('sagitta')
    out[:, 12] = np.sqrt(np.bincount(group, weights=off2, minlength=g) / n_cl)
    out[:, 13] = jump_near
    out[:, 14] = jump_far
    return out, centroids
