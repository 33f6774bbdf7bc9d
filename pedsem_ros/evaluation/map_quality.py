"""Map quality against honest truth: walked path, walked entrances/exits, crossings one by one.

:class:`MapTruth` holds every truth of one site on one grid: the cells where the truth is
defined (``region``), the cells the vehicle's sensors covered (``observed``), the walked path
(true trajectories with a body width), the designed walkway strips (simulated worlds only), the
sidewalk and crossing cells, each crossing's own cells, the walked entrance/exit points and the
walked axial direction. :func:`score_map` compares a semantic map with it:

* per layer, precision / recall / IoU over all truth (``all``) and over the observed cells
  (``observed``); the path against the walked truth and against the strips;
* entrance/exit objects matched one-to-one to the true points within ``max_distance`` m;
* every true crossing, found when at least half its cells are labelled crossing
  (:func:`crossings_found`);
* the learned direction against the walked one on walked, observed cells (acute angle between
  the two undirected lines), median and 90th percentile.

:func:`sim_map_truth` builds the truth of a simulated world from a track run;
:func:`real_scene_truth` that of a real scene with labelled road and sidewalk.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
from scipy.spatial import cKDTree

from pedsem_ros.core.grid import GridGeometry

from .semantic_metrics import layer_metrics, match_points

__all__ = ['MapTruth', 'crossings_found', 'axial_error', 'direction_errors', 'score_map', 'entrance_cells',
           'sim_map_truth', 'real_scene_truth', 'dataset_map_truth', 'CROSSING_FOUND_SHARE', 'MIN_WALKING_SPEED']

#: A crossing is found when at least this share of its cells is labelled crossing (issue 17).
CROSSING_FOUND_SHARE = 0.5


@dataclasses.dataclass
class MapTruth:
    """The truths of one site on ``geometry`` (bool arrays of its shape unless stated)."""

    geometry: GridGeometry
    region: np.ndarray                      # where the truth is defined (scored cells)
    walked_path: np.ndarray                 # cells a true trajectory (with body width) covered
    sidewalk: np.ndarray
    crossing: np.ndarray
    entrance_exit: np.ndarray               # walked path cells near a walked entrance/exit point
    ee_points: np.ndarray                   # (k, 2) m: walked entrances/exits
    crossings: dict[str, np.ndarray]        # each true crossing's cells, by id
    observed: np.ndarray | None = None      # cells the sensors covered (None: all)
    strip_path: np.ndarray | None = None    # designed walkway/crossing/footpath strips (simulated worlds)
    designed_ee_points: np.ndarray | None = None
    walked_direction: np.ndarray | None = None   # float, rad, axial; NaN where nobody walked


def entrance_cells(path: np.ndarray, points: np.ndarray, geometry: GridGeometry, radius: float) -> np.ndarray:
    """Bool cells of ``path`` within ``radius`` m of any of ``points`` ``(k, 2)``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(points) == 0:
        return np.zeros(geometry.shape, dtype=bool)
    d, _ = cKDTree(points).query(geometry.cell_centres_flat())
    return (d.reshape(geometry.shape) <= radius) & np.asarray(path, dtype=bool)


def crossings_found(crossing_layer: np.ndarray, crossings: Mapping[str, np.ndarray],
                    min_share: float = CROSSING_FOUND_SHARE) -> list[dict]:
    """One entry per true crossing: its cells, how many are labelled crossing, the share, found or not."""
    labelled = np.nan_to_num(np.asarray(crossing_layer, dtype=np.float64), nan=0.0) > 0.5
    out = []
    for ident, mask in crossings.items():
        mask = np.asarray(mask, dtype=bool)
        cells = int(mask.sum())
        hits = int((labelled & mask).sum())
        share = hits / cells if cells else math.nan
        out.append({'id': str(ident), 'cells': cells, 'labelled': hits, 'share': share,
                    'found': bool(cells and share >= min_share)})
    return out


def axial_error(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Acute angle (rad, [0, pi/2]) between undirected lines of headings ``a`` and ``b``."""
    d = np.mod(np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64), math.pi)
    return np.minimum(d, math.pi - d)


def direction_errors(learned: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> dict:
    """Median and 90th percentile (degrees) of :func:`axial_error` on ``mask`` where both are finite."""
    learned = np.asarray(learned, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    use = np.asarray(mask, dtype=bool) & np.isfinite(learned) & np.isfinite(truth)
    if not np.any(use):
        return {'cells': 0, 'median_deg': math.nan, 'p90_deg': math.nan}
    err = np.degrees(axial_error(learned[use], truth[use]))
    return {'cells': int(use.sum()), 'median_deg': float(np.median(err)), 'p90_deg': float(np.quantile(err, 0.9))}


def _points_in(points: np.ndarray, mask: np.ndarray, geometry: GridGeometry) -> np.ndarray:
    """The points whose cell is set in ``mask``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(points) == 0:
        return points
    row, col = geometry.world_to_cell(points[:, 0], points[:, 1])
    inside = (row >= 0) & (row < geometry.height) & (col >= 0) & (col < geometry.width)
    keep = np.zeros(len(points), dtype=bool)
    keep[inside] = mask[row[inside], col[inside]]
    return points[keep]


def score_map(layers: Mapping[str, np.ndarray], ee_positions: np.ndarray, truth: MapTruth,
              learned_direction: np.ndarray | None = None, max_distance: float = 3.0) -> dict:
    """Every figure of the map-quality benchmark for one map, JSON-ready (see the module docstring).

    ``layers`` holds ``path``, ``sidewalk``, ``crossing``, ``entrance_exit`` (values > 0.5 are
    the class, NaN = unknown counts as not); ``ee_positions`` (n, 2) m are the EE objects.
    """
    g = truth.geometry
    observed = truth.region & (np.ones(g.shape, dtype=bool) if truth.observed is None else truth.observed)
    domains = {'all': truth.region, 'observed': observed}
    out: dict = {}
    for name, domain in domains.items():
        figures = {'path_walked': layer_metrics(layers['path'], truth.walked_path, domain).as_dict(),
                   'sidewalk': layer_metrics(layers['sidewalk'], truth.sidewalk, domain).as_dict(),
                   'crossing': layer_metrics(layers['crossing'], truth.crossing, domain).as_dict(),
                   'entrance_exit': layer_metrics(layers['entrance_exit'], truth.entrance_exit, domain).as_dict()}
        if truth.strip_path is not None:
            figures['path_strip'] = layer_metrics(layers['path'], truth.strip_path, domain).as_dict()
        figures['cells'] = int(np.count_nonzero(domain))
        out[name] = figures
    predicted = np.asarray(ee_positions, dtype=np.float64).reshape(-1, 2)
    ee = {'walked': match_points(predicted, truth.ee_points, max_distance).as_dict(),
          'walked_observed': match_points(predicted, _points_in(truth.ee_points, observed, g), max_distance).as_dict()}
    if truth.designed_ee_points is not None:
        ee['designed'] = match_points(predicted, truth.designed_ee_points, max_distance).as_dict()
    out['ee_objects'] = ee
    found = crossings_found(layers['crossing'], truth.crossings)
    out['crossings'] = found
    out['crossings_found'] = int(sum(c['found'] for c in found))
    out['crossings_total'] = len(found)
    if learned_direction is not None and truth.walked_direction is not None:
        walked = truth.walked_path & observed
        out['direction'] = direction_errors(learned_direction, truth.walked_direction, walked)
        if np.any(truth.crossing):
            out['direction_crossings'] = direction_errors(learned_direction, truth.walked_direction,
                                                          walked & truth.crossing)
    return out


def sim_map_truth(world, run, geometry: GridGeometry) -> MapTruth:
    """The truth of a simulated world from a track run made with ``truth_geometry=geometry``.

    ``run`` is a :class:`pedsem_ros.sim.track_level.TrackRun` with ``walked`` and ``observed``.
    The region is the world's road region (road surface + ``region_margin``); the sidewalk and
    crossing truths are the designed strips and crossing rectangles; the entrance/exit cells are
    the walked path within the world's ``entrance_radius`` of a walked entrance/exit.
    """
    if run.walked is None or run.observed is None:
        raise ValueError('the track run has no walked truth: pass truth_geometry to run_track_simulation')
    designed = world.ground_truth_layers(geometry)
    region = world.signed_distance_grid(geometry, far=world.region_margin + 1.0) <= world.region_margin
    walked = run.walked.path & region
    return MapTruth(
        geometry=geometry, region=region, walked_path=walked,
        sidewalk=designed['sidewalk'] > 0.5, crossing=designed['crossing'] > 0.5,
        entrance_exit=entrance_cells(walked, run.walked.ee_points, geometry, world.entrance_radius),
        ee_points=run.walked.ee_points, crossings=world.crossing_masks(geometry), observed=run.observed,
        strip_path=designed['path'] > 0.5,
        designed_ee_points=np.array([[e.x, e.y] for e in world.entrance_exit_points()]).reshape(-1, 2),
        walked_direction=run.walked.direction)


#: Below this speed (m/s) a tracked person is standing or shuffling: slower than the slowest walking
#: pace (about 0.5 m/s), so the heading is no sign of where they go.
MIN_WALKING_SPEED = 0.5


def real_scene_truth(scene, prior, half_width: float | None = None, merge_radius: float = 2.0,
                     entrance_radius: float = 1.5, across_deg: float = 45.0,
                     min_crossing_area: float = 2.0) -> MapTruth:
    """The truth of a real scene with labelled road and sidewalk (:class:`~pedsem_ros.semantics.scenes.SddScene`).

    * walked path: the real tracks rasterised with the body width;
    * crossing: labelled road cells walked *across*, i.e. by track segments that move at walking
      speed (>= :data:`MIN_WALKING_SPEED`) with a heading more than ``across_deg`` from the local
      road direction (``prior.link_direction``, the nearest road link);
    * sidewalk: the walked labelled sidewalk;
    * entrances/exits: clusters (``merge_radius`` m, at least two walkers) of the tracks'
      road/non-road transitions; their cells: walked cells within ``entrance_radius`` m.
      Both radii default to the simulator's (``ground_truth`` of docs/simulator.md);
    * crossings one by one: the 8-connected pieces of the crossing truth of at least
      ``min_crossing_area`` m² (smaller pieces are a few stray steps).
    """
    from scipy import ndimage

    from pedsem_ros.sim.walked_truth import BODY_HALF_WIDTH, WalkedTruthBuilder

    half_width = BODY_HALF_WIDTH if half_width is None else half_width
    g = scene.geometry
    road = scene.mask('road')
    # signed distance to the labelled road's boundary (m, negative on the road), cell centres
    # lie half a cell from the boundary between two cells
    inside = ndimage.distance_transform_edt(road)
    outside = ndimage.distance_transform_edt(~road)
    signed = np.where(road, -(inside - 0.5), outside - 0.5) * g.resolution
    xy = np.vstack([t.xy for t in scene.tracks])
    velocity = np.vstack([t.v for t in scene.tracks])
    walker = np.concatenate([np.full(len(t.xy), i) for i, t in enumerate(scene.tracks)])
    everything = WalkedTruthBuilder(g, signed, half_width)
    everything.add(xy, walker)
    walked = everything.finish(merge_radius)
    rows, cols = g.world_to_cell(xy[:, 0], xy[:, 1])
    rows = np.clip(rows, 0, g.height - 1)
    cols = np.clip(cols, 0, g.width - 1)
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    heading = np.arctan2(velocity[:, 1], velocity[:, 0])
    across = road[rows, cols] & (speed >= MIN_WALKING_SPEED) & \
        (axial_error(heading, prior.link_direction[rows, cols]) > math.radians(across_deg))
    crossers = WalkedTruthBuilder(g, signed, half_width)
    crossers.add(xy, walker, across)
    crossing = crossers.finish(merge_radius).path & road
    pieces, n = ndimage.label(crossing, structure=np.ones((3, 3)))
    min_cells = min_crossing_area / g.resolution ** 2
    sizes = np.bincount(pieces.ravel(), minlength=n + 1)
    big = [k for k in np.argsort(sizes[1:])[::-1] + 1 if sizes[k] >= min_cells]   # largest first
    crossings = {f'walked_across_{i}': pieces == k for i, k in enumerate(big, start=1)}
    return MapTruth(
        geometry=g, region=np.ones(g.shape, dtype=bool), walked_path=walked.path,
        sidewalk=walked.path & scene.mask('sidewalk'), crossing=crossing,
        entrance_exit=entrance_cells(walked.path, walked.ee_points, g, entrance_radius),
        ee_points=walked.ee_points, crossings=crossings, walked_direction=walked.direction)


def dataset_map_truth(dataset_root) -> MapTruth:
    """The truth of a track-level simulator dataset (``ground_truth/walked.npz`` and the world file)."""
    from pedsem_ros.sim.dataset import dataset_paths, load_ground_truth, load_walked_truth
    from pedsem_ros.sim.world import World

    paths = dataset_paths(dataset_root)
    loaded = load_walked_truth(dataset_root)
    if loaded is None:
        raise FileNotFoundError(f'{paths.walked_layers}: this dataset has no walked truth (a track-level run makes one)')
    walked, points = loaded
    designed, designed_points = load_ground_truth(dataset_root)
    world = World.from_yaml_text(paths.world.read_text(), source=str(paths.world))
    g = walked.geometry
    region = world.signed_distance_grid(g, far=world.region_margin + 1.0) <= world.region_margin
    return MapTruth(
        geometry=g, region=region, walked_path=walked['path_walked'] > 0.5,
        sidewalk=designed['sidewalk'] > 0.5, crossing=designed['crossing'] > 0.5,
        entrance_exit=walked['entrance_exit_walked'] > 0.5,
        ee_points=np.array([[p['x'], p['y']] for p in points]).reshape(-1, 2),
        crossings=world.crossing_masks(g), observed=walked['observed'] > 0.5, strip_path=designed['path'] > 0.5,
        designed_ee_points=np.array([[p['x'], p['y']] for p in designed_points]).reshape(-1, 2),
        walked_direction=walked['direction_walked'])
