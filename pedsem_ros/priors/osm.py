"""OpenStreetMap highways as road centre lines and widths (``.osm`` XML or ``.osm.pbf``, pyosmium).

Which ways are road: ``highway=*`` of the classes in :data:`ROAD_CLASSES` (carriageways a
vehicle drives on). Footways, paths, cycleways, steps, pedestrian streets, bridleways, tracks,
corridors and proposed or under-construction ways are not road surface (they are where people
walk, which is what the map learns), nor is any way tagged ``area=yes``.

Width of a way, in this order (:func:`way_width`):

1. the ``width`` tag (m; ``ft`` and ``'`` / ``"`` are converted), if it parses and is positive;
2. the ``lanes`` tag times the class's lane width;
3. the class's default number of lanes times its lane width (:data:`ROAD_CLASSES`).

Sources of the defaults: lane widths are the middle of the ranges of the AASHTO Green Book
(2018, §4.3: 2.7-3.6 m, 3.6 m on high-speed roads) and of the German RASt 06 (3.25-3.5 m on
main roads, 2.75-3.0 m on residential streets); default lane counts follow the OpenStreetMap
wiki (Key:lanes: two lanes unless tagged, one on a ``oneway`` way, motorways mapped per
carriageway with two lanes; service roads one lane).

Ways are split into links at junctions: OSM nodes shared by two or more road ways (or used
twice by one way), so that every link runs from junction to junction or to a dead end. A node
missing from the extract (a way that leaves it) ends the way there.
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
from pathlib import Path

import numpy as np

from pedsem_ros.priors.local_frame import LocalFrame
from pedsem_ros.priors.network import (
    DEFAULT_MARGIN_M,
    BuiltPrior,
    PriorBuildError,
    RoadCentreline,
    prior_from_centrelines,
)

__all__ = ['ROAD_CLASSES', 'OsmWay', 'read_osm_ways', 'way_width', 'parse_width', 'osm_centrelines',
           'prior_from_osm']


@dataclasses.dataclass(frozen=True)
class _RoadClass:
    lanes: float        # default number of lanes (both directions)
    lane_width: float   # m


#: highway=* classes that are road surface: default lanes and lane width (module docstring: sources).
ROAD_CLASSES: dict[str, _RoadClass] = {
    'motorway': _RoadClass(2, 3.6), 'motorway_link': _RoadClass(1, 3.6),
    'trunk': _RoadClass(2, 3.5), 'trunk_link': _RoadClass(1, 3.5),
    'primary': _RoadClass(2, 3.25), 'primary_link': _RoadClass(1, 3.25),
    'secondary': _RoadClass(2, 3.25), 'secondary_link': _RoadClass(1, 3.25),
    'tertiary': _RoadClass(2, 3.0), 'tertiary_link': _RoadClass(1, 3.0),
    'unclassified': _RoadClass(2, 3.0), 'residential': _RoadClass(2, 3.0),
    'living_street': _RoadClass(2, 2.75), 'road': _RoadClass(2, 3.0),
    'service': _RoadClass(1, 3.0), 'busway': _RoadClass(1, 3.5),
}
_ONEWAY = {'yes', 'true', '1', '-1', 'reversible'}
_FEET = 0.3048


@dataclasses.dataclass(frozen=True)
class OsmWay:
    """A road way of the extract: id, tags and its node ids with positions (deg)."""

    way_id: int
    tags: dict[str, str]
    node_ids: list[int]
    lonlat: np.ndarray  # (n, 2) deg


def parse_width(text: str | None) -> float | None:
    """A ``width`` tag in metres (``"7"``, ``"7.5 m"``, ``"20 ft"``, ``"6'6\\""``), else ``None``."""
    if not text:
        return None
    text = text.strip().lower().replace(',', '.')
    feet_inches = re.fullmatch(r"(\d+(?:\.\d+)?)\s*'\s*(?:(\d+(?:\.\d+)?)\s*\")?", text)
    if feet_inches:
        value = float(feet_inches.group(1)) * _FEET + float(feet_inches.group(2) or 0.0) * _FEET / 12.0
    else:
        match = re.fullmatch(r'(\d+(?:\.\d+)?)\s*(m|ft|feet)?', text)
        if not match:
            return None
        value = float(match.group(1)) * (_FEET if match.group(2) in ('ft', 'feet') else 1.0)
    return value if math.isfinite(value) and value > 0.0 else None


def _parse_lanes(text: str | None) -> int | None:
    """The ``lanes`` tag as a positive integer (the largest of ``"2;3"``), else ``None``."""
    if not text:
        return None
    values = [int(part) for part in re.findall(r'\d+', text)]
    values = [v for v in values if v > 0]
    return max(values) if values else None


def way_width(tags: dict[str, str]) -> tuple[float, str]:
    """Width (m) of a road way and where it came from (module docstring: the order)."""
    road_class = ROAD_CLASSES[tags['highway']]
    width = parse_width(tags.get('width'))
    if width is not None:
        return width, 'width tag'
    lanes = _parse_lanes(tags.get('lanes'))
    if lanes is not None:
        return lanes * road_class.lane_width, f'lanes tag: {lanes} x {road_class.lane_width} m'
    default = road_class.lanes
    if tags.get('oneway', '').lower() in _ONEWAY and not tags['highway'].startswith('motorway'):
        default = max(1, default // 2)
    return default * road_class.lane_width, f'default for {tags["highway"]}: {default} x {road_class.lane_width} m'


def _is_road(tags: dict[str, str]) -> bool:
    return tags.get('highway') in ROAD_CLASSES and tags.get('area', 'no').lower() not in ('yes', 'true', '1')


def read_osm_ways(path: str | os.PathLike) -> list[OsmWay]:
    """The road ways of an ``.osm`` / ``.osm.pbf`` file, with their node positions.

    Raises :class:`PriorBuildError` (one line) on a missing or unreadable file.
    """
    import osmium  # imported here: only this source needs it

    path = Path(path)
    if not path.is_file():
        raise PriorBuildError(f'{path}: no such file')
    ways: list[OsmWay] = []
    try:
        processor = osmium.FileProcessor(str(path), osmium.osm.NODE | osmium.osm.WAY).with_locations()
        for obj in processor:
            if not obj.is_way():
                continue
            tags = {tag.k: tag.v for tag in obj.tags}
            if not _is_road(tags):
                continue
            node_ids, lonlat = [], []
            for ref in obj.nodes:
                location = ref.location
                node_ids.append(int(ref.ref))
                lonlat.append((location.lon, location.lat) if location.valid() else (math.nan, math.nan))
            ways.append(OsmWay(int(obj.id), tags, node_ids, np.asarray(lonlat, dtype=np.float64).reshape(-1, 2)))
    except (RuntimeError, ValueError, OSError) as err:
        raise PriorBuildError(f'{path}: cannot read OpenStreetMap data: {str(err).splitlines()[0]}') from err
    return ways


def _pieces(way: OsmWay, junctions: set[int]) -> list[tuple[list[int], np.ndarray]]:
    """Split a way at its junction nodes and at nodes missing from the extract."""
    pieces, ids, points = [], [], []
    for node_id, lonlat in zip(way.node_ids, way.lonlat):
        if not np.all(np.isfinite(lonlat)):
            if len(ids) >= 2:
                pieces.append((ids, np.asarray(points)))
            ids, points = [], []
            continue
        ids.append(node_id)
        points.append(lonlat)
        if node_id in junctions and len(ids) >= 2:
            pieces.append((ids, np.asarray(points)))
            ids, points = [node_id], [lonlat]
    if len(ids) >= 2:
        pieces.append((ids, np.asarray(points)))
    return pieces


def osm_centrelines(ways: list[OsmWay], frame: LocalFrame) -> tuple[list[RoadCentreline], set[int]]:
    """Road centre lines in the map frame, split at junctions; also the junction node ids."""
    if not ways:
        raise PriorBuildError('the extract has no road (no highway=* way of a road class; footways, paths '
                              'and cycleways are not road)')
    use: dict[int, int] = {}
    for way in ways:
        ids = way.node_ids[:-1] if len(way.node_ids) > 1 and way.node_ids[0] == way.node_ids[-1] else way.node_ids
        for node_id in ids:
            use[node_id] = use.get(node_id, 0) + 1
    junctions = {node_id for node_id, count in use.items() if count >= 2}
    centrelines = []
    for way in ways:
        width, source = way_width(way.tags)
        pieces = _pieces(way, junctions)
        for number, (_, lonlat) in enumerate(pieces):
            link_id = f'way{way.way_id}' + (f'_{number}' if len(pieces) > 1 else '')
            xy = frame.to_map(lonlat[:, 0], lonlat[:, 1])
            centrelines.append(RoadCentreline(link_id, xy, width, source))
    if not centrelines:
        raise PriorBuildError('no road way has two nodes inside the extract')
    return centrelines, junctions


def prior_from_osm(path: str | os.PathLike, frame: LocalFrame, resolution: float,
                   margin: float = DEFAULT_MARGIN_M) -> BuiltPrior:
    """Road prior of an OpenStreetMap extract: road surface and junction-to-junction links."""
    centrelines, junctions = osm_centrelines(read_osm_ways(path), frame)
    built = prior_from_centrelines(centrelines, resolution, margin)
    built.summary += f', {len(junctions)} junctions'
    return built
