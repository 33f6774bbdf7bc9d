"""Quality of the semantic layers on simulator datasets with ground truth (prints figures, writes JSON/PNG).

For each dataset directory (the simulator layout of docs/interfaces.md: ``bag/``, ``prior/``,
``ground_truth/``) the completed tracks are read from the bag (``pedestrians/completed_tracks``,
deduplicated by id), turned into activity layers, mapped by :class:`SemanticMapper` with the
default configuration, and compared with the ground truth:

* per layer, over the road region (road surface + the world's ``region_margin``, where the
  ground truth is defined) and inside each evaluation area of the world: cell precision, recall,
  IoU; the paper's crossing accuracy is the crossing precision;
* entrance/exit objects matched one-to-one to the true points within 3 m: precision, recall,
  mean position error;
* crossing and sidewalk with and without removing fragments smaller than ``--fragment-cells``,
  and from the naive Bayes posteriors alone (> 0.5, no MRF), with and without that removal;
* the path MRF with EM parameters (the default) and with parameters learned on the labelled
  ground truth of ``--train`` (another dataset), when given.

Activity layers come from the project's activity learner (``--activity learner``, the default,
:mod:`pedsem_ros.activity.activity_model`), or from the axial stand-in of
:mod:`pedsem_ros.semantics.synthetic` (``--activity axial``; it has no track classifier, so it
uses the tracks labelled moving in ``ground_truth/tracks.csv``), or from an ``.npz`` GridMap
written beforehand (``--activity-npz``, one per dataset, same order).

    .venv/bin/python bench/bench_semantics_quality.py DATASET [DATASET ...] [--train DATASET]
        [--activity learner|axial] [--out bench/output/semantics]

The learned activity grids are written to ``<out>/<dataset>_activity_<source>.npz`` and can be
reused with ``--activity-npz``.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pedsem_ros.bag import BagReader  # noqa: E402
from pedsem_ros.conversions.encoding import decode_completed_tracks  # noqa: E402
from pedsem_ros.core.grid import GridMap  # noqa: E402
from pedsem_ros.core.tracks import Track, points_to_tracks  # noqa: E402
from pedsem_ros.evaluation.semantic_metrics import (  # noqa: E402
    evaluate_against_dataset,
    evaluate_semantic_layers,
    load_dataset_truth,
)
from pedsem_ros.semantics.render import render_semantic_map, write_png  # noqa: E402
from pedsem_ros.semantics.road_prior import RoadPrior, load_road_prior  # noqa: E402
from pedsem_ros.semantics.semantic_map import (  # noqa: E402
    BINARY_LAYERS,
    SemanticConfig,
    SemanticMapper,
    fit_path_params,
    save_semantic_result,
)
from pedsem_ros.semantics.synthetic import axial_activity_layers  # noqa: E402
from pedsem_ros.sim.dataset import dataset_paths, load_ground_truth, read_track_labels  # noqa: E402

COMPLETED_TRACKS = 'pedestrians/completed_tracks'


def read_completed_tracks(bag_dir: Path) -> list[Track]:
    """Every completed track of a bag, once per track id (map frame)."""
    seen: dict[int, Track] = {}
    with BagReader(bag_dir) as reader:
        for item in reader.messages([COMPLETED_TRACKS]):
            for track in points_to_tracks(decode_completed_tracks(item.msg)):
                seen.setdefault(track.track_id, track)
    return [seen[k] for k in sorted(seen)]


def oracle_moving(dataset: Path, tracks: list[Track]) -> list[Track]:
    """The tracks labelled 'moving' in ``ground_truth/tracks.csv`` (the stand-in has no classifier)."""
    path = dataset_paths(dataset).tracks_csv
    if not path.exists():
        return tracks
    labels = read_track_labels(path)
    moving = set(labels['track_id'][labels['true_class'] == 'moving'].tolist())
    return [t for t in tracks if t.track_id in moving]


def learn_activity(tracks: list[Track], prior: RoadPrior, source: str) -> tuple[GridMap, float]:
    """Activity layers on the prior's geometry from completed tracks; returns (grid, seconds)."""
    start = time.perf_counter()
    if source == 'axial':
        grid = axial_activity_layers([t.xy for t in tracks], prior.geometry)
    else:
        from pedsem_ros.activity.activity_model import ActivityModel
        grid = ActivityModel().fit(tracks).predict_layers(prior.geometry)
    return grid, time.perf_counter() - start


def dataset_exposure(dataset: Path, geometry) -> np.ndarray:
    """Seconds each cell was in the scanner's view: the world's vehicle route driven for the run's
    duration from its start time with its seed, the scanner offset, range and field of view of
    ``ground_truth/generator.yaml``. The simulator draws the vehicle's random stops from its own
    stream, so this is the same route and time in view, not the identical pose sequence."""
    import math

    import yaml

    from pedsem_ros.semantics.exposure import sensor_exposure
    from pedsem_ros.sim.vehicle import simulate_vehicle
    from pedsem_ros.sim.world import load_world

    paths = dataset_paths(dataset)
    generator = yaml.safe_load((paths.ground_truth / 'generator.yaml').read_text())
    params = generator['params']
    world = load_world(paths.world)
    drive = simulate_vehicle(world, float(generator['start_time']), float(generator['duration_s']),
                             int(generator['seed']), rate_hz=float(params['rate_hz']))
    sensor_x = float(params.get('sensor_x', 0.0))
    x = drive.x + sensor_x * np.cos(drive.yaw)
    y = drive.y + sensor_x * np.sin(drive.yaw)
    return sensor_exposure(drive.t, x, y, drive.yaw, geometry, float(params['sensor_range']),
                           math.radians(float(params['fov_deg'])), float(params.get('min_range', 0.0)))


def _line(label: str, figures: dict) -> str:
    def f(value):
        return '  nan' if value is None or (isinstance(value, float) and np.isnan(value)) else f'{value:5.3f}'
    return (f'    {label:28s} P {f(figures["precision"])}  R {f(figures["recall"])}  '
            f'IoU {f(figures.get("iou", float("nan")))}')


def evaluate(dataset: Path, activity: GridMap, prior: RoadPrior, config: SemanticConfig, fragment_cells: int,
             out_dir: Path | None, tracks: list[Track], label: str, exposure: np.ndarray | None = None) -> dict:
    truth = load_dataset_truth(dataset, prior.geometry)
    result = SemanticMapper(config).run(activity, prior, exposure)
    figures = {'config': label, 'timings_s': result.timings, 'notes': result.notes,
               'path_model': {'mean': result.path_model.mean_.tolist(), 'std': result.path_model.std_.tolist()},
               'n_ee_objects': len(result.ee_objects)}
    figures.update(evaluate_against_dataset(result, prior, dataset, fragment_cells, truth=truth))
    figures.setdefault('fragments_removed', figures['unfiltered'])  # fragment_cells 0: nothing removed
    figures['fragment_cells'] = fragment_cells
    positions = np.array([o.position for o in result.ee_objects]).reshape(-1, 2)
    layers = {name: result.grid[name] for name in BINARY_LAYERS}
    from pedsem_ros.semantics.mrf import remove_small_fragments

    def score(candidate: dict) -> dict:
        return evaluate_semantic_layers(candidate, truth.layers, positions, truth.ee_points, prior.geometry,
                                        truth.areas, domain=truth.region)

    # The naive Bayes posteriors alone (> 0.5), before the MRF: what the smoothing contributes.
    bayes = dict(layers)
    for name in ('crossing', 'sidewalk'):
        bayes[name] = np.nan_to_num(result.grid[f'p_{name}']) > 0.5
    bayes_frag = dict(bayes)
    for name in ('crossing', 'sidewalk'):
        bayes_frag[name] = remove_small_fragments(bayes[name], fragment_cells)
    figures['bayes_only'] = score(bayes)
    figures['bayes_only_fragments_removed'] = score(bayes_frag)
    if out_dir is not None:
        save_semantic_result(out_dir / label, result, prior)
        picture = render_semantic_map(prior.geometry, prior.road, layers, result.ee_objects, pixels_per_cell=2,
                                      truth_points=truth.ee_points,
                                      title=f'{dataset.name} ({label}): layers, EE objects (circles), true EE (+)')
        write_png(out_dir / label / 'semantic_map_with_truth.png', picture)
    return figures


def report(name: str, figures: dict) -> None:
    print(f'  [{figures["config"]}] path model mean {np.round(figures["path_model"]["mean"], 3).tolist()} '
          f'std {np.round(figures["path_model"]["std"], 3).tolist()}; {figures["n_ee_objects"]} EE objects; '
          f'mapping {figures["timings_s"]["total"]:.2f} s')
    outside = figures['unfiltered'].get('outside_domain', {})
    if outside:
        print('   predicted cells beyond the road region (not scored): '
              + ', '.join(f'{k} {v}' for k, v in outside.items()))
    for area, by_layer in figures['unfiltered'].items():
        if area == 'outside_domain':
            continue
        print(f'   area {area}:')
        for layer in ('path', 'entrance_exit', 'crossing', 'sidewalk'):
            if layer in by_layer:
                print(_line(layer, by_layer[layer]))
        for layer in ('crossing', 'sidewalk'):
            if layer in figures['fragments_removed'][area]:
                print(_line(f'{layer} (< {figures["fragment_cells"]} cells removed)',
                            figures['fragments_removed'][area][layer]))
                print(_line(f'{layer} naive Bayes only', figures['bayes_only'][area][layer]))
                print(_line(f'{layer} NB, < {figures["fragment_cells"]} removed',
                            figures['bayes_only_fragments_removed'][area][layer]))
        ee = by_layer['entrance_exit_objects']
        print(f'    EE objects within 3 m: {ee["matched"]}/{ee["true"]} true found, {ee["matched"]}/{ee["predicted"]} '
              f'predicted correct, mean error {ee["mean_error_m"]:.2f} m')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('datasets', nargs='+', type=Path)
    parser.add_argument('--train', type=Path, help='dataset whose ground truth trains the path MRF parameters')
    parser.add_argument('--activity', choices=('learner', 'axial'), default='learner')
    parser.add_argument('--activity-npz', type=Path, nargs='*', help='precomputed activity grids, one per dataset')
    parser.add_argument('--train-activity-npz', type=Path, help='precomputed activity grid of --train')
    parser.add_argument('--exposure', action='store_true',
                        help='also map with the sensor exposure of the vehicle route (label em_exposure)')
    parser.add_argument('--fragment-cells', type=int, default=12, help='fragment size removed in the filtered figures')
    parser.add_argument('--out', type=Path, default=Path('bench/output/semantics'))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    def activity_of(dataset: Path, index: int, prior: RoadPrior) -> tuple[GridMap, list[Track], float]:
        tracks = read_completed_tracks(dataset_paths(dataset).bag)
        if args.activity == 'axial':
            tracks = oracle_moving(dataset, tracks)
        if args.activity_npz:
            return GridMap.load_npz(args.activity_npz[index]), tracks, 0.0
        grid, seconds = learn_activity(tracks, prior, args.activity)
        grid.save_npz(args.out / f'{dataset.name}_activity_{args.activity}.npz')
        return grid, tracks, seconds

    trained = None
    if args.train is not None:
        prior = load_road_prior(dataset_paths(args.train).road_map, dataset_paths(args.train).road_links)
        if args.train_activity_npz is not None:
            activity = GridMap.load_npz(args.train_activity_npz)
        else:
            train_tracks = read_completed_tracks(dataset_paths(args.train).bag)
            if args.activity == 'axial':
                train_tracks = oracle_moving(args.train, train_tracks)
            activity, _ = learn_activity(train_tracks, prior, args.activity)
        from pedsem_ros.semantics.intensity import expected_count_from_counts, pedestrian_intensity
        cfg = SemanticConfig()
        expected = cfg.expected_count if cfg.expected_count > 0 else expected_count_from_counts(activity['track_count'])
        intensity = pedestrian_intensity(activity['track_count'], cfg.intensity_window, expected or 1.0)
        truth_grid, _ = load_ground_truth(args.train)
        trained = fit_path_params(intensity, truth_grid['path'] > 0.5, cfg.path_min_std)
        print(f'path MRF parameters learned on {args.train}: non-path N({trained.mean_[0]:.4f}, {trained.std_[0]:.4f}), '
              f'path N({trained.mean_[1]:.4f}, {trained.std_[1]:.4f})')

    everything = {}
    for index, dataset in enumerate(args.datasets):
        paths = dataset_paths(dataset)
        prior = load_road_prior(paths.road_map, paths.road_links)
        activity, tracks, seconds = activity_of(dataset, index, prior)
        g = prior.geometry
        print(f'\n{dataset}: {len(tracks)} completed tracks; grid {g.width} x {g.height} at {g.resolution} m; '
              f'activity ({args.activity}) {seconds:.1f} s')
        runs = {'em': SemanticConfig()}
        if trained is not None:
            runs['trained'] = SemanticConfig(path_params='fixed', path_mean=float(trained.mean_[1]),
                                             path_std=float(trained.std_[1]), nonpath_mean=float(trained.mean_[0]),
                                             nonpath_std=float(trained.std_[0]))
        results = {}
        exposures = {label: None for label in runs}
        if args.exposure:
            runs['em_exposure'] = SemanticConfig()
            exposures['em_exposure'] = dataset_exposure(dataset, g)
        for label, config in runs.items():
            figures = evaluate(dataset, activity, prior, config, args.fragment_cells, args.out / dataset.name,
                               tracks, label, exposures[label])
            report(dataset.name, figures)
            results[label] = figures
        everything[str(dataset)] = {'tracks': len(tracks), 'activity': args.activity, 'activity_s': seconds,
                                    'results': results}
    out_json = args.out / 'quality.json'
    out_json.write_text(json.dumps(everything, indent=2, default=float))
    print(f'\nwrote {out_json}')


if __name__ == '__main__':
    main()
