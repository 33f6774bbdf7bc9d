"""Real scenes with semantic ground truth, as map-frame grids (for evaluation, not for the nodes).

:func:`load_sdd_scene` reads a Stanford Drone Dataset scene directory such as
``../shared/data/scenes/sdd_bookstore_video0/`` (Robicquet et al., ECCV 2016, CC BY-NC-SA 3.0;
labels rasterised from MZHI/stanford_drone_dataset_to_semantic_task): an aerial frame
(``reference.jpg``), a label image (``labels.png``: 0 unlabelled, 1 road, 2 sidewalk, 3 greens)
and real pedestrian tracks in metres (trajnet ``frame ped_id x y``, 2.5 Hz; every ``*.txt`` file
whose name starts with ``trajnet`` is read, ids kept apart per file).

Frames. Trajnet metres map to pixels by ``u = x/s + u0``, ``v = y/s + v0`` with ``s`` the video's
scale (m/px). Nothing of this is hard-coded: ``s``, ``u0`` and ``v0`` are fitted by least squares
to ``pedestrians_px.csv`` (the same tracks with their pixels), or read from a 3 x 3 homography
file (``H.txt`` or ``*homography*.txt``, pixels = H · [x, y, 1]) when there is no such csv. So
trajnet ``y`` grows *down* the image. The scene's ``map`` frame keeps ``x`` and flips ``y``
(``y_map = -y``), so that the map is right-handed with +y up the image, and the map picture looks
like the aerial frame. The grid covers the whole frame.

Labels are brought onto the grid by area: each class's share of every cell (``cv2.INTER_AREA``
on one-hot images), the cell taking the class with the largest share. The grid is a whole
number of cells, up to one cell larger than the frame, and the frame is resampled onto all of it.
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import cv2
import numpy as np

from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.core.tracks import Track

__all__ = ['SddScene', 'SceneError', 'load_sdd_scene', 'SDD_LABELS', 'SDD_FRAME_RATE_HZ']

#: Label values of ``labels.png``.
SDD_LABELS = {'unlabelled': 0, 'road': 1, 'sidewalk': 2, 'greens': 3}
#: Stanford Drone Dataset videos are recorded at 30 frames per second; trajnet keeps their frame numbers.
SDD_FRAME_RATE_HZ = 30.0


class SceneError(ValueError):
    """A scene directory is incomplete or inconsistent (the message names the file and the problem)."""


@dataclasses.dataclass
class SddScene:
    """The scene on a map grid: labels per cell, the aerial picture, tracks in ``map``."""

    geometry: GridGeometry
    labels: np.ndarray        # uint8 (height, width), SDD_LABELS values, array order (row 0 = lowest y)
    picture: np.ndarray       # BGR uint8 (height, width, 3), resampled aerial frame, array order
    tracks: list[Track]       # positions (m) and velocities (m/s) in map, times in s
    scale: float              # m per pixel of the original frame
    name: str = ''            # the scene directory's name
    centre_px: tuple[float, float] = (0.0, 0.0)   # (u0, v0): the pixel of trajnet (0, 0)

    def mask(self, name: str) -> np.ndarray:
        return np.asarray(self.labels == SDD_LABELS[name])


def _pixel_frame_from_csv(path: Path) -> tuple[float, float, float]:
    """(scale m/px, u0, v0) fitted to ``frame,ped_id,x_m,y_m,u_px,v_px`` rows by least squares."""
    try:
        data = np.genfromtxt(path, delimiter=',', names=True)
        x, y, u, v = (np.atleast_1d(data[k]).astype(np.float64) for k in ('x_m', 'y_m', 'u_px', 'v_px'))
    except (ValueError, KeyError, TypeError) as err:
        raise SceneError(f'{path}: expected columns frame,ped_id,x_m,y_m,u_px,v_px ({err})') from err
    good = np.isfinite(x) & np.isfinite(y) & np.isfinite(u) & np.isfinite(v)
    if good.sum() < 3 or np.ptp(x[good]) <= 0.0 or np.ptp(y[good]) <= 0.0:
        raise SceneError(f'{path}: too few distinct positions to fit the metres-to-pixels scale')
    # u = x / s + u0 and v = y / s + v0 share the scale: one least-squares fit of both
    a = np.zeros((2 * good.sum(), 3))
    a[0::2, 0], a[0::2, 1] = x[good], 1.0
    a[1::2, 0], a[1::2, 2] = y[good], 1.0
    b = np.empty(2 * good.sum())
    b[0::2], b[1::2] = u[good], v[good]
    (inv_scale, u0, v0), *_ = np.linalg.lstsq(a, b, rcond=None)
    if not inv_scale > 0.0:
        raise SceneError(f'{path}: the fitted scale is not positive')
    return float(1.0 / inv_scale), float(u0), float(v0)


def _pixel_frame_from_homography(path: Path) -> tuple[float, float, float]:
    """(scale, u0, v0) of a 3 x 3 metres-to-pixels homography without rotation or shear."""
    try:
        h = np.loadtxt(path, dtype=np.float64).reshape(3, 3)
    except ValueError as err:
        raise SceneError(f'{path}: expected a 3 x 3 homography ({err})') from err
    h = h / h[2, 2]
    if abs(h[0, 1]) + abs(h[1, 0]) + abs(h[2, 0]) + abs(h[2, 1]) > 1e-6 * abs(h[0, 0]) or \
            not np.isclose(h[0, 0], h[1, 1], rtol=1e-3) or not h[0, 0] > 0.0:
        raise SceneError(f'{path}: only a scale-and-shift homography (pixels = x / s + u0) is supported')
    return float(1.0 / h[0, 0]), float(h[0, 2]), float(h[1, 2])


def _find_pixel_frame(directory: Path) -> tuple[float, float, float]:
    csv = directory / 'pedestrians_px.csv'
    if csv.exists():
        return _pixel_frame_from_csv(csv)
    candidates = sorted({*directory.glob('H.txt'), *directory.glob('*homography*.txt')})
    if candidates:
        return _pixel_frame_from_homography(candidates[0])
    raise SceneError(f'{directory}: no pedestrians_px.csv or homography (H.txt, *homography*.txt) to give the scale')


def _read_trajnet(directory: Path) -> np.ndarray:
    """Rows ``frame, id, x, y`` of every ``trajnet*.txt`` file; ids made distinct across files."""
    files = sorted(directory.glob('trajnet*.txt'))
    if not files:
        raise SceneError(f'{directory}: no track file (trajnet*.txt)')
    parts, id_offset = [], 0.0
    for path in files:
        try:
            raw = np.loadtxt(path, dtype=np.float64, ndmin=2)
        except ValueError as err:
            raise SceneError(f'{path}: expected rows "frame ped_id x y" ({err})') from err
        if raw.shape[1] != 4 or len(raw) == 0:
            raise SceneError(f'{path}: expected rows "frame ped_id x y", got {raw.shape[1]} columns')
        raw = raw.copy()
        raw[:, 1] += id_offset
        id_offset = float(raw[:, 1].max()) + 1.0
        parts.append(raw)
    return np.vstack(parts)


def load_sdd_scene(directory: str | os.PathLike[str], resolution: float = 0.25) -> SddScene:
    """Load an SDD scene directory onto a grid of ``resolution`` m (see the module docstring)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise SceneError(f'{directory}: not a scene directory')
    labels_px = cv2.imread(str(directory / 'labels.png'), cv2.IMREAD_UNCHANGED)
    picture_px = cv2.imread(str(directory / 'reference.jpg'), cv2.IMREAD_COLOR)
    if labels_px is None or picture_px is None:
        raise SceneError(f'{directory}: labels.png or reference.jpg is missing or unreadable')
    if labels_px.ndim != 2:
        raise SceneError(f'{directory / "labels.png"}: expected a single-channel label image')
    scale, u0, v0 = _find_pixel_frame(directory)
    height_px, width_px = labels_px.shape
    x_min, x_max = -u0 * scale, (width_px - u0) * scale
    y_min, y_max = -(height_px - v0) * scale, v0 * scale   # y_map = -y
    geometry = GridGeometry.from_bounds(x_min, y_min, x_max, y_max, resolution)
    # The grid is whole cells, so it is up to one cell larger than the frame: the frame is
    # resampled onto all of it (a stretch of under one cell across the frame).
    size = (geometry.width, geometry.height)
    shares = np.stack([cv2.resize((labels_px == value).astype(np.float32), size, interpolation=cv2.INTER_AREA)
                       for value in range(4)])
    labels = np.argmax(shares, axis=0).astype(np.uint8)[::-1].copy()      # image top row = highest y
    picture = cv2.resize(picture_px, size, interpolation=cv2.INTER_AREA)[::-1].copy()

    raw = _read_trajnet(directory)
    tracks = []
    for ped_id in np.unique(raw[:, 1]).astype(int):
        rows = raw[raw[:, 1] == ped_id]
        rows = rows[np.argsort(rows[:, 0])]
        if len(rows) < 2:
            continue
        t = rows[:, 0] / SDD_FRAME_RATE_HZ
        xy = np.column_stack([rows[:, 2], -rows[:, 3]])
        tracks.append(Track.from_positions(int(ped_id), t, xy))
    return SddScene(geometry, labels, picture, tracks, scale, directory.name, (u0, v0))
