"""Semantic mapping on a real Stanford Drone Dataset scene (default: "bookstore, video 0"; ``--data`` any scene directory).

The scene (``../shared/data/scenes/sdd_bookstore_video0``; Robicquet et al., ECCV 2016,
CC BY-NC-SA 3.0; labels from MZHI/stanford_drone_dataset_to_semantic_task) is an aerial frame
of a campus plaza with road and sidewalk polygons and 805 real pedestrian tracks.

1. The labelled *road* is the road prior's road surface (label 1 on the grid,
   :func:`pedsem_ros.semantics.scenes.load_sdd_scene`); road links are derived from that mask
   by :func:`pedsem_ros.semantics.centrelines.centreline_links_from_mask` (Zhang-Suen skeleton,
   junction split, spur pruning, control points every 2 m).
2. Activity layers from the real tracks: the project's activity learner
   (``--activity learner``, default) or the axial stand-in (``--activity axial``).
3. :class:`SemanticMapper` with the default configuration; ``--expected-count`` sets N_exp
   (default: the configuration's; 0 derives it from the map's counts), ``--sweep 1 2 3`` also maps with each of those
   counts and prints how many crossing cells each gives (the layer's stability).
4. Agreement: the sidewalk layer against the labelled sidewalk; the path layer against the
   labelled walkable surface (road + sidewalk) and against the road alone; plus the share of
   each layer's cells on each label. Against what people did: crossing against the labelled road
   cells *walked across* (most of the tracks through the cell head more than 45 degrees from
   the local road direction) and sidewalk against the labelled sidewalk cells any track walked.
   A picture of the layers over the aerial frame.

    .venv/bin/python bench/bench_semantics_sdd.py [--data DIR] [--resolution 0.5] [--out bench/output/sdd]
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pedsem_ros.core.grid import GridMap  # noqa: E402
from pedsem_ros.core.tracks import Track  # noqa: E402
from pedsem_ros.evaluation.semantic_metrics import layer_metrics  # noqa: E402
from pedsem_ros.semantics.centrelines import centreline_links_from_mask  # noqa: E402
from pedsem_ros.semantics.render import render_semantic_map, write_png  # noqa: E402
from pedsem_ros.semantics.road_prior import build_road_prior  # noqa: E402
from pedsem_ros.semantics.scenes import SDD_LABELS, load_sdd_scene  # noqa: E402
from pedsem_ros.semantics.semantic_map import BINARY_LAYERS, SemanticConfig, SemanticMapper  # noqa: E402
from pedsem_ros.semantics.synthetic import axial_activity_layers  # noqa: E402

DEFAULT_DATA = Path(os.environ.get('PEDSEM_SHARED_DATA', Path(__file__).resolve().parents[2] / 'shared' / 'data')) \
    / 'scenes' / 'sdd_bookstore_video0'


def activity_layers(tracks: list[Track], geometry, source: str) -> GridMap:
    if source == 'axial':
        return axial_activity_layers([t.xy for t in tracks], geometry)
    from pedsem_ros.activity.activity_model import ActivityModel
    return ActivityModel().fit(tracks).predict_layers(geometry)


def walked_truth(tracks: list[Track], prior, sidewalk_label: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Road cells walked across and sidewalk cells walked at all (bool grids).

    Per track and cell, the mean acute angle (rad) between the track's steps in the cell and
    the nearest road link; a road cell is walked across when more than half of the tracks
    through it head more than pi/4 from the road.
    """
    from pedsem_ros.semantics.feature_models import acute_angle
    g = prior.geometry
    across = np.zeros(g.shape)
    through = np.zeros(g.shape)
    for track in tracks:
        step = np.diff(track.xy, axis=0)
        middle = 0.5 * (track.xy[1:] + track.xy[:-1])
        moving = np.hypot(step[:, 0], step[:, 1]) > 1e-6
        rows, cols = g.world_to_cell(middle[moving, 0], middle[moving, 1])
        inside = g.in_bounds(rows, cols)
        rows, cols = rows[inside], cols[inside]
        if rows.size == 0:
            continue
        heading = np.arctan2(step[moving][inside, 1], step[moving][inside, 0])
        angle = acute_angle(heading, prior.link_direction[rows, cols])
        flat = rows * g.width + cols
        cells, inverse = np.unique(flat, return_inverse=True)
        mean_angle = np.bincount(inverse, weights=angle) / np.bincount(inverse)
        through.flat[cells] += 1.0
        across.flat[cells] += mean_angle > 0.25 * np.pi
    walked_across = prior.road & (through > 0) & (across > 0.5 * through)
    return walked_across, sidewalk_label & (through > 0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--data', type=Path, default=DEFAULT_DATA)
    parser.add_argument('--resolution', type=float, default=0.5)
    parser.add_argument('--expected-count', type=float, default=SemanticConfig.expected_count,
                        help='N_exp; 0: from the map\'s counts')
    parser.add_argument('--sweep', type=float, nargs='*', default=[], help='N_exp values mapped for the stability figure')
    parser.add_argument('--activity', choices=('learner', 'axial'), default='learner')
    parser.add_argument('--out', type=Path, default=Path('bench/output/sdd'))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    scene = load_sdd_scene(args.data, args.resolution)
    g = scene.geometry
    road = scene.mask('road')
    start = time.perf_counter()
    links = centreline_links_from_mask(road, g, min_branch_length=6.0, control_spacing=2.0, min_link_length=3.0)
    prior = build_road_prior(road, g, links)
    t_prior = time.perf_counter() - start
    start = time.perf_counter()
    activity = activity_layers(scene.tracks, g, args.activity)
    t_activity = time.perf_counter() - start
    config = SemanticConfig(expected_count=args.expected_count)
    result = SemanticMapper(config).run(activity, prior)
    print(f'{args.data.name}: {len(scene.tracks)} tracks, grid {g.width} x {g.height} at {g.resolution} m '
          f'({scene.scale:.4f} m/px); {len(links)} centre-line links in {t_prior:.2f} s; activity ({args.activity}) '
          f'{t_activity:.1f} s; mapping {result.timings["total"]:.2f} s; {len(result.ee_objects)} EE objects; '
          f'N_exp {result.expected_count:.2f}')
    crossing_truth, walked_sidewalk = walked_truth(scene.tracks, prior, scene.mask('sidewalk'))

    labels = {name: scene.mask(name) for name in ('road', 'sidewalk', 'greens', 'unlabelled')}
    walkable = labels['road'] | labels['sidewalk']
    figures = {
        'path_vs_walkable': layer_metrics(result.grid['path'], walkable).as_dict(),
        'path_vs_road': layer_metrics(result.grid['path'], labels['road']).as_dict(),
        'sidewalk_vs_sidewalk': layer_metrics(result.grid['sidewalk'], labels['sidewalk']).as_dict(),
        'sidewalk_vs_sidewalk_unfiltered_mrf': layer_metrics(result.sidewalk_unfiltered, labels['sidewalk']).as_dict(),
        'sidewalk_vs_walked_sidewalk': layer_metrics(result.grid['sidewalk'], walked_sidewalk).as_dict(),
        'crossing_vs_walked_across_road': layer_metrics(result.grid['crossing'], crossing_truth).as_dict(),
    }
    sweep = {}
    for count in args.sweep:
        other = SemanticMapper(SemanticConfig(expected_count=count)).run(activity, prior)
        sweep[count] = {'crossing_cells': int(np.count_nonzero(np.nan_to_num(other.grid['crossing']) > 0.5)),
                        'crossing_vs_walked_across_road': layer_metrics(other.grid['crossing'], crossing_truth).as_dict()}
    figures['expected_count_sweep'] = sweep
    shares = {}
    for layer in BINARY_LAYERS:
        cells = np.nan_to_num(result.grid[layer]) > 0.5
        total = int(cells.sum())
        shares[layer] = {'cells': total, **{name: (float((cells & mask).sum()) / total if total else float('nan'))
                                            for name, mask in labels.items()}}
    figures['label_shares'] = shares
    figures['label_cells'] = {name: int(mask.sum()) for name, mask in labels.items()}
    for name, value in figures.items():
        if name.startswith(('path', 'sidewalk', 'crossing')):
            print(f'  {name:38s} P {value["precision"]:.3f}  R {value["recall"]:.3f}  IoU {value["iou"]:.3f}')
    print(f'  walked-across road cells {int(crossing_truth.sum())}, walked sidewalk cells {int(walked_sidewalk.sum())}')
    for count, value in sweep.items():
        m = value['crossing_vs_walked_across_road']
        print(f'  N_exp {count:g}: crossing {value["crossing_cells"]} cells, P {m["precision"]:.3f} R {m["recall"]:.3f}')
    for layer, share in shares.items():
        print(f'  {layer:14s} {share["cells"]:6d} cells: ' + ', '.join(
            f'{name} {share[name]:.2f}' for name in ('road', 'sidewalk', 'greens', 'unlabelled')))
    image = render_semantic_map(g, road, {n: result.grid[n] for n in BINARY_LAYERS}, result.ee_objects,
                                [t.xy for t in scene.tracks[::3]], pixels_per_cell=max(1, int(round(1.0 / g.resolution * 3))),
                                background=scene.picture, title=f'SDD {scene.name}: semantic layers')
    write_png(args.out / f'{scene.name}_semantics.png', image)
    truth_image = render_semantic_map(g, road, {'sidewalk': labels['sidewalk']}, [], [],
                                      pixels_per_cell=max(1, int(round(1.0 / g.resolution * 3))),
                                      background=scene.picture, title=f'SDD {scene.name}: labelled sidewalk')
    write_png(args.out / f'{scene.name}_labels.png', truth_image)
    write_png(args.out / f'{scene.name}_side_by_side.png', np.hstack([image, truth_image]))
    figures.update({'tracks': len(scene.tracks), 'links': len(links), 'activity': args.activity,
                    'resolution': g.resolution, 'expected_count': result.expected_count,
                    'timings_s': result.timings, 'labels': SDD_LABELS})
    (args.out / f'{scene.name}_quality.json').write_text(json.dumps(figures, indent=2, default=float))
    print(f'wrote {args.out}/{scene.name}_semantics.png, {scene.name}_quality.json')


if __name__ == '__main__':
    main()
