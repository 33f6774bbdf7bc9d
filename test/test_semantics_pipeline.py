"""The whole semantic mapping on the synthetic junction, its metrics, picture and input checks."""
import math

import numpy as np
import pytest
import scipy.ndimage as ndi

from pedsem_ros.core.grid import GridGeometry, GridMap
from pedsem_ros.evaluation.semantic_metrics import evaluate_semantic_layers, layer_metrics, match_points
from pedsem_ros.semantics.render import render_semantic_map
from pedsem_ros.semantics.road_prior import GeometryMismatchError, build_road_prior
from pedsem_ros.semantics.semantic_map import (
    BINARY_LAYERS,
    SemanticConfig,
    SemanticInputError,
    SemanticMapper,
    binary_to_occupancy,
    fit_path_params,
)
from pedsem_ros.semantics.synthetic import junction_scene


@pytest.fixture(scope='module')
def junction():
    scene = junction_scene(n_tracks=300, seed=0)
    prior = build_road_prior(scene.road, scene.geometry, scene.links)
    return scene, prior


def test_junction_layers_match_the_ground_truth(junction):
    scene, prior = junction
    result = SemanticMapper().run(scene.activity, prior)
    path = layer_metrics(result.grid['path'], scene.truth['path'])
    assert path.precision > 0.99 and path.recall > 0.95
    sidewalk = layer_metrics(result.grid['sidewalk'], scene.truth['sidewalk'])
    assert sidewalk.precision > 0.95 and sidewalk.recall > 0.9
    crossing = layer_metrics(result.grid['crossing'], scene.truth['crossing'])
    # The EE objects sit about a metre inside the road edges, so only the middle of the
    # crossing has d1 + d2 close to the road width.
    assert crossing.paper_accuracy > 0.8 and crossing.recall > 0.35
    match = match_points(np.array([o.position for o in result.ee_objects]), scene.entrance_exit_points, 3.0)
    assert match.recall == 1.0 and match.precision == 1.0 and match.mean_error < 1.5
    # Noise tracks far from the road leave (almost) no path: a few cells where two cross.
    assert np.nansum(result.grid['path'][:20]) < 10
    assert np.nansum(result.grid['sidewalk'][:20]) == 0 and np.nansum(result.grid['crossing'][:20]) == 0
    # Unknown (NaN) exactly where the activity model did not observe, except for path.
    unobserved = scene.activity['observed'] < 0.5
    for name in ('entrance_exit', 'crossing', 'sidewalk'):
        assert np.all(np.isnan(result.grid[name][unobserved])) and not np.any(np.isnan(result.grid[name][~unobserved]))
    assert not np.any(np.isnan(result.grid['path']))
    vector = result.semantic_vector()
    assert vector.shape == scene.geometry.shape + (4,)
    assert set(np.unique(binary_to_occupancy(result.grid['crossing']))) <= {-1, 0, 100}
    assert set(result.timings) >= {'intensity', 'path_mrf', 'entrance_exit_gmm', 'crossing', 'sidewalk', 'total'}


def test_fragment_removal_only_removes(junction):
    scene, prior = junction
    plain = SemanticMapper(SemanticConfig(cr_beta=0.0, sw_beta=0.0)).run(scene.activity, prior)
    filtered = SemanticMapper(SemanticConfig(cr_beta=0.0, sw_beta=0.0, cr_min_fragment_cells=20,
                                             sw_min_fragment_cells=20)).run(scene.activity, prior)
    for name in ('crossing', 'sidewalk'):
        before = np.nan_to_num(plain.grid[name]) > 0.5
        after = np.nan_to_num(filtered.grid[name]) > 0.5
        assert not np.any(after & ~before)
        # What was removed lay in fragments smaller than 20 cells; what is left in none.
        removed = before & ~after
        labels, _ = ndi.label(before, structure=np.ones((3, 3)))
        sizes = np.bincount(labels.ravel())
        assert np.all(sizes[labels[removed]] < 20) and np.all(sizes[labels[after]] >= 20)
    np.testing.assert_array_equal(filtered.crossing_unfiltered, plain.crossing_unfiltered)


def test_supervised_path_parameters(junction):
    scene, prior = junction
    em = SemanticMapper().run(scene.activity, prior)
    model = fit_path_params(em.grid['intensity'], scene.truth['path'])
    assert model.mean_[1] > model.mean_[0] + 0.3
    config = SemanticConfig(path_params='fixed', path_mean=float(model.mean_[1]), path_std=float(model.std_[1]),
                            nonpath_mean=float(model.mean_[0]), nonpath_std=float(model.std_[0]))
    fixed = SemanticMapper(config).run(scene.activity, prior)
    assert fixed.path_model.mean_[1] == pytest.approx(model.mean_[1])
    supervised = layer_metrics(fixed.grid['path'], scene.truth['path'])
    assert supervised.recall > 0.95 and supervised.iou > 0.85


def test_bad_inputs_are_refused(junction):
    scene, prior = junction
    partial = GridMap(scene.geometry, {'track_count': scene.activity['track_count']})
    with pytest.raises(SemanticInputError, match='direction_mean'):
        SemanticMapper().run(partial, prior)
    g = scene.geometry
    other = GridMap(GridGeometry(g.resolution, g.width, g.height, g.origin_x, g.origin_y + 0.5),
                    {name: scene.activity[name] for name in scene.activity})
    with pytest.raises(GeometryMismatchError):
        SemanticMapper().run(other, prior)
    with pytest.raises(ValueError):
        SemanticConfig(path_params='guess')


def test_layer_metrics_known_answer():
    truth = np.array([[1, 1, 0, 0], [1, 0, 0, 0]], dtype=float)
    predicted = np.array([[1, 0, 1, np.nan], [1, 0, 0, 0]])
    metrics = layer_metrics(predicted, truth)
    assert (metrics.true_positive, metrics.false_positive, metrics.false_negative) == (2, 1, 1)
    assert metrics.precision == pytest.approx(2 / 3) and metrics.recall == pytest.approx(2 / 3)
    assert metrics.iou == pytest.approx(0.5)
    masked = layer_metrics(predicted, truth, mask=np.array([[True, True, False, False]] * 2))
    assert masked.precision == 1.0 and masked.recall == pytest.approx(2 / 3)
    assert math.isnan(layer_metrics(np.zeros((2, 2)), np.zeros((2, 2))).precision)


def test_match_points_is_one_to_one_and_gated():
    truth = np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    predicted = np.array([[0.5, 0.0], [1.0, 0.0], [10.0, 2.0], [30.0, 0.0]])
    match = match_points(predicted, truth, 3.0)
    assert sorted(match.pairs) == [(0, 0), (2, 1)]
    assert match.precision == 0.5 and match.recall == pytest.approx(2 / 3)
    assert match.mean_error == pytest.approx(1.25)
    assert match_points(np.empty((0, 2)), truth).recall == 0.0


def test_picture_shows_the_layers(junction):
    scene, prior = junction
    result = SemanticMapper().run(scene.activity, prior)
    image = render_semantic_map(scene.geometry, prior.road, {n: result.grid[n] for n in BINARY_LAYERS},
                                result.ee_objects, scene.tracks[:10], pixels_per_cell=2)
    assert image.shape == (2 * scene.geometry.height, 2 * scene.geometry.width, 3) and image.dtype == np.uint8
    # Picture rows run from the top of the map (+y up): the north sidewalk (y = 33.5..36 m) is
    # tinted green at 2 px per cell, the road below it is plain grey, the empty south is light.
    height_px = image.shape[0]

    def pixel(x, y):
        return image[height_px - 1 - int(y / scene.geometry.resolution * 2), int(x / scene.geometry.resolution * 2)]

    assert pixel(10.0, 5.0).tolist() == [228, 228, 228]
    image = render_semantic_map(scene.geometry, prior.road, {n: result.grid[n] for n in BINARY_LAYERS},
                                pixels_per_cell=2)
    # path then sidewalk blended over the light non-road grey (alpha 0.55 each)
    path_tint = 0.45 * 228.0 + 0.55 * np.array([230.0, 140.0, 40.0])
    expected = (0.45 * path_tint + 0.55 * np.array([60.0, 180.0, 60.0])).astype(np.uint8)
    assert pixel(10.0, 34.75).tolist() == expected.tolist()
    assert pixel(10.0, 30.0).tolist() == [150, 150, 150]
    assert pixel(10.0, 5.0).tolist() == [228, 228, 228]


def test_evaluate_semantic_layers_by_area():
    g = GridGeometry(1.0, 10, 4)
    truth = {'path': np.zeros(g.shape), 'crossing': np.zeros(g.shape)}
    truth['path'][1, :] = 1
    layers = {'path': truth['path'].copy(), 'crossing': np.zeros(g.shape)}
    layers['path'][2, 8] = 1   # one false positive, in the right half
    figures = evaluate_semantic_layers(layers, truth, np.array([[2.0, 1.0], [8.0, 3.0]]),
                                       np.array([[2.5, 1.5], [9.0, 0.5]]), g,
                                       areas={'left': (0.0, 0.0, 5.0, 4.0), 'right': (5.0, 0.0, 10.0, 4.0)})
    assert figures['all']['path']['fp'] == 1 and figures['all']['path']['tp'] == 10
    assert figures['left']['path']['precision'] == 1.0 and figures['right']['path']['fp'] == 1
    assert figures['all']['entrance_exit_objects']['matched'] == 2
    assert figures['left']['entrance_exit_objects']['matched'] == 1
    assert figures['right']['entrance_exit_objects']['true'] == 1
    assert math.isnan(figures['all']['crossing']['precision'])


def test_expected_count_can_come_from_the_map(junction):
    from pedsem_ros.semantics.intensity import expected_count_from_counts

    scene, prior = junction
    result = SemanticMapper(SemanticConfig(expected_count=0.0)).run(scene.activity, prior)
    assert result.expected_count == pytest.approx(expected_count_from_counts(scene.activity['track_count']))
    assert any('N_exp' in note for note in result.notes)
    assert SemanticMapper().run(scene.activity, prior).expected_count == 3.0
