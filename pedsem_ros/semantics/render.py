"""A picture of the semantic layers over the road map (cv2), for docs, demos and the node's save.

The image is drawn with +y up (the first image row is the top of the map, as map_server
pictures are), ``pixels_per_cell`` pixels per cell. Road surface is mid grey, the rest light
grey (or an optional background image of the same size as the map, e.g. an aerial frame);
path cells are tinted blue, sidewalk green, crossing orange and entrance/exit cells red;
entrance/exit objects are drawn as circles of their extent with their index; tracks, if given,
as thin translucent dark polylines. A legend sits in the top-left corner.

Without a road prior, :func:`render_activity_map` draws the activity layers alone: the mean
walking speed on the observed cells (a colour scale), the tracks over it.
"""
from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pedsem_ros.core.grid import GridGeometry

__all__ = ['LAYER_COLOURS', 'render_semantic_map', 'render_activity_map', 'write_png']

#: BGR colours of the layers, drawn in this order (later on top).
LAYER_COLOURS: dict[str, tuple[int, int, int]] = {
    'path': (230, 140, 40),
    'sidewalk': (60, 180, 60),
    'crossing': (0, 150, 255),
    'entrance_exit': (40, 40, 220),
}


def render_semantic_map(geometry: GridGeometry, road: np.ndarray, layers: dict[str, np.ndarray],
                        ee_objects: Sequence[Any] = (), tracks: Iterable[np.ndarray] = (),
                        pixels_per_cell: int = 2, background: np.ndarray | None = None,
                        alpha: float = 0.55, title: str | None = None,
                        truth_points: np.ndarray | None = None) -> np.ndarray:
    """BGR uint8 picture of the layers (bool/0-1 arrays, NaN = unknown) over the road map.

    ``ee_objects`` need ``x``, ``y``, ``radius`` and ``index`` attributes (``map``, m);
    ``truth_points`` (``(n, 2)``, m) are drawn as black crosses (e.g. true entrances/exits);
    ``tracks`` are ``(n, 2)`` positions in ``map``, m; ``background`` an optional BGR image
    of shape ``(height, width, 3)`` in array order (row 0 = lowest y).
    """
    if pixels_per_cell < 1:
        raise ValueError('pixels_per_cell must be >= 1')
    road = np.asarray(road, dtype=bool)
    if road.shape != geometry.shape:
        raise ValueError(f'road has shape {road.shape}, the map is {geometry.shape}')
    if background is not None:
        base = np.asarray(background, dtype=np.float64)
        if base.shape[:2] != geometry.shape:
            raise ValueError('background must have the map shape')
        base = 0.6 * base + 0.4 * np.where(road[..., None], 150.0, 225.0)
    else:
        base = np.where(road[..., None], 150.0, 228.0) * np.ones(3)
    image = base.copy()
    for name, colour in LAYER_COLOURS.items():
        if name not in layers:
            continue
        mask = np.nan_to_num(np.asarray(layers[name], dtype=np.float64), nan=0.0) > 0.5
        image[mask] = (1.0 - alpha) * image[mask] + alpha * np.asarray(colour, dtype=np.float64)
    image = np.clip(image, 0, 255).astype(np.uint8)
    image = np.repeat(np.repeat(image, pixels_per_cell, axis=0), pixels_per_cell, axis=1)
    image = np.ascontiguousarray(image[::-1])  # +y up

    scale = pixels_per_cell / geometry.resolution
    height_px = image.shape[0]

    def to_pixel(xy: np.ndarray) -> np.ndarray:
        u = (xy[:, 0] - geometry.origin_x) * scale
        v = height_px - (xy[:, 1] - geometry.origin_y) * scale
        return np.column_stack([u, v]).round().astype(np.int32)

    lines = [to_pixel(np.asarray(t, dtype=np.float64).reshape(-1, 2)) for t in tracks]
    lines = [line for line in lines if len(line) >= 2]
    if lines:
        overlay = image.copy()
        cv2.polylines(overlay, lines, False, (60, 60, 60), 1, cv2.LINE_AA)
        image = np.asarray(cv2.addWeighted(overlay, 0.35, image, 0.65, 0.0), dtype=image.dtype)
    for obj in ee_objects:
        centre = to_pixel(np.array([[obj.x, obj.y]]))[0]
        radius = max(3, int(round(max(obj.radius, geometry.resolution) * scale)))
        cv2.circle(image, (int(centre[0]), int(centre[1])), radius, (0, 0, 170), 1, cv2.LINE_AA)
        cv2.putText(image, str(obj.index), (int(centre[0]) + radius + 2, int(centre[1]) + 4),
                    cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 120), 1, cv2.LINE_AA)
    if truth_points is not None:
        for u, v in to_pixel(np.asarray(truth_points, dtype=np.float64).reshape(-1, 2)):
            cv2.drawMarker(image, (int(u), int(v)), (0, 0, 0), cv2.MARKER_CROSS, 9, 1)
    y = 16
    if title:
        cv2.putText(image, title, (6, y), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
        y += 18
    for name, colour in LAYER_COLOURS.items():
        if name in layers:
            cv2.rectangle(image, (6, y - 10), (18, y + 2), colour, -1)
            cv2.putText(image, name, (24, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1, cv2.LINE_AA)
            y += 16
    return image


def render_activity_map(geometry: GridGeometry, speed: np.ndarray, observed: np.ndarray,
                        tracks: Iterable[np.ndarray] = (), pixels_per_cell: int = 2,
                        max_speed: float = 2.0) -> np.ndarray:
    """BGR uint8 picture of the activity layers: mean speed (m/s, ``0..max_speed`` on the
    viridis scale) where ``observed`` > 0, light grey elsewhere; ``tracks`` are ``(n, 2)``
    positions in the grid's frame (m), drawn as in :func:`render_semantic_map`; +y up."""
    if pixels_per_cell < 1:
        raise ValueError('pixels_per_cell must be >= 1')
    if not max_speed > 0.0:
        raise ValueError('max_speed must be positive')
    speed = np.asarray(speed, dtype=np.float64)
    seen = np.asarray(observed, dtype=np.float64) > 0
    if speed.shape != geometry.shape or seen.shape != geometry.shape:
        raise ValueError(f'speed and observed must have the map shape {geometry.shape}')
    level = np.rint(255.0 * np.clip(np.nan_to_num(speed) / max_speed, 0.0, 1.0)).astype(np.uint8)
    colours = cv2.applyColorMap(level.reshape(-1, 1), cv2.COLORMAP_VIRIDIS).reshape(*geometry.shape, 3)
    image = np.where(seen[..., None], colours, np.uint8(228)).astype(np.uint8)
    image = np.repeat(np.repeat(image, pixels_per_cell, axis=0), pixels_per_cell, axis=1)
    image = np.ascontiguousarray(image[::-1])  # +y up
    scale = pixels_per_cell / geometry.resolution
    height_px = image.shape[0]
    lines = []
    for track in tracks:
        xy = np.asarray(track, dtype=np.float64).reshape(-1, 2)
        if len(xy) >= 2:
            u = (xy[:, 0] - geometry.origin_x) * scale
            v = height_px - (xy[:, 1] - geometry.origin_y) * scale
            lines.append(np.column_stack([u, v]).round().astype(np.int32))
    if lines:
        overlay = image.copy()
        cv2.polylines(overlay, lines, False, (60, 60, 60), 1, cv2.LINE_AA)
        image = np.asarray(cv2.addWeighted(overlay, 0.35, image, 0.65, 0.0), dtype=image.dtype)
    cv2.putText(image, f'mean speed 0..{max_speed:g} m/s', (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                (20, 20, 20), 1, cv2.LINE_AA)
    return image


def write_png(path: str | os.PathLike[str], image: np.ndarray) -> Path:
    """Write a BGR image as PNG (atomically: a temporary file, then a rename)."""
    path = Path(path)
    ok, encoded = cv2.imencode('.png', image)
    if not ok:
        raise OSError(f'PNG encoding failed for {path}')
    tmp = path.with_name(path.name + '.tmp')
    tmp.write_bytes(encoded.tobytes())
    os.replace(tmp, path)
    return path
