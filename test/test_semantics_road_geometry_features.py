"""Crossing and sidewalk position models defined against the local road geometry of the prior."""
import math

import numpy as np
import pytest

from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.semantics import feature_models as fm
from pedsem_ros.semantics.crossing import CrossingClassifier, object_road_offsets, two_nearest_objects
from pedsem_ros.semantics.sidewalk import BAND_QUANTILE, SidewalkClassifier, measured_walking_band


def _likelihood_ratio(distance, radius, width):
    return (fm.boundary_position_density(distance, radius)
            / fm.uniform_position_density(distance, width, radius))


@pytest.mark.parametrize('band,width', [(1.25, 7.0), (1.3, 9.0), (0.5, 12.0), (3.0, 6.0), (1.5, 6.0)])
def test_walking_band_radius_puts_the_likelihood_ratio_one_at_the_band(band, width):
    radius = fm.walking_band_radius(np.array([band]), np.array([width]))
    ratio = _likelihood_ratio(np.array([band]), radius, np.array([width]))
    assert ratio[0] == pytest.approx(1.0, rel=1e-9)
    # Inside the band position favours the class, beyond it it does not.
    assert _likelihood_ratio(np.array([0.5 * band]), radius, np.array([width]))[0] > 1.0
    assert _likelihood_ratio(np.array([1.2 * band]), radius, np.array([width]))[0] < 1.0


def test_walking_band_radius_is_continuous_where_its_branches_meet():
    width = np.array([8.0, 8.0])
    radius = fm.walking_band_radius(np.array([2.0 - 1e-9, 2.0 + 1e-9]), width)
    assert radius[0] == pytest.approx(radius[1], abs=1e-4)
    assert radius[0] == pytest.approx(4.0, abs=1e-4)


def _crossing_features(geometry, width, inside):
    """A straight road along x of ``width`` m, a crossing at x = 0 with EE objects ``inside`` m
    inside each kerb, perpendicular flow on the crossing, parallel flow elsewhere."""
    rows, cols = np.indices(geometry.shape)
    x, y = geometry.cell_to_world(rows, cols)
    road = np.abs(y) < 0.5 * width
    boundary = np.abs(np.abs(y) - 0.5 * width)
    on_crossing = road & (np.abs(x) <= 1.5)
    direction = np.where(on_crossing, 0.5 * math.pi, 0.0)
    features = fm.CellFeatures.build(road, direction, np.full(geometry.shape, 0.1), np.ones(geometry.shape),
                                     np.zeros(geometry.shape), boundary, np.full(geometry.shape, width), road)
    objects = np.array([[0.0, 0.5 * width - inside], [0.0, -0.5 * width + inside],
                        [-30.0, 0.5 * width - inside], [30.0, -0.5 * width + inside]])
    return features, road, boundary, objects


@pytest.mark.parametrize('width,inside', [(7.0, 1.0), (9.0, 1.3), (12.0, 0.4)])
def test_crossing_excess_uses_the_objects_measured_offsets(width, inside):
    geometry = GridGeometry.from_bounds(-40.0, -10.0, 40.0, 10.0, 0.5)
    features, road, boundary, objects = _crossing_features(geometry, width, inside)
    offsets = object_road_offsets(objects, geometry, road, boundary)
    # Offsets measured on the grid to within a cell.
    np.testing.assert_allclose(offsets, inside, atol=0.5)
    # On the line between the two objects the sum equals their distance, the width less both offsets.
    point = np.array([[0.0, 0.0]])
    distance_sum, first, second = two_nearest_objects(point, objects)
    assert {int(first[0]), int(second[0])} == {0, 1}
    expected = width - offsets[first] - offsets[second]
    assert abs(float(distance_sum[0] - expected[0])) < 0.5
    # The paper's plain width would put the crossing 2 * inside short.
    assert float(distance_sum[0] - width) == pytest.approx(-2.0 * inside, abs=1e-9)


def test_crossing_posterior_is_the_same_on_a_narrow_and_a_wide_road():
    """The same crossing (1.5 m half-width objects) on a 7 m road, objects 1 m inside, and on a 9 m
    road, objects 1.3 m inside: the crossing centre gets the same posterior, above 0.5; with the old
    fixed model (sigma 1 m against the plain width) the wide road's centre is 2.6 sigma short."""
    geometry = GridGeometry.from_bounds(-40.0, -10.0, 40.0, 10.0, 0.5)
    spreads = np.full(4, 1.5 / math.sqrt(3.0))
    centre = geometry.world_to_cell(np.array([0.25]), np.array([0.25]))
    derived, fixed = [], []
    for width, inside in ((7.0, 1.0), (9.0, 1.3)):
        features, road, boundary, objects = _crossing_features(geometry, width, inside)
        offsets = object_road_offsets(objects, geometry, road, boundary)
        derived.append(CrossingClassifier().posterior(features, geometry, objects, offsets, spreads)[centre][0])
        fixed.append(CrossingClassifier(sigma=1.0, span=20.0).posterior(features, geometry, objects)[centre][0])
    assert derived[0] > 0.5 and derived[1] > 0.5
    # Equal but for the non-class span, which grows with the width (2 w: 14 m and 18 m).
    assert derived[1] == pytest.approx(derived[0], abs=0.08)
    assert fixed[1] < 0.1 < 0.5 < derived[1]


def test_crossing_sigma_and_span_are_derived_from_the_objects_and_the_width():
    """Derived sigma^2 = 3/8 (s_a^2 + s_b^2) + res^2 / 6 and span = 2 w give the same posterior as
    those values set explicitly."""
    geometry = GridGeometry.from_bounds(-40.0, -10.0, 40.0, 10.0, 0.5)
    features, road, boundary, objects = _crossing_features(geometry, 8.0, 0.5)
    offsets = object_road_offsets(objects, geometry, road, boundary)
    spreads = np.full(4, 1.2)
    sigma = math.sqrt(0.375 * 2 * 1.2**2 + 0.25 / 6.0)
    derived = CrossingClassifier().posterior(features, geometry, objects, offsets, spreads)
    explicit = CrossingClassifier(sigma=sigma, span=16.0).posterior(features, geometry, objects, offsets, spreads)
    np.testing.assert_allclose(derived, explicit, rtol=1e-12, atol=1e-15)
    wider = CrossingClassifier().posterior(features, geometry, objects, offsets, 2.0 * spreads)
    assert not np.allclose(derived, wider)


def test_measured_walking_band_is_the_quantile_of_along_road_path_cells():
    rng = np.random.default_rng(3)
    shape = (60, 80)
    distance = rng.uniform(0.0, 3.0, shape)
    path = rng.random(shape) < 0.5
    direction = np.where(rng.random(shape) < 0.7, 0.1, 1.4)          # along or across the road
    width = np.full(shape, 7.0)
    features = fm.CellFeatures.build(path, direction, np.full(shape, 0.2), np.ones(shape), np.zeros(shape),
                                     distance, width, np.ones(shape, dtype=bool))
    along = path & (direction < 0.5)
    assert measured_walking_band(features) == pytest.approx(float(np.quantile(distance[along], BAND_QUANTILE)))
    sidewalk = SidewalkClassifier()
    sidewalk.posterior(features)
    assert sidewalk.band_ == pytest.approx(measured_walking_band(features))
    # Too few along-road cells: no band, and the radius falls back to half the road width.
    few = fm.CellFeatures.build(np.zeros(shape, dtype=bool), direction, np.full(shape, 0.2), np.ones(shape),
                                np.zeros(shape), distance, width, np.ones(shape, dtype=bool))
    assert measured_walking_band(few) is None
    np.testing.assert_allclose(SidewalkClassifier().position_radius(few), 3.5)
    # A positive radius is used as given.
    assert SidewalkClassifier(radius=4.0).position_radius(features) == 4.0


def test_pairs_across_the_road_and_not_along_it():
    """Objects facing each other across a 7 m road pair up; two on the same kerb 30 m apart, or
    across but 30 m apart along the road (longer than twice the width), do not."""
    from pedsem_ros.semantics.crossing import crossing_pairs
    geometry = GridGeometry.from_bounds(-40.0, -10.0, 40.0, 10.0, 0.5)
    features, road, _, objects = _crossing_features(geometry, 7.0, 1.0)
    pairs = crossing_pairs(objects, geometry, road, features.road_width, features.boundary_distance)
    assert sorted(map(tuple, pairs.tolist())) == [(0, 1)]


def test_the_pair_across_the_road_explains_a_crossing_cell_beside_a_footpath_entrance():
    """A crossing at x = 0 and a footpath entrance 3 m east of its southern end. At the crossing
    cell next to that end the two nearest objects are the end and the footpath (a distance sum
    of about 4 m against an expected 5 m, and a spread of 0.2 m), so the paper's rule rules the cell
    out; the pair across the road (sum = the 5 m between the ends) keeps it."""
    from pedsem_ros.semantics.crossing import best_crossing_pair, crossing_pairs
    geometry = GridGeometry.from_bounds(-40.0, -10.0, 40.0, 10.0, 0.5)
    features, road, boundary, objects = _crossing_features(geometry, 7.0, 1.0)
    objects = np.vstack([objects, [[3.0, -2.5]]])           # the footpath entrance, on the south kerb
    offsets = object_road_offsets(objects, geometry, road, boundary)
    spreads = np.full(objects.shape[0], 0.2)
    cell = geometry.world_to_cell(np.array([0.25]), np.array([-1.75]))
    x, y = geometry.cell_to_world(*cell)
    point = np.column_stack([x, y])
    pairs = crossing_pairs(objects, geometry, road, features.road_width, features.boundary_distance)
    total, length, best = best_crossing_pair(point, objects, pairs)
    assert float(total[0] - length[0]) < 0.1                # on the segment between the two ends
    across = CrossingClassifier().posterior(features, geometry, objects, offsets, spreads, road=road)[cell][0]
    nearest = CrossingClassifier(pairing='nearest').posterior(features, geometry, objects, offsets, spreads,
                                                              road=road)[cell][0]
    assert across > 0.5 > nearest
    with pytest.raises(ValueError):
        CrossingClassifier(pairing='closest')
