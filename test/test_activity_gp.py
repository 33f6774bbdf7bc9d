"""Campus-scale GP regression against scikit-learn's exact GaussianProcessRegressor."""
import math

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from pedsem_ros.activity.gp import GPError, SparseGPRegressor, block_log_marginal_likelihood, spatial_blocks
from pedsem_ros.activity.gp_mean import ProcessConvolutionMean
from pedsem_ros.core.grid import GridGeometry

threadpoolctl = pytest.importorskip('threadpoolctl')


@pytest.fixture(autouse=True)
def single_blas_thread():
    """Small dense matrices: one BLAS thread avoids OpenBLAS oversubscription on a busy machine."""
    with threadpoolctl.threadpool_limits(1, 'blas'):
        yield


def field(X):
    return np.sin(X[:, 0] / 3.0) + 0.5 * np.cos(X[:, 1] / 2.0)


def data(n, extent, seed=0, noise=0.2):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0.0, 1.0, (n, 2)) * np.asarray(extent)
    return X, field(X) + rng.normal(0.0, noise, n)


def exact_latent(X, y, ell, sy, sn, Xs):
    """Exact posterior mean and latent variance (scikit-learn, fixed hyperparameters)."""
    ref = GaussianProcessRegressor(ConstantKernel(sy ** 2, 'fixed') * RBF(ell, 'fixed'), alpha=sn ** 2,
                                   optimizer=None).fit(X, y)
    mean, std = ref.predict(Xs, return_std=True)
    return mean, std ** 2


def test_block_likelihood_equals_sklearn_and_gradient_is_exact():
    X, y = data(120, (10, 8), seed=1)
    theta = np.log([1.7, 0.9, 0.25])
    ell, sy, sn = np.exp(theta)
    kernel = ConstantKernel(sy ** 2) * RBF(ell) + WhiteKernel(sn ** 2)
    sk = GaussianProcessRegressor(kernel, alpha=0.0, optimizer=None).fit(X, y)
    value, grad = block_log_marginal_likelihood(X, y, theta)
    assert value == pytest.approx(sk.log_marginal_likelihood_value_, rel=1e-10)
    for k in range(3):
        step = np.zeros(3)
        step[k] = 1e-5
        numeric = (block_log_marginal_likelihood(X, y, theta + step, False)[0]
                   - block_log_marginal_likelihood(X, y, theta - step, False)[0]) / 2e-5
        assert grad[k] == pytest.approx(numeric, rel=1e-5, abs=1e-6)


def test_hyperparameters_match_sklearn_on_one_block():
    X, y = data(300, (20, 10), seed=2)
    kernel = (ConstantKernel(1.0, (1e-6, 100.0)) * RBF(2.0, (0.25, 50.0))
              + WhiteKernel(0.09, (1e-6, 100.0)))
    sk = GaussianProcessRegressor(kernel).fit(X, y)
    ours = SparseGPRegressor(2.0, 1.0, 0.3, signal_std_bounds=(1e-3, 10.0), noise_std_bounds=(1e-3, 10.0)).fit(X, y)
    assert ours.n_hyper_blocks_ == 1
    hp = ours.hyperparameters_
    assert hp.length_scale == pytest.approx(sk.kernel_.k1.k2.length_scale, rel=1e-3)
    assert hp.signal_std == pytest.approx(math.sqrt(sk.kernel_.k1.k1.constant_value), rel=1e-3)
    assert hp.noise_std == pytest.approx(math.sqrt(sk.kernel_.k2.noise_level), rel=1e-3)
    assert ours.log_marginal_likelihood_value_ == pytest.approx(sk.log_marginal_likelihood_value_, abs=1e-4)


def test_composite_likelihood_is_nearly_as_good_as_the_exact_optimum():
    """Blocks a few length scales wide: the noise level is recovered and the predictions are as
    good as with the exact single-block optimum (held-out RMSE within 15 %)."""
    rng = np.random.default_rng(3)
    X = rng.uniform(0.0, 1.0, (1100, 2)) * [30.0, 15.0]
    y = np.sin(X[:, 0] / 1.2) * np.cos(X[:, 1] / 1.5) + rng.normal(0.0, 0.2, len(X))
    train, test = slice(0, 900), slice(900, None)
    exact = SparseGPRegressor(1.5, 1.0, 0.3, hyper_block_size=1000).fit(X[train], y[train])
    blocks = SparseGPRegressor(1.5, 1.0, 0.3, hyper_block_size=300).fit(X[train], y[train])
    assert exact.n_hyper_blocks_ == 1 and blocks.n_hyper_blocks_ == 4
    assert blocks.hyperparameters_.noise_std == pytest.approx(exact.hyperparameters_.noise_std, rel=0.1)
    assert blocks.hyperparameters_.length_scale == pytest.approx(exact.hyperparameters_.length_scale, rel=0.25)
    truth = np.sin(X[test, 0] / 1.2) * np.cos(X[test, 1] / 1.5)
    rmse = [np.sqrt(np.mean((m.predict(X[test], False)[0] - truth) ** 2)) for m in (exact, blocks)]
    assert rmse[1] < 1.15 * rmse[0]


@pytest.mark.parametrize('ell,sy,sn', [(1.5, 1.0, 0.2), (4.0, 1.2, 0.2), (1.0, 1.0, 0.05)])
def test_predictions_match_exact_gp(ell, sy, sn):
    """Data spanning many variance tiles; test points inside, at the edges and outside the data."""
    X, y = data(700, (30, 15), seed=4)
    model = SparseGPRegressor(ell, sy, sn, optimize=False).fit(X, y)
    rng = np.random.default_rng(5)
    Xs = rng.uniform(-0.2, 1.2, (800, 2)) * [30, 15]
    mean_ref, var_ref = exact_latent(X, y, ell, sy, sn, Xs)
    mean, var = model.predict(Xs)
    assert np.max(np.abs(mean - mean_ref)) < 1e-4 * sy
    assert np.max(np.abs(var - var_ref)) < 5e-3 * sy ** 2
    assert np.sqrt(np.mean((var - var_ref) ** 2)) < 1e-3 * sy ** 2
    geometry = GridGeometry(0.5, 80, 50, -5.0, -5.0)
    grid_mean, grid_var = model.predict_grid(geometry)
    mean_ref, var_ref = exact_latent(X, y, ell, sy, sn, geometry.cell_centres_flat())
    assert grid_mean.dtype == np.float32 and grid_mean.shape == geometry.shape
    assert np.max(np.abs(grid_mean.ravel() - mean_ref)) < 1e-4 * sy
    assert np.max(np.abs(grid_var.ravel() - var_ref)) < 5e-3 * sy ** 2


def test_far_from_data_is_the_prior():
    X, y = data(200, (10, 10), seed=6)
    model = SparseGPRegressor(1.0, 0.8, 0.2, optimize=False).fit(X, y)
    far = np.array([[200.0, 200.0], [-150.0, 3.0], [5.0, 60.0]])
    mean, var = model.predict(far)
    np.testing.assert_array_equal(mean, 0.0)
    np.testing.assert_allclose(var, 0.64)
    grid_mean, grid_var = model.predict_grid(GridGeometry(1.0, 50, 50, 100.0, 100.0))
    assert np.all(grid_mean == 0.0) and np.allclose(grid_var, 0.64)


def test_schwarz_cg_equals_direct_solve():
    X, y = data(600, (20, 15), seed=7)
    iterative = SparseGPRegressor(1.0, 1.0, 0.1, optimize=False).fit(X, y)
    assert iterative.cg_converged_ and 0 < iterative.cg_iterations_ < 60
    hp = iterative.hyperparameters_
    direct = ProcessConvolutionMean(X, y, hp, iterative.mean_density, iterative.cg_rtol, iterative.cg_maxiter,
                                    dense_nodes=10 ** 9)
    assert direct.iterations == 0
    Xs = np.random.default_rng(8).uniform(0, 1, (500, 2)) * [20, 15]
    np.testing.assert_allclose(iterative.predict(Xs, False)[0], direct.predict(Xs), atol=1e-6)


def test_spatial_blocks_partition_the_points():
    X = np.random.default_rng(9).uniform(0, 100, (1234, 2))
    blocks = spatial_blocks(X, 100)
    assert all(len(b) <= 100 for b in blocks)
    np.testing.assert_array_equal(np.sort(np.concatenate(blocks)), np.arange(1234))


def test_bad_input_is_rejected():
    with pytest.raises(GPError):
        SparseGPRegressor().fit(np.zeros((3, 3)), np.zeros(3))
    with pytest.raises(GPError):
        SparseGPRegressor().fit(np.zeros((3, 2)), np.zeros(2))
    with pytest.raises(GPError):
        SparseGPRegressor().fit(np.array([[0.0, np.nan]]), np.zeros(1))
    with pytest.raises(GPError):
        SparseGPRegressor().fit(np.zeros((0, 2)), np.zeros(0))
    with pytest.raises(GPError):
        SparseGPRegressor(length_scale_bounds=(2.0, 1.0)).fit(np.zeros((2, 2)) + [[0, 0], [1, 1]], np.ones(2))
