"""Ground truth from a world's ways: the semantic layers and entrance/exit points of docs/simulator.md.

These are the *designed* truths (what the world file says pedestrians use): walkway strips,
crossing rectangles, footpath strips and the points where footpaths and crossings meet the road
boundary. What simulated pedestrians actually walk is in :mod:`pedsem_ros.sim.walked_truth`.
No ROS imports here.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from ..core.grid import GridGeometry, GridMap
from .geom2d import DensePolyline
from .world_schema import EntranceExit

if TYPE_CHECKING:
    from .world import World

__all__ = ['GROUND_TRUTH_LAYERS', 'strip_mask', 'entrance_exit_points', 'ground_truth_layers', 'crossing_masks']

#: Layer names of :func:`ground_truth_layers`, in file order.
GROUND_TRUTH_LAYERS = ('road', 'path', 'entrance_exit', 'crossing', 'sidewalk')


def strip_mask(geometry: GridGeometry, line: np.ndarray, half_width: float) -> np.ndarray:
    """Cells whose centre lies within ``half_width`` m of a polyline (only its bounding box is queried)."""
    mask = np.zeros(geometry.shape, dtype=bool)
    lo = line.min(axis=0) - half_width - geometry.resolution
    hi = line.max(axis=0) + half_width + geometry.resolution
    r0, c0 = geometry.world_to_cell(lo[0], lo[1])
    r1, c1 = geometry.world_to_cell(hi[0], hi[1])
    r0, c0 = max(int(r0), 0), max(int(c0), 0)
    r1, c1 = min(int(r1), geometry.height - 1), min(int(c1), geometry.width - 1)
    if r1 < r0 or c1 < c0:
        return mask
    rows, cols = np.mgrid[r0:r1 + 1, c0:c1 + 1]
    x, y = geometry.cell_to_world(rows.ravel(), cols.ravel())
    d = DensePolyline(line, 0.05).distance(np.column_stack([x, y]))
    mask[rows.ravel(), cols.ravel()] = d <= half_width
    return mask


def entrance_exit_points(world: World) -> list[EntranceExit]:
    """Designed entrances/exits: where the world's ways cross the road boundary (m, map).

    Both ends of every crossing, and the point where each footpath (with its connector to the
    walking line) enters the road. A footpath entrance within ``entrance_merge_radius`` of a
    crossing end or of an earlier entrance is the same entrance/exit and is merged.
    """
    points: list[tuple[np.ndarray, str]] = []
    for c in world.crossings.values():
        points.append((c.ends[0], f'crossing:{c.id}:right'))
        points.append((c.ends[1], f'crossing:{c.id}:left'))
    for f in world.footpaths.values():
        if f.entrance is None:
            continue
        if points and min(np.hypot(*(p - f.entrance)) for p, _ in points) <= world.entrance_merge_radius:
            continue
        points.append((f.entrance, f'footpath:{f.id}'))
    return [EntranceExit(f'ee_{i:02d}', float(p[0]), float(p[1]), source, world.area_of(p[0], p[1]))
            for i, (p, source) in enumerate(points)]


def crossing_masks(world: World, geometry: GridGeometry) -> dict[str, np.ndarray]:
    """Boolean ``(height, width)`` cells of each crossing (inside its rectangle and on the road), by id."""
    centres = geometry.cell_centres_flat()
    road = world.signed_distance_grid(geometry, far=1.0) <= 0.0
    return {c.id: c.contains(centres).reshape(geometry.shape) & road for c in world.crossings.values()}


def ground_truth_layers(world: World, geometry: GridGeometry) -> GridMap:
    """Designed ground-truth layers (0/1 float32) on ``geometry``.

    * ``road``: cell centre on the road surface (the road prior).
    * ``sidewalk``: within a walkway strip, i.e. where pedestrians walk alongside the road near
      its boundary (walking margins inside the road, sidewalks just outside it).
    * ``crossing``: inside a crossing's rectangle and on the road, spanning it edge to edge.
    * ``path``: where pedestrians walk in the road region (the road surface plus
      ``region_margin``): walkway strips, crossings and footpath strips.
    * ``entrance_exit``: path cells within ``entrance_radius`` of an entrance/exit point.
    """
    g = geometry
    centres = g.cell_centres_flat()
    sd = world.signed_distance_grid(g, far=world.region_margin + 1.0)
    road = sd <= 0.0
    region = sd <= world.region_margin
    sidewalk = np.zeros(g.shape, dtype=bool)
    for w in world.walkways.values():
        sidewalk |= strip_mask(g, w.line, w.width / 2.0)
    sidewalk &= region
    crossing = np.zeros(g.shape, dtype=bool)
    for mask in crossing_masks(world, g).values():
        crossing |= mask
    footpath = np.zeros(g.shape, dtype=bool)
    for f in world.footpaths.values():
        footpath |= strip_mask(g, f.route, f.width / 2.0)
    path = (sidewalk | crossing | footpath) & region
    ee = np.zeros(g.shape, dtype=bool)
    eps = entrance_exit_points(world)
    if eps:
        tree = cKDTree(np.array([[e.x, e.y] for e in eps]))
        d, _ = tree.query(centres)
        ee = (d.reshape(g.shape) <= world.entrance_radius) & path
    layers = {'road': road, 'path': path, 'entrance_exit': ee, 'crossing': crossing, 'sidewalk': sidewalk}
    return GridMap(g, {name: layers[name].astype(np.float32) for name in GROUND_TRUTH_LAYERS})
