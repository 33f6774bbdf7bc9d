"""Road priors from GeoJSON: road polygons and/or road centre lines.

Coordinates are local metric map coordinates (``x, y`` in m), or longitude/latitude (RFC 7946)
when a :class:`~pedsem_ros.priors.local_frame.LocalFrame` is given.

* ``Polygon`` / ``MultiPolygon`` features are road surface (holes are not road).
* ``LineString`` / ``MultiLineString`` features are road centre lines. Their width is the
  feature's ``width`` property (m), else ``lanes`` times the lane width of its ``highway``
  class, else the ``highway`` class's default (:func:`pedsem_ros.priors.osm.way_width`), else
  ``default_width``. Their surface is added to the polygons'.

With centre lines, the links are those lines; with polygons only, the links are the surface's
centre lines (:func:`pedsem_ros.semantics.centrelines.centreline_links_from_mask`). Other
geometry types (points) are ignored and counted in the summary.
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.priors.local_frame import LocalFrame
from pedsem_ros.priors.mask_source import prior_from_mask
from pedsem_ros.priors.network import (
    DEFAULT_MARGIN_M,
    BuiltPrior,
    PriorBuildError,
    RoadCentreline,
    grid_for,
    links_of,
    rasterise_roads,
)
from pedsem_ros.priors.osm import ROAD_CLASSES, parse_width, way_width

__all__ = ['read_geojson', 'prior_from_geojson']


def _features(data: object, path: Path) -> list[dict]:
    if not isinstance(data, dict) or 'type' not in data:
        raise PriorBuildError(f'{path}: not a GeoJSON object (no "type")')
    if data['type'] == 'FeatureCollection':
        features = data.get('features')
        if not isinstance(features, list):
            raise PriorBuildError(f'{path}: a FeatureCollection needs a list "features"')
        return features
    if data['type'] == 'Feature':
        return [data]
    return [{'type': 'Feature', 'geometry': data, 'properties': {}}]


def _coords(values: object, where: str) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=np.float64) if isinstance(values, list) else np.zeros((0, 0))
    except (TypeError, ValueError):
        array = np.zeros((0, 0))
    if array.ndim != 2 or array.shape[1] < 2 or not np.all(np.isfinite(array[:, :2])):
        raise PriorBuildError(f'{where}: coordinates must be a list of [x, y] numbers')
    return array[:, :2]


def read_geojson(path: str | os.PathLike, frame: LocalFrame | None = None,
                 default_width: float | None = None) -> tuple[list[list[np.ndarray]], list[RoadCentreline], int]:
    """Polygons (each a list of rings, exterior first, map m), centre lines, number ignored."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except OSError as err:
        raise PriorBuildError(f'cannot read {path}: {err.strerror or err}') from err
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise PriorBuildError(f'{path}: not valid JSON: {err}') from err

    def to_map(ring: np.ndarray) -> np.ndarray:
        return ring if frame is None else frame.to_map(ring[:, 0], ring[:, 1])

    polygons: list[list[np.ndarray]] = []
    lines: list[RoadCentreline] = []
    ignored = 0
    for number, feature in enumerate(_features(data, path)):
        where = f'{path}: feature #{number}'
        geometry = feature.get('geometry') if isinstance(feature, dict) else None
        properties = feature.get('properties') or {} if isinstance(feature, dict) else {}
        if not isinstance(geometry, dict):
            ignored += 1
            continue
        kind, coordinates = geometry.get('type'), geometry.get('coordinates')
        if kind in ('Polygon', 'MultiPolygon'):
            parts = [coordinates] if kind == 'Polygon' else coordinates
            for part in parts or []:
                rings = [to_map(_coords(ring, where)) for ring in part]
                if rings:
                    polygons.append(rings)
        elif kind in ('LineString', 'MultiLineString'):
            width, _ = _line_width(properties, default_width, where)
            parts = [coordinates] if kind == 'LineString' else coordinates
            name = str(properties.get('id', feature.get('id', number)))
            for index, part in enumerate(parts or []):
                xy = to_map(_coords(part, where))
                if len(xy) >= 2:
                    lines.append(RoadCentreline(f'{name}' + (f'_{index}' if len(parts) > 1 else ''), xy, width))
        else:
            ignored += 1
    if not polygons and not lines:
        raise PriorBuildError(f'{path}: no road polygon or centre line (Polygon, MultiPolygon, LineString, '
                              'MultiLineString)')
    return polygons, lines, ignored


def _line_width(properties: dict, default_width: float | None, where: str) -> tuple[float, str]:
    width = parse_width(str(properties['width'])) if 'width' in properties else None
    if width is not None:
        return width, 'width property'
    highway = properties.get('highway')
    if highway in ROAD_CLASSES:
        return way_width({k: str(v) for k, v in properties.items()})
    if default_width is not None:
        return default_width, 'default width'
    raise PriorBuildError(f'{where}: a centre line needs a "width" property (m), a "highway" road class, '
                          'or --default-width')


def _fill_polygons(polygons: list[list[np.ndarray]], geometry: GridGeometry) -> np.ndarray:
    """Cells whose centre is inside a polygon (even-odd rule over its rings: holes are not road).

    Scanline fill: for each row of cell centres, the crossings of the rings' edges with that
    row, sorted, bound the inside spans.
    """
    road = np.zeros(geometry.shape, dtype=bool)
    res = geometry.resolution
    row_y = geometry.origin_y + (np.arange(geometry.height) + 0.5) * res
    for rings in polygons:
        edges = np.vstack([np.hstack([ring[:-1], ring[1:]]) for ring in rings if len(ring) >= 2])
        if len(edges) and not np.allclose(rings[0][0], rings[0][-1]):
            edges = np.vstack([edges, np.hstack([rings[0][-1], rings[0][0]])])   # close an open ring
        x1, y1, x2, y2 = edges.T
        low, high = np.minimum(y1, y2), np.maximum(y1, y2)
        rows = np.flatnonzero((row_y >= low.min()) & (row_y < high.max()))
        for row in rows:
            yc = row_y[row]
            cut = (low <= yc) & (yc < high)
            if not cut.any():
                continue
            t = (yc - y1[cut]) / (y2[cut] - y1[cut])
            xs = np.sort(x1[cut] + t * (x2[cut] - x1[cut]))
            for xa, xb in zip(xs[0::2], xs[1::2]):
                # Cells with centre x in [xa, xb).
                first = int(np.ceil((xa - geometry.origin_x) / res - 0.5))
                last = int(np.ceil((xb - geometry.origin_x) / res - 0.5))
                road[row, max(first, 0):min(last, geometry.width)] = True
    return road


def prior_from_geojson(path: str | os.PathLike, resolution: float, frame: LocalFrame | None = None,
                       margin: float = DEFAULT_MARGIN_M, default_width: float | None = None,
                       control_spacing: float = 3.0) -> BuiltPrior:
    """Road prior from a GeoJSON file (module docstring)."""
    if default_width is not None and not (math.isfinite(default_width) and default_width > 0.0):
        raise PriorBuildError(f'--default-width must be a positive number of metres, got {default_width!r}')
    polygons, lines, ignored = read_geojson(path, frame, default_width)
    extent = [RoadCentreline(f'polygon_{i}', rings[0], 1e-3) for i, rings in enumerate(polygons)] + lines
    geometry = grid_for(extent, resolution, margin)
    road = _fill_polygons(polygons, geometry) if polygons else np.zeros(geometry.shape, dtype=bool)
    if lines:
        road |= rasterise_roads(lines, geometry)
    if not road.any():
        raise PriorBuildError(f'{path}: no cell centre is on a road at {resolution} m: use a finer resolution')
    note = f', {ignored} other features ignored' if ignored else ''
    if lines:
        links = links_of(lines)
        return BuiltPrior(road, geometry, links, f'{len(links)} links from the centre lines, {len(polygons)} '
                          f'polygons, {geometry.width} x {geometry.height} cells at {resolution} m{note}')
    built = prior_from_mask(road, geometry, control_spacing)
    built.summary += f', from {len(polygons)} polygons{note}'
    return built
