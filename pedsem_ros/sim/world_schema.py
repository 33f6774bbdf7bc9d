"""The world schema: the items of a world file and the YAML parsing helpers (no ROS, no grids).

Each dataclass is one validated item of ``config/worlds/*.yaml`` (docs/simulator.md), in metres
and radians in ``map``. :class:`pedsem_ros.sim.world.World` builds them; :class:`WorldError`
names the item and the rule that a malformed file breaks.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from .geom2d import DensePolyline, resample_polyline

__all__ = [
    'WorldError', 'Road', 'Walkway', 'Crossing', 'Building', 'Footpath', 'ClutterItem', 'VehicleRoute',
    'EntranceExit', 'CLUTTER_DEFAULTS', 'CLUTTER_COLOURS',
]

#: Default dimensions of each clutter kind (m). Round kinds have ``radius``; boxes ``length``/``width``.
CLUTTER_DEFAULTS: dict[str, dict[str, float]] = {
    'pole': {'radius': 0.06, 'height': 4.0},
    'bollard': {'radius': 0.10, 'height': 0.9},
    'tree': {'radius': 0.18, 'height': 7.0, 'canopy_radius': 2.2, 'canopy_base': 2.4},
    'bin': {'radius': 0.30, 'height': 1.0},
    'bench': {'length': 1.8, 'width': 0.5, 'height': 0.8, 'yaw': 0.0},
    'hedge': {'length': 4.0, 'width': 0.8, 'height': 1.1, 'yaw': 0.0},
    'parked_vehicle': {'length': 4.4, 'width': 1.8, 'height': 1.5, 'yaw': 0.0},
}
_ROUND_KINDS = ('pole', 'bollard', 'tree', 'bin')

CLUTTER_COLOURS = {  # BGR for the camera
    'pole': (90, 90, 95), 'bollard': (60, 140, 200), 'tree': (40, 70, 100), 'bin': (40, 110, 40),
    'bench': (50, 90, 140), 'hedge': (40, 110, 50), 'parked_vehicle': (160, 60, 40),
}


class WorldError(ValueError):
    """A world description is malformed or inconsistent (the message names the item and the rule)."""


# ---- world items ---------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True, eq=False)
class Road:
    """A road link: centreline through control points (m, map) and a constant width (m)."""

    id: str
    width: float
    control_points: np.ndarray
    interpolation: str
    curve: DensePolyline

    @property
    def length(self) -> float:
        return self.curve.length


@dataclasses.dataclass(frozen=True, eq=False)
class Walkway:
    """A strip alongside a road where pedestrians walk (a walking margin inside it, or a sidewalk).

    ``line`` is the walking line (dense, m, map); the strip is every point within ``width / 2``.
    """

    id: str
    road: str
    side: str
    station_from: float
    station_to: float
    offset: float
    width: float
    line: np.ndarray


@dataclasses.dataclass(frozen=True, eq=False)
class Crossing:
    """A pedestrian crossing spanning a road at ``station`` (m along the centreline)."""

    id: str
    road: str
    station: float
    width: float
    centre: np.ndarray
    along: np.ndarray    # unit vector along the road
    across: np.ndarray   # unit vector across the road (left normal)
    half_span: float     # half the road width, m
    ends: np.ndarray     # (2, 2): the right end and the left end, on the road boundary

    @property
    def line(self) -> np.ndarray:
        """The walking line from one end to the other (dense, m)."""
        return resample_polyline(self.ends, 0.5)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean ``(n,)``: points inside the crossing's rectangle."""
        rel = np.asarray(points, dtype=np.float64).reshape(-1, 2) - self.centre
        return ((np.abs(rel @ self.along) <= self.width / 2.0)
                & (np.abs(rel @ self.across) <= self.half_span))


@dataclasses.dataclass(frozen=True, eq=False)
class Building:
    """A building footprint polygon (m, map) of a given height (m)."""

    id: str
    polygon: np.ndarray
    height: float
    color: tuple[int, int, int]


@dataclasses.dataclass(frozen=True, eq=False)
class Footpath:
    """A footpath from a building door (or a gate) to the road.

    ``route`` is the footpath followed by the connector to the nearest walking line; ``entrance``
    is where it crosses the road boundary (``None`` if it joins a walkway outside the road).
    """

    id: str
    building: str | None
    points: np.ndarray
    width: float
    weight: float
    route: np.ndarray
    entrance: np.ndarray | None


@dataclasses.dataclass(frozen=True)
class ClutterItem:
    """A static object beside the road (kinds in :data:`CLUTTER_DEFAULTS`), m and rad in map."""

    kind: str
    x: float
    y: float
    height: float
    radius: float = 0.0
    length: float = 0.0
    width: float = 0.0
    yaw: float = 0.0
    canopy_radius: float = 0.0
    canopy_base: float = 0.0

    @property
    def is_round(self) -> bool:
        return self.kind in _ROUND_KINDS

    @property
    def footprint_radius(self) -> float:
        """Radius of a circle that holds the footprint at ground level, m."""
        return self.radius if self.is_round else 0.5 * math.hypot(self.length, self.width)

    def outline(self) -> np.ndarray:
        """Points on the footprint's outline (m, map), for clearance checks."""
        if self.is_round:
            a = np.linspace(0.0, 2.0 * np.pi, 16, endpoint=False)
            return np.column_stack([self.x + self.radius * np.cos(a), self.y + self.radius * np.sin(a)])
        corners = self.box_corners()
        edges = zip(corners, np.roll(corners, -1, axis=0))
        return np.vstack([resample_polyline(np.vstack([p, q]), 0.25) for p, q in edges])

    def box_corners(self) -> np.ndarray:
        """Footprint corners ``(4, 2)`` of a box item, counter-clockwise."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        hl, hw = self.length / 2.0, self.width / 2.0
        local = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
        return local @ np.array([[c, s], [-s, c]]) + np.array([self.x, self.y])


@dataclasses.dataclass(frozen=True, eq=False)
class VehicleRoute:
    """The vehicle's route: waypoints on road centrelines (m, map), driven in order (a loop if closed)."""

    waypoints: np.ndarray
    closed: bool
    lane_offset: float
    turn_radius: float
    cruise_speed: float
    turn_speed: float
    stops: tuple[tuple[np.ndarray, float], ...]


@dataclasses.dataclass(frozen=True)
class EntranceExit:
    """A ground-truth entrance/exit point on the road boundary (m, map)."""

    id: str
    x: float
    y: float
    source: str
    area: str | None

    def as_dict(self) -> dict[str, Any]:
        return {'id': self.id, 'x': round(float(self.x), 4), 'y': round(float(self.y), 4),
                'source': self.source, 'area': self.area}


# ---- YAML parsing helpers ----------------------------------------------------------------------------
def check_keys(item: Mapping[str, Any], where: str, required: Sequence[str], optional: Sequence[str]) -> None:
    if not isinstance(item, Mapping):
        raise WorldError(f'{where}: expected a mapping, got {type(item).__name__}')
    missing = [k for k in required if k not in item]
    if missing:
        raise WorldError(f'{where}: missing key(s) {missing}')
    unknown = sorted(set(item) - set(required) - set(optional))
    if unknown:
        raise WorldError(f'{where}: unknown key(s) {unknown}; allowed: {sorted(set(required) | set(optional))}')


def number(value: Any, where: str, minimum: float | None = None, maximum: float | None = None,
            strict_min: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise WorldError(f'{where}: expected a number, got {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise WorldError(f'{where}: must be finite, got {value}')
    if minimum is not None and (value < minimum or (strict_min and value <= minimum)):
        raise WorldError(f'{where}: must be {">" if strict_min else ">="} {minimum}, got {value}')
    if maximum is not None and value > maximum:
        raise WorldError(f'{where}: must be <= {maximum}, got {value}')
    return value


def points_arg(value: Any, where: str, min_points: int = 1) -> np.ndarray:
    try:
        pts = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise WorldError(f'{where}: expected a list of [x, y] points: {err}') from err
    if pts.ndim == 1 and pts.size == 2 and min_points == 1:
        pts = pts.reshape(1, 2)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < min_points:
        raise WorldError(f'{where}: expected at least {min_points} [x, y] point(s), got {value!r}')
    if not np.all(np.isfinite(pts)):
        raise WorldError(f'{where}: points must be finite')
    return pts


def unique_id(item: Mapping[str, Any], where: str, seen: set[str]) -> str:
    ident = item.get('id')
    if not isinstance(ident, str) or not ident:
        raise WorldError(f'{where}: id must be a non-empty string, got {ident!r}')
    if ident in seen:
        raise WorldError(f'{where}: duplicate id {ident!r}')
    seen.add(ident)
    return ident


def centreline(points: np.ndarray, interpolation: str) -> np.ndarray:
    """Dense centreline through control points: straight pieces or an interpolating cubic spline."""
    if interpolation == 'linear' or len(points) == 2:
        return resample_polyline(points, 0.05)
    steps = np.hypot(*np.diff(points, axis=0).T)
    if np.any(steps <= 1e-6):
        raise WorldError('road control points must be distinct')
    u = np.concatenate([[0.0], np.cumsum(steps)])
    spline = CubicSpline(u, points, bc_type='natural')
    dense = spline(np.linspace(0.0, u[-1], max(2, int(u[-1] / 0.05) + 1)))
    return resample_polyline(dense, 0.05)
