"""Is a road prior usable? Checks run before anything plays (``pedsem prior check``, replay).

:func:`check_prior` reads ``road_map.yaml`` and ``road_links.yaml`` and reports, each as one
line, the problems that make the semantic layers impossible or meaningless:

* a file that does not parse, links in another frame than the map, a link that cannot be a
  spline, no link at all;
* a road mask with no road cell or no non-road cell (no road boundary);
* links off the road surface: the fraction of link samples (every half cell) that fall on road
  cells, among those on the grid. A centre line lies on its road except where it crosses a
  junction's corner, so a registered prior has nearly all of them there; below
  :data:`MIN_LINKS_ON_ROAD` the links and the map are in different places or frames;
* with ``extent_xy`` (positions in the map frame where the vehicle or the tracks were, e.g. from
  a bag): the fraction of those positions on the grid. None on it means the prior is of another
  place (or frame); less than :data:`MIN_EXTENT_ON_GRID` is a warning (part of the drive is
  outside the map, its tracks are lost).

``usable`` is true when there are no problems; warnings do not make a prior unusable.
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from pedsem_ros.core.grid import OCC_FREE, GridGeometry, MapFileError, load_map_server
from pedsem_ros.semantics.road_prior import RoadPriorError, load_road_links, sample_link

__all__ = ['PriorReport', 'check_prior', 'prior_files', 'MIN_LINKS_ON_ROAD', 'WARN_LINKS_ON_ROAD', 'MIN_EXTENT_ON_GRID']

#: Below this fraction of link samples on road cells, the links are not on this map's roads.
MIN_LINKS_ON_ROAD = 0.5
#: Below this fraction, some links leave the road surface: a warning.
WARN_LINKS_ON_ROAD = 0.9
#: Below this fraction of the bag's positions on the grid, a warning.
MIN_EXTENT_ON_GRID = 0.9


@dataclasses.dataclass
class PriorReport:
    """What :func:`check_prior` found; ``problems`` and ``warnings`` are one line each."""

    problems: list[str] = dataclasses.field(default_factory=list)
    warnings: list[str] = dataclasses.field(default_factory=list)
    geometry: GridGeometry | None = None
    link_count: int = 0
    road_fraction: float = float('nan')          # share of grid cells that are road
    links_on_road: float = float('nan')          # share of link samples (on the grid) on road cells
    links_on_grid: float = float('nan')          # share of link samples on the grid
    extent_on_grid: float | None = None          # share of extent_xy positions on the grid
    extent_on_road: float | None = None          # share of extent_xy positions on road cells

    @property
    def usable(self) -> bool:
        return not self.problems

    def lines(self) -> list[str]:
        """A short human summary, problems and warnings last."""
        out = []
        if self.geometry is not None:
            g = self.geometry
            out.append(f'grid {g.width} x {g.height} cells at {g.resolution} m, origin ({g.origin_x:.2f}, '
                       f'{g.origin_y:.2f}) in {g.frame_id!r}, {100 * self.road_fraction:.1f} % road')
        if self.link_count:
            out.append(f'{self.link_count} links, {100 * self.links_on_road:.1f} % of their samples on road cells, '
                       f'{100 * self.links_on_grid:.1f} % on the grid')
        if self.extent_on_grid is not None:
            out.append(f'bag extent: {100 * self.extent_on_grid:.1f} % of the positions on the grid, '
                       f'{100 * (self.extent_on_road or 0.0):.1f} % on road cells')
        out += [f'problem: {text}' for text in self.problems]
        out += [f'warning: {text}' for text in self.warnings]
        return out


def check_prior(road_map_yaml: str | os.PathLike[str], road_links_yaml: str | os.PathLike[str],
                extent_xy: np.ndarray | None = None) -> PriorReport:
    """Check a road prior's files, and their overlap with positions ``extent_xy`` ((n, 2), m, map)."""
    report = PriorReport()
    road = None
    try:
        occupancy, geometry = load_map_server(road_map_yaml)
        report.geometry = geometry
        road = occupancy == OCC_FREE
        report.road_fraction = float(np.mean(road))
        if not road.any():
            report.problems.append(f'{road_map_yaml}: no road cell (road surface must be free, white, 0)')
        elif road.all():
            report.problems.append(f'{road_map_yaml}: every cell is road, so there is no road boundary')
    except MapFileError as err:
        report.problems.append(str(err))
    links = []
    try:
        links = load_road_links(road_links_yaml, expected_frame=None if report.geometry is None
                                else report.geometry.frame_id)
    except RoadPriorError as err:
        report.problems.append(str(err))
    report.link_count = len(links)
    if road is None or not links:
        return report
    samples = []
    for link in links:
        try:
            samples.append(sample_link(link, 0.5 * geometry.resolution).xy)
        except RoadPriorError as err:
            report.problems.append(f'{road_links_yaml}: {err}')
    if samples:
        xy = np.vstack(samples)
        rows, cols = geometry.world_to_cell(xy[:, 0], xy[:, 1])
        inside = geometry.in_bounds(rows, cols)
        report.links_on_grid = float(np.mean(inside))
        if not inside.any():
            report.problems.append('no road link passes through the road map: are the links in the map\'s frame '
                                   'and place?')
        else:
            report.links_on_road = float(np.mean(road[rows[inside], cols[inside]]))
            share = f'{100 * report.links_on_road:.0f} % of the link samples are on road cells'
            if report.links_on_road < MIN_LINKS_ON_ROAD:
                report.problems.append(f'{share}: the links and the road map do not describe the same roads')
            elif report.links_on_road < WARN_LINKS_ON_ROAD:
                report.warnings.append(f'{share}: some links leave the road surface')
    if extent_xy is not None:
        _check_extent(report, geometry, road, np.asarray(extent_xy, dtype=np.float64).reshape(-1, 2))
    return report


def _check_extent(report: PriorReport, geometry: GridGeometry, road: np.ndarray, xy: np.ndarray) -> None:
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if len(xy) == 0:
        report.warnings.append('the bags have no position to compare with the prior')
        return
    rows, cols = geometry.world_to_cell(xy[:, 0], xy[:, 1])
    inside = geometry.in_bounds(rows, cols)
    report.extent_on_grid = float(np.mean(inside))
    report.extent_on_road = float(np.mean(road[rows[inside], cols[inside]])) * report.extent_on_grid \
        if inside.any() else 0.0
    low, high = xy.min(axis=0), xy.max(axis=0)
    x0, y0, x1, y1 = geometry.extent
    where = (f'the bags span x {low[0]:.1f} .. {high[0]:.1f}, y {low[1]:.1f} .. {high[1]:.1f} m; the map '
             f'x {x0:.1f} .. {x1:.1f}, y {y0:.1f} .. {y1:.1f} m')
    if not inside.any():
        report.problems.append(f'no position of the bags is on the road map ({where}): a prior of another place '
                               'or frame?')
    elif report.extent_on_grid < MIN_EXTENT_ON_GRID:
        report.warnings.append(f'{100 * (1 - report.extent_on_grid):.0f} % of the bags\' positions are off the road '
                               f'map ({where}); tracks there are not mapped')


def prior_files(directory: str | os.PathLike[str]) -> tuple[Path, Path]:
    """``road_map.yaml`` and ``road_links.yaml`` of a prior directory."""
    directory = Path(directory)
    return directory / 'road_map.yaml', directory / 'road_links.yaml'
