"""Sensor exposure: how long each cell was in view of the vehicle's sensors, and what it does to
the pedestrian count.

A pedestrian can only be counted on a cell while the cell is in view, so a way the vehicle
passes rarely collects few tracks however busy it is, and a cell never in view has 0 tracks
without being "not path". :func:`sensor_exposure` integrates, from the vehicle's sensor poses
over time (``map`` frame), the seconds each cell centre spent inside the sensor's field of view
(range ``min_range .. max_range`` m, horizontal field of view ``fov`` rad about the sensor's
heading). Occlusion by buildings is not modelled: the exposure is an upper bound.

:func:`exposure_normalised_count` turns the distinct-track count ``N`` into the count the cell
would have at a reference exposure ``T_ref``: ``N_eff = N T_ref / T``. ``T_ref`` is the median
exposure of the cells any track crossed (the observation time of a typical walked cell, from the
data), so a typical cell keeps its count and the paper's ``N_exp`` keeps its meaning. Over
``T_min = T_ref / N_exp`` seconds a way at the expected path count shows one track; a cell seen
for less than that with no track says nothing about path, so it is *unknown* (as is every cell
never in view) rather than "not path". A cell with a track was observed whatever its exposure,
so it stays known, and its count is scaled by at most ``T_ref / T_min = N_exp`` (one track seen
in a glimpse is not made into a busy way).

Speed: poses are quantised to the cell they lie in and to heading bins of ``resolution /
max_range`` rad (an error under one cell at the far edge of the view), their durations summed per
distinct quantised pose, and each distinct pose adds its duration to a precomputed footprint of
cell offsets. A vehicle driving loops for hours repeats the same few thousand quantised poses.
"""
from __future__ import annotations

import math

import numpy as np

from pedsem_ros.core.grid import GridGeometry

__all__ = ['sensor_exposure', 'exposure_normalised_count', 'ExposureError']


class ExposureError(ValueError):
    """The poses or the exposure grid are unusable (shape, NaN, negative durations)."""


def _footprint(resolution: float, min_range: float, max_range: float, fov: float,
               heading: float) -> tuple[np.ndarray, np.ndarray]:
    """Cell offsets ``(d_row, d_col)`` whose centres lie in the view of a sensor at a cell centre."""
    reach = int(math.ceil(max_range / resolution))
    d_row, d_col = np.mgrid[-reach:reach + 1, -reach:reach + 1]
    dx, dy = d_col * resolution, d_row * resolution
    distance = np.hypot(dx, dy)
    bearing = np.angle(np.exp(1j * (np.arctan2(dy, dx) - heading)))
    inside = (distance <= max_range) & (distance >= min_range) & (np.abs(bearing) <= 0.5 * fov)
    return d_row[inside], d_col[inside]


def sensor_exposure(times: np.ndarray, x: np.ndarray, y: np.ndarray, yaw: np.ndarray, geometry: GridGeometry,
                    max_range: float, fov: float, min_range: float = 0.0,
                    max_step: float | None = None) -> np.ndarray:
    """Seconds each cell of ``geometry`` was in the sensor's view, ``(height, width)`` float64.

    Args:
        times: sample times of the sensor pose, s, increasing.
        x, y, yaw: sensor position (m) and heading (rad) in the grid's frame (``map``) at ``times``.
        geometry: the map grid.
        max_range, min_range: the sensor's detection range, m.
        fov: horizontal field of view, rad (``2 pi`` for all round).
        max_step: a sample counts for the time to the next one, at most this long (s; a longer
            gap is a dropout, not time in view); default 5 times the median step. The last
            sample counts for the median step.
    """
    times = np.asarray(times, dtype=np.float64).ravel()
    x, y, yaw = (np.asarray(v, dtype=np.float64).ravel() for v in (x, y, yaw))
    if not (times.shape == x.shape == y.shape == yaw.shape):
        raise ExposureError('times, x, y and yaw need one value per pose sample')
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(x)) and np.all(np.isfinite(y))
            and np.all(np.isfinite(yaw))):
        raise ExposureError('vehicle poses must be finite')
    if not (max_range > min_range >= 0.0 and 0.0 < fov <= 2.0 * math.pi + 1e-9):
        raise ExposureError(f'need 0 <= min_range < max_range and 0 < fov <= 2 pi, got {min_range!r}, '
                            f'{max_range!r}, {fov!r}')
    exposure = np.zeros(geometry.shape)
    if times.size == 0:
        return exposure
    steps = np.diff(times)
    if np.any(steps < 0.0):
        raise ExposureError('pose times must be increasing')
    median_step = float(np.median(steps)) if steps.size else 0.0
    limit = 5.0 * median_step if max_step is None else float(max_step)
    duration = np.append(np.minimum(steps, limit), median_step)
    res = geometry.resolution
    bin_width = res / max_range
    n_bins = max(1, int(math.ceil(2.0 * math.pi / bin_width)))
    heading_bin = np.mod(np.rint(np.mod(yaw, 2.0 * math.pi) / (2.0 * math.pi) * n_bins), n_bins).astype(np.int64)
    rows, cols = geometry.world_to_cell(x, y)
    rows, cols = np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)
    reach = int(math.ceil(max_range / res))
    # Poses off the grid still see it when within range of its edge.
    near = ((rows >= -reach) & (rows < geometry.height + reach) & (cols >= -reach) & (cols < geometry.width + reach)
            & (duration > 0.0))
    if not near.any():
        return exposure
    key = np.stack([heading_bin[near], rows[near], cols[near]], axis=1)
    unique, inverse = np.unique(key, axis=0, return_inverse=True)
    seconds = np.bincount(inverse.ravel(), weights=duration[near])
    flat = exposure.ravel()
    for b in np.unique(unique[:, 0]):
        d_row, d_col = _footprint(res, min_range, max_range, fov, b * 2.0 * math.pi / n_bins)
        for (_, row, col), value in zip(unique[unique[:, 0] == b], seconds[unique[:, 0] == b]):
            r, c = row + d_row, col + d_col
            keep = (r >= 0) & (r < geometry.height) & (c >= 0) & (c < geometry.width)
            flat[r[keep] * geometry.width + c[keep]] += value
    return exposure


def exposure_normalised_count(count: np.ndarray, exposure: np.ndarray,
                              expected_count: float) -> tuple[np.ndarray, np.ndarray, float]:
    """``(N_eff, known, T_ref)``: the count at the reference exposure, where it is known, and ``T_ref`` (s).

    See the module docstring. ``count`` NaN reads as 0; ``exposure`` in seconds, ``>= 0``.
    Where no cell with a track was in view, every count is unknown and ``T_ref`` is 0.
    """
    count = np.nan_to_num(np.asarray(count, dtype=np.float64), nan=0.0)
    exposure = np.asarray(exposure, dtype=np.float64)
    if exposure.shape != count.shape:
        raise ExposureError(f'exposure grid has shape {exposure.shape}, the counts {count.shape}')
    if not np.all(np.isfinite(exposure)) or np.any(exposure < 0.0):
        raise ExposureError('exposure must be finite and non-negative seconds')
    walked = (count >= 1.0) & (exposure > 0.0)
    if not walked.any():
        return np.zeros_like(count), np.zeros(count.shape, dtype=bool), 0.0
    reference = float(np.median(exposure[walked]))
    minimum = reference / max(float(expected_count), 1.0)
    known = (exposure >= minimum) | ((count >= 1.0) & (exposure > 0.0))
    effective = np.zeros_like(count)
    effective[known] = count[known] * reference / np.maximum(exposure[known], minimum)
    return effective, known, reference
