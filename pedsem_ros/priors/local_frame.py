"""A local metric map frame on the WGS84 ellipsoid, centred at a chosen origin.

The projection is azimuthal equidistant (``+proj=aeqd``, pyproj/PROJ) centred at the origin:
distances and bearings from the origin are exact, and within a few kilometres of it every
distance is right to far better than a grid cell. ``heading_deg`` is the yaw of the map frame in
ENU: the map's +x axis points ``heading_deg`` degrees counter-clockwise from east (0: x east,
y north, as REP 103 asks of a map frame).
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pyproj

__all__ = ['LocalFrame', 'LocalFrameError']


class LocalFrameError(ValueError):
    """The origin or heading of a local frame is invalid."""


@dataclasses.dataclass(frozen=True)
class LocalFrame:
    """Longitude/latitude (deg, WGS84) <-> map ``x, y`` (m) around ``(lat0, lon0)``."""

    lat0: float
    lon0: float
    heading_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lat0) and -90.0 < self.lat0 < 90.0):
            raise LocalFrameError(f'origin latitude must be in (-90, 90) degrees, got {self.lat0!r}')
        if not (math.isfinite(self.lon0) and -180.0 <= self.lon0 <= 180.0):
            raise LocalFrameError(f'origin longitude must be in [-180, 180] degrees, got {self.lon0!r}')
        if not math.isfinite(self.heading_deg):
            raise LocalFrameError(f'heading must be a finite number of degrees, got {self.heading_deg!r}')
        crs = pyproj.CRS.from_proj4(f'+proj=aeqd +lat_0={self.lat0!r} +lon_0={self.lon0!r} '
                                    '+x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs')
        object.__setattr__(self, '_forward', pyproj.Transformer.from_crs('EPSG:4326', crs, always_xy=True))

    def to_map(self, lon: np.ndarray, lat: np.ndarray) -> np.ndarray:
        """(n, 2) map ``x, y`` (m) of longitudes and latitudes (deg)."""
        east, north = self._forward.transform(np.asarray(lon, dtype=np.float64), np.asarray(lat, dtype=np.float64))
        east, north = np.atleast_1d(east), np.atleast_1d(north)
        if not (np.all(np.isfinite(east)) and np.all(np.isfinite(north))):
            raise LocalFrameError('some coordinates cannot be projected (are longitude and latitude swapped?)')
        yaw = math.radians(self.heading_deg)
        cos, sin = math.cos(yaw), math.sin(yaw)
        # A point's map coordinates are its ENU offset rotated by -yaw.
        return np.column_stack([cos * east + sin * north, -sin * east + cos * north])
