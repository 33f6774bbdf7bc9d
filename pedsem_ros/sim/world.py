"""Simulated campus worlds: the YAML schema, loading and validation, the road prior and the ground truth.

A world (``config/worlds/*.yaml``, described in docs/simulator.md) lists roads (centreline
control points and a width), walkways (strips alongside a road where pedestrians walk),
crossings, buildings, footpaths from building doors (or gates) to the road, clutter (poles,
trees, bins, benches, hedges, parked vehicles), the evaluation areas and the vehicle's route.
All coordinates are metres in the ``map`` frame.

From it :class:`World` derives what the rest of pedsem_ros consumes:

* the prior road map of the paper (Section IV-B.1): a binary road-surface grid
  (:meth:`World.road_prior`, written as a map_server pair) and the road links as spline control
  points (:meth:`World.road_links`, written as ``road_links.yaml``);
* the ground-truth semantic layers on the same grid (:meth:`World.ground_truth_layers`): ``road``,
  ``path``, ``entrance_exit``, ``crossing`` and ``sidewalk``, plus the entrance/exit points
  (:meth:`World.entrance_exit_points`), with the definitions of docs/simulator.md;
* the static obstacles that the sensors see (:meth:`World.static_scene`).

No ROS imports here.
"""
from __future__ import annotations

import math
import os
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.spatial import cKDTree

from ..core.grid import OCC_FREE, OCC_OCCUPIED, GridGeometry, GridMap, save_map_server
from . import world_truth
from .geom2d import DensePolyline, points_in_polygon, polygon_edges, resample_polyline
from .world_checks import validate_world
from .world_schema import (
    CLUTTER_COLOURS,
    CLUTTER_DEFAULTS,
    Building,
    ClutterItem,
    Crossing,
    EntranceExit,
    Footpath,
    Road,
    VehicleRoute,
    Walkway,
    WorldError,
    centreline,
    check_keys,
    number,
    points_arg,
    unique_id,
)
from .world_truth import GROUND_TRUTH_LAYERS

__all__ = [
    'WorldError', 'Road', 'Walkway', 'Crossing', 'Building', 'Footpath', 'ClutterItem', 'VehicleRoute',
    'EntranceExit', 'World', 'load_world', 'world_path', 'list_worlds', 'GROUND_TRUTH_LAYERS',
    'CLUTTER_DEFAULTS',
]


# ---- the world -------------------------------------------------------------------------------------
class World:
    """A validated campus world. Build it with :func:`load_world` (or ``World.from_dict``)."""

    def __init__(self, spec: Mapping[str, Any], source: str | None = None) -> None:
        self.spec = dict(spec)
        self.source = source
        self._scene = None
        self._parse(self.spec)
        self._validate()

    # -- construction --------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, spec: Mapping[str, Any]) -> World:
        return cls(spec)

    @classmethod
    def from_yaml_text(cls, text: str, source: str | None = None) -> World:
        try:
            spec = yaml.load(text, Loader=getattr(yaml, 'CSafeLoader', yaml.SafeLoader))
        except yaml.YAMLError as err:
            raise WorldError(f'{source or "world"}: invalid YAML: {err}') from err
        if not isinstance(spec, dict):
            raise WorldError(f'{source or "world"}: the world file must be a mapping')
        return cls(spec, source)

    def _parse(self, spec: Mapping[str, Any]) -> None:
        check_keys(spec, 'world', ['name', 'bounds', 'roads'],
                    ['frame_id', 'resolution', 'traffic_side', 'ground_truth', 'areas', 'walkways',
                     'crossings', 'buildings', 'footpaths', 'clutter', 'vehicle', 'pedestrians', 'description'])
        self.name = str(spec['name'])
        self.description = str(spec.get('description', ''))
        self.frame_id = str(spec.get('frame_id', 'map'))
        self.resolution = number(spec.get('resolution', 0.5), 'world.resolution', 0.01, 10.0)
        bounds = np.asarray(spec['bounds'], dtype=np.float64).reshape(-1)
        if bounds.size != 4 or not np.all(np.isfinite(bounds)) or bounds[2] <= bounds[0] or bounds[3] <= bounds[1]:
            raise WorldError(f'world.bounds must be [x_min, y_min, x_max, y_max] with max > min, got {spec["bounds"]!r}')
        self.bounds = tuple(float(b) for b in bounds)
        self.traffic_side = str(spec.get('traffic_side', 'left'))
        if self.traffic_side not in ('left', 'right'):
            raise WorldError(f"world.traffic_side must be 'left' or 'right', got {self.traffic_side!r}")
        gt = spec.get('ground_truth') or {}
        check_keys(gt, 'world.ground_truth', [], ['region_margin', 'entrance_radius', 'entrance_merge_radius'])
        self.region_margin = number(gt.get('region_margin', 3.0), 'ground_truth.region_margin', 0.0)
        self.entrance_radius = number(gt.get('entrance_radius', 1.5), 'ground_truth.entrance_radius', 0.0, strict_min=True)
        self.entrance_merge_radius = number(gt.get('entrance_merge_radius', 2.0), 'ground_truth.entrance_merge_radius', 0.0)

        self.areas: dict[str, tuple[float, float, float, float]] = {}
        for name, box in (spec.get('areas') or {}).items():
            b = np.asarray(box, dtype=np.float64).reshape(-1)
            if b.size != 4 or b[2] <= b[0] or b[3] <= b[1]:
                raise WorldError(f'areas.{name}: expected [x_min, y_min, x_max, y_max], got {box!r}')
            self.areas[str(name)] = tuple(float(v) for v in b)

        ids: set[str] = set()
        self.roads: dict[str, Road] = {}
        if not isinstance(spec['roads'], list) or not spec['roads']:
            raise WorldError('world.roads must be a non-empty list')
        for i, item in enumerate(spec['roads']):
            where = f'roads[{i}]'
            check_keys(item, where, ['id', 'width', 'points'], ['interpolation'])
            rid = unique_id(item, where, ids)
            width = number(item['width'], f'{where}.width', 1.0, 50.0)
            pts = points_arg(item['points'], f'{where}.points', 2)
            interp = str(item.get('interpolation', 'cubic'))
            if interp not in ('cubic', 'linear'):
                raise WorldError(f"{where}.interpolation must be 'cubic' or 'linear', got {interp!r}")
            self.roads[rid] = Road(rid, width, pts, interp, DensePolyline(centreline(pts, interp), 0.05))

        self.walkways: dict[str, Walkway] = {}
        for i, item in enumerate(spec.get('walkways') or []):
            where = f'walkways[{i}]'
            check_keys(item, where, ['id', 'road', 'side'], ['from', 'to', 'offset', 'width'])
            wid = unique_id(item, where, ids)
            road = self._road(item['road'], where)
            side = str(item['side'])
            if side not in ('left', 'right'):
                raise WorldError(f"{where}.side must be 'left' or 'right', got {side!r}")
            s0 = number(item.get('from', 0.0), f'{where}.from', 0.0, road.length)
            s1 = number(item.get('to', road.length), f'{where}.to', 0.0, road.length)
            if s1 - s0 < 1.0:
                raise WorldError(f'{where}: to ({s1}) must exceed from ({s0}) by at least 1 m')
            width = number(item.get('width', 1.4), f'{where}.width', 0.5, 10.0)
            offset = number(item.get('offset', 0.8), f'{where}.offset', -20.0, road.width / 2.0)
            lateral = (road.width / 2.0 - offset) * (1.0 if side == 'left' else -1.0)
            st = np.linspace(s0, s1, max(2, int(math.ceil((s1 - s0) / 0.25)) + 1))
            p, _, n = road.curve.at(st)
            self.walkways[wid] = Walkway(wid, road.id, side, s0, s1, offset, width, p + lateral * n)

        self.crossings: dict[str, Crossing] = {}
        for i, item in enumerate(spec.get('crossings') or []):
            where = f'crossings[{i}]'
            check_keys(item, where, ['id', 'road', 'at'], ['width'])
            cid = unique_id(item, where, ids)
            road = self._road(item['road'], where)
            station = number(item['at'], f'{where}.at', 0.0, road.length)
            width = number(item.get('width', 4.0), f'{where}.width', 1.0, 20.0)
            p, t, n = road.curve.at(station)
            half = road.width / 2.0
            ends = np.vstack([p[0] - half * n[0], p[0] + half * n[0]])
            self.crossings[cid] = Crossing(cid, road.id, station, width, p[0], t[0], n[0], half, ends)

        self.buildings: dict[str, Building] = {}
        for i, item in enumerate(spec.get('buildings') or []):
            where = f'buildings[{i}]'
            check_keys(item, where, ['id', 'polygon'], ['height', 'color'])
            bid = unique_id(item, where, ids)
            poly = points_arg(item['polygon'], f'{where}.polygon', 3)
            area2 = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
            if abs(area2) < 1e-6:
                raise WorldError(f'{where}: polygon has zero area')
            if area2 < 0:
                poly = poly[::-1].copy()  # counter-clockwise
            height = number(item.get('height', 10.0), f'{where}.height', 0.5, 200.0)
            tint = zlib.crc32(bid.encode())
            color = item.get('color', [140 + tint % 60, 140 + (tint >> 8) % 50, 150 + (tint >> 16) % 40])
            if not (isinstance(color, (list, tuple)) and len(color) == 3):
                raise WorldError(f'{where}.color must be [b, g, r]')
            self.buildings[bid] = Building(bid, poly, height, tuple(int(np.clip(c, 0, 255)) for c in color))

        self._footpath_specs = []
        for i, item in enumerate(spec.get('footpaths') or []):
            where = f'footpaths[{i}]'
            check_keys(item, where, ['id', 'from', 'points'], ['width', 'weight'])
            fid = unique_id(item, where, ids)
            origin = str(item['from'])
            if origin != 'gate' and origin not in self.buildings:
                raise WorldError(f"{where}.from must be a building id or 'gate', got {origin!r}")
            pts = points_arg(item['points'], f'{where}.points', 2)
            width = number(item.get('width', 2.0), f'{where}.width', 0.5, 10.0)
            weight = number(item.get('weight', 1.0), f'{where}.weight', 0.0)
            self._footpath_specs.append((where, fid, None if origin == 'gate' else origin, pts, width, weight))

        self.clutter: list[ClutterItem] = []
        for i, item in enumerate(spec.get('clutter') or []):
            self.clutter.extend(self._parse_clutter(item, f'clutter[{i}]'))

        self.vehicle = self._parse_vehicle(spec.get('vehicle'))
        self.pedestrian_defaults: dict[str, Any] = dict(spec.get('pedestrians') or {})

        # Footpaths need the walking lines (for their connectors), so they come last.
        self.footpaths: dict[str, Footpath] = {}
        lines = self.walking_lines()
        if self._footpath_specs and not lines:
            raise WorldError('footpaths need at least one walkway or crossing to connect to')
        line_points = np.vstack([l for _, l in lines]) if lines else np.zeros((0, 2))
        tree = cKDTree(line_points) if len(line_points) else None
        for where, fid, building, pts, width, weight in self._footpath_specs:
            d, idx = tree.query(pts[-1])
            if d > 4.0:
                raise WorldError(f'{where}: its last point is {d:.2f} m from the nearest walkway or crossing '
                                 f'(at most 4 m allowed)')
            route = pts if d < 0.05 else np.vstack([pts, line_points[idx]])
            if building is not None:
                # pedestrians appear and vanish just outside the door, not on the wall itself
                step = route[1] - route[0]
                route = route.copy()
                route[0] = route[0] + step * min(0.15 / max(float(np.hypot(*step)), 1e-9), 0.5)
            entrance = self._first_road_entry(route)
            self.footpaths[fid] = Footpath(fid, building, pts, width, weight, route, entrance)

    def _road(self, rid: Any, where: str) -> Road:
        if rid not in self.roads:
            raise WorldError(f'{where}: unknown road {rid!r}; roads are {sorted(self.roads)}')
        return self.roads[rid]

    def _parse_clutter(self, item: Mapping[str, Any], where: str) -> list[ClutterItem]:
        if not isinstance(item, Mapping) or 'kind' not in item:
            raise WorldError(f'{where}: expected a mapping with a kind')
        kind = item['kind']
        if kind not in CLUTTER_DEFAULTS:
            raise WorldError(f'{where}: unknown clutter kind {kind!r}; kinds are {sorted(CLUTTER_DEFAULTS)}')
        dims = dict(CLUTTER_DEFAULTS[kind])
        check_keys(item, where, ['kind'], ['at', 'from', 'to', 'spacing', *dims])
        for key in dims:
            if key in item:
                dims[key] = number(item[key], f'{where}.{key}', None if key == 'yaw' else 0.0)
        if 'at' in item:
            if any(k in item for k in ('from', 'to', 'spacing')):
                raise WorldError(f'{where}: give either at or from/to/spacing')
            positions = points_arg(item['at'], f'{where}.at', 1)
        else:
            if not all(k in item for k in ('from', 'to', 'spacing')):
                raise WorldError(f'{where}: needs at, or from, to and spacing (a row)')
            a = points_arg(item['from'], f'{where}.from', 1)[0]
            b = points_arg(item['to'], f'{where}.to', 1)[0]
            spacing = number(item['spacing'], f'{where}.spacing', 0.1, strict_min=True)
            length = math.hypot(*(b - a))
            n = int(math.floor(length / spacing + 1e-9)) + 1
            direction = (b - a) / length if length > 0.0 else np.zeros(2)
            positions = a + np.arange(n)[:, None] * spacing * direction
        out = []
        for x, y in positions:
            out.append(ClutterItem(kind=kind, x=float(x), y=float(y), height=dims['height'],
                                   radius=dims.get('radius', 0.0), length=dims.get('length', 0.0),
                                   width=dims.get('width', 0.0), yaw=dims.get('yaw', 0.0),
                                   canopy_radius=dims.get('canopy_radius', 0.0),
                                   canopy_base=dims.get('canopy_base', 0.0)))
        return out

    def _parse_vehicle(self, item: Any) -> VehicleRoute | None:
        if item is None:
            return None
        where = 'vehicle'
        check_keys(item, where, ['route'], ['closed', 'lane_offset', 'turn_radius', 'cruise_speed',
                                             'turn_speed', 'stops'])
        wps = points_arg(item['route'], f'{where}.route', 2)
        stops = []
        for i, stop in enumerate(item.get('stops') or []):
            check_keys(stop, f'{where}.stops[{i}]', ['at'], ['duration'])
            stops.append((points_arg(stop['at'], f'{where}.stops[{i}].at', 1)[0],
                          number(stop.get('duration', 4.0), f'{where}.stops[{i}].duration', 0.0)))
        cruise = number(item.get('cruise_speed', 4.5), f'{where}.cruise_speed', 0.5, 20.0)
        turn = number(item.get('turn_speed', 2.2), f'{where}.turn_speed', 0.3, cruise)
        return VehicleRoute(wps, bool(item.get('closed', True)),
                            number(item.get('lane_offset', 1.75), f'{where}.lane_offset', -10.0, 10.0),
                            number(item.get('turn_radius', 7.0), f'{where}.turn_radius', 1.0, 100.0),
                            cruise, turn, tuple(stops))

    def _first_road_entry(self, route: np.ndarray) -> np.ndarray | None:
        """Where a polyline first crosses the road boundary from outside (m), or None."""
        dense = resample_polyline(route, 0.02)
        sd = self.signed_distance(dense)
        inside = np.flatnonzero(sd <= 0.0)
        if len(inside) == 0 or inside[0] == 0:
            return None
        k = inside[0]
        a, b = sd[k - 1], sd[k]
        f = a / (a - b) if a != b else 0.0
        return dense[k - 1] + f * (dense[k] - dense[k - 1])

    # -- validation ----------------------------------------------------------------------------
    def _validate(self) -> None:
        validate_world(self)

    # -- queries -------------------------------------------------------------------------------
    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) from points ``(n, 2)`` to the road boundary: negative on the road."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        out = np.full(len(pts), np.inf)
        for road in self.roads.values():
            np.minimum(out, road.curve.distance(pts) - road.width / 2.0, out=out)
        return out

    def signed_distance_grid(self, geometry: GridGeometry | None = None, far: float = 50.0) -> np.ndarray:
        """Signed distance (m) of every cell centre to the road boundary, ``(height, width)``.

        Exact within ``far`` m of a road (each road is evaluated only in its bounding box grown
        by ``far``); ``+inf`` further away. Cached per geometry.
        """
        g = self._geometry_or_default(geometry)
        key = (g.resolution, g.width, g.height, g.origin_x, g.origin_y, far)
        cache = self.__dict__.setdefault('_sd_cache', {})
        if key in cache:
            return cache[key]
        sd = np.full(g.shape, np.inf)
        for road in self.roads.values():
            pad = road.width / 2.0 + far
            lo = road.curve.points.min(axis=0) - pad
            hi = road.curve.points.max(axis=0) + pad
            r0, c0 = g.world_to_cell(lo[0], lo[1])
            r1, c1 = g.world_to_cell(hi[0], hi[1])
            r0, c0 = max(int(r0), 0), max(int(c0), 0)
            r1, c1 = min(int(r1), g.height - 1), min(int(c1), g.width - 1)
            if r1 < r0 or c1 < c0:
                continue
            rows, cols = np.mgrid[r0:r1 + 1, c0:c1 + 1]
            x, y = g.cell_to_world(rows.ravel(), cols.ravel())
            d = road.curve.distance(np.column_stack([x, y])).reshape(rows.shape) - road.width / 2.0
            np.minimum(sd[r0:r1 + 1, c0:c1 + 1], d, out=sd[r0:r1 + 1, c0:c1 + 1])
        sd.setflags(write=False)
        cache[key] = sd
        return sd

    def on_road(self, points: np.ndarray) -> np.ndarray:
        """Boolean ``(n,)``: points on the road surface."""
        return self.signed_distance(points) <= 0.0

    def inside_building(self, points: np.ndarray) -> np.ndarray:
        """Boolean ``(n,)``: points strictly inside any building footprint."""
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        out = np.zeros(len(pts), dtype=bool)
        for b in self.buildings.values():
            lo, hi = b.polygon.min(axis=0), b.polygon.max(axis=0)
            cand = np.flatnonzero(np.all((pts >= lo) & (pts <= hi), axis=1))
            if len(cand):
                out[cand] |= points_in_polygon(pts[cand], b.polygon)
        return out

    def walking_lines(self) -> list[tuple[str, np.ndarray]]:
        """``(id, dense line)`` of every walkway and crossing (what footpaths connect to)."""
        return [(w.id, w.line) for w in self.walkways.values()] + \
               [(c.id, c.line) for c in self.crossings.values()]

    def pedestrian_ways(self) -> list[tuple[str, str, np.ndarray, float]]:
        """``(kind, id, line (m), width (m))`` of every way pedestrians normally walk along.

        Kinds: ``walkway``, ``crossing`` (width = the crossing's width along the road) and
        ``footpath`` (its route including the connector to the walking line).
        """
        ways = [('walkway', w.id, w.line, w.width) for w in self.walkways.values()]
        ways += [('crossing', c.id, c.line, c.width) for c in self.crossings.values()]
        ways += [('footpath', f.id, f.route, f.width) for f in getattr(self, 'footpaths', {}).values()]
        return ways

    def area_of(self, x: float, y: float) -> str | None:
        """Name of the first evaluation area that contains the point, or None."""
        for name, (ax0, ay0, ax1, ay1) in self.areas.items():
            if ax0 <= x <= ax1 and ay0 <= y <= ay1:
                return name
        return None

    # -- grids -----------------------------------------------------------------------------------
    def geometry(self, resolution: float | None = None) -> GridGeometry:
        """The grid covering the world bounds (``resolution`` defaults to the world's, 0.5 m)."""
        res = self.resolution if resolution is None else float(resolution)
        x0, y0, x1, y1 = self.bounds
        return GridGeometry.from_bounds(x0, y0, x1, y1, res, self.frame_id)

    def _geometry_or_default(self, geometry: GridGeometry | None) -> GridGeometry:
        return self.geometry() if geometry is None else geometry

    def road_mask(self, geometry: GridGeometry | None = None) -> np.ndarray:
        """Boolean ``(height, width)``: cells whose centre lies on the road surface."""
        return self.signed_distance_grid(geometry, far=1.0) <= 0.0

    def road_prior(self, geometry: GridGeometry | None = None) -> np.ndarray:
        """The binary road image as int8 occupancy: road surface free (0), everything else 100."""
        mask = self.road_mask(geometry)
        return np.where(mask, OCC_FREE, OCC_OCCUPIED).astype(np.int8)

    def area_mask(self, name: str, geometry: GridGeometry | None = None) -> np.ndarray:
        """Boolean ``(height, width)``: cells inside evaluation area ``name``."""
        if name not in self.areas:
            raise KeyError(f'no area {name!r}; areas are {sorted(self.areas)}')
        g = self._geometry_or_default(geometry)
        x, y = g.cell_centres()
        ax0, ay0, ax1, ay1 = self.areas[name]
        return (x >= ax0) & (x <= ax1) & (y >= ay0) & (y <= ay1)

    def building_mask(self, geometry: GridGeometry | None = None) -> np.ndarray:
        """Boolean ``(height, width)``: cells whose centre lies inside a building."""
        g = self._geometry_or_default(geometry)
        return self.inside_building(g.cell_centres_flat()).reshape(g.shape)

    @staticmethod
    def _strip_mask(geometry: GridGeometry, line: np.ndarray, half_width: float) -> np.ndarray:
        """Cells within ``half_width`` of a polyline (see :func:`world_truth.strip_mask`)."""
        return world_truth.strip_mask(geometry, line, half_width)

    def entrance_exit_points(self) -> list[EntranceExit]:
        """Ground-truth entrances/exits of the world's ways (:func:`world_truth.entrance_exit_points`)."""
        return world_truth.entrance_exit_points(self)

    def ground_truth_layers(self, geometry: GridGeometry | None = None) -> GridMap:
        """Ground-truth semantic layers (0/1 float32) from the ways (:func:`world_truth.ground_truth_layers`)."""
        return world_truth.ground_truth_layers(self, self._geometry_or_default(geometry))

    def crossing_masks(self, geometry: GridGeometry | None = None) -> dict[str, np.ndarray]:
        """Boolean cells of each crossing by id (:func:`world_truth.crossing_masks`)."""
        return world_truth.crossing_masks(self, self._geometry_or_default(geometry))

    def road_links(self, spacing: float = 5.0) -> list[dict[str, Any]]:
        """Road links for ``road_links.yaml``: id, width and centreline control points.

        The control points are the centreline resampled every ``spacing`` m at most (both ends
        kept), so any interpolating spline through them follows the true centreline closely.
        """
        links = []
        for road in self.roads.values():
            if len(road.control_points) == 2:
                pts = road.control_points
            else:
                pts = resample_polyline(road.curve.points, spacing)
            links.append({'id': road.id, 'width': float(road.width),
                          'points': [[round(float(x), 4), round(float(y), 4)] for x, y in pts]})
        return links

    # -- sensors -----------------------------------------------------------------------------------
    def static_scene(self):
        """The static obstacles for the sensors (:class:`pedsem_ros.sim.raycast.Scene`), built once."""
        if self._scene is None:
            from .raycast import Scene
            seg_a, seg_b, seg_z, seg_mat, seg_col = [], [], [], [], []
            for b in self.buildings.values():
                a, c = polygon_edges(b.polygon)
                seg_a.append(a)
                seg_b.append(c)
                seg_z.append(np.tile([0.0, b.height], (len(a), 1)))
                seg_mat.append(np.full(len(a), Scene.BUILDING))
                seg_col.append(np.tile(b.color, (len(a), 1)))
            circles, circ_z, circ_mat, circ_col = [], [], [], []
            for item in self.clutter:
                colour = CLUTTER_COLOURS[item.kind]
                if item.is_round:
                    top = item.canopy_base if item.kind == 'tree' else item.height
                    circles.append([item.x, item.y, item.radius])
                    circ_z.append([0.0, top])
                    circ_mat.append(Scene.POLE if item.kind in ('pole', 'bollard') else
                                    Scene.TRUNK if item.kind == 'tree' else Scene.CLUTTER)
                    circ_col.append(colour)
                    if item.kind == 'tree':
                        circles.append([item.x, item.y, item.canopy_radius])
                        circ_z.append([item.canopy_base, item.height])
                        circ_mat.append(Scene.FOLIAGE)
                        circ_col.append((50, 120, 60))
                else:
                    corners = item.box_corners()
                    a, c = polygon_edges(corners)
                    seg_a.append(a)
                    seg_b.append(c)
                    seg_z.append(np.tile([0.0 if item.kind != 'parked_vehicle' else 0.25, item.height], (4, 1)))
                    mat = Scene.VEHICLE if item.kind == 'parked_vehicle' else \
                        Scene.FOLIAGE if item.kind == 'hedge' else Scene.CLUTTER
                    seg_mat.append(np.full(4, mat))
                    seg_col.append(np.tile(colour, (4, 1)))
            cat = (lambda parts, shape: np.concatenate(parts) if parts else np.zeros(shape))
            self._scene = Scene(
                segments=np.hstack([cat(seg_a, (0, 2)), cat(seg_b, (0, 2))]),
                segment_z=cat(seg_z, (0, 2)), segment_material=cat(seg_mat, (0,)).astype(np.int16),
                segment_color=cat(seg_col, (0, 3)).astype(np.uint8),
                circles=np.asarray(circles, dtype=np.float64).reshape(-1, 3),
                circle_z=np.asarray(circ_z, dtype=np.float64).reshape(-1, 2),
                circle_material=np.asarray(circ_mat, dtype=np.int16).reshape(-1),
                circle_color=np.asarray(circ_col, dtype=np.uint8).reshape(-1, 3))
        return self._scene

    # -- files ---------------------------------------------------------------------------------------
    def write_prior(self, directory: str | os.PathLike, geometry: GridGeometry | None = None) -> dict[str, Path]:
        """Write ``road_map.yaml`` + ``road_map.pgm`` and ``road_links.yaml`` into ``directory``."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        g = self._geometry_or_default(geometry)
        map_yaml = save_map_server(directory / 'road_map.yaml', self.road_prior(g), g, mode='trinary')
        links_yaml = directory / 'road_links.yaml'
        links_yaml.write_text(yaml.safe_dump({'frame_id': self.frame_id, 'links': self.road_links()},
                                             sort_keys=False, default_flow_style=None))
        return {'road_map': map_yaml, 'road_links': links_yaml}

    def write_ground_truth(self, directory: str | os.PathLike, geometry: GridGeometry | None = None) -> dict[str, Path]:
        """Write the world, the layers (npz + one map_server pair each) and the entrance/exit points."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        g = self._geometry_or_default(geometry)
        grid = self.ground_truth_layers(g)
        out = {'world': directory / 'world.yaml', 'layers': grid.save_npz(directory / 'layers.npz')}
        out['world'].write_text(yaml.safe_dump(self.spec, sort_keys=False, default_flow_style=None))
        for name in GROUND_TRUTH_LAYERS:
            occ = np.where(grid[name] > 0.5, OCC_OCCUPIED, OCC_FREE).astype(np.int8)
            out[name] = save_map_server(directory / f'{name}.yaml', occ, g, mode='trinary')
        eps = directory / 'entrance_exit_points.yaml'
        eps.write_text(yaml.safe_dump([e.as_dict() for e in self.entrance_exit_points()], sort_keys=False))
        out['entrance_exit_points'] = eps
        return out


# ---- loading -------------------------------------------------------------------------------------------
def _world_dirs() -> list[Path]:
    dirs = [Path(__file__).resolve().parents[2] / 'config' / 'worlds']
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            dirs.append(Path(prefix) / 'share' / 'pedsem_ros' / 'config' / 'worlds')
    return dirs


def list_worlds() -> list[str]:
    """Names of the bundled worlds (``config/worlds/*.yaml``)."""
    names: set[str] = set()
    for d in _world_dirs():
        if d.is_dir():
            names.update(p.stem for p in d.glob('*.yaml'))
    return sorted(names)


def world_path(name_or_path: str | os.PathLike) -> Path:
    """A world file path, or the bundled world of that name (``campus`` -> config/worlds/campus.yaml)."""
    path = Path(name_or_path)
    if path.suffix in ('.yaml', '.yml') or path.exists():
        if not path.exists():
            raise WorldError(f'world file {path} does not exist')
        return path
    for d in _world_dirs():
        candidate = d / f'{path.name}.yaml'
        if candidate.exists():
            return candidate
    raise WorldError(f'no world named {str(name_or_path)!r}; bundled worlds: {list_worlds()}')


def load_world(name_or_path: str | os.PathLike) -> World:
    """Load and validate a world file (or a bundled world by name, e.g. ``'campus'``)."""
    path = world_path(name_or_path)
    try:
        text = path.read_text()
    except OSError as err:
        raise WorldError(f'cannot read world file {path}: {err}') from err
    return World.from_yaml_text(text, source=str(path))
