"""Local spread of velocities about the field: a smoothed 2 x 2 covariance per place."""
import numpy as np
import pytest

from pedsem_ros.activity.local_spread import (
    LocalSpreadError,
    LocalVelocitySpread,
    gaussian_logpdf_cov,
    weighted_bidirectional_logpdf_cov,
)
from pedsem_ros.activity.travel_sense import weighted_bidirectional_logpdf
from pedsem_ros.core.tracks import Track


def _region_tracks(y0, cov, n_tracks, seed, first_id):
    """Eastbound tracks along y = y0 with velocity residuals drawn from N(0, cov)."""
    rng = np.random.default_rng(seed)
    tracks, residuals = [], []
    for k in range(n_tracks):
        t = 10.0 * k + 0.4 * np.arange(40)
        xy = np.column_stack([1.3 * (t - t[0]), np.full(40, y0 + rng.uniform(-1, 1))])
        r = rng.multivariate_normal([0.0, 0.0], cov, 40)
        tracks.append(Track(first_id + k, t, xy, np.array([1.3, 0.0]) + r))
        residuals.append(r)
    return tracks, residuals


def test_local_covariances_are_recovered_and_fall_back_to_the_global_one():
    narrow = np.array([[0.09, 0.0], [0.0, 0.01]])
    wide = np.array([[0.25, 0.1], [0.1, 0.25]])
    a, ra = _region_tracks(0.0, narrow, 60, seed=0, first_id=0)
    b, rb = _region_tracks(40.0, wide, 60, seed=1, first_id=100)
    model = LocalVelocitySpread().fit(a + b, np.concatenate(ra + rb))
    cov = model.predict(np.array([[25.0, 0.0], [25.0, 40.0], [25.0, 400.0]]))
    # Shrinkage towards the global covariance (its weight chosen by cross-validation) leaves a
    # little of it in each region: far closer to the local truth than to the global one.
    np.testing.assert_allclose(cov[0, :2], [0.09, 0.0], atol=0.02)
    assert cov[0, 2] < 0.04 < model.global_cov_[2]
    np.testing.assert_allclose(cov[1], [0.25, 0.1, 0.25], rtol=0.25)
    np.testing.assert_allclose(cov[2], model.global_cov_, rtol=1e-6)
    np.testing.assert_allclose(model.global_cov_, [0.17, 0.05, 0.13], rtol=0.15)


def test_gaussian_with_covariance_known_answers():
    rng = np.random.default_rng(2)
    d = rng.normal(size=(20, 2))
    cov = np.array([[0.3, 0.1], [0.1, 0.2]])
    from scipy.stats import multivariate_normal
    np.testing.assert_allclose(gaussian_logpdf_cov(d, np.tile([0.3, 0.1, 0.2], (20, 1))),
                               multivariate_normal(np.zeros(2), cov).logpdf(d))
    mean, var = rng.normal(size=(20, 2)), rng.uniform(0.1, 0.5, (20, 2))
    p = rng.random(20)
    diagonal = np.column_stack([var[:, 0], np.zeros(20), var[:, 1]])
    np.testing.assert_allclose(weighted_bidirectional_logpdf_cov(d, mean, diagonal, p),
                               weighted_bidirectional_logpdf(d, mean, var, p))


def test_mixture_with_covariance_integrates_to_one():
    g = np.linspace(-4, 4, 401)
    vx, vy = np.meshgrid(g, g)
    v = np.column_stack([vx.ravel(), vy.ravel()])
    n = len(v)
    dens = np.exp(weighted_bidirectional_logpdf_cov(v, np.tile([1.0, 0.5], (n, 1)),
                                                    np.tile([0.2, -0.08, 0.1], (n, 1)), np.full(n, 0.7)))
    assert dens.sum() * (g[1] - g[0]) ** 2 == pytest.approx(1.0, abs=1e-6)


def test_bad_input_gives_a_clear_error():
    tracks, r = _region_tracks(0.0, np.eye(2) * 0.1, 3, seed=3, first_id=0)
    with pytest.raises(LocalSpreadError, match='no track'):
        LocalVelocitySpread().fit([], np.zeros((0, 2)))
    with pytest.raises(LocalSpreadError, match='residuals'):
        LocalVelocitySpread().fit(tracks, np.zeros((5, 2)))
    with pytest.raises(LocalSpreadError, match='bandwidth'):
        LocalVelocitySpread(bandwidth=-1.0).fit(tracks, np.concatenate(r))
