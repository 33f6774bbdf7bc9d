"""Map quality on every bundled world and on the real SDD scene, against honest truth (one table).

For every world of ``config/worlds/`` (``--worlds``, default all, the campus among them) and every
collection length (``--hours``, default 10 and 1), a track-level collection is simulated
(:func:`pedsem_ros.sim.track_level.run_track_simulation` with its default settings, seed
``--seed``) together with its walked truth and the cells the scanner covered; the completed tracks
go through the package's own pipeline (the activity learner, then :class:`SemanticMapper` with
the default configuration, as ``bench_semantics_quality.py`` does); the map is scored by
:func:`pedsem_ros.evaluation.map_quality.score_map`:

* path P / R / IoU against the walked truth (true trajectories with a 0.5 m body width) on the
  observed cells and on all of the road region, and against the designed walkway strips;
* sidewalk, crossing and entrance/exit cells P / R / IoU on the observed cells;
* entrance/exit objects matched within 3 m to the walked entrances/exits (every place where
  the true flow crosses the road boundary): found / true, object precision, mean error;
* every true crossing, found when half its cells are labelled crossing (k of n, and one by one);
* the learned direction against the walked one on walked, observed cells: median / 90th pct.

The real scene (``--sdd``, default ``../shared/data/scenes/sdd_bookstore_video0``, skipped when
absent) is scored the same way against its own truth
(:func:`pedsem_ros.evaluation.map_quality.real_scene_truth`): walked path, labelled road cells
walked across as crossings, walked labelled sidewalk, clusters of road/non-road transitions.

    .venv/bin/python bench/bench_map_quality.py [--worlds campus curves ...] [--hours 10 1] [--quick]
        [--seed 1] [--sdd DIR | --no-sdd] [--out bench/output/map_quality]
    .venv/bin/python bench/bench_map_quality.py --table-from bench/output/map_quality/report.json

``--quick`` runs 0.25 h of three worlds and the SDD scene (for development). Figures go to the
terminal and to ``<out>/report.json``. Nothing here asserts a figure or a time.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pedsem_ros.evaluation.map_quality import real_scene_truth, score_map, sim_map_truth  # noqa: E402
from pedsem_ros.semantics.centrelines import centreline_links_from_mask  # noqa: E402
from pedsem_ros.semantics.road_prior import RoadLink, build_road_prior  # noqa: E402
from pedsem_ros.semantics.semantic_map import BINARY_LAYERS, SemanticConfig, SemanticMapper  # noqa: E402
from pedsem_ros.sim.track_level import run_track_simulation  # noqa: E402
from pedsem_ros.sim.world import list_worlds, load_world  # noqa: E402

DEFAULT_SDD = Path(os.environ.get('PEDSEM_SHARED_DATA', Path(__file__).resolve().parents[2] / 'shared' / 'data')) \
    / 'scenes' / 'sdd_bookstore_video0'
QUICK_WORLDS = ['campus', 'curves', 'roundabout']


def map_and_score(tracks, prior, truth) -> tuple[dict, dict]:
    """Activity learner + SemanticMapper (defaults) on ``tracks``; the scores and the timings (s)."""
    from pedsem_ros.activity.activity_model import ActivityModel

    start = time.perf_counter()
    activity = ActivityModel().fit(tracks).predict_layers(prior.geometry)
    t_activity = time.perf_counter() - start
    result = SemanticMapper(SemanticConfig()).run(activity, prior)
    layers = {name: result.grid[name] for name in BINARY_LAYERS}
    positions = np.array([o.position for o in result.ee_objects]).reshape(-1, 2)
    scores = score_map(layers, positions, truth, learned_direction=activity['direction_mean'])
    return scores, {'activity_s': t_activity, 'mapping_s': result.timings['total']}


def run_world(name: str, hours: float, seed: int) -> dict:
    world = load_world(name)
    g = world.geometry()
    start = time.perf_counter()
    run = run_track_simulation(world, hours * 3600.0, seed=seed, truth_geometry=g)
    t_sim = time.perf_counter() - start
    links = [RoadLink(link['id'], link['width'], np.asarray(link['points'])) for link in world.road_links()]
    prior = build_road_prior(world.road_mask(g), g, links)
    truth = sim_map_truth(world, run, g)
    scores, timings = map_and_score(run.tracks, prior, truth)
    timings['simulation_s'] = t_sim
    return {'site': name, 'hours': hours, 'tracks': len(run.tracks), 'tuples': run.stats['tuples'],
            'ee_walked_support': run.walked.ee_support.tolist(), 'scores': scores, 'timings_s': timings}


def run_sdd(directory: Path) -> dict:
    from pedsem_ros.semantics.scenes import load_sdd_scene

    scene = load_sdd_scene(directory, 0.5)
    g = scene.geometry
    road = scene.mask('road')
    # the road links of the labelled road, as bench_semantics_sdd.py derives them
    links = centreline_links_from_mask(road, g, min_branch_length=6.0, control_spacing=2.0, min_link_length=3.0)
    prior = build_road_prior(road, g, links)
    truth = real_scene_truth(scene, prior)
    scores, timings = map_and_score(scene.tracks, prior, truth)
    return {'site': f'sdd:{scene.name}', 'hours': None, 'tracks': len(scene.tracks),
            'tuples': int(sum(len(t.xy) for t in scene.tracks)), 'scores': scores, 'timings_s': timings}


def _f(value: float | None, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '–'
    return f'{value:.{digits}f}'


def _prf(figures: dict) -> str:
    return f'{_f(figures["precision"])}/{_f(figures["recall"])}/{_f(figures["iou"])}'


HEADER = ('| site | h | path vs walked, observed P/R/IoU | path vs walked, all IoU | path vs strips P/R/IoU | '
          'sidewalk P/R/IoU | crossing P/R/IoU | EE cells P/R/IoU | EE points found/true | EE object P | '
          'EE error m | crossings found | direction med/p90 ° | on crossings med/p90 ° |')


def table_row(entry: dict) -> str:
    s = entry['scores']
    obs, every = s['observed'], s['all']
    ee = s['ee_objects']['walked']
    strip = _prf(obs['path_strip']) if 'path_strip' in obs else '–'
    none = {'median_deg': math.nan, 'p90_deg': math.nan}
    direction = s.get('direction', none)
    on_crossings = s.get('direction_crossings', none)
    hours = '–' if entry['hours'] is None else f'{entry["hours"]:g}'
    return (f'| {entry["site"]} | {hours} | {_prf(obs["path_walked"])} | {_f(every["path_walked"]["iou"])} | {strip} | '
            f'{_prf(obs["sidewalk"])} | {_prf(obs["crossing"])} | {_prf(obs["entrance_exit"])} | '
            f'{ee["matched"]}/{ee["true"]} | {_f(ee["precision"])} ({ee["predicted"]}) | {_f(ee["mean_error_m"])} | '
            f'{s["crossings_found"]}/{s["crossings_total"]} | {_f(direction["median_deg"], 1)}/{_f(direction["p90_deg"], 1)} | '
            f'{_f(on_crossings["median_deg"], 1)}/{_f(on_crossings["p90_deg"], 1)} |')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--worlds', nargs='+', help='world names (default: every bundled world)')
    parser.add_argument('--hours', nargs='+', type=float, default=[10.0, 1.0])
    parser.add_argument('--quick', action='store_true', help='0.25 h of campus, curves and roundabout, plus SDD')
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--sdd', type=Path, default=DEFAULT_SDD)
    parser.add_argument('--no-sdd', action='store_true')
    parser.add_argument('--out', type=Path, default=Path('bench/output/map_quality'))
    parser.add_argument('--table-from', type=Path, metavar='REPORT', help='print the table of a report.json and exit')
    args = parser.parse_args()
    if args.table_from is not None:
        try:
            entries = json.loads(args.table_from.read_text())['entries']
        except (OSError, ValueError, KeyError) as err:
            parser.error(f'cannot read the report {args.table_from}: {err}')
        print_table(entries)
        return
    worlds = args.worlds or (QUICK_WORLDS if args.quick else list_worlds())
    hours = [0.25] if args.quick else args.hours
    unknown = sorted(set(worlds) - set(list_worlds()))
    if unknown:
        parser.error(f'unknown world(s) {unknown}; bundled: {list_worlds()}')
    if any(not (h > 0.0 and math.isfinite(h)) for h in hours):
        parser.error(f'--hours must be positive, got {hours}')
    args.out.mkdir(parents=True, exist_ok=True)
    entries = []
    wall = time.perf_counter()
    out = args.out / 'report.json'

    def save(done: bool) -> None:
        # written after every site, so that a long run that is stopped keeps what it measured
        report = {'seed': args.seed, 'hours': hours, 'worlds': worlds, 'complete': done,
                  'total_s': time.perf_counter() - wall, 'entries': entries}
        out.write_text(json.dumps(report, indent=1, default=float))

    for name in worlds:
        for h in hours:
            entry = run_world(name, h, args.seed)
            entries.append(entry)
            t = entry['timings_s']
            print(f'{name} {h:g} h: {entry["tracks"]} tracks, {entry["tuples"]} tuples; simulation {t["simulation_s"]:.0f} s, '
                  f'activity {t["activity_s"]:.0f} s, mapping {t["mapping_s"]:.1f} s', flush=True)
            print('  ' + table_row(entry), flush=True)
            save(False)
    if not args.no_sdd:
        if args.sdd.is_dir():
            entry = run_sdd(args.sdd)
            entries.append(entry)
            print(f'{entry["site"]}: {entry["tracks"]} tracks; activity {entry["timings_s"]["activity_s"]:.0f} s', flush=True)
            save(False)
        else:
            print(f'SDD scene not found at {args.sdd}: skipped')
    total = time.perf_counter() - wall
    print_table(entries)
    print(f'\ntotal {total:.0f} s')
    save(True)
    print(f'wrote {out}')


def print_table(entries: list[dict]) -> None:
    """The one table, and every crossing's share."""
    print()
    print(HEADER)
    print('|' + '---|' * (HEADER.count('|') - 1))
    for entry in entries:
        print(table_row(entry))
    print('\nCrossings one by one (share of each true crossing\'s cells labelled crossing; found at >= 0.5):')
    for entry in entries:
        found = entry['scores']['crossings']
        items = ', '.join(f'{c["id"]} {_f(c["share"])}' for c in found[:12]) + (f', ... ({len(found)} in all)' if len(found) > 12 else '')
        hours = '' if entry['hours'] is None else f' {entry["hours"]:g} h'
        print(f'  {entry["site"]}{hours}: {items or "none"}')


if __name__ == '__main__':
    main()
