"""Honest truth: walked path of hand-made trajectories, entrance/exit truth at a known crossing point,
the crossing-found rule, observed cells, direction errors, and the map score built on them."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pedsem_ros.core.grid import GridGeometry
from pedsem_ros.evaluation.map_quality import (
    MapTruth,
    axial_error,
    crossings_found,
    direction_errors,
    entrance_cells,
    score_map,
    sim_map_truth,
)
from pedsem_ros.sim.walked_truth import (
    BODY_HALF_WIDTH,
    WalkedTruthBuilder,
    boundary_transitions,
    cluster_transitions,
    observed_cells,
)
from pedsem_ros.sim.world import World


def _road_sd(g: GridGeometry, y_low: float = 4.0, y_high: float = 10.0) -> np.ndarray:
    """Signed distance to a straight road y in [y_low, y_high] (negative on it)."""
    _, y = g.cell_centres()
    return np.maximum(y_low - y, y - y_high)


def test_a_straight_walk_covers_a_body_wide_band():
    g = GridGeometry(0.1, 200, 100)          # 20 x 10 m at 0.1 m
    builder = WalkedTruthBuilder(g, _road_sd(g))
    x = np.arange(2.0, 18.0, 0.26)           # 1.3 m/s at 5 Hz
    builder.add(np.column_stack([x, np.full_like(x, 5.03)]), np.zeros(len(x), dtype=int))
    truth = builder.finish(merge_radius=2.0)
    cx, cy = g.cell_centres()
    inside = (cx > 2.5) & (cx < 17.5)
    # exactly the cells whose centre is within the half width of the line y = 5.03
    expected = (np.abs(cy - 5.03) <= BODY_HALF_WIDTH) & inside
    np.testing.assert_array_equal(truth.path & inside, expected)
    assert truth.walkers.max() == 1
    # heading along +x: the axial direction is 0 everywhere it was walked
    np.testing.assert_allclose(truth.direction[expected], 0.0, atol=1e-6)
    assert np.all(np.isnan(truth.direction[~truth.path]))
    # never left the road: no transitions, no entrances/exits
    assert len(truth.transitions) == 0 and len(truth.ee_points) == 0


def test_walkers_are_counted_once_per_cell_and_jaywalk_samples_can_be_dropped():
    g = GridGeometry(0.5, 40, 30)
    builder = WalkedTruthBuilder(g, _road_sd(g))
    y = np.arange(1.0, 14.0, 0.2)            # across the road, slowly: many samples per cell
    xy = np.vstack([np.column_stack([np.full_like(y, 5.1), y]), np.column_stack([np.full_like(y, 5.1), y])])
    walker = np.repeat([7, 8], len(y))
    keep = np.ones(len(xy), dtype=bool)
    keep[len(y):] = False                    # the second walker was jaywalking: not path
    builder.add(xy, walker, keep)
    truth = builder.finish(2.0)
    assert truth.walkers.max() == 1
    assert truth.path.sum() > 0
    r, c = g.world_to_cell(5.1, 7.0)
    assert truth.walkers[r, c] == 1
    np.testing.assert_allclose(abs(truth.direction[r, c]), math.pi / 2, atol=1e-6)


def test_entrance_exit_truth_at_a_known_crossing_point():
    # many walkers cross the road (y in [4, 10]) at x = 12.3, wandering a little; one walks along it
    g = GridGeometry(0.5, 60, 30)
    rng = np.random.default_rng(5)
    xy, walker = [], []
    for k in range(20):
        y = np.arange(0.5, 14.0, 0.25)
        x = 12.3 + rng.normal(0.0, 0.2) + 0.05 * np.sin(y)
        xy.append(np.column_stack([x, y]))
        walker.append(np.full(len(y), k))
    x = np.arange(1.0, 29.0, 0.25)
    xy.append(np.column_stack([x, np.full_like(x, 9.3)]))
    walker.append(np.full(len(x), 99))
    xy, walker = np.vstack(xy), np.concatenate(walker)
    sd = np.maximum(4.0 - xy[:, 1], xy[:, 1] - 10.0)
    points, owner = boundary_transitions(xy, walker, sd)
    assert len(points) == 40                  # each crossing walker enters and leaves once
    np.testing.assert_allclose(np.sort(np.unique(np.round(points[:, 1], 6))), [4.0, 10.0])
    centres, support = cluster_transitions(points, owner, radius=2.0, min_walkers=2)
    assert len(centres) == 2 and list(support) == [20, 20]
    order = np.argsort(centres[:, 1])
    np.testing.assert_allclose(centres[order], [[12.3, 4.0], [12.3, 10.0]], atol=0.15)
    # the builder finds the same points on the grid's signed distance
    builder = WalkedTruthBuilder(g, _road_sd(g))
    builder.add(xy, walker)
    truth = builder.finish(2.0)
    order = np.argsort(truth.ee_points[:, 1])
    np.testing.assert_allclose(truth.ee_points[order], [[12.3, 4.0], [12.3, 10.0]], atol=0.2)
    # a single walker touching the boundary somewhere else is not an entrance/exit
    lone = np.array([[25.0, 3.0], [25.0, 5.0], [25.0, 3.0]])
    p2, o2 = boundary_transitions(lone, np.zeros(3, dtype=int), np.maximum(4.0 - lone[:, 1], lone[:, 1] - 10.0))
    assert len(cluster_transitions(p2, o2, 2.0, 2)[0]) == 0
    # entrance/exit cells: walked cells within the radius of the points
    cells = entrance_cells(truth.path, truth.ee_points, g, 1.5)
    cx, cy = g.cell_centres()
    assert np.all(np.hypot(cx[cells] - 12.3, np.minimum(abs(cy[cells] - 4.0), abs(cy[cells] - 10.0))) <= 1.5 + 0.2)


def test_the_crossing_found_rule():
    mask_a = np.zeros((10, 10), dtype=bool)
    mask_a[2:4, 0:10] = True                 # 20 cells
    mask_b = np.zeros((10, 10), dtype=bool)
    mask_b[6:8, 0:10] = True
    layer = np.zeros((10, 10), dtype=np.float32)
    layer[2:4, 0:5] = 1.0                    # exactly half of a: found
    layer[6:8, 0:4] = 1.0                    # 8 of 20 cells of b: not found
    layer[9, 9] = np.nan                     # unknown counts as not labelled
    found = crossings_found(layer, {'a': mask_a, 'b': mask_b})
    assert [(c['id'], c['cells'], c['labelled'], c['found']) for c in found] == [('a', 20, 10, True), ('b', 20, 8, False)]
    assert found[1]['share'] == pytest.approx(0.4)


def test_observed_cells_follow_range_and_field_of_view():
    g = GridGeometry(0.5, 100, 100)          # 50 x 50 m
    seen = observed_cells(g, np.array([[25.0, 25.0]]), np.array([0.0]), sensor_range=10.0, fov=math.pi / 2)
    cx, cy = g.cell_centres()
    dx, dy = cx - 25.0, cy - 25.0
    expected = (np.hypot(dx, dy) <= 10.0) & (np.abs(np.arctan2(dy, dx)) <= math.pi / 4)
    np.testing.assert_array_equal(seen, expected)
    # a second pose facing the other way adds the opposite sector; a repeated pose adds nothing
    both = observed_cells(g, np.array([[25.0, 25.0], [25.0, 25.0], [25.0, 25.0]]), np.array([0.0, 0.0, math.pi]),
                          sensor_range=10.0, fov=math.pi / 2)
    assert both.sum() == 2 * expected.sum()


def test_axial_direction_errors():
    np.testing.assert_allclose(axial_error(np.array([0.0, 0.1, math.pi - 0.1, math.pi / 2]), np.zeros(4)),
                               [0.0, 0.1, 0.1, math.pi / 2], atol=1e-12)
    learned = np.array([[0.0, math.radians(10.0)], [math.radians(170.0), np.nan]])
    truth = np.zeros((2, 2))
    figures = direction_errors(learned, truth, np.ones((2, 2), dtype=bool))
    assert figures['cells'] == 3
    assert figures['median_deg'] == pytest.approx(10.0)


def test_score_map_on_a_known_answer():
    g = GridGeometry(1.0, 10, 10)
    region = np.ones(g.shape, dtype=bool)
    walked = np.zeros(g.shape, dtype=bool)
    walked[4, :] = True                      # 10 cells
    strip = np.zeros(g.shape, dtype=bool)
    strip[3:6, :] = True                     # 30 cells
    crossing = np.zeros(g.shape, dtype=bool)
    crossing[:, 5] = True
    observed = np.zeros(g.shape, dtype=bool)
    observed[:, :5] = True
    truth = MapTruth(geometry=g, region=region, walked_path=walked, sidewalk=walked, crossing=crossing,
                     entrance_exit=np.zeros(g.shape, dtype=bool), ee_points=np.array([[2.5, 4.5], [8.0, 8.0]]),
                     crossings={'c': crossing}, observed=observed, strip_path=strip,
                     walked_direction=np.zeros(g.shape))
    path = np.zeros(g.shape, dtype=np.float32)
    path[4, :] = 1.0
    path[0, 0] = 1.0                         # one false positive, observed
    layers = {'path': path, 'sidewalk': path, 'crossing': crossing.astype(np.float32),
              'entrance_exit': np.zeros(g.shape)}
    scores = score_map(layers, np.array([[3.0, 4.0]]), truth, learned_direction=np.full(g.shape, math.radians(5.0)))
    assert scores['all']['path_walked'] == {'tp': 10, 'fp': 1, 'fn': 0, 'precision': 10 / 11, 'recall': 1.0,
                                            'iou': 10 / 11}
    assert scores['observed']['path_walked']['tp'] == 5 and scores['observed']['path_walked']['fp'] == 1
    assert scores['all']['path_strip']['recall'] == pytest.approx(10 / 30)
    assert scores['ee_objects']['walked']['matched'] == 1 and scores['ee_objects']['walked']['true'] == 2
    assert scores['ee_objects']['walked_observed']['true'] == 1      # (8, 8) lies in an unobserved cell
    assert scores['crossings_found'] == 1 and scores['crossings_total'] == 1
    assert scores['direction']['median_deg'] == pytest.approx(5.0) and scores['direction']['cells'] == 5


def test_sim_truth_of_a_short_run_on_a_small_world():
    from pedsem_ros.sim.track_level import run_track_simulation

    world = World.from_dict({
        'name': 'mini', 'bounds': [0, 0, 60, 40], 'traffic_side': 'right',
        'roads': [{'id': 'r', 'width': 7.0, 'points': [[5, 20], [55, 20]]},
                  {'id': 'loop', 'width': 6.0, 'points': [[55, 20], [55, 35], [5, 35], [5, 20]], 'interpolation': 'linear'}],
        'walkways': [{'id': 'n', 'road': 'r', 'side': 'left', 'from': 3, 'to': 47, 'offset': -1.0, 'width': 1.6},
                     {'id': 's', 'road': 'r', 'side': 'right', 'from': 3, 'to': 47, 'offset': 0.8, 'width': 1.4}],
        'crossings': [{'id': 'x', 'road': 'r', 'at': 25.0, 'width': 3.0}],
        'footpaths': [{'id': 'a', 'from': 'gate', 'points': [[30, 2], [30, 16.3]]},
                      {'id': 'b', 'from': 'gate', 'points': [[12, 28], [12, 23.8]]}],
        'vehicle': {'route': [[5, 20], [55, 20], [55, 35], [5, 35]], 'lane_offset': 1.0, 'turn_radius': 3.0},
        'pedestrians': {'arrival_rate_per_min': 10.0, 'jaywalker_fraction': 0.0, 'standing_fraction': 0.0},
    })
    g = world.geometry()
    run = run_track_simulation(world, 1800.0, seed=2, truth_geometry=g)
    truth = sim_map_truth(world, run, g)
    # walked truth lies inside the designed strips (walkers keep inside their ways), and is narrower
    assert np.mean(truth.strip_path[truth.walked_path]) > 0.97
    assert truth.walked_path.sum() < truth.strip_path.sum()
    # entrances/exits: gate a enters the inside margin at y = 16.5; the crossing's north end at
    # (30, 23.5) meets a raised sidewalk outside the kerb: both are boundary crossings
    d = np.min(np.hypot(*(truth.ee_points[:, None, :] - np.array([[30.0, 16.5], [30.0, 23.5]])[None]).transpose(2, 0, 1)), axis=0)
    assert np.all(d < 1.0), truth.ee_points
    assert run.observed[world.road_mask(g)].all()          # a 60 x 40 m world is all within 25 m of the loop
    assert run.sensor_poses.shape[1] == 3


def test_track_datasets_carry_the_walked_truth(tmp_path):
    from pedsem_ros.evaluation.map_quality import dataset_map_truth
    from pedsem_ros.sim.dataset import load_walked_truth
    from pedsem_ros.sim.track_level import generate_track_dataset

    run = generate_track_dataset('junction', tmp_path / 'tracks', duration_s=600.0, seed=2)
    grid, points = load_walked_truth(tmp_path / 'tracks')
    truth = dataset_map_truth(tmp_path / 'tracks')
    # what was written is what the run measured (limited to the road region)
    np.testing.assert_array_equal(truth.walked_path, run.walked.path & truth.region)
    np.testing.assert_array_equal(truth.observed, run.observed)
    assert len(points) == len(run.walked.ee_points) > 0
    np.testing.assert_allclose(truth.ee_points, run.walked.ee_points, atol=1e-4)
    assert np.all(truth.walked_path[truth.entrance_exit])
    assert set(truth.crossings) == {'street_crossing', 'side_crossing'}
    assert grid['walkers'].max() >= 1
