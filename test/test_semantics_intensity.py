"""Pedestrian intensity: local and global factors, distinct-track counting."""
import math

import numpy as np
import pytest

from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.semantics.intensity import distinct_track_count, global_factor, local_factor, pedestrian_intensity


def test_local_factor_normalises_by_the_window_maximum():
    count = np.zeros((5, 9))
    count[2, 1] = 4.0
    count[2, 2] = 2.0
    count[2, 7] = 10.0
    local = local_factor(count, 3)
    assert local[2, 1] == 1.0 and local[2, 2] == 0.5 and local[2, 7] == 1.0
    assert local[0, 0] == 0.0  # empty window
    # l = 4 has offsets in [-2, 2]: a 5 x 5 window, so (2, 2) still does not see (2, 7).
    assert local_factor(count, 4)[2, 2] == 0.5
    # A window of 13 (offsets up to 6) sees the busy cell six columns away, which suppresses
    # the quiet one; 11 (offsets up to 5) does not.
    assert local_factor(count, 13)[2, 1] == pytest.approx(0.4)
    assert local_factor(count, 11)[2, 1] == 1.0
    with pytest.raises(ValueError):
        local_factor(count, 0)
    with pytest.raises(ValueError):
        local_factor(-count, 3)


def test_global_factor_known_values():
    n_exp = 5.0
    values = global_factor(np.array([0.0, 5.0, 1e3]), n_exp)
    assert values[0] == pytest.approx(0.0)
    assert values[1] == pytest.approx(0.5 - 1.0 / (1.0 + math.exp(5.0)))
    assert values[2] == pytest.approx(1.0 - 1.0 / (1.0 + math.exp(5.0)))
    assert np.all(np.diff(global_factor(np.arange(20.0), n_exp)) > 0)


def test_intensity_is_the_product_and_reads_nan_as_zero():
    count = np.array([[0.0, 3.0, 6.0], [np.nan, 6.0, 1.0]])
    intensity = pedestrian_intensity(count, 3, 5.0)
    expected = local_factor(np.nan_to_num(count), 3) * global_factor(np.nan_to_num(count), 5.0)
    np.testing.assert_allclose(intensity, expected, rtol=1e-6)
    assert intensity.dtype == np.float32 and intensity[1, 0] == 0.0


def test_distinct_track_count_counts_each_track_once_per_cell():
    g = GridGeometry(1.0, 10, 4)
    walker = np.column_stack([np.linspace(0.5, 9.5, 10), np.full(10, 1.5)])
    # A slow pedestrian: 500 points dithering in one cell still counts once there.
    slow = np.column_stack([np.full(500, 4.5), np.linspace(1.2, 1.8, 500)])
    count = distinct_track_count([walker, slow], g)
    assert count[1].tolist() == [1, 1, 1, 1, 2, 1, 1, 1, 1, 1]
    assert count[[0, 2, 3]].sum() == 0
    # A diagonal segment marks every cell it passes through (no gaps from sparse samples).
    diagonal = distinct_track_count([np.array([[0.5, 0.5], [3.5, 3.5]])], g)
    assert all(diagonal[i, i] == 1 for i in range(4))
    assert distinct_track_count([], g).sum() == 0


def test_expected_count_separates_stray_cells_from_walked_ways():
    from sklearn.mixture import GaussianMixture

    from pedsem_ros.semantics.intensity import expected_count_from_counts

    rng = np.random.default_rng(7)
    stray = rng.choice([1.0, 1.0, 1.0, 2.0], size=3000)
    walked = np.round(np.exp(rng.normal(np.log(25.0), 0.6, 1500)))
    counts = np.concatenate([stray, walked, np.zeros(20000)]).reshape(-1, 100)
    n_exp = expected_count_from_counts(counts)
    assert 1.0 < n_exp < 10.0
    # It is where the lowest component of the BIC-chosen mixture on the log counts has posterior 1/2.
    values = np.log(counts[counts >= 1]).reshape(-1, 1)
    floor = np.log(2.0) / np.sqrt(12.0)
    fits = [GaussianMixture(k, reg_covar=floor ** 2, n_init=2, random_state=0).fit(values) for k in range(1, 6)]
    model = min(fits, key=lambda m: m.bic(values))
    lowest = int(np.argmin(model.means_.ravel()))
    assert model.predict_proba(np.array([[np.log(n_exp)]]))[0, lowest] == pytest.approx(0.5, abs=0.01)
    # Twice the collection (every walked count doubled) does not push it past the walked ways.
    doubled = np.concatenate([stray, 2.0 * walked, np.zeros(20000)]).reshape(-1, 100)
    assert expected_count_from_counts(doubled) < 10.0
    # Nothing to separate: no value.
    assert expected_count_from_counts(np.ones((10, 10))) is None
    assert expected_count_from_counts(np.zeros((10, 10))) is None


def test_expected_count_stays_below_quiet_ways_beside_busy_ones():
    """Stray cells, quiet ways (crossings, ~8 tracks, broad) and busy narrow sidewalks (~60 tracks):
    a two-component fit splits busy from the rest and puts N_exp near 20, above the quiet ways
    (what happened on the dense-grid and diagonal worlds); the BIC-chosen mixture separates the
    strays from everything walked."""
    from pedsem_ros.semantics.intensity import expected_count_from_counts
    from pedsem_ros.semantics.mrf import TwoClassGaussian

    rng = np.random.default_rng(3)
    stray = rng.choice([1.0, 1.0, 1.0, 2.0], size=600)
    quiet = np.maximum(1.0, np.round(np.exp(rng.normal(np.log(8.0), 0.7, 700))))
    busy = np.round(np.exp(rng.normal(np.log(60.0), 0.3, 1000)))
    counts = np.concatenate([stray, quiet, busy])
    values = np.log(counts)
    two = TwoClassGaussian(min_std=np.log(2.0) / np.sqrt(12.0)).fit(values)
    assert np.exp(two.mean_[1]) > 40.0          # the two-component fit's upper class is the busy ways only
    n_exp = expected_count_from_counts(counts.reshape(-1, 100))
    assert 1.0 < n_exp < 4.0
    # most quiet-way cells are above it, most stray cells below
    assert np.mean(quiet > n_exp) > 0.9 and np.mean(stray < n_exp) > 0.7


def _sidewalk_and_crossing() -> tuple[np.ndarray, np.ndarray]:
    """A busy band along x (rows 10-12, 100 tracks, heading 0) with spill rows 9 and 13 (5 tracks,
    heading 0), and a quiet crossing leaving it along y (cols 30-32, rows 13-30, 5 tracks, heading pi/2)."""
    count = np.zeros((40, 60))
    direction = np.full(count.shape, np.nan)
    count[10:13, :] = 100.0
    direction[10:13, :] = 0.0
    count[[9, 13], :] = 5.0
    direction[[9, 13], :] = 0.0
    count[13:31, 30:33] = 5.0
    direction[13:31, 30:33] = 0.5 * np.pi
    return count, direction


def test_cross_section_keeps_a_quiet_way_that_branches_off_and_suppresses_spill():
    from pedsem_ros.semantics.intensity import cross_section_local_factor
    count, direction = _sidewalk_and_crossing()
    across = cross_section_local_factor(count, direction, 21)
    square = local_factor(count, 21)
    # The crossing next to the band: the square window divides it by the band, the segment across
    # the crossing (along x) sees only crossing cells.
    assert square[15, 31] == pytest.approx(0.05)
    assert across[15:31, 30:33] == pytest.approx(np.ones((16, 3)))
    # Spill beside the band (heading along x): the segment along y reaches the band.
    assert across[9, 5] == pytest.approx(0.05)
    assert across[13, 5] == pytest.approx(0.05)
    assert across[11, 5] == 1.0
    # Empty cells stay 0.
    assert across[35, 5] == 0.0


def test_cross_section_falls_back_to_the_square_window_without_a_direction():
    from pedsem_ros.semantics.intensity import cross_section_local_factor
    count, direction = _sidewalk_and_crossing()
    unknown = np.full(count.shape, np.nan)
    assert np.array_equal(cross_section_local_factor(count, unknown, 21), local_factor(count, 21))
    with pytest.raises(ValueError, match='direction grid'):
        cross_section_local_factor(count, unknown[:, :-1], 21)


def test_cross_section_on_a_diagonal_band():
    from pedsem_ros.semantics.intensity import cross_section_local_factor
    rows, cols = np.indices((50, 50))
    offset = rows - cols                       # the band runs along x = y (heading pi/4)
    count = np.where(np.abs(offset) <= 1, 80.0, np.where(np.abs(offset) == 3, 4.0, 0.0))
    direction = np.where(count > 0, 0.25 * np.pi, np.nan)
    # a quiet way across the band's end region, heading -pi/4 (perpendicular to the band)
    across = cross_section_local_factor(count, direction, 11)
    inner = (np.abs(offset) == 3) & (rows > 10) & (rows < 40)
    assert np.allclose(across[inner], 4.0 / 80.0)
    core = (np.abs(offset) <= 1) & (rows > 10) & (rows < 40)
    assert np.allclose(across[core], 1.0)
    # the direction is axial: heading pi/4 + pi gives the same factor
    assert np.allclose(cross_section_local_factor(count, direction + np.pi, 11), across)


def test_pedestrian_intensity_with_a_direction_uses_the_cross_section():
    from pedsem_ros.semantics.intensity import cross_section_local_factor
    count, direction = _sidewalk_and_crossing()
    got = pedestrian_intensity(count, 21, 3.0, direction)
    want = cross_section_local_factor(count, direction, 21) * global_factor(count, 3.0)
    assert np.allclose(got, want, atol=1e-6)
