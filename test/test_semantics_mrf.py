"""Binary Potts MRF: exact minimum cut against brute force, the persistency reduction, ICM, unaries."""
import itertools
import math

import numpy as np
import pytest

from pedsem_ros.semantics.mrf import (
    TwoClassGaussian,
    gaussian_cost,
    icm,
    minimise_binary_mrf,
    potts_energy,
    probability_unaries,
    remove_small_fragments,
    smooth_probability,
)


def _brute_force(unary0, unary1, beta, connectivity, mask=None):
    """Minimum energy over every labelling, enumerated and evaluated independently of mrf.py."""
    height, width = unary0.shape
    mask = np.ones(unary0.shape, dtype=bool) if mask is None else mask
    flat_mask = mask.ravel()
    labels = np.array(list(itertools.product((0, 1), repeat=unary0.size)), dtype=bool)
    labels = labels[~np.any(labels & ~flat_mask, axis=1)]
    energy = np.where(labels, unary1.ravel(), unary0.ravel())[:, flat_mask].sum(axis=1)
    steps = [(0, 1, beta), (1, 0, beta)]
    if connectivity == 8:
        steps += [(1, 1, beta / math.sqrt(2)), (1, -1, beta / math.sqrt(2))]
    for r, c in itertools.product(range(height), range(width)):
        for dr, dc, weight in steps:
            r2, c2 = r + dr, c + dc
            if 0 <= r2 < height and 0 <= c2 < width and mask[r, c] and mask[r2, c2]:
                a, b = r * width + c, r2 * width + c2
                energy = energy + weight * (labels[:, a] != labels[:, b])
    best = int(np.argmin(energy))
    return float(energy[best]), labels[best].reshape(unary0.shape)


@pytest.mark.parametrize('connectivity', [4, 8])
def test_min_cut_is_the_exact_optimum_on_small_grids(connectivity):
    rng = np.random.default_rng(7)
    for trial in range(12):
        shape = (3, 4)
        unary0 = rng.normal(0.0, 1.0, shape)
        unary1 = rng.normal(0.0, 1.0, shape)
        beta = rng.uniform(0.0, 1.5)
        mask = rng.random(shape) > 0.2 if trial % 3 == 0 else None
        best, _ = _brute_force(unary0, unary1, beta, connectivity, mask)
        for reduce in (True, False):
            result = minimise_binary_mrf(unary0, unary1, beta, connectivity, mask=mask, reduce=reduce)
            assert result.energy <= best + result.suboptimality_bound
            assert result.energy == pytest.approx(best, abs=1e-3)
            if mask is not None:
                assert not np.any(result.labels & ~mask)
        # ICM is only a local minimum: never better than the optimum.
        assert potts_energy(icm(unary0, unary1, beta, connectivity, mask), unary0, unary1, beta,
                            connectivity, mask) >= best - 1e-9


def test_min_cut_beats_icm_where_icm_gets_stuck():
    # A weakly class-preferring block surrounded by strong non-class cells: every single flip
    # costs more boundary than it gains, so ICM keeps the unary labelling; the cut does better.
    unary0 = np.zeros((6, 6))
    unary1 = np.full((6, 6), 2.0)
    unary1[1:5, 1:5] = -0.9   # each block cell prefers the class by 0.9 < 2 beta at a corner
    beta = 0.5
    cut = minimise_binary_mrf(unary0, unary1, beta)
    start = np.zeros((6, 6), dtype=bool)
    local = icm(unary0, unary1, beta, init=start)
    assert cut.energy < potts_energy(local, unary0, unary1, beta)
    assert cut.labels[1:5, 1:5].all() and cut.labels.sum() == 16


def test_limits_of_beta():
    rng = np.random.default_rng(3)
    unary0 = rng.normal(size=(8, 9))
    unary1 = rng.normal(size=(8, 9))
    # beta = 0: independent cells, the unary argmin.
    np.testing.assert_array_equal(minimise_binary_mrf(unary0, unary1, 0.0).labels, unary1 < unary0)
    # Very large beta: one label everywhere, the one with the lower unary sum.
    labels = minimise_binary_mrf(unary0, unary1, 1e3).labels
    assert labels.all() == (unary1.sum() < unary0.sum()) and (labels.all() or not labels.any())


def test_reduction_is_exact_on_a_large_noisy_grid():
    rng = np.random.default_rng(11)
    truth = np.zeros((60, 70), dtype=bool)
    truth[20:35, :] = True
    truth[:, 40:48] = True
    values = truth * 0.7 + rng.normal(0.0, 0.3, truth.shape)
    unary0 = gaussian_cost(values, 0.0, 0.2)
    unary1 = gaussian_cost(values, 0.7, 0.3)
    for connectivity in (4, 8):
        full = minimise_binary_mrf(unary0, unary1, 0.8, connectivity, reduce=False)
        reduced = minimise_binary_mrf(unary0, unary1, 0.8, connectivity, reduce=True)
        assert reduced.n_free < full.n_free
        assert reduced.energy == pytest.approx(full.energy, abs=full.suboptimality_bound)
        assert np.mean(reduced.labels == truth) > 0.95


def test_scale_is_lowered_to_fit_int32_and_bound_reported():
    unary0 = np.array([[0.0, 1e7], [0.0, 0.0]])
    unary1 = np.array([[1.0, 0.0], [0.0, 2.0]])
    result = minimise_binary_mrf(unary0, unary1, 0.5, scale=1e6)
    assert result.scale < 1e6
    assert result.suboptimality_bound == pytest.approx((4 + 4) / result.scale)
    assert result.labels.tolist() == [[False, True], [False, False]]


def test_bad_inputs_raise():
    with pytest.raises(ValueError):
        minimise_binary_mrf(np.zeros((2, 2)), np.zeros((2, 3)), 1.0)
    with pytest.raises(ValueError):
        minimise_binary_mrf(np.zeros((2, 2)), np.full((2, 2), np.inf), 1.0)
    with pytest.raises(ValueError):
        minimise_binary_mrf(np.zeros((2, 2)), np.zeros((2, 2)), -1.0)
    with pytest.raises(ValueError):
        minimise_binary_mrf(np.zeros((2, 2)), np.zeros((2, 2)), 1.0, connectivity=6)


def test_gaussian_cost_is_the_paper_unary():
    assert gaussian_cost(np.array([0.5]), 0.5, 0.2)[0] == pytest.approx(math.log(math.sqrt(2 * math.pi) * 0.2))
    assert gaussian_cost(np.array([0.9]), 0.5, 0.2)[0] == pytest.approx(
        math.log(math.sqrt(2 * math.pi) * 0.2) + 0.16 / 0.08)


def test_two_class_gaussian_supervised_and_em():
    rng = np.random.default_rng(5)
    low = rng.normal(0.05, 0.03, 4000)
    high = rng.normal(0.7, 0.1, 1000)
    values = np.concatenate([low, high])
    labels = np.r_[np.zeros(4000, bool), np.ones(1000, bool)]
    supervised = TwoClassGaussian().fit(values, labels)
    np.testing.assert_allclose(supervised.mean_, [low.mean(), high.mean()])
    np.testing.assert_allclose(supervised.std_, [low.std(), high.std()])
    em = TwoClassGaussian().fit(values)
    assert em.converged_
    np.testing.assert_allclose(em.mean_, [0.05, 0.7], atol=0.01)
    np.testing.assert_allclose(em.std_, [0.03, 0.1], atol=0.01)
    assert em.weight_ == pytest.approx(0.2, abs=0.01)
    # Posterior with equal priors is 1/2 where the two costs are equal (between the means).
    grid = np.linspace(em.mean_[0], em.mean_[1], 20001)
    cost0, cost1 = em.unaries(grid)
    equal = grid[np.argmin(np.abs(cost0 - cost1))]
    assert em.posterior(np.array([equal]))[0] == pytest.approx(0.5, abs=0.01)
    assert em.posterior(np.array([em.mean_[1]]), prior=0.5)[0] > 0.99
    # Standard deviations are floored.
    floored = TwoClassGaussian(min_std=0.05).fit(np.r_[np.zeros(50), np.ones(50)])
    assert np.all(floored.std_ >= 0.05)


def test_probability_unaries_and_smoothing():
    unary0, unary1 = probability_unaries(np.array([[0.9, np.nan]]))
    assert unary0[0, 0] == pytest.approx(-math.log(0.1)) and unary1[0, 0] == pytest.approx(-math.log(0.9))
    assert unary0[0, 1] == 0.0 and unary1[0, 1] == 0.0
    # An isolated confident-ish cell is removed by smoothing; a block survives.
    p = np.full((10, 10), 0.1)
    p[2, 2] = 0.7
    p[5:9, 5:9] = 0.8
    labels = smooth_probability(p, beta=1.0).labels
    assert not labels[2, 2] and labels[5:9, 5:9].all() and labels.sum() == 16


def test_remove_small_fragments():
    labels = np.zeros((8, 8), dtype=bool)
    labels[0, 0] = True
    labels[3:6, 3:6] = True
    labels[7, 6:8] = True
    kept = remove_small_fragments(labels, 3)
    assert kept.sum() == 9 and kept[4, 4] and not kept[0, 0]
    np.testing.assert_array_equal(remove_small_fragments(labels, 0), labels)
