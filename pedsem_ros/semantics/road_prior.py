"""Prior road information (paper Section IV-B.1): the binary road grid and the road links.

Two inputs, as in the paper:

* a binary road grid on the map geometry (road surface vs non-road), read from a map_server
  map in which **road is free (0)** (docs/interfaces.md, "Road prior"), or from the same values
  on an ``OccupancyGrid`` topic;
* road links: centre-line splines fitted (``scipy.interpolate``) through control points read
  from ``road_links.yaml``.

From them :func:`build_road_prior` derives, per cell of the map:

* ``boundary_distance`` – the *unsigned* distance from the cell centre to the road boundary, m
  (the feature ``F_p``): a cell just inside the road surface and a cell just outside it are both
  near the boundary (method notes);
* ``link_direction`` – the direction of the nearest road link at its closest sample, rad in
  (-pi, pi] (links are undirected lines, only the acute angle to it is ever used);
* ``road_width`` – the local width of that road, m: twice the boundary distance measured on the
  link's centre line at that sample (the link's nominal width where the sample is off the road);
* ``link_distance`` and ``link_index`` – distance to and index of the nearest link;
* ``boundary_direction`` – the direction of the road boundary nearest to the cell, rad in
  (-pi/2, pi/2]: the tangent of the level lines of the signed boundary distance, smoothed by a
  Gaussian of ``boundary_smoothing`` m. It differs from ``link_direction`` at corners and
  junctions, where walkers follow the kerb round while the nearest link changes abruptly
  (an option of the entrance/exit and sidewalk classifiers, see docs/semantics.md).

:func:`pedsem_ros.semantics.centrelines.centreline_links_from_mask` derives road links from a
road mask alone (priors with a road surface but no network, such as the Stanford Drone Dataset
scene or a user's labelled image).

Frames: everything is in the grid's frame (``map``), metres and radians.
"""
from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import scipy.interpolate
import scipy.ndimage as ndi
import yaml
from scipy.spatial import cKDTree

from pedsem_ros.core.grid import OCC_FREE, GridGeometry, MapFileError, load_map_server

__all__ = [
    'RoadPriorError', 'GeometryMismatchError', 'EmptyRoadMaskError', 'DegenerateLinkError',
    'RoadLink', 'LinkSamples', 'RoadPrior',
    'load_road_links', 'save_road_links', 'road_mask_from_occupancy', 'sample_link',
    'build_road_prior', 'load_road_prior', 'check_same_geometry', 'unsigned_boundary_distance',
    'boundary_tangent_direction',
]


class RoadPriorError(ValueError):
    """The road prior (grid or links) is unusable."""


class GeometryMismatchError(RoadPriorError):
    """Two grids that must share one geometry (size, resolution, origin, frame) do not."""


class EmptyRoadMaskError(RoadPriorError):
    """The road grid has no road cell, or no non-road cell (so no boundary)."""


class DegenerateLinkError(RoadPriorError):
    """A road link cannot be turned into a spline (too few distinct points, zero length, NaN)."""


@dataclasses.dataclass(frozen=True)
class RoadLink:
    """One road link: a centre line through control points (``map``, m) and a nominal width (m)."""

    link_id: str
    width: float
    points: np.ndarray  # (n, 2), m

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 2:
            raise DegenerateLinkError(f'road link {self.link_id!r}: points must be a list of [x, y], '
                                      f'got an array of shape {points.shape}')
        if not np.all(np.isfinite(points)):
            raise DegenerateLinkError(f'road link {self.link_id!r}: points contain NaN or inf')
        if not (math.isfinite(self.width) and self.width > 0.0):
            raise DegenerateLinkError(f'road link {self.link_id!r}: width must be a positive number of '
                                      f'metres, got {self.width!r}')
        object.__setattr__(self, 'points', points)
        object.__setattr__(self, 'width', float(self.width))

    def distinct_points(self) -> np.ndarray:
        """Control points with consecutive duplicates (closer than 1 mm) removed."""
        step = np.hypot(*np.diff(self.points, axis=0).T)
        keep = np.r_[True, step > 1e-3]
        return self.points[keep]


@dataclasses.dataclass(frozen=True)
class LinkSamples:
    """Dense samples of a fitted link spline: positions (m), unit tangents and arc length (m)."""

    xy: np.ndarray        # (m, 2)
    tangent: np.ndarray   # (m, 2), unit vectors
    arc_length: np.ndarray  # (m,)

    @property
    def direction(self) -> np.ndarray:
        """Tangent direction of every sample, rad in (-pi, pi]."""
        return np.asarray(np.arctan2(self.tangent[:, 1], self.tangent[:, 0]))


@dataclasses.dataclass
class RoadPrior:
    """The road prior on one grid geometry, with the per-cell quantities the classifiers use."""

    geometry: GridGeometry
    road: np.ndarray               # bool (height, width): road surface
    links: list[RoadLink]
    samples: list[LinkSamples]
    boundary_distance: np.ndarray  # float32, m, unsigned distance to the road boundary
    link_direction: np.ndarray     # float32, rad in (-pi, pi], direction of the nearest link
    link_distance: np.ndarray      # float32, m, distance to the nearest link sample
    link_index: np.ndarray         # int32, index into ``links`` of the nearest link
    road_width: np.ndarray         # float32, m, local width of the nearest link's road
    boundary_direction: np.ndarray  # float32, rad in (-pi/2, pi/2], tangent of the nearest boundary

    @property
    def road_area_cells(self) -> int:
        return int(np.count_nonzero(self.road))


# ---- files -----------------------------------------------------------------------------------

def load_road_links(path: str | os.PathLike[str], expected_frame: str | None = 'map') -> list[RoadLink]:
    """Read ``road_links.yaml`` (docs/interfaces.md) into validated :class:`RoadLink` objects.

    Raises :class:`RoadPriorError` (or its subclass :class:`DegenerateLinkError`) on a missing
    file, malformed YAML, a wrong frame, duplicate ids, fewer than two distinct points or a
    non-positive width.
    """
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as err:
        raise RoadPriorError(f'cannot read road links {path}: {err}') from err
    if not isinstance(data, dict) or not isinstance(data.get('links'), list):
        raise RoadPriorError(f'{path}: expected a mapping with a list "links"')
    frame = data.get('frame_id', 'map')
    if expected_frame is not None and frame != expected_frame:
        raise RoadPriorError(f'{path}: road links are in frame {frame!r}, expected {expected_frame!r}')
    links: list[RoadLink] = []
    seen: set[str] = set()
    for number, entry in enumerate(data['links']):
        if not isinstance(entry, dict) or 'points' not in entry or 'width' not in entry:
            raise RoadPriorError(f'{path}: link #{number} needs "points" and "width"')
        link_id = str(entry.get('id', f'link_{number}'))
        if link_id in seen:
            raise RoadPriorError(f'{path}: duplicate link id {link_id!r}')
        seen.add(link_id)
        try:
            width = float(entry['width'])
            points = np.asarray(entry['points'], dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise DegenerateLinkError(f'{path}: link {link_id!r}: {err}') from err
        link = RoadLink(link_id, width, points)
        if len(link.distinct_points()) < 2:
            raise DegenerateLinkError(f'{path}: link {link_id!r} needs at least two distinct control points')
        links.append(link)
    if not links:
        raise RoadPriorError(f'{path}: no road links')
    return links


def save_road_links(path: str | os.PathLike[str], links: Sequence[RoadLink], frame_id: str = 'map') -> Path:
    """Write links in the ``road_links.yaml`` format (inverse of :func:`load_road_links`)."""
    path = Path(path)
    data = {'frame_id': frame_id,
            'links': [{'id': link.link_id, 'width': float(link.width),
                       'points': [[round(float(x), 4), round(float(y), 4)] for x, y in link.points]}
                      for link in links]}
    path.write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None))
    return path


def road_mask_from_occupancy(occupancy: np.ndarray) -> np.ndarray:
    """Occupancy values (0 free = road, 100 occupied, -1 unknown) -> bool road mask.

    Unknown cells count as non-road. Raises :class:`EmptyRoadMaskError` if nothing is road.
    """
    occupancy = np.asarray(occupancy)
    road = occupancy == OCC_FREE
    if not road.any():
        raise EmptyRoadMaskError('the road grid has no road cell (road surface must be free, value 0)')
    return np.asarray(road)


def check_same_geometry(expected: GridGeometry, actual: GridGeometry, what: str) -> None:
    """Raise :class:`GeometryMismatchError` naming ``what`` unless the two geometries agree."""
    if not expected.same_as(actual):
        raise GeometryMismatchError(
            f'{what} does not match the map geometry: got {actual.width}x{actual.height} cells at '
            f'{actual.resolution} m, origin ({actual.origin_x}, {actual.origin_y}), frame '
            f'{actual.frame_id!r}; expected {expected.width}x{expected.height} at {expected.resolution} m, '
            f'origin ({expected.origin_x}, {expected.origin_y}), frame {expected.frame_id!r}')


# ---- splines ---------------------------------------------------------------------------------

def sample_link(link: RoadLink, spacing: float, smoothing: float = 0.0) -> LinkSamples:
    """Fit the link's spline and sample it every ``spacing`` metres (or closer).

    The spline is the parametric B-spline through the control points (``scipy.interpolate.splprep``,
    chord-length parameter, cubic when there are at least four distinct points, otherwise of
    degree ``n - 1``); ``smoothing`` is splprep's ``s`` (0 interpolates). Tangents come from the
    spline's first derivative.
    """
    if not (spacing > 0.0):
        raise ValueError(f'sample spacing must be positive, got {spacing!r}')
    points = link.distinct_points()
    if len(points) < 2:
        raise DegenerateLinkError(f'road link {link.link_id!r} needs at least two distinct control points')
    chord = float(np.sum(np.hypot(*np.diff(points, axis=0).T)))
    if chord <= 1e-3:
        raise DegenerateLinkError(f'road link {link.link_id!r} has zero length')
    degree = min(3, len(points) - 1)
    try:
        tck, _ = scipy.interpolate.splprep([points[:, 0], points[:, 1]], k=degree, s=smoothing)
    except (ValueError, TypeError) as err:
        raise DegenerateLinkError(f'road link {link.link_id!r}: spline fit failed: {err}') from err
    # Oversample by 4 relative to the control polygon so that a curved spline (longer than its
    # chord) is still sampled at least every `spacing` metres; then measure the arc length.
    count = max(2, int(math.ceil(4.0 * chord / spacing)) + 1)
    u = np.linspace(0.0, 1.0, count)
    x, y = scipy.interpolate.splev(u, tck)
    dx, dy = scipy.interpolate.splev(u, tck, der=1)
    xy = np.column_stack([x, y])
    tangent = np.column_stack([dx, dy])
    norm = np.hypot(tangent[:, 0], tangent[:, 1])
    if not np.all(np.isfinite(xy)) or not np.all(np.isfinite(norm)):
        raise DegenerateLinkError(f'road link {link.link_id!r}: spline evaluation gave NaN')
    # A vanishing derivative (a cusp) leaves the tangent undefined: use the chord of the samples.
    chord_tangent = np.gradient(xy, axis=0)
    bad = norm < 1e-9
    tangent[bad] = chord_tangent[bad]
    norm = np.hypot(tangent[:, 0], tangent[:, 1])
    if np.any(norm < 1e-12):
        raise DegenerateLinkError(f'road link {link.link_id!r}: spline has no direction somewhere')
    tangent /= norm[:, None]
    arc = np.r_[0.0, np.cumsum(np.hypot(*np.diff(xy, axis=0).T))]
    return LinkSamples(xy=xy, tangent=tangent, arc_length=arc)


# ---- per-cell quantities ---------------------------------------------------------------------

def unsigned_boundary_distance(road: np.ndarray, resolution: float) -> np.ndarray:
    """Unsigned distance from every cell centre to the road boundary, m (float32).

    The boundary runs between road and non-road cells, half a cell from the centres on either
    side, so the distance is the Euclidean distance to the nearest cell of the other kind minus
    half a cell (``scipy.ndimage.distance_transform_edt`` on both the mask and its complement).
    """
    road = np.asarray(road, dtype=bool)
    if road.all() or not road.any():
        raise EmptyRoadMaskError('the road mask must contain both road and non-road cells '
                                 '(otherwise there is no road boundary)')
    inside = ndi.distance_transform_edt(road)
    outside = ndi.distance_transform_edt(~road)
    distance = (np.where(road, inside, outside) - 0.5) * resolution
    return np.asarray(np.maximum(distance, 0.0).astype(np.float32))


def _trim_junctions(links: Sequence[RoadLink], samples: list[LinkSamples]) -> list[LinkSamples]:
    """Drop the samples of each link that lie within half another link's width of that link.

    Where a side road ends on a main road's centre line, its last samples would otherwise be the
    nearest link for cells across the main road (a tie with the main road, broken arbitrarily),
    and the width measured there is the junction's, not the road's. A link keeps all its
    samples if trimming would remove all of them.
    """
    trees = [cKDTree(sample.xy) for sample in samples]
    trimmed = []
    for i, sample in enumerate(samples):
        keep = np.ones(len(sample.xy), dtype=bool)
        for j, (other, tree) in enumerate(zip(links, trees)):
            if j == i:
                continue
            distance, _ = tree.query(sample.xy, distance_upper_bound=0.5 * other.width)
            keep &= ~np.isfinite(distance)
        if keep.any() and not keep.all():
            sample = LinkSamples(sample.xy[keep], sample.tangent[keep], sample.arc_length[keep])
        trimmed.append(sample)
    return trimmed


def boundary_tangent_direction(road: np.ndarray, resolution: float, smoothing: float = 1.0,
                               fallback: np.ndarray | None = None) -> np.ndarray:
    """Direction of the road boundary near every cell, rad in (-pi/2, pi/2] (float32).

    The signed distance to the boundary (positive on the road) is smoothed by a Gaussian of
    ``smoothing`` m; its gradient is the boundary normal, and the tangent is perpendicular to it.
    Where the gradient vanishes (on a centre line, far from any boundary) ``fallback`` is used.
    """
    road = np.asarray(road, dtype=bool)
    signed = np.where(road, ndi.distance_transform_edt(road), -ndi.distance_transform_edt(~road)) * resolution
    if smoothing > 0.0:
        signed = ndi.gaussian_filter(signed, smoothing / resolution, mode='nearest')
    grad_row, grad_col = np.gradient(signed)
    tangent = np.arctan2(grad_row, grad_col) + 0.5 * math.pi
    tangent = np.mod(tangent + 0.5 * math.pi, math.pi) - 0.5 * math.pi  # undirected: (-pi/2, pi/2]
    weak = np.hypot(grad_row, grad_col) < 0.2 * resolution
    if fallback is not None:
        tangent = np.where(weak, fallback, tangent)
    return np.asarray(tangent.astype(np.float32))


def build_road_prior(road: np.ndarray, geometry: GridGeometry, links: Sequence[RoadLink],
                     sample_spacing: float | None = None, spline_smoothing: float = 0.0,
                     trim_junctions: bool = True, boundary_smoothing: float = 1.0) -> RoadPrior:
    """Derive the per-cell road quantities from a road mask and road links.

    Args:
        road: bool ``(height, width)`` mask of the road surface on ``geometry``.
        geometry: the map geometry (``map`` frame).
        links: road links in the same frame.
        sample_spacing: spline sample spacing, m (default half a cell).
        spline_smoothing: splprep's smoothing factor ``s`` (0 interpolates the control points).
        trim_junctions: leave out, as nearest-link candidates, the samples of a link that lie
            within half another link's width of it (see :func:`_trim_junctions`).
        boundary_smoothing: Gaussian smoothing of the signed distance for ``boundary_direction``, m.

    The nearest link of each cell is found at cell resolution: every spline sample marks its
    cell, and one Euclidean distance transform with indices gives every cell its nearest marked
    cell (so the nearest-link distance is exact to within half a cell diagonal).
    """
    road = np.asarray(road)
    if road.shape != geometry.shape:
        raise GeometryMismatchError(f'road mask has shape {road.shape}, the map is {geometry.shape} (rows, cols)')
    road = road.astype(bool)
    if not road.any():
        raise EmptyRoadMaskError('the road mask is empty: no cell is road surface')
    if not links:
        raise RoadPriorError('at least one road link is needed')
    res = geometry.resolution
    spacing = 0.5 * res if sample_spacing is None else float(sample_spacing)
    boundary = unsigned_boundary_distance(road, res)

    samples = [sample_link(link, spacing, spline_smoothing) for link in links]
    seed_samples = _trim_junctions(links, samples) if trim_junctions else samples
    # For every road cell, the nearest non-road cell: the width at a spline sample is twice the
    # distance from the sample point itself (not its cell centre) to that cell's square.
    _, (off_row, off_col) = ndi.distance_transform_edt(road, return_indices=True)
    seed_link = np.full(geometry.shape, -1, dtype=np.int32)
    seed_direction = np.zeros(geometry.shape, dtype=np.float32)
    seed_width = np.zeros(geometry.shape, dtype=np.float32)
    for index, (link, sample) in enumerate(zip(links, seed_samples)):
        rows, cols = geometry.world_to_cell(sample.xy[:, 0], sample.xy[:, 1])
        inside = geometry.in_bounds(rows, cols)
        rows, cols = rows[inside], cols[inside]
        if rows.size == 0:
            continue
        # Local width: twice the boundary distance on the centre line, where the centre line is
        # on the road surface; the nominal width where it is not.
        on_road = road[rows, cols]
        near_x, near_y = geometry.cell_to_world(off_row[rows, cols], off_col[rows, cols])
        gap_x = np.maximum(np.abs(sample.xy[inside, 0] - near_x) - 0.5 * res, 0.0)
        gap_y = np.maximum(np.abs(sample.xy[inside, 1] - near_y) - 0.5 * res, 0.0)
        width = np.where(on_road, 2.0 * np.hypot(gap_x, gap_y), link.width)
        width = np.where(width > 0.0, width, link.width)
        seed_link[rows, cols] = index
        seed_direction[rows, cols] = sample.direction[inside]
        seed_width[rows, cols] = width
    if not np.any(seed_link >= 0):
        raise RoadPriorError('no road link passes through the map: check the links\' frame and coordinates')
    distance, (near_row, near_col) = ndi.distance_transform_edt(seed_link < 0, return_indices=True)
    link_direction = seed_direction[near_row, near_col]
    return RoadPrior(
        geometry=geometry, road=road, links=list(links), samples=samples,
        boundary_distance=boundary,
        link_direction=link_direction,
        boundary_direction=boundary_tangent_direction(road, res, boundary_smoothing, link_direction),
        link_distance=(distance * res).astype(np.float32),
        link_index=seed_link[near_row, near_col],
        road_width=seed_width[near_row, near_col].astype(np.float32),
    )


def load_road_prior(road_map_yaml: str | os.PathLike[str], road_links_yaml: str | os.PathLike[str],
                    geometry: GridGeometry | None = None, **kwargs: Any) -> RoadPrior:
    """Read the road prior files and build the :class:`RoadPrior`.

    If ``geometry`` is given (the activity map's), the road map must match it exactly
    (:class:`GeometryMismatchError` otherwise). ``kwargs`` go to :func:`build_road_prior`.
    """
    try:
        occupancy, road_geometry = load_map_server(road_map_yaml)
    except MapFileError as err:
        raise RoadPriorError(str(err)) from err
    if geometry is not None:
        check_same_geometry(geometry, road_geometry, f'road map {road_map_yaml}')
    links = load_road_links(road_links_yaml, expected_frame=road_geometry.frame_id)
    return build_road_prior(road_mask_from_occupancy(occupancy), road_geometry, links, **kwargs)
