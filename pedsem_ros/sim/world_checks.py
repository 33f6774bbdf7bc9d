"""Validation of a world: the consistency rules of docs/simulator.md ("Validation").

Each rule raises :class:`~pedsem_ros.sim.world_schema.WorldError` with one line that names the
item, the rule and, for the route and crossing rules, the world file and the position.
No ROS imports here.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from .geom2d import DensePolyline, point_segment_distance, points_in_polygon, polygon_edges, resample_polyline
from .world_schema import WorldError

if TYPE_CHECKING:
    from .world import World

__all__ = ['validate_world', 'check_route_legs', 'check_crossings_connected']


def validate_world(world: World) -> None:
    """Every consistency rule of docs/simulator.md ("Validation"); raises :class:`WorldError`."""
    x0, y0, x1, y1 = world.bounds
    for b in world.buildings.values():
        if np.any(b.polygon[:, 0] < x0) or np.any(b.polygon[:, 0] > x1) or \
                np.any(b.polygon[:, 1] < y0) or np.any(b.polygon[:, 1] > y1):
            raise WorldError(f'building {b.id}: polygon leaves the world bounds {world.bounds}')
        edge_pts = np.vstack([resample_polyline(np.vstack([a, c]), 0.25) for a, c in zip(*polygon_edges(b.polygon))])
        sd = world.signed_distance(edge_pts)
        if np.min(sd) < 0.5:
            raise WorldError(f'building {b.id}: comes within {np.min(sd):.2f} m of the road surface '
                             f'(0.5 m clearance required)')
    for kind, way_id, line, _width in world.pedestrian_ways():
        if np.any((line[:, 0] <= x0) | (line[:, 0] >= x1) | (line[:, 1] <= y0) | (line[:, 1] >= y1)):
            raise WorldError(f'{kind} {way_id} leaves the world bounds {world.bounds}')
    # Ways must not pass through buildings (pedestrians never walk through buildings).
    for kind, way_id, line, _width in world.pedestrian_ways():
        dense = resample_polyline(line, 0.1)
        if kind == 'footpath':
            fp = world.footpaths[way_id]
            if fp.building is not None:
                poly = world.buildings[fp.building].polygon
                a, c = polygon_edges(poly)
                door_d = float(np.min(point_segment_distance(fp.points[:1], a, c)))
                if door_d > 0.5:
                    raise WorldError(f'footpath {way_id}: its first point (the door) is {door_d:.2f} m '
                                     f'from building {fp.building} (at most 0.5 m)')
                # the door may lie on the wall itself: only samples beyond 0.25 m must be outside
                dense = dense[np.hypot(*(dense - fp.points[0]).T) > 0.25]
            sd_end = float(world.signed_distance(fp.points[-1:])[0])
            if sd_end > 0.5:
                raise WorldError(f'footpath {way_id}: ends {sd_end:.2f} m outside the road (at most 0.5 m)')
        for b in world.buildings.values():
            inside = points_in_polygon(dense, b.polygon)
            if np.any(inside):
                raise WorldError(f'{kind} {way_id} passes through building {b.id} near '
                                 f'{dense[np.argmax(inside)].round(2).tolist()}')
    # Clutter stays off the road surface, off every walking strip and out of buildings.
    if world.clutter:
        outlines = [c.outline() for c in world.clutter]
        owner = np.concatenate([np.full(len(o), i) for i, o in enumerate(outlines)])
        pts = np.vstack(outlines)
        sd = world.signed_distance(pts)
        if np.min(sd) < 0.05:
            c = world.clutter[owner[int(np.argmin(sd))]]
            raise WorldError(f'clutter {c.kind} at ({c.x}, {c.y}) stands on the road surface '
                             f'({np.min(sd):.2f} m from its edge, 0.05 m clearance required)')
        for kind, way_id, line, width in world.pedestrian_ways():
            d = DensePolyline(line, 0.05).distance(pts)
            if np.min(d) < width / 2.0:
                c = world.clutter[owner[int(np.argmin(d))]]
                raise WorldError(f'clutter {c.kind} at ({c.x}, {c.y}) stands on {kind} {way_id}')
        inside = world.inside_building(pts)
        if np.any(inside):
            c = world.clutter[owner[int(np.argmax(inside))]]
            raise WorldError(f'clutter {c.kind} at ({c.x}, {c.y}) overlaps a building')
    if world.vehicle is not None:
        sd = world.signed_distance(world.vehicle.waypoints)
        if np.max(sd) > 0.0:
            k = int(np.argmax(sd))
            raise WorldError(f'vehicle.route: waypoint {world.vehicle.waypoints[k].tolist()} is off the road')
        for at, _ in world.vehicle.stops:
            if world.signed_distance(at[None])[0] > 0.0:
                raise WorldError(f'vehicle.stops: {at.tolist()} is off the road')
        check_route_legs(world)
    check_crossings_connected(world)

def _where(world: World) -> str:
    """The world file (or the world's name) for error messages."""
    return world.source or f'world {world.name!r}'

def check_route_legs(world: World) -> None:
    """Every leg of the vehicle route, and the lane the vehicle drives, stay on the road surface.

    A leg is the straight line between consecutive waypoints (sampled every 0.25 m, so a leg
    that cuts across the inside of a curve is caught between its waypoints); the lane is the
    path the vehicle actually drives (corners rounded, offset to the traffic side).
    """
    wps = world.vehicle.waypoints
    pts = np.vstack([wps, wps[:1]]) if world.vehicle.closed else wps
    for i in range(len(pts) - 1):
        leg = resample_polyline(pts[i:i + 2], 0.25)
        sd = world.signed_distance(leg)
        if np.max(sd) > 0.0:
            k = int(np.argmax(sd))
            raise WorldError(f'{_where(world)}: vehicle.route leg {i} ({pts[i].tolist()} -> {pts[i + 1].tolist()}) '
                             f'leaves the road surface at {leg[k].round(2).tolist()} ({sd[k]:.2f} m off)')
    from .vehicle import plan_path  # vehicle.py builds on this module
    lane, _, _ = plan_path(world, spacing=0.25)
    sd = world.signed_distance(lane)
    if np.max(sd) > 0.0:
        k = int(np.argmax(sd))
        raise WorldError(f'{_where(world)}: vehicle.route: the driven lane (lane_offset {world.vehicle.lane_offset} m) '
                         f'leaves the road surface at {lane[k].round(2).tolist()} ({sd[k]:.2f} m off)')

def check_crossings_connected(world: World) -> None:
    """Both ends of every crossing reach a walkway or footpath (pedestrians can get on and off it).

    An end is connected when a walkway line or footpath route passes within the walking
    network's link radius (:attr:`PedestrianNetwork.LINK_RADIUS`, 1.3 m) of the crossing's
    walking line on that half of the road, as the network would join them.
    """
    from .pedestrians import PedestrianNetwork  # pedestrians.py builds on this module
    others = [w.line for w in world.walkways.values()] + [f.route for f in world.footpaths.values()]
    tree = cKDTree(np.vstack(others)) if others else None
    for c in world.crossings.values():
        line = c.line
        along = (line - c.ends[0]) @ c.across
        for name, half, end in (('right', along <= c.half_span, c.ends[0]), ('left', along >= c.half_span, c.ends[1])):
            gap = float(np.min(tree.query(line[half])[0])) if tree is not None and np.any(half) else np.inf
            if gap > PedestrianNetwork.LINK_RADIUS:
                raise WorldError(f'{_where(world)}: crossing {c.id}: its {name} end at {end.round(2).tolist()} '
                                 f'is connected to nothing (no walkway or footpath within '
                                 f'{PedestrianNetwork.LINK_RADIUS} m)')
