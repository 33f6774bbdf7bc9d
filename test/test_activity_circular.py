"""Circular statistics and the projected normal moments (paper III-C.2)."""
import math

import numpy as np
import pytest

from pedsem_ros.activity.circular import (
    abs_angle_difference,
    angle_difference,
    axial_angle_difference,
    circular_mean,
    circular_variance,
    isotropic_mean_resultant_length,
    projected_normal_density,
    projected_normal_direction,
    projected_normal_moment,
    wrap_angle,
)


def test_wrap_angle_range_and_boundary():
    angles = np.array([-3 * math.pi, -math.pi, -0.5, 0.0, math.pi, 3 * math.pi, 7.0])
    wrapped = wrap_angle(angles)
    assert np.all(wrapped > -math.pi) and np.all(wrapped <= math.pi)
    np.testing.assert_allclose(wrapped, [math.pi, math.pi, -0.5, 0.0, math.pi, math.pi, 7.0 - 2 * math.pi],
                               atol=1e-12)


def test_one_and_359_degrees_are_two_degrees_apart():
    a, b = math.radians(1.0), math.radians(359.0)
    assert math.degrees(abs_angle_difference(a, b)) == pytest.approx(2.0)
    assert math.degrees(angle_difference(a, b)) == pytest.approx(2.0)
    assert math.degrees(angle_difference(b, a)) == pytest.approx(-2.0)
    assert math.degrees(circular_mean(np.radians([1.0, 359.0]))) == pytest.approx(0.0, abs=1e-9)
    assert circular_variance(np.radians([1.0, 359.0])) == pytest.approx(1.0 - math.cos(math.radians(1.0)))
    # Undirected lines: 10 deg and 190 deg are the same line.
    assert axial_angle_difference(math.radians(10.0), math.radians(190.0)) == pytest.approx(0.0, abs=1e-12)
    assert math.degrees(axial_angle_difference(0.0, math.radians(100.0))) == pytest.approx(80.0)


def test_circular_mean_of_opposite_directions_has_unit_variance():
    assert circular_variance(np.array([0.0, math.pi])) == pytest.approx(1.0, abs=1e-12)


def test_isotropic_closed_form_limits():
    assert isotropic_mean_resultant_length(0.0) == 0.0
    assert isotropic_mean_resultant_length(1e4) == pytest.approx(1.0, abs=1e-8)
    rho = np.linspace(0.0, 30.0, 301)
    assert np.all(np.diff(isotropic_mean_resultant_length(rho)) > 0.0)


@pytest.mark.parametrize('rho', [0.05, 0.5, 1.0, 2.0, 5.0, 20.0, 39.0, 41.0, 200.0])
def test_moment_matches_isotropic_closed_form(rho):
    # Mean along an arbitrary direction: |E| is the closed form, arg E the mean direction.
    direction = 2.3
    sigma = 0.4
    moment = projected_normal_moment(rho * sigma * math.cos(direction), rho * sigma * math.sin(direction),
                                     sigma ** 2, sigma ** 2)
    assert abs(moment) == pytest.approx(isotropic_mean_resultant_length(rho), abs=3e-6)
    assert float(np.angle(moment)) == pytest.approx(direction, abs=1e-9)


def test_moment_matches_monte_carlo():
    rng = np.random.default_rng(3)
    cases = [(1.3, 0.2, 0.01, 0.02), (0.1, 0.0, 1.0, 1.0), (0.5, -0.5, 0.3, 0.01),
             (0.0, 0.01, 2.0, 1e-4), (-0.8, 0.3, 0.05, 0.6), (0.02, -0.01, 1e-4, 1.0)]
    n = 400_000
    for mx, my, vx, vy in cases:
        samples = rng.normal([mx, my], np.sqrt([vx, vy]), size=(n, 2))
        mc = np.mean(np.exp(1j * np.arctan2(samples[:, 1], samples[:, 0])))
        # 4 standard errors of a mean of unit complex numbers.
        assert abs(projected_normal_moment(mx, my, vx, vy) - mc) < 4.0 / math.sqrt(n), (mx, my, vx, vy)


def test_moment_matches_fine_density_quadrature():
    """Against a brute-force quadrature of the PN density over theta, over a wide parameter range."""
    rng = np.random.default_rng(7)
    n = 80
    mx = rng.normal(size=n) * rng.choice([0.01, 0.3, 1.5], n)
    my = rng.normal(size=n) * rng.choice([0.01, 0.3, 1.5], n)
    vx = 10 ** rng.uniform(-3, 0.5, n)
    vy = vx * 10 ** rng.uniform(-1.5, 1.5, n)
    theta = np.linspace(-math.pi, math.pi, 40_001)[:-1]
    step = 2 * math.pi / theta.size
    cov = np.zeros((n, 1, 2, 2))
    cov[:, 0, 0, 0], cov[:, 0, 1, 1] = vx, vy
    density = projected_normal_density(theta[None, :], np.column_stack([mx, my])[:, None, :], cov)
    usable = np.abs(density.sum(axis=1) * step - 1.0) < 1e-7   # resolved by the brute-force grid
    assert usable.sum() > 0.8 * n
    reference = (density * np.exp(1j * theta)[None, :]).sum(axis=1) * step
    moment = projected_normal_moment(mx, my, vx, vy)
    assert np.max(np.abs(moment - reference)[usable]) < 1e-5


def test_density_integrates_to_one_for_a_full_covariance():
    theta = np.linspace(-math.pi, math.pi, 20_001)[:-1]
    density = projected_normal_density(theta, np.array([0.4, -0.2]), np.array([[0.3, 0.1], [0.1, 0.2]]))
    assert np.all(density > 0.0)
    assert density.sum() * (2 * math.pi / theta.size) == pytest.approx(1.0, abs=1e-9)


def test_degenerate_cases():
    assert projected_normal_moment(0.0, 0.0, 1.0, 1.0) == 0.0
    assert projected_normal_moment(3.0, 4.0, 0.0, 0.0) == pytest.approx(0.6 + 0.8j)
    mean, var = projected_normal_direction(np.array([0.0, 1.0]), np.array([0.0, 0.0]),
                                           np.array([1.0, 1e-4]), np.array([1.0, 1e-4]))
    assert mean[0] == 0.0 and var[0] == 1.0
    assert mean[1] == pytest.approx(0.0, abs=1e-12) and 0.0 < var[1] < 1e-3
    with pytest.raises(ValueError):
        projected_normal_moment(1.0, 0.0, -1.0, 1.0)


def test_direction_is_vectorised_and_wraps_at_pi():
    # Mean velocity pointing just below -x: the circular mean must be near +-pi, in (-pi, pi].
    mx = np.full((3, 4), -1.0)
    my = np.full((3, 4), -1e-9)
    mean, var = projected_normal_direction(mx, my, np.full((3, 4), 0.01), np.full((3, 4), 0.01))
    assert mean.shape == (3, 4)
    assert np.all(mean > -math.pi) and np.all(mean <= math.pi)
    assert np.all(abs_angle_difference(mean, math.pi) < 1e-6)
    assert np.all((var > 0.0) & (var < 0.01))
