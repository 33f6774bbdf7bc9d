"""A road network as centre-line polylines with widths, and its rasterised road prior.

:class:`RoadCentreline` is one road between junctions (map frame, m). :func:`rasterise_roads`
marks every cell whose centre is within half the road's width of its centre line (the road
surface, with round ends, so that roads meeting at a junction overlap), on a grid that covers
the roads plus ``margin`` m. :func:`write_prior` writes the files every other part of the
package reads (docs/interfaces.md, "Road prior").
"""
from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pedsem_ros.core.grid import OCC_FREE, OCC_OCCUPIED, GridGeometry, save_map_server
from pedsem_ros.semantics.road_prior import RoadLink, RoadPriorError, save_road_links

__all__ = ['PriorBuildError', 'RoadCentreline', 'BuiltPrior', 'grid_for', 'rasterise_roads', 'links_of',
           'prior_from_centrelines', 'write_prior', 'MAX_GRID_CELLS', 'DEFAULT_MARGIN_M']


class PriorBuildError(RoadPriorError):
    """A road prior cannot be built from the given source (one line, for the CLI)."""


#: Largest grid written (cells): 10^8 int8 cells are 100 MB in memory and on disk.
MAX_GRID_CELLS = 100_000_000
#: Default margin around the roads, m: pedestrians are only observed within the vehicle's sensor
#: range of the road it drives on, and 2D laser scanners of the kind the detector is trained for
#: reach about 30 m (Hokuyo UTM-30LX: 30 m; SICK LMS1xx: 20 m at 10 % reflectivity).
DEFAULT_MARGIN_M = 30.0


@dataclasses.dataclass(frozen=True)
class RoadCentreline:
    """One road between junctions: centre-line vertices (``map``, m), width (m), source and id."""

    link_id: str
    points: np.ndarray   # (n, 2), m
    width: float         # m
    source: str = ''     # where the width came from, e.g. "width tag", "2 lanes x 3.25 m"


def grid_for(roads: Sequence[RoadCentreline], resolution: float, margin: float,
             frame_id: str = 'map') -> GridGeometry:
    """The grid covering every road's surface plus ``margin`` m on each side."""
    if not (math.isfinite(resolution) and resolution > 0.0):
        raise PriorBuildError(f'resolution must be a positive number of metres, got {resolution!r}')
    if not (math.isfinite(margin) and margin >= 0.0):
        raise PriorBuildError(f'margin must be a non-negative number of metres, got {margin!r}')
    if not roads:
        raise PriorBuildError('no road to build a prior from')
    points = np.vstack([road.points for road in roads])
    reach = max(0.5 * road.width for road in roads) + margin
    low = np.floor((points.min(axis=0) - reach) / resolution) * resolution
    high = points.max(axis=0) + reach
    geometry = GridGeometry.from_bounds(low[0], low[1], high[0], high[1], resolution, frame_id)
    if geometry.size > MAX_GRID_CELLS:
        raise PriorBuildError(f'the grid would have {geometry.size} cells ({geometry.width} x {geometry.height} at '
                              f'{resolution} m), more than {MAX_GRID_CELLS}: use a coarser resolution, a '
                              'smaller margin or a smaller extract')
    return geometry


def rasterise_roads(roads: Sequence[RoadCentreline], geometry: GridGeometry) -> np.ndarray:
    """Bool road mask: cells whose centre is within ``width / 2`` of a road's centre line."""
    road = np.zeros(geometry.shape, dtype=bool)
    res = geometry.resolution
    for centreline in roads:
        half = 0.5 * centreline.width
        for a, b in zip(centreline.points[:-1], centreline.points[1:]):
            # Only the cells of the segment's bounding box (plus half the width) are tested.
            col0, row0 = np.floor((np.minimum(a, b) - half - np.array([geometry.origin_x, geometry.origin_y]))
                                  / res).astype(int)
            col1, row1 = np.ceil((np.maximum(a, b) + half - np.array([geometry.origin_x, geometry.origin_y]))
                                 / res).astype(int)
            row0, col0 = max(row0, 0), max(col0, 0)
            row1, col1 = min(row1, geometry.height), min(col1, geometry.width)
            if row0 >= row1 or col0 >= col1:
                continue
            rows, cols = np.mgrid[row0:row1, col0:col1]
            x, y = geometry.cell_to_world(rows, cols)
            ab = b - a
            length2 = float(ab @ ab)
            t = np.zeros_like(x) if length2 == 0.0 else np.clip(((x - a[0]) * ab[0] + (y - a[1]) * ab[1]) / length2,
                                                                 0.0, 1.0)
            inside = np.hypot(x - a[0] - t * ab[0], y - a[1] - t * ab[1]) <= half
            road[row0:row1, col0:col1] |= inside
    return road


def densify(points: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline's vertices plus points every ``spacing`` m (or closer) along each segment."""
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        count = max(1, int(math.ceil(float(np.hypot(*(b - a))) / spacing)))
        out.append(a + np.outer(np.arange(1, count + 1) / count, b - a))
    return np.vstack(out)


def links_of(roads: Sequence[RoadCentreline]) -> list[RoadLink]:
    """The centre lines as road links whose splines follow the polylines.

    Links are splines through their control points (docs/semantics.md), and a spline through
    a polyline's vertices alone swings off a straight segment between two bends. So control
    points are added every half road width along each segment: the spline then stays within a
    small fraction of the width of the polyline, which is what the road surface is drawn from.
    Consecutive duplicates are dropped.
    """
    links = []
    for road in roads:
        points = np.asarray(road.points, dtype=np.float64)
        step = np.hypot(*np.diff(points, axis=0).T)
        points = points[np.r_[True, step > 1e-3]]
        if len(points) >= 2:
            links.append(RoadLink(road.link_id, road.width, densify(points, 0.5 * road.width)))
    if not links:
        raise PriorBuildError('no road has two distinct points')
    return links


def write_prior(directory: str | os.PathLike, road: np.ndarray, geometry: GridGeometry,
                links: Sequence[RoadLink]) -> Path:
    """Write ``road_map.yaml``/``.pgm`` (road free 0, else occupied 100) and ``road_links.yaml``.

    The directory is created if needed; an existing file of the same name is replaced, nothing
    else in the directory is touched. An existing *file* at ``directory`` is refused.
    """
    directory = Path(directory)
    if directory.exists() and not directory.is_dir():
        raise PriorBuildError(f'--out {directory} is an existing file, not a directory')
    road = np.asarray(road, dtype=bool)
    if not road.any() or road.all():
        raise PriorBuildError('the road mask must have road and non-road cells')
    try:
        directory.mkdir(parents=True, exist_ok=True)
        occupancy = np.where(road, OCC_FREE, OCC_OCCUPIED).astype(np.int8)
        save_map_server(directory / 'road_map.yaml', occupancy, geometry, mode='trinary')
        save_road_links(directory / 'road_links.yaml', links, frame_id=geometry.frame_id)
    except OSError as err:
        raise PriorBuildError(f'cannot write the prior to {directory}: {err.strerror or err}') from err
    return directory


@dataclasses.dataclass
class BuiltPrior:
    """A road prior ready to write: mask on its grid, links, and a one-line summary."""

    road: np.ndarray
    geometry: GridGeometry
    links: list[RoadLink]
    summary: str


def prior_from_centrelines(roads: Sequence[RoadCentreline], resolution: float,
                           margin: float = DEFAULT_MARGIN_M, frame_id: str = 'map') -> BuiltPrior:
    """Road surface rasterised from centre lines with widths, on a grid fitted to them."""
    geometry = grid_for(roads, resolution, margin, frame_id)
    road = rasterise_roads(roads, geometry)
    if not road.any():
        raise PriorBuildError(f'no cell centre is on a road at {resolution} m: use a finer resolution')
    links = links_of(roads)
    return BuiltPrior(road, geometry, links,
                      f'{len(links)} links, {geometry.width} x {geometry.height} cells at {resolution} m, '
                      f'{np.count_nonzero(road) * resolution ** 2:.0f} m^2 of road')
