"""Pedestrian intensity (paper Section IV-A.1): the feature of the path MRF.

``I = I_local * I_global`` with, for the distinct-track count ``N`` of a cell,

* ``I_local = N / max(N over the l x l window centred on the cell)`` (0 where the window is
  empty): normalises against local observation effort, like an adaptive threshold;
* ``I_global = 1 / (1 + exp(-(N - N_exp))) - 1 / (1 + exp(N_exp))``: a logistic in ``N`` that
  rises fastest around ``N_exp``, the expected count on a path, shifted so that ``N = 0`` gives 0.

**Expected count from the data.** ``N_exp`` (the paper leaves it open) can be derived from the
map itself (:func:`expected_count_from_counts`): the counts of the cells that any track crossed
are, in log space, a mixture of stray cells (one or two tracks: jaywalkers, noisy tracks, the
edges of walked bands) and walked ways (many tracks, over a wide range). A two-component
Gaussian mixture is fitted by EM to ``log N`` (``N >= 1``) and ``N_exp`` is the count at which
the two weighted components are equally probable: the count from which a cell is more likely on
a walked way than stray. The standard deviations are floored at ``log(2) / sqrt(12)``, the
quantisation of a log count at its finest step (1 to 2 tracks).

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

__all__ = ['pedestrian_intensity', 'local_factor', 'global_factor', 'distinct_track_count',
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
    return np.divide(count, window_max, out=np.zeros_like(count), where=window_max > 0)


def global_factor(count: np.ndarray, expected_count: float) -> np.ndarray:
    """Shifted logistic ``sigmoid(N - N_exp) - sigmoid(-N_exp)``, in [0, 1 - sigmoid(-N_exp))."""
    count = np.asarray(count, dtype=np.float64)
    return expit(count - expected_count) - expit(-expected_count)


def pedestrian_intensity(count: np.ndarray, window_cells: int, expected_count: float) -> np.ndarray:
    """Pedestrian intensity ``I_local * I_global`` of every cell (dimensionless, in [0, 1)).

    Args:
        count: distinct-track count ``N`` per cell, ``(height, width)``; NaN is read as 0.
        window_cells: ``l``, the side of the local normalisation window, cells.
        expected_count: ``N_exp``, the expected count on a path cell (tracks).
    """
    count = np.nan_to_num(np.asarray(count, dtype=np.float64), nan=0.0)
    return (local_factor(count, window_cells) * global_factor(count, expected_count)).astype(np.float32)


def distinct_track_count(polylines: Iterable[np.ndarray], geometry: GridGeometry) -> np.ndarray:
    """Number of distinct polylines (tracks, ``(n, 2)`` positions in the grid frame, m) through each cell.

    The same exact rasterisation as the learner's ``track_count`` layer
    (:func:`pedsem_ros.activity.track_counts.polyline_counts`): each (track, cell) pair counts
    once, and a segment that only touches a cell corner does not count there.
    """
    return polyline_counts(polylines, geometry)


def expected_count_from_counts(count: np.ndarray) -> float | None:
    """``N_exp`` (tracks) from the distinct-track counts of a map (module docstring).

    ``None`` when the counts cannot support a two-component fit (fewer than 4 crossed cells, a
    single distinct count, or no separate upper component).
    """
    from pedsem_ros.semantics.mrf import TwoClassGaussian

    count = np.nan_to_num(np.asarray(count, dtype=np.float64), nan=0.0)
    values = np.log(count[count >= 1.0])
    if values.size < 4 or np.ptp(values) <= 0.0:
        return None
    floor = math.log(2.0) / math.sqrt(12.0)
    model = TwoClassGaussian(min_std=floor).fit(values)
    low, high = float(model.mean_[0]), float(model.mean_[1])
    if high - low < floor:
        return None
    grid = np.linspace(low, high, 2001)
    posterior = model.posterior(grid, prior=min(max(model.weight_, 1e-6), 1.0 - 1e-6))
    return float(np.exp(grid[int(np.argmin(np.abs(posterior - 0.5)))]))
