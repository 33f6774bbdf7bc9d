"""GP variances by Cholesky factors and triangular solves (pedsem_ros.activity.gp_variance)."""
import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel

from pedsem_ros.activity.gp import SparseGPRegressor
from pedsem_ros.activity.gp_kernel import GPHyperparameters, se_kernel
from pedsem_ros.activity.gp_variance import KEEP_RADIUS, VarianceWindow
from pedsem_ros.core.grid import GridGeometry

threadpoolctl = pytest.importorskip('threadpoolctl')

ELL, SY, JITTER = 1.5, 1.0, 1e-8
LO, HI = np.array([-2.0, -2.0]), np.array([8.0, 8.0])     # window around data in [0, 6]^2, m


@pytest.fixture(autouse=True)
def single_blas_thread():
    with threadpoolctl.threadpool_limits(1, 'blas'):
        yield


def dense_window(noise_std, n=400, seed=0):
    """400 tuples over 6 m x 6 m: more data than lattice nodes, so the window is DTC."""
    X = np.random.default_rng(seed).uniform(0.0, 6.0, (n, 2))
    hp = GPHyperparameters(ELL, SY, noise_std)
    return X, hp, VarianceWindow(X, hp, LO, HI, 1.5, KEEP_RADIUS, JITTER)


def dtc_references(window, X, noise_std, Xs):
    """DTC latent variance ``sy^2 - k'Kuu^-1 k + k'P^-1 k``: by dense solves, and by the former
    explicit-inverse formula ``sy^2 - k'(Kuu^-1 - P^-1)k``."""
    Z = window.support
    Kuu = se_kernel(Z, Z, ELL, SY ** 2)
    Kuu[np.diag_indices_from(Kuu)] += JITTER * SY ** 2
    Kuf = se_kernel(Z, X, ELL, SY ** 2)
    P = Kuu + Kuf @ Kuf.T / noise_std ** 2
    Ks = se_kernel(Z, Xs, ELL, SY ** 2)
    solved = SY ** 2 - np.einsum('ij,ij->j', Ks, np.linalg.solve(Kuu, Ks)) + np.einsum(
        'ij,ij->j', Ks, np.linalg.solve(P, Ks))
    inverse = SY ** 2 - np.einsum('ij,ij->j', Ks, (np.linalg.inv(Kuu) - np.linalg.inv(P)) @ Ks)
    return solved, inverse


def test_dtc_variance_equals_the_textbook_formula():
    X, hp, window = dense_window(0.2)
    assert not window.exact and len(window.kept) == 121
    Xs = np.random.default_rng(1).uniform(-1.0, 7.0, (300, 2))
    var = window.predict(Xs)
    solved, inverse = dtc_references(window, X, 0.2, Xs)
    np.testing.assert_allclose(var, solved, rtol=0.0, atol=1e-10)
    np.testing.assert_allclose(var, inverse, rtol=0.0, atol=1e-7)    # the old formula, less accurate
    assert np.all(var > 0.0) and np.all(var < SY ** 2)


def test_grid_block_equals_the_point_path():
    """The Kronecker evaluation on a grid block (quadratic-form matrix from the factors) equals the
    per-point triangular solves, for a DTC window and for an exact one."""
    xs, ys = np.linspace(-1.0, 7.0, 17), np.linspace(-1.0, 7.0, 13)
    gx, gy = np.meshgrid(xs, ys)
    cells = np.column_stack([gx.ravel(), gy.ravel()])
    for n in (400, 30):
        _, _, window = dense_window(0.2, n=n)
        assert window.exact == (n == 30)
        block = window.predict_block(xs, ys)
        np.testing.assert_allclose(block, window.predict(cells).reshape(block.shape), rtol=0.0, atol=1e-10)


@pytest.mark.parametrize('noise_std', [0.2, 0.01, 1e-3])
def test_exact_variance_matches_sklearn_and_is_non_negative(noise_std):
    """Few data, all within one window's margin: the exact path, against scikit-learn's std, down
    to a noise level where the posterior variance near the data is ~1e-7 sigma_y^2."""
    rng = np.random.default_rng(2)
    X = rng.uniform(0.0, 3.0, (40, 2))
    y = np.sin(X[:, 0]) + rng.normal(0.0, 0.1, len(X))
    model = SparseGPRegressor(ELL, SY, noise_std, optimize=False).fit(X, y)
    ref = GaussianProcessRegressor(ConstantKernel(SY ** 2, 'fixed') * RBF(ELL, 'fixed'), alpha=noise_std ** 2,
                                   optimizer=None).fit(X, y)
    Xs = np.vstack([X, rng.uniform(-2.0, 5.0, (200, 2))])
    _, var = model.predict(Xs)
    _, std = ref.predict(Xs, return_std=True)
    np.testing.assert_allclose(var, std ** 2, rtol=0.0, atol=1e-8)
    assert np.all(var >= 0.0) and np.all(var <= SY ** 2)
    geometry = GridGeometry(0.25, 28, 28, -2.0, -2.0)
    _, grid_var = model.predict_grid(geometry, dtype=np.float64)
    _, grid_std = ref.predict(geometry.cell_centres_flat(), return_std=True)
    np.testing.assert_allclose(grid_var.ravel(), grid_std ** 2, rtol=0.0, atol=1e-8)


@pytest.mark.parametrize('noise_std', [0.05, 0.01])
def test_dtc_variances_stay_in_range_with_little_noise(noise_std):
    """Dense data and little noise (posterior variance ~1e-5 sigma_y^2): no cancellation below 0."""
    X, hp, window = dense_window(noise_std)
    xs = ys = np.linspace(-1.0, 7.0, 33)
    block = window.predict_block(xs, ys)
    solved, _ = dtc_references(window, X, noise_std, np.column_stack([a.ravel() for a in np.meshgrid(xs, ys)]))
    assert np.all(block > 0.0) and np.all(block <= SY ** 2)
    np.testing.assert_allclose(block.ravel(), solved, rtol=0.0, atol=1e-7)
