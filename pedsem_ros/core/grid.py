"""Multi-layer grid map: the paper's cell ``m_ij`` (Section II-A) with metric, activity and semantic layers.

Conventions (shared with ``nav_msgs/OccupancyGrid``):

* The grid is axis-aligned in its frame (``map`` by default). ``origin_x, origin_y`` is the
  position in metres of the outer corner of cell (row 0, col 0), i.e. the cell with the lowest x
  and y. ``resolution`` is the cell edge in metres.
* Arrays are indexed ``[row, col]`` with ``row`` along +y (``height`` rows) and ``col`` along +x
  (``width`` columns), stored row-major, so ``array.ravel()`` is exactly ``OccupancyGrid.data``'s
  order. The paper's ``m_ij`` (i along the width, j along the height) is ``array[j, i]``.
* Layers are float32 arrays of shape ``(height, width)``. NaN means "no value" where a layer
  allows it.

This module has no ROS dependency; ``pedsem_ros.conversions.occupancy`` turns grids into messages.
"""
from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Iterator, Mapping
from pathlib import Path

import numpy as np
import numpy.typing as npt
import yaml

from .arrays import BoolArray, Float32Array, FloatArray, Int8Array, IntArray, UInt8Array

__all__ = [
    'GridGeometry', 'GridMap', 'MapFileError',
    'OCC_UNKNOWN', 'OCC_FREE', 'OCC_OCCUPIED',
    'save_map_server', 'load_map_server', 'probability_to_occupancy',
]

OCC_UNKNOWN = -1
OCC_FREE = 0
OCC_OCCUPIED = 100


class MapFileError(ValueError):
    """A map file (PGM/YAML/npz) is missing, malformed or inconsistent."""


@dataclasses.dataclass(frozen=True)
class GridGeometry:
    """Geometry shared by every layer of a grid map (metres, in ``frame_id``)."""

    resolution: float
    width: int
    height: int
    origin_x: float = 0.0
    origin_y: float = 0.0
    frame_id: str = 'map'

    def __post_init__(self) -> None:
        if not (math.isfinite(self.resolution) and self.resolution > 0.0):
            raise ValueError(f'grid resolution must be a positive finite number, got {self.resolution!r}')
        if int(self.width) != self.width or int(self.height) != self.height or self.width < 1 or self.height < 1:
            raise ValueError(f'grid size must be positive integers, got {self.width!r} x {self.height!r}')
        if not (math.isfinite(self.origin_x) and math.isfinite(self.origin_y)):
            raise ValueError('grid origin must be finite')
        object.__setattr__(self, 'width', int(self.width))
        object.__setattr__(self, 'height', int(self.height))
        object.__setattr__(self, 'resolution', float(self.resolution))
        object.__setattr__(self, 'origin_x', float(self.origin_x))
        object.__setattr__(self, 'origin_y', float(self.origin_y))

    @classmethod
    def from_bounds(cls, x_min: float, y_min: float, x_max: float, y_max: float,
                    resolution: float, frame_id: str = 'map') -> GridGeometry:
        """Smallest grid with origin ``(x_min, y_min)`` that covers the box up to ``(x_max, y_max)``."""
        width = max(1, int(math.ceil((x_max - x_min) / resolution - 1e-9)))
        height = max(1, int(math.ceil((y_max - y_min) / resolution - 1e-9)))
        return cls(resolution, width, height, x_min, y_min, frame_id)

    @property
    def shape(self) -> tuple[int, int]:
        """Array shape ``(height, width)``."""
        return (self.height, self.width)

    @property
    def size(self) -> int:
        return self.width * self.height

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` of the covered area in metres."""
        return (self.origin_x, self.origin_y,
                self.origin_x + self.width * self.resolution,
                self.origin_y + self.height * self.resolution)

    def world_to_cell(self, x: npt.ArrayLike, y: npt.ArrayLike) -> tuple[IntArray, IntArray]:
        """Metres -> integer ``(row, col)`` of the containing cell (may lie outside the grid)."""
        col = np.floor((np.asarray(x, dtype=np.float64) - self.origin_x) / self.resolution).astype(np.int64)
        row = np.floor((np.asarray(y, dtype=np.float64) - self.origin_y) / self.resolution).astype(np.int64)
        return row, col

    def cell_to_world(self, row: npt.ArrayLike, col: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Integer ``(row, col)`` -> metres of the cell centre."""
        x = self.origin_x + (np.asarray(col, dtype=np.float64) + 0.5) * self.resolution
        y = self.origin_y + (np.asarray(row, dtype=np.float64) + 0.5) * self.resolution
        return x, y

    def in_bounds(self, row: npt.ArrayLike, col: npt.ArrayLike) -> BoolArray:
        """Boolean mask of the ``(row, col)`` pairs that lie inside the grid."""
        rows = np.asarray(row)
        cols = np.asarray(col)
        inside: BoolArray = (rows >= 0) & (rows < self.height) & (cols >= 0) & (cols < self.width)
        return inside

    def cell_centres(self) -> tuple[FloatArray, FloatArray]:
        """Cell-centre coordinates ``(X, Y)``, each of shape ``(height, width)``, metres."""
        xs = self.origin_x + (np.arange(self.width) + 0.5) * self.resolution
        ys = self.origin_y + (np.arange(self.height) + 0.5) * self.resolution
        x, y = np.meshgrid(xs, ys)
        return x, y

    def cell_centres_flat(self, start: int = 0, stop: int | None = None) -> FloatArray:
        """Centres of the cells with flat (row-major) index in ``[start, stop)`` as ``(n, 2)``."""
        stop = self.size if stop is None else min(stop, self.size)
        flat = np.arange(start, stop)
        x, y = self.cell_to_world(flat // self.width, flat % self.width)
        return np.column_stack([x, y])

    def same_as(self, other: GridGeometry, tol: float = 1e-6) -> bool:
        """Same size and frame, and origin/resolution equal within ``tol`` metres."""
        return (self.width == other.width and self.height == other.height
                and self.frame_id == other.frame_id
                and abs(self.resolution - other.resolution) <= tol
                and abs(self.origin_x - other.origin_x) <= tol
                and abs(self.origin_y - other.origin_y) <= tol)


class GridMap:
    """Named float32 layers sharing one :class:`GridGeometry`.

    >>> g = GridMap(GridGeometry(0.5, 4, 3))
    >>> g.add_layer('speed_mean', fill=0.0).shape
    (3, 4)
    """

    def __init__(self, geometry: GridGeometry, layers: Mapping[str, npt.ArrayLike] | None = None) -> None:
        self.geometry = geometry
        self._layers: dict[str, Float32Array] = {}
        for name, values in (layers or {}).items():
            self[name] = values

    def add_layer(self, name: str, fill: float = np.nan) -> Float32Array:
        """Create (or reset) layer ``name`` filled with ``fill`` and return it."""
        self._layers[name] = np.full(self.geometry.shape, fill, dtype=np.float32)
        return self._layers[name]

    def __setitem__(self, name: str, values: npt.ArrayLike) -> None:
        if not name or not isinstance(name, str):
            raise ValueError(f'layer name must be a non-empty string, got {name!r}')
        array = np.asarray(values)
        if array.shape != self.geometry.shape:
            raise ValueError(f'layer {name!r} has shape {array.shape}, grid is {self.geometry.shape}')
        self._layers[name] = np.ascontiguousarray(array, dtype=np.float32)

    def __getitem__(self, name: str) -> Float32Array:
        try:
            return self._layers[name]
        except KeyError:
            raise KeyError(f'no layer {name!r}; layers are {sorted(self._layers)}') from None

    def __contains__(self, name: object) -> bool:
        return name in self._layers

    def __iter__(self) -> Iterator[str]:
        return iter(self._layers)

    def __len__(self) -> int:
        return len(self._layers)

    @property
    def layer_names(self) -> list[str]:
        return list(self._layers)

    def sample(self, name: str, x: npt.ArrayLike, y: npt.ArrayLike, fill: float = np.nan) -> Float32Array:
        """Values of layer ``name`` at world points (``fill`` outside the grid)."""
        row, col = self.geometry.world_to_cell(x, y)
        inside = self.geometry.in_bounds(row, col)
        out = np.full(np.shape(row), fill, dtype=np.float32)
        out[inside] = self[name][row[inside], col[inside]]
        return out

    # ---- compressed npz -------------------------------------------------------------------
    def save_npz(self, path: str | os.PathLike[str]) -> Path:
        """Write all layers and the geometry to a compressed ``.npz`` (atomically)."""
        path = Path(path)
        g = self.geometry
        meta = np.array([g.resolution, g.width, g.height, g.origin_x, g.origin_y], dtype=np.float64)
        arrays = {f'layer__{n}': a for n, a in self._layers.items()}
        tmp = path.with_name(path.name + '.tmp')
        with open(tmp, 'wb') as f:
            np.savez_compressed(f, __geometry__=meta, __frame_id__=np.array(g.frame_id), allow_pickle=False, **arrays)
        os.replace(tmp, path)
        return path

    @classmethod
    def load_npz(cls, path: str | os.PathLike[str]) -> GridMap:
        """Read a grid written by :meth:`save_npz`."""
        try:
            with np.load(path, allow_pickle=False) as data:
                meta = data['__geometry__']
                frame = str(data['__frame_id__'])
                geometry = GridGeometry(float(meta[0]), int(meta[1]), int(meta[2]),
                                        float(meta[3]), float(meta[4]), frame)
                layers = {k[len('layer__'):]: data[k] for k in data.files if k.startswith('layer__')}
        except (OSError, KeyError, ValueError) as err:
            raise MapFileError(f'cannot read grid map {path}: {err}') from err
        return cls(geometry, layers)


# ---- map_server PGM + YAML ---------------------------------------------------------------------
# map_server conventions: the PGM's first image row is the top of the map (highest y); in
# 'trinary' mode a pixel p gives occ = (255 - p) / 255 (negate 0), occupied if occ >
# occupied_thresh, free if occ < free_thresh, unknown otherwise; in 'raw' mode the pixel value
# is the cell value (0..100, 255 = unknown). We write occupied 0, free 254, unknown 205 with
# free_thresh 0.196 (as ROS 1's map_saver does): 205 gives occ = 0.19608, just above it, so a
# reader reads it back as unknown and not as free.
_PGM_OCCUPIED, _PGM_FREE, _PGM_UNKNOWN = 0, 254, 205


def probability_to_occupancy(probability: npt.ArrayLike) -> Int8Array:
    """Probabilities in [0, 1] (NaN = unknown) -> int8 occupancy values 0..100 (-1 unknown)."""
    p = np.asarray(probability, dtype=np.float64)
    out = np.full(p.shape, OCC_UNKNOWN, dtype=np.int8)
    known = np.isfinite(p)
    out[known] = np.clip(np.rint(p[known] * 100.0), 0, 100).astype(np.int8)
    return out


def _write_pgm(path: Path, image: UInt8Array) -> None:
    header = f'P5\n# pedsem_ros\n{image.shape[1]} {image.shape[0]}\n255\n'.encode('ascii')
    with open(path, 'wb') as f:
        f.write(header)
        f.write(np.ascontiguousarray(image, dtype=np.uint8).tobytes())


def _read_pgm(path: Path) -> UInt8Array:
    try:
        data = path.read_bytes()
    except OSError as err:
        raise MapFileError(f'cannot read map image {path}: {err}') from err
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b'#':
            while pos < len(data) and data[pos:pos + 1] not in (b'\n', b'\r'):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos:pos + 1].isspace():
            pos += 1
        if start == pos:
            raise MapFileError(f'{path}: truncated PGM header')
        tokens.append(data[start:pos])
    pos += 1  # the single whitespace after maxval
    if tokens[0] != b'P5':
        raise MapFileError(f'{path}: only binary PGM (P5) is supported, found {tokens[0]!r}')
    try:
        width, height, maxval = (int(t) for t in tokens[1:])
    except ValueError as err:
        raise MapFileError(f'{path}: malformed PGM header') from err
    if maxval != 255:
        raise MapFileError(f'{path}: only 8-bit PGM is supported (maxval {maxval})')
    pixels = np.frombuffer(data, dtype=np.uint8, count=-1, offset=pos)
    if pixels.size < width * height:
        raise MapFileError(f'{path}: PGM holds {pixels.size} pixels, header says {width}x{height}')
    return pixels[:width * height].reshape(height, width)


def save_map_server(yaml_path: str | os.PathLike[str], occupancy: npt.ArrayLike, geometry: GridGeometry,
                    mode: str = 'trinary') -> Path:
    """Write int8 occupancy values (0..100, -1 unknown) as a map_server PGM + YAML pair.

    ``mode='trinary'`` stores 100 as black, 0 as white and -1 as grey (anything between 1 and 99
    is thresholded like map_saver does); ``mode='raw'`` stores the values losslessly (255 =
    unknown), which suits probability layers. Both files are written to temporary names first.
    """
    if mode not in ('trinary', 'raw'):
        raise ValueError(f"mode must be 'trinary' or 'raw', got {mode!r}")
    occ = np.asarray(occupancy)
    if occ.shape != geometry.shape:
        raise ValueError(f'occupancy shape {occ.shape} does not match the grid {geometry.shape}')
    occ = occ.astype(np.int16)
    if mode == 'raw':
        image = np.where(occ < 0, 255, np.clip(occ, 0, 100)).astype(np.uint8)
    else:
        image = np.full(occ.shape, _PGM_UNKNOWN, dtype=np.uint8)
        image[(occ >= 0) & (occ <= 25)] = _PGM_FREE
        image[occ >= 65] = _PGM_OCCUPIED
    yaml_path = Path(yaml_path)
    pgm_path = yaml_path.with_suffix('.pgm')
    meta = {
        'image': pgm_path.name,
        'mode': mode,
        'resolution': float(geometry.resolution),
        'origin': [float(geometry.origin_x), float(geometry.origin_y), 0.0],
        'negate': 0,
        'occupied_thresh': 0.65,
        'free_thresh': 0.196,
    }
    tmp_pgm = pgm_path.with_name(pgm_path.name + '.tmp')
    tmp_yaml = yaml_path.with_name(yaml_path.name + '.tmp')
    _write_pgm(tmp_pgm, image[::-1])  # first image row = top of the map
    tmp_yaml.write_text(yaml.safe_dump(meta, sort_keys=False))
    os.replace(tmp_pgm, pgm_path)
    os.replace(tmp_yaml, yaml_path)
    return yaml_path


def load_map_server(yaml_path: str | os.PathLike[str], frame_id: str = 'map') -> tuple[Int8Array, GridGeometry]:
    """Read a map_server PGM + YAML pair -> (int8 occupancy ``(height, width)``, geometry).

    Supports ``trinary``, ``scale`` and ``raw`` modes and ``negate``. A map origin with a
    non-zero yaw is rejected: every grid in pedsem_ros is axis-aligned.
    """
    yaml_path = Path(yaml_path)
    try:
        meta = yaml.safe_load(yaml_path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise MapFileError(f'cannot read map YAML {yaml_path}: {err}') from err
    if not isinstance(meta, dict):
        raise MapFileError(f'{yaml_path}: expected a mapping')
    for key in ('image', 'resolution', 'origin'):
        if key not in meta:
            raise MapFileError(f'{yaml_path}: missing key {key!r}')
    origin = meta['origin']
    if not (isinstance(origin, (list, tuple)) and len(origin) == 3):
        raise MapFileError(f'{yaml_path}: origin must be [x, y, yaw]')
    if abs(float(origin[2])) > 1e-9:
        raise MapFileError(f'{yaml_path}: rotated map origins (yaw {origin[2]}) are not supported')
    image_path = Path(meta['image'])
    if not image_path.is_absolute():
        image_path = yaml_path.parent / image_path
    pixels = _read_pgm(image_path)[::-1].astype(np.float64)
    mode = meta.get('mode', 'trinary')
    negate = int(meta.get('negate', 0))
    occupied_thresh = float(meta.get('occupied_thresh', 0.65))
    free_thresh = float(meta.get('free_thresh', 0.25))
    try:
        geometry = GridGeometry(float(meta['resolution']), pixels.shape[1], pixels.shape[0],
                                float(origin[0]), float(origin[1]), frame_id)
    except ValueError as err:
        raise MapFileError(f'{yaml_path}: {err}') from err
    if mode == 'raw':
        occ = np.where(pixels > 100, OCC_UNKNOWN, pixels).astype(np.int8)
        return occ, geometry
    occ_p = pixels / 255.0 if negate else (255.0 - pixels) / 255.0
    out = np.full(pixels.shape, OCC_UNKNOWN, dtype=np.int8)
    if mode == 'trinary':
        out[occ_p > occupied_thresh] = OCC_OCCUPIED
        out[occ_p < free_thresh] = OCC_FREE
    elif mode == 'scale':
        out[occ_p > occupied_thresh] = OCC_OCCUPIED
        out[occ_p < free_thresh] = OCC_FREE
        mid = (occ_p >= free_thresh) & (occ_p <= occupied_thresh)
        out[mid] = np.rint(99.0 * (occ_p[mid] - free_thresh) / (occupied_thresh - free_thresh)).astype(np.int8)
    else:
        raise MapFileError(f'{yaml_path}: unknown mode {mode!r}')
    return out, geometry
