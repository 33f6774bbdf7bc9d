"""Pedestrian intensity (paper Section IV-A.1): the feature of the path MRF.

``I = I_local * I_global`` with, for the distinct-track count ``N`` of a cell,

* ``I_local = N / max(N over the l x l window centred on the cell)`` (0 where the window is
  empty): normalises against local observation effort, like an adaptive threshold;
* ``I_global = 1 / (1 + exp(-(N - N_exp))) - 1 / (1 + exp(N_exp))``: a logistic in ``N`` that
  rises fastest around ``N_exp``, the expected count on a path, shifted so that ``N = 0`` gives 0.

**Local factor across the flow** (``direction`` given, the default of :class:`SemanticConfig`).
The paper's square window compares a cell with the busiest cell anywhere within ``l/2``, so a
way walked by few tracks next to a busy one (a crossing leaving a sidewalk, a footpath beside a
road) is divided by the busy way's count and erased: on the simulated suite the walked cells the
path missed had a median ``I_local`` of 0.02-0.07 while their ``I_global`` was 0.2-0.95. What
the local factor should suppress is *spill*: the tracked positions scatter across the direction
of walking (tracker noise, lateral wander), so the cells beside a busy band collect a few of its
tracks, and those tracks run along the band. The segment of ``l`` cells through the cell,
perpendicular to the cell's own learned walking direction, contains the band a spill cell
borrows from but not a way that branches off at an angle (its cross-section runs along the busy
way, not into it). So ``I_local = N / max(N on that segment)``; where the direction is unknown
the square window is used. ``l`` keeps its meaning (the paper's window side).

**Expected count from the data** (``expected_count <= 0``). ``N_exp`` (the paper leaves it open) is derived
from the map itself (:func:`expected_count_from_counts`): the counts of the cells that any
track crossed are, in log space, a mixture of stray cells (one or two tracks: jaywalkers, noisy
tracks, the edges of walked bands) and walked ways, which themselves spread over several modes
(quiet crossings and footpaths at a few tracks, busy sidewalks at tens). A two-component fit
fails where busy ways form a narrow mode of their own: its two classes become "busy" and
"everything else" and the crossing point lands between them (on the suite's dense-grid world
at 29.5 tracks, above every crossing). So a Gaussian mixture with 1-5 components is fitted to
``log N`` (``N >= 1``), the component count chosen by BIC, and ``N_exp`` is the count, between
the lowest component (the strays) and the next, at which the lowest component's posterior is
one half: the count from which a cell is more likely walked than stray. The variances are
regularised by ``(log(2) / sqrt(12))^2``, the quantisation of a log count at its finest step
(1 to 2 tracks).

``N`` counts distinct tracks whose polyline passes through the cell (method notes): each track
is rasterised once, so a slow or standing pedestrian does not inflate it. The activity learner
publishes it as the ``track_count`` layer; :func:`distinct_track_count` computes it here too
(for tests and for track sets that come without an activity model).
"""
from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import scipy.ndimage as ndi
from scipy.special import expit

from pedsem_ros.activity.track_counts import polyline_counts
from pedsem_ros.core.grid import GridGeometry

__all__ = ['pedestrian_intensity', 'local_factor', 'cross_section_local_factor', 'global_factor', 'distinct_track_count',
           'expected_count_from_counts']


def _window_size(window_cells: int) -> int:
    """Window side: the offsets a, b run over the integers in [-l/2, l/2], so 2*floor(l/2) + 1."""
    if int(window_cells) != window_cells or window_cells < 1:
        raise ValueError(f'intensity window must be a positive integer number of cells, got {window_cells!r}')
    return 2 * (int(window_cells) // 2) + 1


def local_factor(count: np.ndarray, window_cells: int) -> np.ndarray:
    """``N / max(N in the l x l window)``, 0 where the whole window is empty (cells beyond the map count 0)."""
    count = np.asarray(count, dtype=np.float64)
    if np.any(count < 0) or not np.all(np.isfinite(count)):
        raise ValueError('track counts must be finite and non-negative')
    window_max = ndi.maximum_filter(count, size=_window_size(window_cells), mode='constant', cval=0.0)
    return np.asarray(np.divide(count, window_max, out=np.zeros_like(count), where=window_max > 0))


def cross_section_local_factor(count: np.ndarray, direction: np.ndarray, window_cells: int) -> np.ndarray:
    """``N / max(N across the cell's own flow)``: the window is the segment of ``l`` cells through
    the cell perpendicular to its walking direction (module docstring, "Local factor across the
    flow"); 0 where that segment is empty (cells beyond the map count 0).

    Args:
        count: distinct-track count per cell, ``(height, width)``, >= 0.
        direction: walking direction per cell, rad in the grid frame (``x`` along columns, ``y``
            along rows), axial; NaN where unknown: there the square ``l x l`` window is used.
        window_cells: ``l``, the length of the segment, cells.
    """
    count = np.asarray(count, dtype=np.float64)
    direction = np.asarray(direction, dtype=np.float64)
    if direction.shape != count.shape:
        raise ValueError(f'direction grid has shape {direction.shape}, the counts {count.shape}')
    square = local_factor(count, window_cells)
    half = _window_size(window_cells) // 2
    height, width = count.shape
    rows, cols = np.indices(count.shape)
    known = np.isfinite(direction)
    theta = np.where(known, direction, 0.0)
    # Unit normal of the flow in (row, col): the direction is (d_col, d_row) = (cos, sin).
    normal_row, normal_col = np.cos(theta), -np.sin(theta)
    across_max = np.zeros_like(count)
    for step in range(-half, half + 1):
        r = rows + np.rint(step * normal_row).astype(np.int64)
        c = cols + np.rint(step * normal_col).astype(np.int64)
        inside = (r >= 0) & (r < height) & (c >= 0) & (c < width)
        sample = np.zeros_like(count)
        sample[inside] = count[r[inside], c[inside]]
        np.maximum(across_max, sample, out=across_max)
    across = np.divide(count, across_max, out=np.zeros_like(count), where=across_max > 0)
    return np.where(known, across, square)


def global_factor(count: np.ndarray, expected_count: float) -> np.ndarray:
    """Shifted logistic ``sigmoid(N - N_exp) - sigmoid(-N_exp)``, in [0, 1 - sigmoid(-N_exp))."""
    count = np.asarray(count, dtype=np.float64)
    return np.asarray(expit(count - expected_count) - expit(-expected_count))


def pedestrian_intensity(count: np.ndarray, window_cells: int, expected_count: float,
                         direction: np.ndarray | None = None) -> np.ndarray:
    """Pedestrian intensity ``I_local * I_global`` of every cell (dimensionless, in [0, 1)).

    Args:
        count: distinct-track count ``N`` per cell, ``(height, width)``; NaN is read as 0.
        window_cells: ``l``, the side of the local normalisation window, cells.
        expected_count: ``N_exp``, the expected count on a path cell (tracks).
        direction: walking direction per cell (rad, grid frame, NaN unknown); given, the local
            window is the segment across the flow (:func:`cross_section_local_factor`), else the
            paper's square window (:func:`local_factor`).
    """
    count = np.nan_to_num(np.asarray(count, dtype=np.float64), nan=0.0)
    local = local_factor(count, window_cells) if direction is None else \
        cross_section_local_factor(count, direction, window_cells)
    return np.asarray((local * global_factor(count, expected_count)).astype(np.float32))


def distinct_track_count(polylines: Iterable[np.ndarray], geometry: GridGeometry) -> np.ndarray:
    """Number of distinct polylines (tracks, ``(n, 2)`` positions in the grid frame, m) through each cell.

    The same exact rasterisation as the learner's ``track_count`` layer
    (:func:`pedsem_ros.activity.track_counts.polyline_counts`): each (track, cell) pair counts
    once, and a segment that only touches a cell corner does not count there.
    """
    return polyline_counts(polylines, geometry)


def expected_count_from_counts(count: np.ndarray, max_components: int = 5, random_state: int = 0,
                               max_samples: int = 20_000) -> float | None:
    """``N_exp`` (tracks) from the distinct-track counts of a map (module docstring).

    A 1-D Gaussian mixture on ``log N`` (``N >= 1``) with 1 to ``max_components`` components, the
    count chosen by BIC; ``N_exp`` is the count between the lowest component (stray cells) and the
    next one where the lowest component's posterior is one half. ``None`` when the counts cannot
    support a mixture (fewer than 4 crossed cells, a single distinct count, or BIC prefers one
    component). Above ``max_samples`` crossed cells the mixture is fitted to a seeded random
    subset of that size (the fit is over a few distinct log counts; 20,000 cells fix the mixture
    weights to about 1 %, and the whole map would take seconds at paper scale).
    """
    from sklearn.mixture import GaussianMixture

    count = np.nan_to_num(np.asarray(count, dtype=np.float64), nan=0.0)
    values = np.log(count[count >= 1.0]).reshape(-1, 1)
    if values.shape[0] < 4 or np.ptp(values) <= 0.0:
        return None
    if values.shape[0] > max_samples:
        values = np.random.default_rng(random_state).choice(values, size=max_samples, replace=False, axis=0)
    floor = math.log(2.0) / math.sqrt(12.0)
    best, best_bic = None, math.inf
    for k in range(1, min(max_components, np.unique(values).size) + 1):
        model = GaussianMixture(k, reg_covar=floor * floor, n_init=2, random_state=random_state).fit(values)
        bic = model.bic(values)
        if bic < best_bic:
            best, best_bic = model, bic
    if best is None or best.n_components < 2:
        return None
    means = best.means_.ravel()
    order = np.argsort(means)
    grid = np.linspace(means[order[0]], means[order[1]], 2001).reshape(-1, 1)
    stray = best.predict_proba(grid)[:, order[0]]
    return float(np.exp(grid[int(np.argmin(np.abs(stray - 0.5))), 0]))
