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
    if k == 0:
        return np.empty((0, len(CLUSTER_FEATURE_NAMES))), np.zeros((0, 2))
    # This runs for every scan: per-point quantities go into the rows of one array, summed per
    # cluster by a single reduceat; per-cluster arithmetic is on (K,) arrays.
    starts, counts = seg.starts, seg.counts
    n = counts.astype(np.float64)
    ends = starts + counts - 1
    xy = seg.xy
    m = xy.shape[0]
    x, y = xy.T.copy()

    centroid = np.add.reduceat(xy, starts, axis=0) / n[:, None]
    cen_x, cen_y = centroid.T
    dx = x - np.repeat(cen_x, counts)
    dy = y - np.repeat(cen_y, counts)
    per_point = np.empty((8, m))
    np.multiply(dx, dx, out=per_point[0])
    np.multiply(dy, dy, out=per_point[1])
    np.multiply(dx, dy, out=per_point[2])
    w = per_point[0] + per_point[1]
    np.multiply(dx, w, out=per_point[3])
    np.multiply(dy, w, out=per_point[4])
    # Consecutive steps inside a cluster (0 across a cluster boundary), and turning angles.
    ax = x[1:] - x[:-1]
    ay = y[1:] - y[:-1]
    inner = np.ones(m, dtype=bool)
    inner[ends] = False
    step_in = per_point[5]
    step_in[-1] = 0.0
    np.multiply(np.sqrt(ax * ax + ay * ay), inner[:-1], out=step_in[:-1])
    np.multiply(step_in, step_in, out=per_point[6])
    turn_in = per_point[7]
    turn_in[-2:] = 0.0
    if m >= 3:
        cross = ax[:-1] * ay[1:] - ay[:-1] * ax[1:]
        dot = ax[:-1] * ax[1:] + ay[:-1] * ay[1:]
        # turn at point i+1 uses steps i and i+1, both inside the cluster
        np.multiply(np.abs(np.arctan2(cross, dot)), inner[:-2] & inner[1:-1], out=turn_in[:-2])
    sums = np.add.reduceat(per_point, starts, axis=1)
    sxx, syy, sxy, m_uw, m_vw = sums[:5] / n
    step_sum, step_sq, turn_sum = sums[5], sums[6], sums[7]
    # Features are written into the rows of `feat` (one row per feature, contiguous).
    feat = np.empty((len(CLUSTER_FEATURE_NAMES), k))
    (f_n, f_width, f_std, f_line, f_elong, f_radius, f_cres, f_blen, f_breg, f_turn, f_sag, f_range,
     f_jnear, f_jfar) = feat
    f_n[:] = n

    # Eigenvalues of the 2x2 scatter [[sxx, sxy], [sxy, syy]].
    scale = sxx + syy
    half_trace = 0.5 * scale
    half_diff = 0.5 * (sxx - syy)
    disc = np.sqrt(half_diff * half_diff + sxy * sxy)
    lam_major = half_trace + disc
    lam_minor = np.maximum(half_trace - disc, 0.0)
    np.sqrt(lam_minor, out=f_line)
    f_elong[:] = 0.0
    np.divide(lam_minor, lam_major, out=f_elong, where=lam_major > 1e-18)
    np.sqrt(f_elong, out=f_elong)

    # Kasa circle fit in centred coordinates: minimise sum (u^2 + v^2 + D u + E v + F)^2.
    # Centred sums of u, v vanish, so F = -mean(w) and [[sxx, sxy], [sxy, syy]] [D, E] = -[m_uw, m_vw].
    det = sxx * syy - sxy * sxy
    well_posed = (det > 1e-6 * scale * scale) & (counts >= 3) & (scale > 0.0)
    inv_det = np.divide(0.5, det, out=np.zeros(k), where=well_posed)
    cx = (syy * m_uw - sxy * m_vw) * inv_det
    cy = (sxx * m_vw - sxy * m_uw) * inv_det
    radius = np.sqrt(cx * cx + cy * cy + scale)
    ex = dx - np.repeat(cx, counts)
    ey = dy - np.repeat(cy, counts)
    resid = np.sqrt(ex * ex + ey * ey) - np.repeat(radius, counts)
    circle_residual = np.sqrt(np.add.reduceat(resid * resid, starts) / n)
    f_radius[:] = np.where(well_posed, np.minimum(radius, RADIUS_CLIP), RADIUS_CLIP)
    f_cres[:] = np.where(well_posed, circle_residual, f_line)

    # Clusters have at least one point, so n - 1 >= 0; one-point clusters get 0 from 0 / 1.
    inv_steps = 1.0 / np.maximum(n - 1.0, 1.0)
    mean_step = step_sum * inv_steps
    var_step = step_sq * inv_steps - mean_step * mean_step
    f_blen[:] = step_sum
    np.sqrt(np.maximum(var_step, 0.0), out=f_breg)
    np.divide(turn_sum, np.maximum(n - 2.0, 1.0), out=f_turn)

    fx, fy = x[starts], y[starts]
    chord_x = x[ends] - fx
    chord_y = y[ends] - fy
    np.sqrt(chord_x * chord_x + chord_y * chord_y, out=f_width)
    # Signed distance of the centroid from the chord, positive on the sensor's side
    # (the sensor is at the origin): cross products with the chord direction.
    side = chord_x * (cen_y - fy) - chord_y * (cen_x - fx)
    sensor_side = chord_y * fx - chord_x * fy
    f_sag[:] = 0.0
    np.divide(np.where(sensor_side < 0.0, -side, side), f_width, out=f_sag, where=f_width > 1e-9)
    np.sqrt(scale, out=f_std)
    np.sqrt(cen_x * cen_x + cen_y * cen_y, out=f_range)

    # Range jumps to the neighbours; inf (no neighbour) -> JUMP_CLIP.
    jump_prev = np.minimum(seg.prev_range - seg.ranges[starts], JUMP_CLIP)
    jump_next = np.minimum(seg.next_range - seg.ranges[ends], JUMP_CLIP)
    np.maximum(np.minimum(jump_prev, jump_next), -JUMP_CLIP, out=f_jnear)
    np.maximum(np.maximum(jump_prev, jump_next), -JUMP_CLIP, out=f_jfar)
    out = feat.T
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
