"""Semantic models on the world suite and the SDD scene, with and without the sensor exposure.

For every world of ``config/worlds/`` (``--worlds``) a ``--hours`` collection is simulated
(:func:`pedsem_ros.sim.track_level.run_track_simulation`, seed ``--seed``, with its walked truth,
observed cells and scanner poses); the activity layers are learned once by the project's learner
and cached as ``<cache>/<world>_<h>h_s<seed>.npz`` (so that two versions of the semantic models
can be compared on identical activity); then :class:`SemanticMapper` maps with the default
configuration, and, when its ``run`` takes an exposure grid, again with the exposure of the
scanner poses (:func:`pedsem_ros.semantics.exposure.sensor_exposure`, the run's range and field
of view). Scores: :func:`pedsem_ros.evaluation.map_quality.score_map` (walked truth, observed
cells, crossings found one by one). The SDD scene (``--sdd``) is mapped the same way (no
exposure: the aerial camera sees the whole scene).

    .venv/bin/python bench/bench_semantics_suite.py [--worlds campus curves ...] [--hours 10] [--seed 1]
        [--cache bench/output/suite_cache] [--out bench/output/suite.json]

To compare with another version of the semantic models, run this file with that version first
on ``PYTHONPATH`` (same ``--cache``): the learned activity is reused.
"""
from __future__ import annotations

import argparse
import inspect
import json
import math
import os
import time
from pathlib import Path

import numpy as np

DEFAULT_SDD = Path(os.environ.get('PEDSEM_SHARED_DATA', Path(__file__).resolve().parents[2] / 'shared' / 'data')) \
    / 'scenes' / 'sdd_bookstore_video0'


def learned_activity(tracks, geometry, cache: Path):
    from pedsem_ros.core.grid import GridMap

    if cache.exists():
        return GridMap.load_npz(cache)
    from pedsem_ros.activity.activity_model import ActivityModel
    grid = ActivityModel().fit(tracks).predict_layers(geometry)
    cache.parent.mkdir(parents=True, exist_ok=True)
    grid.save_npz(cache)
    return grid


def scanner_exposure(run, geometry) -> np.ndarray:
    from pedsem_ros.semantics.exposure import sensor_exposure

    poses = np.asarray(run.sensor_poses, dtype=np.float64)
    times = np.arange(poses.shape[0]) / run.params.rate_hz
    return sensor_exposure(times, poses[:, 0], poses[:, 1], poses[:, 2], geometry, run.params.sensor_range,
                           math.radians(run.params.fov_deg), run.params.min_range)


def summary(scores: dict) -> dict:
    obs = scores['observed']
    ee = scores['ee_objects']['walked']
    return {'path': obs['path_walked'], 'sidewalk': obs['sidewalk'], 'crossing': obs['crossing'],
            'crossings_found': f'{scores["crossings_found"]}/{scores["crossings_total"]}',
            'ee': f'{ee["matched"]}/{ee["true"]} P {ee["precision"]:.2f}'}


def line(site: str, label: str, s: dict) -> str:
    def prf(m):
        return f'{m["precision"]:.2f}/{m["recall"]:.2f}/{m["iou"]:.2f}'
    return (f'| {site} | {label} | {prf(s["path"])} | {prf(s["sidewalk"])} | {prf(s["crossing"])} | '
            f'{s["crossings_found"]} | {s["ee"]} |')


def main() -> None:
    from pedsem_ros.evaluation.map_quality import real_scene_truth, score_map, sim_map_truth
    from pedsem_ros.semantics.centrelines import centreline_links_from_mask
    from pedsem_ros.semantics.road_prior import RoadLink, build_road_prior
    from pedsem_ros.semantics.semantic_map import BINARY_LAYERS, SemanticMapper
    from pedsem_ros.sim.track_level import run_track_simulation
    from pedsem_ros.sim.world import list_worlds, load_world

    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--worlds', nargs='+')
    parser.add_argument('--hours', type=float, default=10.0)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--sdd', type=Path, default=DEFAULT_SDD)
    parser.add_argument('--cache', type=Path, default=Path('bench/output/suite_cache'))
    parser.add_argument('--out', type=Path, default=Path('bench/output/suite.json'))
    args = parser.parse_args()
    takes_exposure = 'exposure' in inspect.signature(SemanticMapper.run).parameters
    rows, report = [], {}

    def map_and_score(activity, prior, truth, exposure=None):
        result = SemanticMapper().run(activity, prior) if exposure is None else \
            SemanticMapper().run(activity, prior, exposure)
        layers = {name: result.grid[name] for name in BINARY_LAYERS}
        positions = np.array([o.position for o in result.ee_objects]).reshape(-1, 2)
        return summary(score_map(layers, positions, truth, learned_direction=activity['direction_mean']))

    for name in args.worlds or list_worlds():
        world = load_world(name)
        g = world.geometry()
        start = time.perf_counter()
        run = run_track_simulation(world, args.hours * 3600.0, seed=args.seed, truth_geometry=g)
        links = [RoadLink(link['id'], link['width'], np.asarray(link['points'])) for link in world.road_links()]
        prior = build_road_prior(world.road_mask(g), g, links)
        truth = sim_map_truth(world, run, g)
        activity = learned_activity(run.tracks, g, args.cache / f'{name}_{args.hours:g}h_s{args.seed}.npz')
        report[name] = {'default': map_and_score(activity, prior, truth)}
        rows.append(line(name, 'default', report[name]['default']))
        if takes_exposure and run.sensor_poses is not None:
            report[name]['exposure'] = map_and_score(activity, prior, truth, scanner_exposure(run, g))
            rows.append(line(name, 'exposure', report[name]['exposure']))
        print(f'{name}: {len(run.tracks)} tracks, {time.perf_counter() - start:.0f} s', flush=True)
    if args.sdd.is_dir():
        from pedsem_ros.semantics.scenes import load_sdd_scene
        scene = load_sdd_scene(args.sdd, 0.5)
        road = scene.mask('road')
        links = centreline_links_from_mask(road, scene.geometry, min_branch_length=6.0, control_spacing=2.0,
                                           min_link_length=3.0)
        prior = build_road_prior(road, scene.geometry, links)
        truth = real_scene_truth(scene, prior)
        activity = learned_activity(scene.tracks, scene.geometry, args.cache / 'sdd_bookstore_video0.npz')
        report['sdd'] = {'default': map_and_score(activity, prior, truth)}
        rows.append(line('sdd', 'default', report['sdd']['default']))
    print('\n| site | mapping | path vs walked, observed P/R/IoU | sidewalk P/R/IoU | crossing P/R/IoU | '
          'crossings found | EE found/true, object P |')
    print('|---|---|---|---|---|---|---|')
    print('\n'.join(rows))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1, default=float))
    print(f'wrote {args.out}')


if __name__ == '__main__':
    main()
