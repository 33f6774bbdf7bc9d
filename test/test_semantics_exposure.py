"""Sensor exposure from vehicle poses, the exposure-normalised count, and the mapper with exposure."""
import math

import numpy as np
import pytest

from pedsem_ros.core.grid import GridGeometry, GridMap
from pedsem_ros.evaluation.semantic_metrics import layer_metrics
from pedsem_ros.semantics.exposure import ExposureError, exposure_normalised_count, sensor_exposure
from pedsem_ros.semantics.road_prior import build_road_prior
from pedsem_ros.semantics.semantic_map import SemanticConfig, SemanticInputError, SemanticMapper
from pedsem_ros.semantics.synthetic import junction_scene


def test_a_standing_sensor_sees_its_sector_for_the_whole_time():
    geometry = GridGeometry.from_bounds(-20.0, -20.0, 20.0, 20.0, 0.5)
    times = np.arange(11.0)                        # 10 steps of 1 s, the last sample counts 1 s too
    zeros = np.zeros_like(times)
    exposure = sensor_exposure(times, zeros + 0.25, zeros + 0.25, zeros, geometry, max_range=10.0,
                               fov=math.radians(90.0), min_range=1.0)

    def at(x, y):
        row, col = geometry.world_to_cell(np.array([x]), np.array([y]))
        return exposure[row[0], col[0]]

    assert at(5.25, 0.25) == pytest.approx(11.0)       # ahead, in range
    assert at(5.25, 3.25) == pytest.approx(11.0)       # 31 degrees off the heading
    assert at(3.25, 5.25) == 0.0                       # 58 degrees off: outside the 90 degree view
    assert at(-5.25, 0.25) == 0.0                      # behind
    assert at(12.25, 0.25) == 0.0                      # beyond the range
    assert at(0.75, 0.25) == 0.0                       # inside the minimum range


def test_exposure_integrates_to_the_view_area_times_the_duration():
    """A vehicle driving a circle: the summed exposure (cell-seconds x cell area) equals the view's
    area times the time driven, to within the quantisation at the view's edges (2 %)."""
    geometry = GridGeometry.from_bounds(-60.0, -60.0, 60.0, 60.0, 0.5)
    times = np.arange(0.0, 600.0, 0.2)
    angle = 2.0 * math.pi * times / 120.0
    x, y = 15.0 * np.cos(angle), 15.0 * np.sin(angle)
    yaw = angle + 0.5 * math.pi
    fov, max_range, min_range = math.radians(100.0), 25.0, 0.8
    exposure = sensor_exposure(times, x, y, yaw, geometry, max_range, fov, min_range)
    area = 0.5 * fov * (max_range**2 - min_range**2)
    total = times.size * 0.2
    assert exposure.sum() * geometry.resolution**2 == pytest.approx(area * total, rel=0.02)
    # The centre of the circle is 90 degrees left of the driver for the whole lap: never in a
    # 100 degree view, always in a 200 degree one.
    centre = geometry.world_to_cell(np.array([0.25]), np.array([0.25]))
    assert exposure[centre][0] == 0.0
    wide = sensor_exposure(times, x, y, yaw, geometry, max_range, math.radians(200.0), min_range)
    assert wide[centre][0] == pytest.approx(total, rel=1e-9)


def test_against_a_per_pose_reference():
    rng = np.random.default_rng(11)
    geometry = GridGeometry.from_bounds(-30.0, -30.0, 30.0, 30.0, 0.5)
    times = np.cumsum(rng.uniform(0.1, 0.3, 300))
    x, y = np.cumsum(rng.normal(0.0, 0.3, (2, 300)), axis=1)
    yaw = np.cumsum(rng.normal(0.0, 0.05, 300))
    fov, max_range = math.radians(120.0), 12.0
    fast = sensor_exposure(times, x, y, yaw, geometry, max_range, fov, max_step=10.0)
    # Reference: every pose, at its exact position and heading, against every cell centre.
    rows, cols = np.indices(geometry.shape)
    cx, cy = geometry.cell_to_world(rows, cols)
    duration = np.append(np.diff(times), np.median(np.diff(times)))
    reference = np.zeros(geometry.shape)
    for t, px, py, pyaw in zip(duration, x, y, yaw):
        d = np.hypot(cx - px, cy - py)
        bearing = np.angle(np.exp(1j * (np.arctan2(cy - py, cx - px) - pyaw)))
        reference += t * ((d <= max_range) & (np.abs(bearing) <= 0.5 * fov))
    # Equal away from the edges of the view; the total within 2 %.
    assert fast.sum() == pytest.approx(reference.sum(), rel=0.02)
    assert np.mean(np.abs(fast - reference) <= 0.05 * reference.max()) > 0.95


def test_a_dropout_counts_at_most_max_step():
    geometry = GridGeometry.from_bounds(-5.0, -5.0, 15.0, 5.0, 0.5)
    times = np.array([0.0, 1.0, 2.0, 100.0, 101.0])
    zeros = np.zeros_like(times)
    exposure = sensor_exposure(times, zeros, zeros, zeros, geometry, 10.0, math.radians(60.0))
    row, col = geometry.world_to_cell(np.array([5.25]), np.array([0.25]))
    assert exposure[row[0], col[0]] == pytest.approx(1.0 + 1.0 + 5.0 + 1.0 + 1.0)   # 98 s gap -> 5 x median step


def test_bad_poses_give_one_clear_error():
    geometry = GridGeometry.from_bounds(0.0, 0.0, 10.0, 10.0, 0.5)
    with pytest.raises(ExposureError, match='one value per pose'):
        sensor_exposure(np.arange(3.0), np.zeros(2), np.zeros(3), np.zeros(3), geometry, 5.0, 1.0)
    with pytest.raises(ExposureError, match='finite'):
        sensor_exposure(np.arange(3.0), np.array([0.0, np.nan, 0.0]), np.zeros(3), np.zeros(3), geometry, 5.0, 1.0)
    with pytest.raises(ExposureError, match='increasing'):
        sensor_exposure(np.array([0.0, 2.0, 1.0]), np.zeros(3), np.zeros(3), np.zeros(3), geometry, 5.0, 1.0)
    with pytest.raises(ExposureError, match='range'):
        sensor_exposure(np.arange(3.0), np.zeros(3), np.zeros(3), np.zeros(3), geometry, 5.0, 0.0)


def test_normalised_count_known_answer():
    count = np.array([[0.0, 1.0, 4.0, 10.0, 2.0, 0.0]])
    exposure = np.array([[0.0, 100.0, 200.0, 400.0, 20.0, 50.0]])
    effective, known, reference = exposure_normalised_count(count, exposure, expected_count=3.0)
    # Walked cells (count >= 1, in view) were seen 100, 200, 400, 20 s: median 150 s.
    assert reference == pytest.approx(150.0)
    # Known from 150 / 3 = 50 s on, or with a track whatever the exposure; never seen is unknown.
    assert known.tolist() == [[False, True, True, True, True, True]]
    # N T_ref / max(T, 50 s): the glimpsed cell's 2 tracks are scaled by N_exp = 3, not 7.5.
    np.testing.assert_allclose(effective, [[0.0, 1.5, 3.0, 3.75, 6.0, 0.0]])
    effective, known, _ = exposure_normalised_count(np.array([[0.0, 5.0]]), np.array([[20.0, 150.0]]), 3.0)
    assert known.tolist() == [[False, True]]
    with pytest.raises(ExposureError):
        exposure_normalised_count(count, -exposure, 3.0)
    with pytest.raises(ExposureError):
        exposure_normalised_count(count, exposure[:, :3], 3.0)


@pytest.fixture(scope='module')
def junction():
    scene = junction_scene(n_tracks=300, seed=0)
    prior = build_road_prior(scene.road, scene.geometry, scene.links)
    return scene, prior


def test_uniform_exposure_changes_nothing(junction):
    scene, prior = junction
    plain = SemanticMapper().run(scene.activity, prior)
    uniform = SemanticMapper().run(scene.activity, prior, np.full(scene.geometry.shape, 600.0))
    for name in ('path', 'entrance_exit', 'crossing', 'sidewalk'):
        np.testing.assert_array_equal(np.nan_to_num(plain.grid[name], nan=-1), np.nan_to_num(uniform.grid[name], nan=-1))


def test_a_rarely_seen_way_is_kept_and_unseen_cells_are_unknown(junction):
    """The right half of the map was in view a quarter of the time (so it has a quarter of the
    tracks) and a strip was never seen: with the exposure the right half's path recall comes most
    of the way back to what full observation gives (the scaling is capped at N_exp = 3 here,
    under the true 4), and the strip is unknown (NaN) in every layer, as are the right
    half's cells without a track (a quarter of the reference is under T_ref / N_exp).

    With the paper's square local window: with the default window across the flow every band
    core of this synthetic scene has ``I_local = 1``, the exposure-scaled counts saturate
    ``I_global``, and EM splits that spike off as the path class (recall 0.60; see
    docs/semantics.md, "Pedestrian intensity")."""
    scene, prior = junction
    geometry = scene.geometry
    mapper = SemanticMapper(SemanticConfig(intensity_local='square'))
    full = mapper.run(scene.activity, prior)
    right = np.zeros(geometry.shape, dtype=bool)
    right[:, geometry.width // 2:] = True
    unseen = np.zeros(geometry.shape, dtype=bool)
    unseen[:, :6] = True
    exposure = np.where(right, 150.0, 600.0)
    exposure[unseen] = 0.0
    layers = {name: scene.activity[name].copy() for name in scene.activity.layer_names}
    layers['track_count'] = np.where(right, np.floor(0.25 * np.nan_to_num(layers['track_count'])),
                                     layers['track_count']).astype(np.float32)
    sparse = GridMap(geometry, layers)
    without = mapper.run(sparse, prior)
    with_exposure = mapper.run(sparse, prior, exposure)
    truth = scene.truth['path'] & right & ~unseen
    recall = {name: layer_metrics(result.grid['path'], truth, mask=right).recall
              for name, result in (('full', full), ('without', without), ('with', with_exposure))}
    assert recall['full'] > 0.95 and recall['without'] < 0.8
    assert recall['with'] > 0.85 and recall['with'] > recall['without'] + 0.1
    assert layer_metrics(with_exposure.grid['path'], scene.truth['path'], mask=right).precision > 0.95
    for name in ('path', 'entrance_exit', 'crossing', 'sidewalk', 'p_path', 'intensity'):
        assert np.all(np.isnan(with_exposure.grid[name][unseen]))
    walked = np.nan_to_num(sparse['track_count']) >= 1
    assert not np.any(np.isnan(with_exposure.grid['path'][right & walked]))
    assert np.all(np.isnan(with_exposure.grid['path'][right & ~walked]))
    assert not np.any(np.isnan(with_exposure.grid['path'][~right & ~unseen]))
    with pytest.raises(SemanticInputError, match='exposure'):
        SemanticMapper().run(sparse, prior, exposure[:, :10])
