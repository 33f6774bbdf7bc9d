"""CLiFF-map (Kucner et al. 2017), the peer of the activity model in the held-out benchmark."""
import math

import numpy as np
import pytest

from pedsem_ros.evaluation.cliff_map import CliffMap, CliffMapError, mean_shift_modes


def _flow(n, senses, weights, seed, speed=1.3, spread=0.15, box=4.0):
    """Velocities of ``n`` samples uniform in a box: direction ``senses[k]`` with probability ``weights[k]``."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, box, (n, 2))
    which = rng.choice(len(senses), size=n, p=weights)
    theta = np.asarray(senses)[which] + rng.normal(0.0, spread, n)
    s = rng.normal(speed, 0.2, n)
    return xy, np.column_stack([s * np.cos(theta), s * np.sin(theta)])


def _modes(model, k):
    used = model.weights_[k] > 0
    return model.weights_[k][used], model.means_[k][used]


def test_recovers_the_two_modes_of_a_two_way_flow():
    xy, v = _flow(1500, [0.3, 0.3 + math.pi], [0.65, 0.35], seed=0)
    model = CliffMap().fit(xy, v)
    k = int(np.argmin(np.hypot(*(model.locations_ - 2.0).T)))
    weights, means = _modes(model, k)
    assert len(weights) == 2
    order = np.argsort(-weights)
    assert weights[order] == pytest.approx([0.65, 0.35], abs=0.1)
    assert means[order[0], 0] == pytest.approx(0.3, abs=0.05)
    assert abs(math.remainder(means[order[1], 0] - (0.3 + math.pi), 2 * math.pi)) < 0.05
    assert means[:, 1] == pytest.approx([1.3, 1.3], abs=0.05)
    # Most locations find exactly the two flows.
    assert np.mean(model.n_components_ == 2) > 0.8


def test_density_integrates_to_one_over_direction_and_speed():
    xy, v = _flow(800, [1.0, -2.0], [0.5, 0.5], seed=1, spread=0.4)
    model = CliffMap().fit(xy, v)
    theta, speed = np.meshgrid(np.linspace(-math.pi, math.pi, 721)[:-1], np.linspace(-3.0, 6.0, 901))
    for k in (0, len(model.locations_) // 2):
        at = np.tile(model.locations_[k], (theta.size, 1))
        density = np.exp(model.polar_logpdf(at, theta.ravel(), speed.ravel()))
        assert density.sum() * (2 * math.pi / 720) * (9.0 / 900) == pytest.approx(1.0, abs=1e-3)


def test_wrapping_at_pi_gives_one_mode_and_a_continuous_density():
    xy, v = _flow(800, [math.pi], [1.0], seed=2, spread=0.2)
    theta = np.arctan2(v[:, 1], v[:, 0])
    assert np.mean(theta > 0) == pytest.approx(0.5, abs=0.1)   # samples on both sides of +-pi
    model = CliffMap().fit(xy, v)
    k = int(np.argmin(np.hypot(*(model.locations_ - 2.0).T)))
    weights, means = _modes(model, k)
    assert len(weights) == 1
    assert abs(math.remainder(means[0, 0] - math.pi, 2 * math.pi)) < 0.05
    at = np.tile(model.locations_[k], (2, 1))
    both = model.polar_logpdf(at, np.array([math.pi - 1e-6, -math.pi + 1e-6]), np.array([1.3, 1.3]))
    assert both[0] == pytest.approx(both[1], abs=1e-4)


def test_mean_shift_finds_separated_modes_and_wraps():
    rng = np.random.default_rng(3)
    theta = np.r_[rng.normal(3.1, 0.1, 100), rng.normal(-3.1, 0.1, 100) , rng.normal(0.0, 0.1, 100)]
    theta = np.angle(np.exp(1j * theta))
    speed = rng.normal(1.2, 0.1, 300)
    modes, labels = mean_shift_modes(theta, speed, (0.15, 0.15))
    assert len(modes) == 2
    assert sorted(np.abs(modes[:, 0]).round(1).tolist()) == [0.0, 3.1]
    assert np.bincount(labels).tolist() in ([200, 100], [100, 200])


def test_cartesian_density_and_empty_locations():
    xy, v = _flow(600, [0.0], [1.0], seed=4)
    model = CliffMap().fit(xy, v)
    q = np.array([[2.0, 2.0]])
    vel = np.array([[1.2, 0.1]])
    polar = model.polar_logpdf(q, np.arctan2(vel[:, 1], vel[:, 0]), np.hypot(*vel.T))
    assert model.logpdf(q, vel)[0] == pytest.approx(polar[0] - math.log(np.hypot(1.2, 0.1)))
    assert model.logpdf(np.array([[50.0, 50.0]]), vel)[0] == -np.inf
    assert np.isnan(model.main_direction(np.array([[50.0, 50.0]])))[0]
    assert model.main_direction(q)[0] == pytest.approx(0.0, abs=0.05)


def test_bad_input_raises_a_clear_error():
    with pytest.raises(CliffMapError, match='shape'):
        CliffMap().fit(np.zeros((5, 3)), np.zeros((5, 3)))
    with pytest.raises(CliffMapError, match='differ'):
        CliffMap().fit(np.zeros((5, 2)), np.zeros((4, 2)))
    with pytest.raises(CliffMapError, match='positive'):
        CliffMap(radius=0.0).fit(np.zeros((5, 2)), np.ones((5, 2)))
