"""Road priors from a road mask: a map_server map (road = free) or a labelled image.

The road links are the mask's centre lines
(:func:`pedsem_ros.semantics.centrelines.centreline_links_from_mask`).
"""
from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pedsem_ros.core.grid import OCC_FREE, GridGeometry, MapFileError, load_map_server
from pedsem_ros.priors.network import MAX_GRID_CELLS, BuiltPrior, PriorBuildError
from pedsem_ros.semantics.centrelines import centreline_links_from_mask
from pedsem_ros.semantics.road_prior import RoadPriorError

__all__ = ['read_labelled_image', 'prior_from_mask', 'prior_from_map_or_image']


def read_labelled_image(path: str | os.PathLike, road_values: Sequence[int]) -> np.ndarray:
    """Bool road mask of a one-channel label image, array order (row 0 = the image's *bottom* row)."""
    import cv2  # the image codecs (a dependency of the camera stage already)

    path = Path(path)
    if not path.is_file():
        raise PriorBuildError(f'{path}: no such file')
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise PriorBuildError(f'{path}: not an image that OpenCV can read (PNG, PGM, TIFF, BMP, ...)')
    if image.ndim == 3:
        channels = image[..., :3]
        if not np.all(channels == channels[..., :1]):
            raise PriorBuildError(f'{path}: a labelled image must have one channel (or equal colour channels), '
                                  f'this one has {image.shape[2]} different ones')
        image = channels[..., 0]
    if image.size > MAX_GRID_CELLS:
        raise PriorBuildError(f'{path}: {image.size} pixels is more than {MAX_GRID_CELLS} cells')
    values = np.asarray(list(road_values))
    if values.size == 0:
        raise PriorBuildError('give at least one --road-value')
    road = np.isin(image, values)
    present = sorted(int(v) for v in np.unique(image)[:20])
    if not road.any():
        raise PriorBuildError(f'{path}: no pixel has a road value {values.tolist()} (values present: {present}'
                              f'{", ..." if np.unique(image).size > 20 else ""})')
    return road[::-1].copy()   # image top row = highest y


def prior_from_mask(road: np.ndarray, geometry: GridGeometry, control_spacing: float = 3.0) -> BuiltPrior:
    """Centre-line links of a road mask on its grid."""
    road = np.asarray(road, dtype=bool)
    if not road.any() or road.all():
        raise PriorBuildError('the road mask must have road and non-road cells')
    try:
        links = centreline_links_from_mask(road, geometry, control_spacing=control_spacing, prefix='centreline')
    except RoadPriorError as err:
        raise PriorBuildError(str(err)) from err
    return BuiltPrior(road, geometry, links,
                      f'{len(links)} links from the centre lines, {geometry.width} x {geometry.height} cells at '
                      f'{geometry.resolution} m')


def prior_from_map_or_image(path: str | os.PathLike, road_values: Sequence[int] | None = None,
                            resolution: float | None = None, origin: tuple[float, float] = (0.0, 0.0),
                            control_spacing: float = 3.0) -> BuiltPrior:
    """A map_server YAML (road = free) or a labelled image (``road_values``, ``resolution`` m/px,
    ``origin`` = map position of the image's bottom-left corner, m)."""
    path = Path(path)
    if path.suffix.lower() in ('.yaml', '.yml'):
        if road_values:
            raise PriorBuildError('--road-value is for labelled images; in a map_server map road is free (0)')
        try:
            occupancy, geometry = load_map_server(path)
        except MapFileError as err:
            raise PriorBuildError(str(err)) from err
        return prior_from_mask(occupancy == OCC_FREE, geometry, control_spacing)
    if not road_values:
        raise PriorBuildError(f'{path}: a labelled image needs --road-value V (the pixel value(s) of road)')
    if resolution is None or not (math.isfinite(resolution) and resolution > 0.0):
        raise PriorBuildError(f'{path}: a labelled image needs --resolution M (metres per pixel, > 0)')
    road = read_labelled_image(path, road_values)
    try:
        geometry = GridGeometry(resolution, road.shape[1], road.shape[0], float(origin[0]), float(origin[1]))
    except ValueError as err:
        raise PriorBuildError(f'{path}: {err}') from err
    return prior_from_mask(road, geometry, control_spacing)
