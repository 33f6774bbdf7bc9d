"""Gibbs marginals of the path MRF: known answers, exact enumeration, calibration, the pruned chain."""
import itertools

import numpy as np
import pytest
from scipy.special import expit

from pedsem_ros.semantics.marginals import gibbs_marginals
from pedsem_ros.semantics.mrf import gaussian_cost, minimise_binary_mrf, potts_energy


def test_without_smoothing_the_marginals_are_the_per_cell_posterior():
    rng = np.random.default_rng(0)
    u0, u1 = rng.normal(0.0, 2.0, (20, 30)), rng.normal(0.0, 2.0, (20, 30))
    np.testing.assert_allclose(gibbs_marginals(u0, u1, 0.0, n_sweeps=3), expit(u0 - u1), rtol=1e-12)


@pytest.mark.parametrize('connectivity', [4, 8])
def test_marginals_match_exact_enumeration_on_a_small_field(connectivity):
    rng = np.random.default_rng(1)
    shape = (3, 3)
    u0, u1 = rng.normal(0.0, 1.0, shape), rng.normal(0.0, 1.0, shape)
    beta = 0.7
    weights, expected = [], np.zeros(shape)
    for bits in itertools.product([False, True], repeat=9):
        labels = np.array(bits).reshape(shape)
        weight = np.exp(-potts_energy(labels, u0, u1, beta, connectivity))
        weights.append(weight)
        expected += weight * labels
    expected /= sum(weights)
    estimate = gibbs_marginals(u0, u1, beta, connectivity, n_sweeps=20000, random_state=2, tolerance=np.inf)
    np.testing.assert_allclose(estimate, expected, atol=0.01)


def _reliability(probability, truth, bins=10):
    index = np.clip((probability * bins).astype(int), 0, bins - 1)
    rows, ece = [], 0.0
    for b in range(bins):
        members = index == b
        if members.any():
            gap = abs(probability[members].mean() - truth[members].mean())
            rows.append((int(members.sum()), gap))
            ece += members.mean() * gap
    return rows, ece


@pytest.mark.parametrize('beta,connectivity', [(0.6, 4), (0.5, 8)])
def test_marginals_are_calibrated_on_a_field_drawn_from_the_model(beta, connectivity):
    """Truth drawn from the Potts prior (a long Gibbs chain), intensities from two overlapping
    Gaussians: cells with marginal ~p are path ~p of the time (every bin of 10 within 0.06,
    expected calibration error under 0.02), and the marginals beat the per-cell posterior and the
    0/1 minimum-cut labelling in log loss."""
    shape = (128, 128)
    zero = np.zeros(shape)
    _, truth = gibbs_marginals(zero, zero, beta, connectivity, n_sweeps=1, burn_in=400, random_state=1,
                               return_sample=True)
    assert 0.05 < truth.mean() < 0.95
    rng = np.random.default_rng(2)
    values = np.where(truth, rng.normal(0.6, 0.3, shape), rng.normal(0.0, 0.3, shape))
    u0, u1 = gaussian_cost(values, 0.0, 0.3), gaussian_cost(values, 0.6, 0.3)
    cut = minimise_binary_mrf(u0, u1, beta, connectivity)
    marginal = gibbs_marginals(u0, u1, beta, connectivity, init=cut.labels, n_sweeps=100, random_state=3)
    rows, ece = _reliability(marginal, truth)
    assert ece < 0.02
    assert all(gap < 0.06 for count, gap in rows if count >= 100)

    def log_loss(p):
        p = np.clip(p, 1e-9, 1.0 - 1e-9)
        return float(-np.mean(np.where(truth, np.log(p), np.log1p(-p))))

    assert log_loss(marginal) < log_loss(expit(u0 - u1)) < log_loss(cut.labels.astype(float))


def test_pruned_chain_agrees_with_the_chain_over_every_cell():
    """Walked strips in a quiet map: leaving the certain cells out changes the marginals by about
    the Monte Carlo noise between two seeds of the full chain (a slowly mixing pair of cells on a
    strip edge differs by up to 0.06 between any two chains)."""
    rng = np.random.default_rng(4)
    shape = (60, 90)
    truth = np.zeros(shape, dtype=bool)
    truth[20:24, :] = True
    truth[:, 40:43] = True
    values = np.clip(np.where(truth, rng.normal(0.4, 0.25, shape), rng.normal(0.0, 0.02, shape)), 0.0, 1.0)
    u0, u1 = gaussian_cost(values, 0.0, 0.03), gaussian_cost(values, 0.4, 0.25)
    cut = minimise_binary_mrf(u0, u1, 1.0)
    pruned = gibbs_marginals(u0, u1, 1.0, init=cut.labels, n_sweeps=400, random_state=5)
    full = gibbs_marginals(u0, u1, 1.0, init=cut.labels, n_sweeps=400, random_state=5, tolerance=np.inf)
    other_seed = gibbs_marginals(u0, u1, 1.0, init=cut.labels, n_sweeps=400, random_state=6, tolerance=np.inf)
    noise = np.max(np.abs(full - other_seed))
    assert noise < 0.1 and np.max(np.abs(pruned - full)) < 0.1
    assert np.mean(np.abs(pruned - full)) <= 2.0 * np.mean(np.abs(full - other_seed)) + 1e-4


def test_mask_and_bad_arguments():
    u = np.zeros((4, 5))
    mask = np.ones((4, 5), dtype=bool)
    mask[0, 0] = False
    out = gibbs_marginals(u, u + 1.0, 0.5, mask=mask, n_sweeps=5)
    assert np.isnan(out[0, 0]) and np.all(np.isfinite(out[mask]))
    with pytest.raises(ValueError):
        gibbs_marginals(u, u, -1.0)
    with pytest.raises(ValueError):
        gibbs_marginals(u, u, 1.0, n_sweeps=0)
    with pytest.raises(ValueError):
        gibbs_marginals(u, np.zeros((3, 3)), 1.0)
