"""Feature models of the naive Bayes classifiers: normalisation, known values, posteriors."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from pedsem_ros.semantics import feature_models as fm


def _integral(density, low, high):
    value, _ = quad(lambda v: float(density(np.array([v]))[0]), low, high, limit=200)
    return value


@pytest.mark.parametrize('density', [fm.perpendicular_direction_density, fm.parallel_direction_density,
                                     fm.uniform_direction_density])
def test_direction_densities_integrate_to_one(density):
    assert _integral(density, 0.0, math.pi / 2) == pytest.approx(1.0, abs=1e-9)
    # No mass outside [0, pi/2].
    assert density(np.array([-0.1, math.pi / 2 + 0.1])).tolist() == [0.0, 0.0]


def test_direction_density_known_values():
    assert fm.perpendicular_direction_density(np.array([math.pi / 2]))[0] == pytest.approx(4.0 / math.pi)
    assert fm.perpendicular_direction_density(np.array([0.0]))[0] == 0.0
    assert fm.parallel_direction_density(np.array([0.0]))[0] == pytest.approx(4.0 / math.pi)
    # The paper's unnormalised (4/pi) Delta integrates to pi/2, not 1: the normalised one is 2/pi of it.
    delta = np.linspace(0.0, math.pi / 2, 7)
    np.testing.assert_allclose(fm.perpendicular_direction_density(delta), (2.0 / math.pi) * (4.0 / math.pi) * delta)


@pytest.mark.parametrize('v_min,v_max', [(0.0, 1.0), (0.05, 0.6)])
def test_direction_variance_densities_integrate_to_one(v_min, v_max):
    cls = _integral(lambda v: fm.direction_variance_densities(v, v_min, v_max)[0], v_min, v_max)
    other = _integral(lambda v: fm.direction_variance_densities(v, v_min, v_max)[1], v_min, v_max)
    assert cls == pytest.approx(1.0, abs=1e-9)
    assert other == pytest.approx(1.0, abs=1e-9)
    c, o = fm.direction_variance_densities(np.array([v_min, v_max]), v_min, v_max)
    assert c[0] == pytest.approx(2.0 / (v_max - v_min)) and c[1] == 0.0
    assert o[0] == pytest.approx(1.0 / (v_max - v_min))


def test_direction_variance_degenerate_range_is_uninformative():
    c, o = fm.direction_variance_densities(np.array([0.3, 0.3]), 0.3, 0.3)
    np.testing.assert_array_equal(c, o)


@pytest.mark.parametrize('radius', [1.0, 3.0])
def test_boundary_position_density_integrates_to_one(radius):
    assert _integral(lambda d: fm.boundary_position_density(d, radius), 0.0, radius) == pytest.approx(1.0, abs=1e-9)
    assert fm.boundary_position_density(np.array([0.0]), radius)[0] == pytest.approx(2.0 / radius)
    assert fm.boundary_position_density(np.array([radius * 1.01]), radius)[0] == 0.0


def test_uniform_position_density_covers_the_class_support():
    # Road 4 m wide (w/2 = 2 m) but radius 3 m: the non-class support must reach 3 m.
    width = np.array([4.0])
    assert _integral(lambda d: fm.uniform_position_density(d, width, 3.0), 0.0, 3.0) == pytest.approx(1.0, abs=1e-9)
    assert fm.uniform_position_density(np.array([2.5]), width, 3.0)[0] == pytest.approx(1.0 / 3.0)
    # Wide road: uniform on [0, w/2] as in the paper.
    assert fm.uniform_position_density(np.array([1.0]), np.array([10.0]), 3.0)[0] == pytest.approx(0.2)


def test_crossing_position_class_density_integrates_to_one():
    width = np.array([7.0])
    value, _ = quad(lambda s: float(fm.crossing_position_densities(np.array([s]), width, 1.2, 20.0)[0][0]),
                    -50.0, 60.0, points=[7.0])
    assert value == pytest.approx(1.0, abs=1e-7)
    c, o = fm.crossing_position_densities(np.array([7.0]), width, 1.0, 20.0)
    assert c[0] == pytest.approx(1.0 / math.sqrt(2.0 * math.pi))
    assert o[0] == pytest.approx(0.05)


def test_path_feature_likelihoods_sum_to_one_per_class():
    c, o = fm.path_feature_likelihoods(np.array([True, False]), 0.01, 0.3)
    assert c.tolist() == pytest.approx([0.99, 0.01])
    assert o.tolist() == pytest.approx([0.3, 0.7])
    with pytest.raises(ValueError):
        fm.path_feature_likelihoods(np.array([True]), 0.0, 0.3)


def test_acute_angle_is_undirected():
    road = np.zeros(6)
    direction = np.array([0.0, math.pi, -math.pi / 2, math.pi / 4, 3 * math.pi / 4, -3 * math.pi / 4])
    np.testing.assert_allclose(fm.acute_angle(direction, road),
                               [0.0, 0.0, math.pi / 2, math.pi / 4, math.pi / 4, math.pi / 4], atol=1e-12)
    assert fm.acute_angle(np.array([0.1]), np.array([math.pi - 0.1]))[0] == pytest.approx(0.2)


def test_naive_bayes_posterior_known_answer_and_zeros():
    # prior 0.2, likelihood ratio 2 * 3 = 6 -> odds 0.25 * 6 = 1.5 -> p = 0.6
    p = fm.naive_bayes_posterior(0.2, [np.array([2.0]), np.array([3.0])], [np.array([1.0]), np.array([1.0])])
    assert p[0] == pytest.approx(0.6)
    # Zero class likelihood -> 0, even when the other is zero as well; zero non-class -> 1.
    p = fm.naive_bayes_posterior(0.5, [np.array([0.0, 0.0, 1.0])], [np.array([1.0, 0.0, 0.0])])
    assert p.tolist() == [0.0, 0.0, 1.0]
    # Tiny likelihoods do not underflow in log space.
    p = fm.naive_bayes_posterior(0.5, [np.array([1e-200])] * 3, [np.array([2e-200])] * 3)
    assert p[0] == pytest.approx(1.0 / 9.0)
