"""Vectorised ray casting of the simulated range sensors against the campus and its people.

The world is a set of vertical prisms: wall segments (buildings, boxes such as parked vehicles
and benches) and ellipses (poles, tree trunks and canopies, bins, body parts), each spanning a
height interval ``[z_min, z_max]``, over a flat ground plane ``z = 0``. A ray leaves the sensor
at height ``z0`` with a horizontal direction (azimuth) and a small elevation; it hits a prism
where its horizontal range meets the prism's outline *and* its height there lies inside the
prism's interval. This is exact for vertical prisms and rays of any elevation.

Several scan planes a fraction of a degree apart (the SICK LD-MRS's four layers) are simply rays
with different elevations; because the height of a plane changes along its range, each plane
cuts people at a different body height (legs, hips, torso), which :func:`pedsem_ros.sim.body.cross_sections`
models per plane and per person.

Sensors: :class:`LaserScanner` (a 2D ``LaserScan``) and :class:`MultiLayerLidar` (a 4-layer
``PointCloud2`` with a ``ring`` field), both with range noise and missing returns. No ROS here.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..core.geometry import Pose2D, Transform3D
from .body import ARM, HEAD, LEG, TORSO, PeopleState, cross_sections

__all__ = ['Scene', 'cast_rays', 'sensor_pose_in_map', 'LaserConfig', 'LidarConfig', 'LaserScanner',
           'MultiLayerLidar', 'ScanResult', 'LIDAR_POINT_DTYPE', 'REFLECTIVITY']

#: Per-point fields of the multi-layer cloud (docs/interfaces.md).
LIDAR_POINT_DTYPE = np.dtype([('x', '<f4'), ('y', '<f4'), ('z', '<f4'), ('intensity', '<f4'), ('ring', '<u2')])


class Scene:
    """Static obstacles: wall segments and circles, each with a height interval, material and colour.

    ``segments (S, 4)`` = x0, y0, x1, y1 (m, map); ``circles (C, 3)`` = cx, cy, radius (m);
    ``*_z (n, 2)`` = z_min, z_max (m); ``*_material`` one of the class constants; ``*_color`` BGR.
    """

    BUILDING, POLE, TRUNK, FOLIAGE, CLUTTER, VEHICLE, GROUND = 0, 1, 2, 3, 4, 5, 6
    PERSON_LEG, PERSON_TORSO, PERSON_ARM, PERSON_HEAD = 7, 8, 9, 10

    def __init__(self, segments: np.ndarray, segment_z: np.ndarray, segment_material: np.ndarray,
                 segment_color: np.ndarray, circles: np.ndarray, circle_z: np.ndarray,
                 circle_material: np.ndarray, circle_color: np.ndarray) -> None:
        self.segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
        self.segment_z = np.asarray(segment_z, dtype=np.float64).reshape(-1, 2)
        self.segment_material = np.asarray(segment_material, dtype=np.int16).reshape(-1)
        self.segment_color = np.asarray(segment_color, dtype=np.uint8).reshape(-1, 3)
        self.circles = np.asarray(circles, dtype=np.float64).reshape(-1, 3)
        self.circle_z = np.asarray(circle_z, dtype=np.float64).reshape(-1, 2)
        self.circle_material = np.asarray(circle_material, dtype=np.int16).reshape(-1)
        self.circle_color = np.asarray(circle_color, dtype=np.uint8).reshape(-1, 3)
        if not (len(self.segments) == len(self.segment_z) == len(self.segment_material) == len(self.segment_color)):
            raise ValueError('segment arrays differ in length')
        if not (len(self.circles) == len(self.circle_z) == len(self.circle_material) == len(self.circle_color)):
            raise ValueError('circle arrays differ in length')

    @classmethod
    def empty(cls) -> Scene:
        return cls(np.zeros((0, 4)), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 3)),
                   np.zeros((0, 3)), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 3)))

    def nearby(self, origin: np.ndarray, radius: float, heading: float | None = None,
               half_fov: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the segments and circles within ``radius`` m of ``origin`` (and, if
        ``heading`` and ``half_fov`` are given (rad), seen at least partly inside that wedge)."""
        o = np.asarray(origin, dtype=np.float64)[:2]
        a = self.segments[:, :2]
        b = self.segments[:, 2:]
        ab = b - a
        denom = np.einsum('ij,ij->i', ab, ab)
        u = np.clip(np.einsum('ij,ij->i', o - a, ab) / np.where(denom > 0, denom, 1.0), 0.0, 1.0)
        d_seg = np.hypot(*(a + u[:, None] * ab - o).T) if len(a) else np.zeros(0)
        rel_c = self.circles[:, :2] - o
        dist_c = np.hypot(rel_c[:, 0], rel_c[:, 1]) if len(self.circles) else np.zeros(0)
        keep_seg = d_seg <= radius
        keep_circ = dist_c - self.circles[:, 2] <= radius
        if heading is not None and half_fov is not None and half_fov < np.pi:
            # a segment spans the arc between its end bearings; keep it if that arc meets the wedge
            a1 = np.arctan2(a[:, 1] - o[1], a[:, 0] - o[0])
            a2 = np.arctan2(b[:, 1] - o[1], b[:, 0] - o[0])
            span = np.angle(np.exp(1j * (a2 - a1)))
            mid = a1 + span / 2.0
            off = np.abs(np.angle(np.exp(1j * (mid - heading))))
            keep_seg &= (off <= half_fov + np.abs(span) / 2.0 + 1e-6) | (d_seg < 0.5)
            ang_c = np.arctan2(rel_c[:, 1], rel_c[:, 0])
            with np.errstate(invalid='ignore', divide='ignore'):
                half = np.arcsin(np.clip(self.circles[:, 2] / np.maximum(dist_c, 1e-9), 0.0, 1.0))
            off_c = np.abs(np.angle(np.exp(1j * (ang_c - heading))))
            keep_circ &= off_c <= half_fov + half + 1e-6
        return np.flatnonzero(keep_seg), np.flatnonzero(keep_circ)


def ray_hit_distances(origin: np.ndarray, azimuth: np.ndarray, segments: np.ndarray,
                      ellipses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal range (m) at which each ray meets each outline, ``inf`` where it does not.

    Returns ``(t_segments (n, S), t_ellipses (n, E))`` for rays from ``origin`` (x, y) with
    horizontal directions ``azimuth`` (rad, n); ``segments (S, 4)`` and ``ellipses (E, 5)`` as in
    :func:`cast_rays`. Heights are not checked here.
    """
    az = np.asarray(azimuth, dtype=np.float64).reshape(-1)
    ux, uy = np.cos(az)[:, None], np.sin(az)[:, None]
    ox, oy = float(origin[0]), float(origin[1])
    t_seg = np.full((len(az), 0), np.inf)
    t_ell = np.full((len(az), 0), np.inf)
    with np.errstate(divide='ignore', invalid='ignore'):
        if len(segments):
            px = segments[None, :, 0] - ox
            py = segments[None, :, 1] - oy
            ex = segments[None, :, 2] - segments[None, :, 0]
            ey = segments[None, :, 3] - segments[None, :, 1]
            denom = ux * ey - uy * ex
            t = (px * ey - py * ex) / denom
            s = (px * uy - py * ux) / denom
            ok = (np.abs(denom) > 1e-12) & (t > 1e-6) & (s >= 0.0) & (s <= 1.0)
            t_seg = np.where(ok, t, np.inf)
        if len(ellipses):
            cx = ellipses[None, :, 0] - ox
            cy = ellipses[None, :, 1] - oy
            ca, sa = np.cos(ellipses[None, :, 4]), np.sin(ellipses[None, :, 4])
            ia, ib = 1.0 / ellipses[None, :, 2], 1.0 / ellipses[None, :, 3]
            # ray and centre in the ellipse's frame, scaled to a unit circle
            Ux = (ux * ca + uy * sa) * ia
            Uy = (-ux * sa + uy * ca) * ib
            Cx = (cx * ca + cy * sa) * ia
            Cy = (-cx * sa + cy * ca) * ib
            uu = Ux * Ux + Uy * Uy
            uc = Ux * Cx + Uy * Cy
            disc = uc * uc - uu * (Cx * Cx + Cy * Cy - 1.0)
            t = (uc - np.sqrt(disc)) / uu
            t_ell = np.where((disc >= 0.0) & (t > 1e-6), t, np.inf)
    return t_seg, t_ell


def nearest_hit(t_seg: np.ndarray, segment_z: np.ndarray, t_ell: np.ndarray, ellipse_z: np.ndarray,
                z0: float, tan_elevation: np.ndarray, ground: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit whose height lies in the outline's interval (see :func:`cast_rays`)."""
    n = t_seg.shape[0] if t_seg.ndim == 2 else t_ell.shape[0]
    tz = np.broadcast_to(np.asarray(tan_elevation, dtype=np.float64), (n,))[:, None]
    best = np.full(n, np.inf)
    index = np.full(n, -1, dtype=np.int64)
    rows = np.arange(n)
    n_seg = t_seg.shape[1]
    with np.errstate(invalid='ignore'):
        for offset, t, zr in ((0, t_seg, segment_z), (n_seg, t_ell, ellipse_z)):
            if t.shape[1] == 0:
                continue
            z = z0 + t * tz
            t = np.where((z >= zr[None, :, 0]) & (z <= zr[None, :, 1]), t, np.inf)
            k = np.argmin(t, axis=1)
            tk = t[rows, k]
            better = tk < best
            best[better] = tk[better]
            index[better] = offset + k[better]
    if ground:
        with np.errstate(divide='ignore'):
            tg = np.where(tz[:, 0] < -1e-9, z0 / -tz[:, 0], np.inf)
        better = tg < best
        best[better] = tg[better]
        index[better] = -2
    return best, index


def cast_rays(origin: np.ndarray, z0: float, azimuth: np.ndarray, tan_elevation: np.ndarray,
              segments: np.ndarray, segment_z: np.ndarray, ellipses: np.ndarray, ellipse_z: np.ndarray,
              ground: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Nearest hit of each ray: ``(horizontal range m (inf if none), hit index)``.

    Rays start at ``origin`` (x, y, m) and height ``z0`` (m), with horizontal directions
    ``azimuth`` (rad, n) and slopes ``tan_elevation`` (n). ``segments (S, 4)``, ``ellipses (E, 5)``
    = cx, cy, semi-axis a (along angle), semi-axis b, angle (rad); ``*_z`` their height intervals.
    The hit index is ``i < S`` for segment i, ``S + j`` for ellipse j, ``-2`` for the ground and
    ``-1`` for no hit.
    """
    segments = np.asarray(segments, dtype=np.float64).reshape(-1, 4)
    ellipses = np.asarray(ellipses, dtype=np.float64).reshape(-1, 5)
    t_seg, t_ell = ray_hit_distances(origin, azimuth, segments, ellipses)
    return nearest_hit(t_seg, np.asarray(segment_z, dtype=np.float64).reshape(-1, 2), t_ell,
                       np.asarray(ellipse_z, dtype=np.float64).reshape(-1, 2), z0, tan_elevation, ground)


def sensor_pose_in_map(base: Pose2D, mount: Transform3D) -> tuple[np.ndarray, np.ndarray]:
    """Sensor position ``(3,)`` (m) and rotation matrix ``(3, 3)`` (sensor -> map) at vehicle pose ``base``."""
    c, s = math.cos(base.yaw), math.sin(base.yaw)
    rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.array([base.x, base.y, 0.0]) + rz @ mount.translation, rz @ mount.matrix()


#: Reflectivity (0..1) of each material, for intensities and long-range dropouts.
REFLECTIVITY = np.array([0.55, 0.8, 0.35, 0.25, 0.5, 0.75, 0.15, 0.3, 0.4, 0.4, 0.35])
_PART_MATERIAL = np.zeros(4, dtype=np.int16)
_PART_MATERIAL[[LEG, TORSO, ARM, HEAD]] = [Scene.PERSON_LEG, Scene.PERSON_TORSO, Scene.PERSON_ARM, Scene.PERSON_HEAD]


class _SweepGeometry:
    """Beam layout shared by the scanner configs (``fov_deg``, ``resolution_deg``)."""

    fov_deg: float
    resolution_deg: float

    @property
    def n_beams(self) -> int:
        return int(round(self.fov_deg / self.resolution_deg)) + 1

    @property
    def angles(self) -> np.ndarray:
        """Beam angles in the sensor frame, rad, from ``-fov/2`` counter-clockwise."""
        return np.deg2rad(-self.fov_deg / 2.0 + self.resolution_deg * np.arange(self.n_beams))


@dataclasses.dataclass
class LaserConfig(_SweepGeometry):
    """A 2D scanner (``sensor_msgs/LaserScan`` in ``frame_id``). Angles in degrees, ranges in m.

    ``pose`` = [x, y, z, roll, pitch, yaw] in ``base_link`` (m, rad). Ranges are quantised to
    ``range_resolution`` (about 2 mm, a binary fraction so that bags compress). Missing returns: each beam
    is lost with ``dropout_prob``, plus up to ``far_dropout`` more towards ``range_max`` on dark
    surfaces; lost beams read NaN and beams with nothing in range read +inf (REP-117).
    """

    frame_id: str = 'laser'
    pose: tuple[float, ...] = (1.9, 0.0, 0.35, 0.0, 0.0, 0.0)
    fov_deg: float = 270.0
    resolution_deg: float = 0.5
    rate_hz: float = 15.0
    range_min: float = 0.05
    range_max: float = 30.0
    range_noise_std: float = 0.015
    range_resolution: float = 1.0 / 512.0
    dropout_prob: float = 0.01
    far_dropout: float = 0.3
    intensities: bool = True


@dataclasses.dataclass
class LidarConfig(_SweepGeometry):
    """A multi-layer scanner like the SICK LD-MRS (``PointCloud2`` in ``frame_id``, field ``ring``).

    ``layer_pitch_deg`` are the elevations of the scan planes (ring 0 = the first = lowest).
    Angles in degrees, ranges in m; ``pose`` = [x, y, z, roll, pitch, yaw] in ``base_link``.
    Ranges are quantised to ``range_resolution`` like the LD-MRS (4 cm), and the point
    coordinates to ``point_resolution`` (a binary fraction, so that bags compress).
    """

    frame_id: str = 'lidar'
    pose: tuple[float, ...] = (1.95, 0.0, 0.9, 0.0, 0.0, 0.0)
    fov_deg: float = 100.0
    resolution_deg: float = 0.25
    rate_hz: float = 12.5
    layer_pitch_deg: tuple[float, ...] = (-1.2, -0.4, 0.4, 1.2)
    range_min: float = 0.5
    range_max: float = 50.0
    range_noise_std: float = 0.03
    range_resolution: float = 0.04
    dropout_prob: float = 0.02
    far_dropout: float = 0.4
    point_resolution: float = 1.0 / 256.0


@dataclasses.dataclass
class ScanResult:
    """Raw result of one sweep: slant ranges (m, NaN lost, inf nothing in range), the material hit,
    and the id of the person hit (0 = not a person), each shaped (layers, beams)."""

    ranges: np.ndarray
    material: np.ndarray
    person_id: np.ndarray
    directions: np.ndarray  # unit beam directions in the sensor frame, (layers, beams, 3)


def _sweep(scene: Scene, people: PeopleState, base: Pose2D, mount: Transform3D, angles: np.ndarray,
           pitches: np.ndarray, range_max: float, range_min: float, noise_std: float, dropout: float,
           far_dropout: float, rng: np.random.Generator, quantum: float = 0.0) -> ScanResult:
    origin, rot = sensor_pose_in_map(base, mount)
    n_layers, n_beams = len(pitches), len(angles)
    ce, se = np.cos(pitches)[:, None], np.sin(pitches)[:, None]
    d_sensor = np.stack([ce * np.cos(angles)[None], ce * np.sin(angles)[None],
                         np.broadcast_to(se, (n_layers, n_beams))], axis=-1)
    d_map = d_sensor @ rot.T
    horiz = np.hypot(d_map[..., 0], d_map[..., 1])
    az = np.arctan2(d_map[..., 1], d_map[..., 0])
    tan_e = d_map[..., 2] / horiz
    fwd = rot[:, 0]
    heading = math.atan2(fwd[1], fwd[0])
    half_fov = 0.5 * (float(angles[-1] - angles[0])) + 0.02
    seg_idx, circ_idx = scene.nearby(origin, range_max, heading, half_fov)
    segs, seg_z = scene.segments[seg_idx], scene.segment_z[seg_idx]
    seg_mat = scene.segment_material[seg_idx]
    circ = scene.circles[circ_idx]
    static_ell = np.column_stack([circ[:, :2], circ[:, 2], circ[:, 2], np.zeros(len(circ))])
    static_z = scene.circle_z[circ_idx]
    static_mat = scene.circle_material[circ_idx]
    # people within range, and the height each scan plane has at each of them
    if len(people):
        rel = people.xy - origin[:2]
        dist = np.hypot(rel[:, 0], rel[:, 1])
        bearing = np.abs(np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - heading))))
        margin = np.arcsin(np.clip(0.6 / np.maximum(dist, 1e-9), 0.0, 1.0))
        near = (dist <= range_max + 1.0) & ((bearing <= half_fov + margin) | (dist < 1.0))
        people = people.subset(near)
        rel, dist = rel[near], dist[near]
    ranges = np.full((n_layers, n_beams), np.inf)
    material = np.full((n_layers, n_beams), -1, dtype=np.int16)
    person_id = np.zeros((n_layers, n_beams), dtype=np.uint32)
    # the static outlines are met at the same horizontal ranges by every plane when the planes
    # share their azimuths (no roll or pitch of the sensor): compute those once
    shared = n_layers > 1 and np.allclose(az, az[:1], atol=1e-9)
    if shared:
        t_seg_all, t_ell_static = ray_hit_distances(origin, az[0], segs, static_ell)
    if len(people):
        # the height each plane has at each person (elevation in the person's direction, as seen
        # in the sensor frame), and the body parts it cuts there: all planes at once
        v_s = np.column_stack([rel, np.zeros(len(rel))]) @ rot
        a_p = np.arctan2(v_s[:, 1], v_s[:, 0])
        z_all = []
        for layer in range(n_layers):
            d_p = np.column_stack([math.cos(pitches[layer]) * np.cos(a_p), math.cos(pitches[layer]) * np.sin(a_p),
                                   np.full(len(a_p), math.sin(pitches[layer]))]) @ rot.T
            z_all.append(origin[2] + dist * d_p[:, 2] / np.hypot(d_p[:, 0], d_p[:, 1]))
        n_p = len(people)
        stacked = people if n_layers == 1 else people.tile(n_layers)
        parts_all = cross_sections(stacked, np.concatenate(z_all))
        part_layer = parts_all.owner // n_p
        part_owner = parts_all.owner % n_p
    for layer in range(n_layers):
        if not shared:
            t_seg_all, t_ell_static = ray_hit_distances(origin, az[layer], segs, static_ell)
        t_ell, ell_z, ell_mat, ell_owner = t_ell_static, static_z, static_mat, np.zeros(len(static_ell), dtype=np.uint32)
        if len(people):
            sel = part_layer == layer
            if np.any(sel):
                ellipses = parts_all.ellipses[sel]
                _, t_parts = ray_hit_distances(origin, az[layer], np.zeros((0, 4)), ellipses)
                t_ell = np.hstack([t_ell_static, t_parts])
                ell_z = np.vstack([static_z, np.tile([-np.inf, np.inf], (len(ellipses), 1))])
                ell_mat = np.concatenate([static_mat, _PART_MATERIAL[parts_all.part[sel]]])
                ell_owner = np.concatenate([ell_owner, people.person_id[part_owner[sel]]])
        t_h, hit = nearest_hit(t_seg_all, seg_z, t_ell, ell_z, origin[2], tan_e[layer])
        rho = t_h / horiz[layer] * np.hypot(horiz[layer], d_map[layer, :, 2])
        mat = np.full(n_beams, -1, dtype=np.int16)
        is_seg = (hit >= 0) & (hit < len(segs))
        is_ell = hit >= len(segs)
        mat[is_seg] = seg_mat[hit[is_seg]]
        mat[is_ell] = ell_mat[hit[is_ell] - len(segs)]
        mat[hit == -2] = Scene.GROUND
        pid = np.zeros(n_beams, dtype=np.uint32)
        pid[is_ell] = ell_owner[hit[is_ell] - len(segs)]
        rho = np.where(rho <= range_max, rho, np.inf)
        mat[~np.isfinite(rho)] = -1
        pid[~np.isfinite(rho)] = 0
        ranges[layer], material[layer], person_id[layer] = rho, mat, pid
    # noise, quantisation and missing returns
    finite = np.isfinite(ranges)
    noisy = ranges + rng.normal(0.0, noise_std, ranges.shape)
    if quantum > 0.0:
        noisy = np.round(noisy / quantum) * quantum
    refl = np.where(material >= 0, REFLECTIVITY[np.clip(material, 0, None)], 1.0)
    p_lost = dropout + far_dropout * (1.0 - refl) * np.clip(np.where(finite, ranges, 0.0) / range_max, 0.0, 1.0) ** 2
    lost = finite & (rng.random(ranges.shape) < p_lost)
    ranges = np.where(finite, np.maximum(noisy, range_min), np.inf)
    ranges[lost] = np.nan
    material[lost] = -1
    person_id[lost] = 0
    return ScanResult(ranges, material, person_id, d_sensor)


class LaserScanner:
    """Simulates a 2D ``LaserScan``: :meth:`scan` -> ranges and intensities per beam."""

    def __init__(self, config: LaserConfig | None = None) -> None:
        self.config = config or LaserConfig()
        self.mount = Transform3D.from_xyz_rpy(self.config.pose)

    def sweep(self, scene: Scene, people: PeopleState, base: Pose2D, rng: np.random.Generator) -> ScanResult:
        """One sweep from the vehicle pose ``base`` (map): raw :class:`ScanResult` with one layer."""
        c = self.config
        return _sweep(scene, people, base, self.mount, c.angles, np.zeros(1), c.range_max, c.range_min,
                      c.range_noise_std, c.dropout_prob, c.far_dropout, rng, quantum=c.range_resolution)

    def scan(self, scene: Scene, people: PeopleState, base: Pose2D,
             rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, ScanResult]:
        """``(ranges float32 m, intensities float32, raw result)`` of one sweep."""
        result = self.sweep(scene, people, base, rng)
        ranges = result.ranges[0].astype(np.float32)
        intensities = np.zeros(0, dtype=np.float32)
        if self.config.intensities:
            mat = result.material[0]
            refl = np.where(mat >= 0, REFLECTIVITY[np.clip(mat, 0, None)], 0.0)
            intensities = np.round(1000.0 * refl * (1.0 + 0.05 * rng.standard_normal(len(mat)))).astype(np.float32)
            intensities[mat < 0] = 0.0
        return ranges, intensities, result


class MultiLayerLidar:
    """Simulates a multi-layer ``PointCloud2`` (LD-MRS-like): :meth:`scan` -> structured points."""

    def __init__(self, config: LidarConfig | None = None) -> None:
        self.config = config or LidarConfig()
        self.mount = Transform3D.from_xyz_rpy(self.config.pose)

    def sweep(self, scene: Scene, people: PeopleState, base: Pose2D, rng: np.random.Generator) -> ScanResult:
        c = self.config
        return _sweep(scene, people, base, self.mount, c.angles, np.deg2rad(np.asarray(c.layer_pitch_deg)),
                      c.range_max, c.range_min, c.range_noise_std, c.dropout_prob, c.far_dropout, rng,
                      quantum=c.range_resolution)

    def scan(self, scene: Scene, people: PeopleState, base: Pose2D,
             rng: np.random.Generator) -> tuple[np.ndarray, ScanResult]:
        """``(points, raw result)``: returns only, in ``frame_id`` (:data:`LIDAR_POINT_DTYPE`),
        ordered by ring then angle."""
        result = self.sweep(scene, people, base, rng)
        valid = np.isfinite(result.ranges)
        rho = result.ranges[valid]
        d = result.directions[valid]
        ring = np.broadcast_to(np.arange(result.ranges.shape[0])[:, None], result.ranges.shape)[valid]
        mat = result.material[valid]
        points = np.empty(len(rho), dtype=LIDAR_POINT_DTYPE)
        q = self.config.point_resolution
        xyz = rho[:, None] * d
        if q > 0.0:
            xyz = np.round(xyz / q) * q
        points['x'] = xyz[:, 0]
        points['y'] = xyz[:, 1]
        points['z'] = xyz[:, 2]
        points['intensity'] = np.round(100.0 * REFLECTIVITY[np.clip(mat, 0, None)]
                                       * (1.0 + 0.05 * rng.standard_normal(len(rho))), 1)
        points['ring'] = ring
        return points, result
