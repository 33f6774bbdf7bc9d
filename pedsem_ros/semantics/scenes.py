"""Real scenes with semantic ground truth, as map-frame grids (for evaluation, not for the nodes).

:func:`load_sdd_scene` reads the Stanford Drone Dataset "bookstore, video 0" scene of
``../shared/data/scenes/sdd_bookstore_video0/`` (Robicquet et al., ECCV 2016, CC BY-NC-SA 3.0;
labels rasterised from MZHI/stanford_drone_dataset_to_semantic_task): an aerial frame of a
campus plaza, a label image (0 unlabelled, 1 road, 2 sidewalk, 3 greens) and 805 real
pedestrian tracks in metres (trajnet, 2.5 Hz).

Frames. The trajnet metres map to pixels by ``u = x/s + 712``, ``v = y/s + 544`` with ``s`` the
video's scale (m/px), so trajnet ``y`` grows *down* the image. The scene's ``map`` frame keeps
``x`` and flips ``y`` (``y_map = -y``), so that the map is right-handed with +y up the image,
and the map picture looks like the aerial frame. The grid covers the whole frame.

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

__all__ = ['SddScene', 'load_sdd_scene', 'SDD_LABELS']

#: Label values of ``labels.png``.
SDD_LABELS = {'unlabelled': 0, 'road': 1, 'sidewalk': 2, 'greens': 3}
_CENTRE_U, _CENTRE_V = 712.0, 544.0
_FRAME_RATE_HZ = 30.0


@dataclasses.dataclass
class SddScene:
    """The scene on a map grid: labels per cell, the aerial picture, tracks in ``map``."""

    geometry: GridGeometry
    labels: np.ndarray        # uint8 (height, width), SDD_LABELS values, array order (row 0 = lowest y)
    picture: np.ndarray       # BGR uint8 (height, width, 3), resampled aerial frame, array order
    tracks: list[Track]       # positions (m) and velocities (m/s) in map, times in s
    scale: float              # m per pixel of the original frame

    def mask(self, name: str) -> np.ndarray:
        return self.labels == SDD_LABELS[name]


def _scale_from_pixels(path: Path) -> float:
    data = np.genfromtxt(path, delimiter=',', names=True)
    du = data['u_px'] - _CENTRE_U
    good = np.abs(du) > 50.0
    if not np.any(good):
        raise ValueError(f'{path}: cannot determine the metres-per-pixel scale')
    return float(np.median(data['x_m'][good] / du[good]))


def load_sdd_scene(directory: str | os.PathLike, resolution: float = 0.25) -> SddScene:
    """Load ``sdd_bookstore_video0`` onto a grid of ``resolution`` m (see the module docstring)."""
    directory = Path(directory)
    labels_px = cv2.imread(str(directory / 'labels.png'), cv2.IMREAD_UNCHANGED)
    picture_px = cv2.imread(str(directory / 'reference.jpg'), cv2.IMREAD_COLOR)
    if labels_px is None or picture_px is None:
        raise FileNotFoundError(f'{directory}: labels.png or reference.jpg is missing or unreadable')
    scale = _scale_from_pixels(directory / 'pedestrians_px.csv')
    height_px, width_px = labels_px.shape
    x_min, x_max = -_CENTRE_U * scale, (width_px - _CENTRE_U) * scale
    y_min, y_max = -(height_px - _CENTRE_V) * scale, _CENTRE_V * scale   # y_map = -y
    geometry = GridGeometry.from_bounds(x_min, y_min, x_max, y_max, resolution)
    # The grid is whole cells, so it is up to one cell larger than the frame: the frame is
    # resampled onto all of it (a stretch of under one cell across the frame).
    size = (geometry.width, geometry.height)
    shares = np.stack([cv2.resize((labels_px == value).astype(np.float32), size, interpolation=cv2.INTER_AREA)
                       for value in range(4)])
    labels = np.argmax(shares, axis=0).astype(np.uint8)[::-1].copy()      # image top row = highest y
    picture = cv2.resize(picture_px, size, interpolation=cv2.INTER_AREA)[::-1].copy()

    raw = np.loadtxt(directory / 'trajnet_bookstore_0.txt')
    tracks = []
    for ped_id in np.unique(raw[:, 1]).astype(int):
        rows = raw[raw[:, 1] == ped_id]
        rows = rows[np.argsort(rows[:, 0])]
        if len(rows) < 2:
            continue
        t = rows[:, 0] / _FRAME_RATE_HZ
        xy = np.column_stack([rows[:, 2], -rows[:, 3]])
        tracks.append(Track.from_positions(int(ped_id), t, xy))
    return SddScene(geometry, labels, picture, tracks, scale)
