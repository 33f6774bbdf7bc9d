"""The fair held-out protocol: time-block folds, damped densities, tuned baselines and cell strata."""
import math

import numpy as np
import pytest
from scipy.special import i0, i1

from pedsem_ros.core.tracks import Track
from pedsem_ros.evaluation.heldout import (
    AxialMeanBaseline,
    GlobalVelocityHistogram,
    axial_concentration,
    cell_strata,
    damped_logpdf,
    moving_points,
    signed_direction_error,
    time_block_folds,
    tune_on_validation,
    validation_split,
)


def _tracks(n, seed):
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        t0 = rng.uniform(0, 1000)
        t = t0 + 0.4 * np.arange(20)
        v = np.tile(rng.normal([1.0, 0.0], 0.1), (20, 1))
        out.append(Track(k, t, rng.uniform(0, 5, 2) + np.cumsum(v * 0.4, axis=0), v))
    return out


def test_time_block_folds_are_contiguous_disjoint_and_cover_everything():
    tracks = _tracks(53, seed=0)
    folds = time_block_folds(tracks)
    assert len(folds) == 5
    tested = [t.track_id for _, test in folds for t in test]
    assert sorted(tested) == list(range(53))
    starts = [sorted(t.t[0] for t in test) for _, test in folds]
    for a, b in zip(starts, starts[1:]):
        assert a[-1] <= b[0]                       # blocks follow each other in time
    for train, test in folds:
        assert {t.track_id for t in train}.isdisjoint({t.track_id for t in test})
        assert len(train) + len(test) == 53
        assert len(test) in (10, 11)
    with pytest.raises(ValueError, match='blocks'):
        time_block_folds(tracks[:3])


def test_validation_split_holds_out_the_latest_quarter():
    tracks = _tracks(40, seed=1)
    inner, val = validation_split(tracks)
    assert len(val) == 10 and len(inner) == 30
    assert max(t.t[0] for t in inner) <= min(t.t[0] for t in val)


def test_moving_points_drops_slow_tuples():
    track = Track(0, [0, 1, 2], [[0, 0], [1, 0], [2, 0]], [[0.1, 0], [1.0, 0], [0.2, 0.2]])
    xy, v = moving_points([track])
    assert v.tolist() == [[1.0, 0.0]] and xy.tolist() == [[1.0, 0.0]]


def _polar_integral(logpdf, smax=8.0):
    """Integral over the velocity plane of exp(logpdf(v)), in polar coordinates."""
    r = np.linspace(1e-4, smax, 1600)
    th = np.linspace(-math.pi, math.pi, 721)[:-1]
    R, T = np.meshgrid(r, th)
    v = np.column_stack([(R * np.cos(T)).ravel(), (R * np.sin(T)).ravel()])
    dens = np.exp(logpdf(v)).reshape(R.shape)
    return float(np.sum(dens * R) * (r[1] - r[0]) * (2 * math.pi / 720))


def test_global_histogram_integrates_to_one():
    rng = np.random.default_rng(2)
    v = rng.normal([1.0, 0.3], 0.4, (3000, 2))
    model = GlobalVelocityHistogram().fit(v)
    top = model.speed_edges_[-1]
    assert _polar_integral(model.logpdf, smax=top - 1e-6) == pytest.approx(1.0, abs=0.01)


def test_damped_logpdf_mixes_one_percent():
    out = damped_logpdf(np.array([-np.inf, 0.0]), np.array([0.0, 0.0]))
    assert out[0] == pytest.approx(math.log(0.01))
    assert out[1] == pytest.approx(0.0)


def test_axial_concentration_inverts_the_mean_resultant_length():
    kappa = np.array([0.2, 1.0, 3.0, 10.0, 40.0])
    np.testing.assert_allclose(axial_concentration(i1(kappa) / i0(kappa)), kappa, rtol=0.03)


def test_axial_mean_baseline_recovers_the_axis_and_integrates_to_one():
    rng = np.random.default_rng(3)
    n = 4000
    theta = 0.7 + rng.normal(0, 0.2, n) + np.pi * (rng.random(n) < 0.3)
    s = rng.normal(1.4, 0.2, n)
    v = np.column_stack([s * np.cos(theta), s * np.sin(theta)])
    xy = rng.uniform(0, 1, (n, 2)) + 10.0
    model = AxialMeanBaseline(cell_size=1.0).fit(xy, v)
    assert len(model.keys_) == 1
    assert model.direction(np.array([[10.5, 10.5]]))[0] == pytest.approx(0.7, abs=0.02)
    assert model.circular_variance_[0] == pytest.approx(1 - math.exp(-2 * 0.2 ** 2), abs=0.02)
    total = _polar_integral(lambda q: model.logpdf(np.tile([10.5, 10.5], (len(q), 1)), q))
    assert total == pytest.approx(1.0, abs=0.01)
    here = np.array([[10.5, 10.5], [10.5, 10.5]])
    a = model.logpdf(here, np.array([[1.0, 0.2], [-1.0, -0.2]]))
    assert a[0] == pytest.approx(a[1])                 # axial: both senses alike
    assert model.logpdf(np.array([[0.5, 0.5]]), np.array([[1.0, 0.0]]))[0] == -np.inf
    assert np.isnan(model.direction(np.array([[0.5, 0.5]])))[0]


def test_tuning_chooses_on_validation_and_refits_on_all_training():
    tracks = _tracks(60, seed=4)
    settings, model = tune_on_validation(AxialMeanBaseline, {'cell_size': (0.5, 2.0, 8.0), 'prior_count': (1.0,)},
                                         tracks)
    assert settings['cell_size'] in (0.5, 2.0, 8.0)
    assert model.cell_size == settings['cell_size']
    assert model.n_.sum() == len(moving_points(tracks)[0])


def test_cell_strata_known_answers():
    rng = np.random.default_rng(5)
    # cell (0, 0): 150 one-way samples; cell (1, 0): 60 two-way; cell (2, 0): 5 samples
    xy = np.r_[rng.uniform(0, 1, (150, 2)), rng.uniform(0, 1, (60, 2)) + [1, 0], rng.uniform(0, 1, (5, 2)) + [2, 0]]
    v = np.r_[np.tile([1.0, 0.0], (150, 1)), np.tile([1.0, 0.0], (30, 1)), np.tile([-1.0, 0.0], (30, 1)),
              np.tile([0.0, 1.0], (5, 1))]
    q = np.array([[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [9.5, 9.5]])
    strata = cell_strata(xy, v, q)
    assert strata['dense'].tolist() == [True, False, False, False]
    assert strata['sparse'].tolist() == [False, False, True, True]
    assert strata['one_way'].tolist() == [True, False, False, False]


def test_signed_direction_error():
    out = signed_direction_error(np.array([0.1, np.nan, 3.0]), np.array([-0.1, 0.0, -3.0]))
    assert out[0] == pytest.approx(math.degrees(0.2))
    assert np.isnan(out[1])
    assert out[2] == pytest.approx(math.degrees(2 * math.pi - 6.0))
