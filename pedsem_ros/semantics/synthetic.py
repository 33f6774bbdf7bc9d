"""A small synthetic junction scene for tests and benchmarks of the semantic mapping.

It is a stand-in used where the simulator and the GP activity learner are not wanted (fast unit
tests, the timing benchmark): a main road along x with a sidewalk on each side, a side road
leaving it northwards at a junction, one marked crossing over the main road and one over the
side road (where the north sidewalk meets it), and pedestrian tracks along the sidewalks,
over the crossings, plus erratic noise tracks. It provides the road prior, ground-truth layers
and entrance/exit points, and activity layers computed by a simple *axial* estimate (doubled
angles averaged with a Gaussian window) instead of the GP model. Everything is in ``map``, m.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import scipy.ndimage as ndi

from pedsem_ros.core.grid import GridGeometry, GridMap
from pedsem_ros.semantics.intensity import distinct_track_count
from pedsem_ros.semantics.road_prior import RoadLink

__all__ = ['SyntheticScene', 'junction_scene', 'axial_activity_layers']


@dataclasses.dataclass
class SyntheticScene:
    """Road mask, links, ground truth, tracks and activity layers of a synthetic scene."""

    geometry: GridGeometry
    road: np.ndarray                 # bool
    links: list[RoadLink]
    truth: dict[str, np.ndarray]     # bool layers: path, entrance_exit, crossing, sidewalk
    entrance_exit_points: np.ndarray  # (k, 2), m
    tracks: list[np.ndarray]         # (n, 2) positions, m, 0.4 s apart
    activity: GridMap


def _walk(waypoints: np.ndarray, speed: float, dt: float) -> np.ndarray:
    """Positions every ``dt`` s along a polyline at constant ``speed`` (m/s)."""
    segment = np.hypot(*np.diff(waypoints, axis=0).T)
    arc = np.r_[0.0, np.cumsum(segment)]
    stations = np.arange(0.0, arc[-1], speed * dt)
    return np.column_stack([np.interp(stations, arc, waypoints[:, 0]), np.interp(stations, arc, waypoints[:, 1])])


def axial_activity_layers(tracks: list[np.ndarray], geometry: GridGeometry, smoothing: float = 0.75,
                          observed_radius: float = 2.0) -> GridMap:
    """Activity layers from tracks without a GP: the axial mean direction and its circular variance.

    Headings are doubled (so opposite directions agree), their unit vectors summed per cell and
    smoothed by a Gaussian of ``smoothing`` m; ``direction_mean`` is half the angle of the
    result and ``direction_var`` is ``1 - R`` with ``R`` the mean resultant length. Cells within
    ``observed_radius`` m of a track are ``observed``. Speed layers are filled with the mean speed.
    """
    shape = geometry.shape
    cos_sum = np.zeros(shape)
    sin_sum = np.zeros(shape)
    weight = np.zeros(shape)
    speeds = []
    for xy in tracks:
        if len(xy) < 2:
            continue
        step = np.diff(xy, axis=0)
        heading = np.arctan2(step[:, 1], step[:, 0])
        mid = 0.5 * (xy[1:] + xy[:-1])
        rows, cols = geometry.world_to_cell(mid[:, 0], mid[:, 1])
        inside = geometry.in_bounds(rows, cols)
        np.add.at(cos_sum, (rows[inside], cols[inside]), np.cos(2.0 * heading[inside]))
        np.add.at(sin_sum, (rows[inside], cols[inside]), np.sin(2.0 * heading[inside]))
        np.add.at(weight, (rows[inside], cols[inside]), 1.0)
        speeds.append(np.hypot(*step.T).mean() / 0.4)
    sigma = smoothing / geometry.resolution
    cos_s, sin_s, w_s = (ndi.gaussian_filter(a, sigma) for a in (cos_sum, sin_sum, weight))
    resultant = np.divide(np.hypot(cos_s, sin_s), w_s, out=np.zeros(shape), where=w_s > 1e-9)
    count = distinct_track_count(tracks, geometry)
    observed = ndi.binary_dilation(count > 0, iterations=max(1, int(round(observed_radius / geometry.resolution))))
    direction = np.where(observed, 0.5 * np.arctan2(sin_s, cos_s), np.nan)
    variance = np.where(observed, np.clip(1.0 - resultant, 0.0, 1.0), np.nan)
    mean_speed = float(np.mean(speeds)) if speeds else 0.0
    grid = GridMap(geometry)
    grid['direction_mean'] = direction
    grid['direction_var'] = variance
    grid['track_count'] = count
    grid['observed'] = observed.astype(np.float32)
    for name in ('speed_mean', 'vx_mean', 'vy_mean'):
        grid[name] = np.where(observed, mean_speed if name == 'speed_mean' else 0.0, 0.0)
    for name in ('speed_var', 'vx_var', 'vy_var'):
        grid[name] = np.where(observed, 0.05, 1.0)
    return grid


def junction_scene(n_tracks: int = 300, seed: int = 0, resolution: float = 0.5,
                   size: tuple[float, float] = (120.0, 60.0), noise_share: float = 0.1) -> SyntheticScene:
    """The junction scene (map ``size`` m, origin 0, 0). Two crossings give four EE points."""
    rng = np.random.default_rng(seed)
    width_m, height_m = size
    geometry = GridGeometry.from_bounds(0.0, 0.0, width_m, height_m, resolution)
    X, Y = geometry.cell_centres()
    yc, road_w = 0.5 * height_m, 7.0           # main road centre line and width
    xs, side_w = 0.65 * width_m, 6.0           # side road centre line and width
    south = (yc - road_w / 2 - 2.5, yc - road_w / 2)
    north = (yc + road_w / 2, yc + road_w / 2 + 2.5)
    xc = 0.33 * width_m                        # main-road crossing
    main_road = np.abs(Y - yc) <= road_w / 2
    side_road = (np.abs(X - xs) <= side_w / 2) & (Y >= yc)
    road = main_road | side_road
    sidewalk = (((Y >= south[0]) & (Y < south[1])) | ((Y > north[0]) & (Y <= north[1]))) & ~road
    crossing_main = main_road & (np.abs(X - xc) <= 1.5)
    crossing_side = side_road & (Y > north[0]) & (Y <= north[1])
    crossing = crossing_main | crossing_side
    links = [RoadLink('main', road_w, np.array([[0.0, yc], [0.5 * width_m, yc], [width_m, yc]])),
             RoadLink('side', side_w, np.array([[xs, yc], [xs, 0.5 * (yc + height_m)], [xs, height_m]]))]
    ee_points = np.array([[xc, yc - road_w / 2], [xc, yc + road_w / 2],
                          [xs - side_w / 2, 0.5 * sum(north)], [xs + side_w / 2, 0.5 * sum(north)]])

    tracks: list[np.ndarray] = []
    n_noise = int(round(noise_share * n_tracks))
    for _ in range(n_tracks - n_noise):
        kind = rng.choice(3, p=[0.4, 0.35, 0.25])
        lane_s = rng.uniform(south[0] + 0.4, south[1] - 0.4)
        lane_n = rng.uniform(north[0] + 0.4, north[1] - 0.4)
        if kind == 0:
            pts = np.array([[0.5, lane_s], [width_m - 0.5, lane_s]])
        elif kind == 1:
            pts = np.array([[0.5, lane_n], [width_m - 0.5, lane_n]])
        else:
            x_cross = xc + rng.uniform(-1.0, 1.0)
            start = rng.uniform(0.5, xc - 3.0) if rng.random() < 0.5 else rng.uniform(xc + 3.0, width_m - 0.5)
            end = rng.uniform(0.5, xc - 3.0) if rng.random() < 0.5 else rng.uniform(xc + 3.0, width_m - 0.5)
            pts = np.array([[start, lane_s], [x_cross, lane_s], [x_cross, lane_n], [end, lane_n]])
        if rng.random() < 0.5:
            pts = pts[::-1]
        xy = _walk(pts, rng.uniform(1.0, 1.6), 0.4)
        tracks.append(xy + rng.normal(0.0, 0.08, xy.shape))
    for _ in range(n_noise):
        origin = rng.uniform([0.0, 0.0], [width_m, height_m])
        steps = rng.normal(0.0, 0.5, (int(rng.integers(5, 30)), 2))
        tracks.append(np.clip(origin + np.cumsum(steps, axis=0), 0.0, [width_m - 1e-6, height_m - 1e-6]))

    # Ground-truth EE cells: within 1.5 m of an EE point and on the walked area.
    walked = sidewalk | crossing
    near_ee = np.zeros(geometry.shape, dtype=bool)
    for px, py in ee_points:
        near_ee |= np.hypot(X - px, Y - py) <= 1.5
    truth = {'path': walked, 'entrance_exit': near_ee & walked, 'crossing': crossing, 'sidewalk': sidewalk}
    activity = axial_activity_layers(tracks, geometry)
    return SyntheticScene(geometry, road, links, truth, ee_points, tracks, activity)
