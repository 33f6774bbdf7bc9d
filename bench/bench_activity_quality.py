"""Quality of activity learning on simulator ground truth and on real ETH/UCY trajectories.

Simulator (``sim``): track-level runs of the campus world (``pedsem_ros.sim.track_level``) give
completed tracks with their true class and direction group. Reported: the classification
confusion matrix; the clustering error (best cluster/group correspondence per stratum, a stratum
being the nearest road link x along/across, and the local pairwise error); the per-cell direction
error where pedestrians walk (axial, against the tangent of the walkway / crossing / footpath
the cell lies on); and on a held-out run (another seed) the directional error, the speed error and
the calibration (z-scores) of the held-out observations, and the held-out log-likelihood of
their velocities against a per-cell histogram baseline.

Real (``real``): ``obsmat.txt`` of ``eth_seq_eth``, ``eth_seq_hotel`` and ``ucy_zara01`` (ETH:
Pellegrini et al., ICCV 2009; UCY: Lerner et al., 2007; via OpenTraj), metres, 2.5 Hz. Reported:
the classification counts and cluster sizes on all tracks, then the fair held-out protocol of
:mod:`pedsem_ros.evaluation.heldout` (5 contiguous time blocks of the moving tracks, each the test
block once; held-out velocities above 0.3 m/s; 1 % of a global histogram mixed into every
density): the log-likelihood per held-out velocity of the GP with the fixed 1/2-1/2 sense mixture,
the GP with travel-sense weights ``p_A N(mu, S) + (1 - p_A) N(-mu, S)``, CLiFF-map
(:mod:`pedsem_ros.evaluation.cliff_map`, 1 m grid, 1 m radius), the per-cell histogram and the
per-cell axial mean (both tuned on a validation split of the training blocks), over all points
and in sparse (< 25 training points in the point's 1 m cell), dense (>= 100) and one-way cells;
direction errors; fit and predict times.

    .venv/bin/python bench/bench_activity_quality.py sim [--hours 2] [--seed 1]
    .venv/bin/python bench/bench_activity_quality.py real ../shared/data/tracks [--folds 5]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pedsem_ros.activity.activity_model import ActivityModel  # noqa: E402
from pedsem_ros.activity.track_classification import TrackClass, TrackClassifier  # noqa: E402
from pedsem_ros.activity.travel_sense import weighted_bidirectional_logpdf  # noqa: E402
from pedsem_ros.evaluation.activity_metrics import (  # noqa: E402
    CLASS_NAMES,
    CellHistogramBaseline,
    best_flip_error,
    bidirectional_logpdf,
    calibration,
    classification_scores,
    confusion_matrix,
    direction_errors_deg,
    gaussian_logpdf_2d,
    load_obsmat_tracks,
    local_clustering_error,
    oriented_velocities,
    way_direction_cells,
)
from pedsem_ros.evaluation.cliff_map import CliffMap  # noqa: E402
from pedsem_ros.evaluation.heldout import (  # noqa: E402
    GLOBAL_WEIGHT,
    MIN_SPEED,
    AxialMeanBaseline,
    GlobalVelocityHistogram,
    cell_strata,
    damped_logpdf,
    moving_points,
    signed_direction_error,
    time_block_folds,
    tune_on_validation,
)

SCENES = ('eth_seq_eth', 'eth_seq_hotel', 'ucy_zara01')


def _pct(values: np.ndarray) -> str:
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return 'n/a'
    return (f'median {np.median(values):.1f}, mean {np.mean(values):.1f}, '
            f'90th pct {np.percentile(values, 90):.1f} (n={values.size})')


def road_strata(world, tracks) -> np.ndarray:
    """Nearest road link x along/across of each track (majority of its tuples)."""
    roads = list(world.roads.values())
    out = np.zeros(len(tracks), dtype=np.int64)
    for k, track in enumerate(tracks):
        best = np.full(len(track), np.inf)
        tangent = np.zeros((len(track), 2))
        which = np.zeros(len(track), dtype=np.int64)
        for r, road in enumerate(roads):
            station, _, dist = road.curve.station_and_offset(track.xy)
            _, tan, _ = road.curve.at(station)
            closer = dist < best
            best[closer], tangent[closer], which[closer] = dist[closer], tan[closer], r
        along = np.abs(np.einsum('ij,ij->i', track.v, tangent)).sum()
        across = np.abs(track.v[:, 0] * -tangent[:, 1] + track.v[:, 1] * tangent[:, 0]).sum()
        out[k] = 2 * int(np.bincount(which).argmax()) + int(across > along)
    return out


def run_sim(args: argparse.Namespace) -> dict:
    from pedsem_ros.sim.track_level import simulate_tracks
    from pedsem_ros.sim.world import load_world
    world = load_world(args.world)
    t0 = time.perf_counter()
    tracks, labels = simulate_tracks(world, args.hours * 3600.0, seed=args.seed)
    held_tracks, held_labels = simulate_tracks(world, args.heldout_hours * 3600.0, seed=args.seed + 1000)
    print(f'simulated {len(tracks)} + {len(held_tracks)} (held-out) tracks in {time.perf_counter() - t0:.1f} s')
    true = np.array([CLASS_NAMES.index(c) for c in labels['true_class']])
    model = ActivityModel().fit(tracks)
    cm = confusion_matrix(true, model.track_classes_)
    scores = classification_scores(cm)
    print('\nclassification confusion matrix (rows true, columns predicted: moving static noisy)')
    for name, row in zip(CLASS_NAMES, cm):
        print(f'  {name:7s} {row.tolist()}')
    print(f'  accuracy {scores["accuracy"]:.3f}; recall {np.round(scores["recall"], 3).tolist()}; '
          f'precision {np.round(scores["precision"], 3).tolist()}')

    moving_index = np.flatnonzero(model.track_classes_ == TrackClass.MOVING)
    groups = labels['direction_group'][moving_index].astype(np.int64)
    clusters = model.clusters_
    strata = road_strata(world, model.moving_tracks_)
    real = groups >= 0
    flip_global = best_flip_error(clusters, groups)
    flip_strata = best_flip_error(clusters, groups, strata)
    local, scored = local_clustering_error(model.moving_tracks_, clusters, groups, strata)
    print(f'\nclustering: {int(np.sum(clusters == 0))} in A, {int(np.sum(clusters == 1))} in B '
          f'({int(real.sum())} moving tracks with a true direction group)')
    print(f'  error, best correspondence over all tracks:        {flip_global:.3f}')
    print(f'  error, best correspondence per (road link, along/across): {flip_strata:.3f}')
    print(f'  local pairwise error (neighbours within 3 m, same stratum): {local:.3f} over {scored} tracks')

    geometry = world.geometry()
    t0 = time.perf_counter()
    layers = model.predict_layers(geometry)
    print(f'\nlearned from {model.n_tuples_} tuples in {model.fit_seconds_:.1f} s, '
          f'layers on {geometry.width} x {geometry.height} cells in {time.perf_counter() - t0:.1f} s')
    print('  hyperparameters', json.dumps(model.summary()['hyperparameters']))
    cells, tangent = way_direction_cells(world, geometry)
    observed = layers['observed'].ravel()[cells] > 0
    axial = direction_errors_deg(layers['direction_mean'].ravel()[cells][observed], tangent[observed], axial=True)
    print(f'  cells on pedestrian ways: {cells.size}, observed {int(observed.sum())} '
          f'({observed.mean():.1%})')
    print(f'  axial direction error on observed way cells (deg): {_pct(axial)}')

    # Held-out run: true moving tracks, assigned to the learned clusters by SIM.
    held_moving = [t for t, c in zip(held_tracks, held_labels['true_class']) if c == 'moving']
    held_clusters = model.clustering_.assign(held_moving)
    xy = np.concatenate([t.xy for t in held_moving])
    v = oriented_velocities(held_moving, held_clusters)
    raw_v = np.concatenate([t.v for t in held_moving])
    pred = model.predict_points(xy)
    seen = pred['observed'] > 0
    heading = np.arctan2(v[:, 1], v[:, 0])
    moving_fast = np.hypot(v[:, 0], v[:, 1]) > 0.3
    sel = seen & moving_fast
    directional = direction_errors_deg(pred['direction_mean'][sel], heading[sel])
    speed_err = np.abs(np.hypot(v[:, 0], v[:, 1]) - pred['speed_mean'])[seen]
    print(f'\nheld-out run: {len(held_moving)} moving tracks, {len(xy)} tuples, {seen.mean():.1%} in observed cells')
    print(f'  direction error of held-out tuples (deg, after cluster assignment): {_pct(directional)}')
    print(f'  speed error |v - speed_mean| (m/s): median {np.median(speed_err):.3f}, '
          f'RMS {np.sqrt(np.mean(speed_err ** 2)):.3f}')
    zs = {}
    for target, y in (('speed', np.hypot(v[:, 0], v[:, 1])), ('vx', v[:, 0]), ('vy', v[:, 1])):
        noise = model.gps_[target].hyperparameters_.noise_std ** 2
        zs[target] = calibration(((y - pred[f'{target}_mean']) / np.sqrt(pred[f'{target}_var'] + noise))[seen])
        print(f'  calibration {target:5s}: ' + ', '.join(f'{k} {val:.3f}' if isinstance(val, float) else f'{k} {val}'
                                                        for k, val in zs[target].items()))
    train_xy = np.concatenate([t.xy for t in model.moving_tracks_])
    train_v = np.concatenate([t.v for t in model.moving_tracks_])
    baseline = CellHistogramBaseline().fit(train_xy, train_v)
    var = np.column_stack([pred['vx_var'] + model.gps_['vx'].hyperparameters_.noise_std ** 2,
                           pred['vy_var'] + model.gps_['vy'].hyperparameters_.noise_std ** 2])
    mean = np.column_stack([pred['vx_mean'], pred['vy_mean']])
    ll_gp = bidirectional_logpdf(raw_v, mean, var)
    ll_assigned = gaussian_logpdf_2d(v, mean, var)
    ll_base = baseline.logpdf(xy, raw_v)
    print(f'  held-out log-likelihood per velocity (nats, observed cells): GP bidirectional '
          f'{ll_gp[seen].mean():.3f}, GP with assigned cluster {ll_assigned[seen].mean():.3f}, '
          f'histogram baseline {ll_base[seen].mean():.3f}')
    return {'confusion': cm.tolist(), 'cluster_error': [flip_global, flip_strata, local]}


METHODS = ('GP 1/2-1/2', 'GP travel sense', 'GP sense + spread', 'CLiFF-map', 'histogram (tuned)',
           'axial mean (tuned)')
#: Settings searched on the validation split of the training blocks (never the test block).
HISTOGRAM_GRID = {'cell_size': (0.5, 1.0, 2.0, 4.0), 'pseudo_count': (0.01, 0.05, 0.2, 1.0)}
AXIAL_GRID = {'cell_size': (0.5, 1.0, 2.0, 4.0), 'prior_count': (0.5, 1.0, 4.0)}
#: Every held-out track was classified moving on the full set; a fold model takes them all.
PERMISSIVE = dict(min_points=1, min_duration=0.0, moving_min_displacement=0.0, moving_min_median_speed=0.0,
                  moving_min_straightness=0.0, max_heading_change_rate=1e9, max_speed_iqr=1e9,
                  max_implausible_fraction=1.0)


def _timed(function, *args):
    start = time.perf_counter()
    out = function(*args)
    return out, time.perf_counter() - start


def real_fold(train: list, test: list) -> dict:
    """Damped log-likelihoods, direction errors, strata and times of every method on one fold."""
    xy, v = moving_points(test)
    train_xy, train_v = moving_points(train)
    glob = GlobalVelocityHistogram().fit(train_v).logpdf(v)
    out: dict = {'ll': {}, 'err': {}, 'fit_s': {}, 'predict_s': {}}

    gp, out['fit_s']['GP'] = _timed(ActivityModel(classifier=TrackClassifier(**PERMISSIVE)).fit, train)
    pred, out['predict_s']['GP'] = _timed(gp.predict_points, xy)
    mean = np.column_stack([pred['vx_mean'], pred['vy_mean']])
    var = np.column_stack([pred['vx_var'] + gp.gps_['vx'].hyperparameters_.noise_std ** 2,
                           pred['vy_var'] + gp.gps_['vy'].hyperparameters_.noise_std ** 2])
    out['ll']['GP 1/2-1/2'] = bidirectional_logpdf(v, mean, var)
    out['ll']['GP travel sense'] = weighted_bidirectional_logpdf(v, mean, var, pred['p_a_mean'])
    out['ll']['GP sense + spread'] = gp.velocity_logpdf(xy, v, pred)

    cliff, out['fit_s']['CLiFF-map'] = _timed(CliffMap().fit, train_xy, train_v)
    out['ll']['CLiFF-map'], out['predict_s']['CLiFF-map'] = _timed(cliff.logpdf, xy, v)

    start = time.perf_counter()
    out['hist_settings'], hist = tune_on_validation(CellHistogramBaseline, HISTOGRAM_GRID, train)
    out['axial_settings'], axial = tune_on_validation(AxialMeanBaseline, AXIAL_GRID, train)
    out['fit_s']['baselines (tuning incl.)'] = time.perf_counter() - start
    out['ll']['histogram (tuned)'] = hist.logpdf(xy, v)
    out['ll']['axial mean (tuned)'] = axial.logpdf(xy, v)
    out['ll'] = {name: damped_logpdf(ll, glob) for name, ll in out['ll'].items()}

    heading = np.arctan2(v[:, 1], v[:, 0])
    out['err']['GP (axial)'] = direction_errors_deg(pred['direction_mean'], heading, axial=True)
    out['err']['CLiFF-map main mode (axial)'] = direction_errors_deg(cliff.main_direction(xy), heading, axial=True)
    out['err']['axial mean (axial)'] = direction_errors_deg(axial.direction(xy), heading, axial=True)
    out['err']['GP dominant, one-way (signed)'] = signed_direction_error(pred['dominant_direction'], heading)
    out['err']['CLiFF-map main mode (signed)'] = signed_direction_error(cliff.main_direction(xy), heading)
    out['strata'] = cell_strata(train_xy, train_v, xy)
    out['strata']['one_way_gp'] = np.isfinite(pred['dominant_direction'])
    return out


def _summarise(folds: list[dict], label: str) -> None:
    cat = {name: np.concatenate([f['ll'][name] for f in folds]) for name in METHODS}
    strata = {s: np.concatenate([f['strata'][s] for f in folds]) for s in folds[0]['strata']}
    print(f'  {label}: {cat[METHODS[0]].size} held-out velocities > {MIN_SPEED} m/s; log-likelihood per '
          f'velocity (nats, mean; {GLOBAL_WEIGHT:.0%} global histogram mixed into each)')
    cols = [('all', np.ones(cat[METHODS[0]].size, bool)), ('sparse <25', strata['sparse']),
            ('dense >=100', strata['dense']), ('one-way', strata['one_way'])]
    print('    ' + f'{"method":22s}' + ''.join(f'{c:>13s}' for c, _ in cols) + f'{"one-way med":>13s}')
    for name in METHODS:
        row = ''.join(f'{cat[name][m].mean():13.3f}' if m.any() else f'{"n/a":>13s}' for _, m in cols)
        med = np.median(cat[name][strata['one_way']]) if strata['one_way'].any() else np.nan
        print(f'    {name:22s}{row}{med:13.3f}')
    print('    points per column: ' + ', '.join(f'{c} {int(m.sum())}' for c, m in cols))
    for name in ('GP travel sense', 'GP sense + spread'):
        gain = cat[name] - cat['CLiFF-map']
        dense = f'{gain[strata["dense"]].mean():+.3f}' if strata['dense'].any() else 'n/a'
        print(f'    {name} - CLiFF-map: mean {gain.mean():+.3f}, dense {dense}, one-way median '
              f'{np.median(cat[name][strata["one_way"]]) - np.median(cat["CLiFF-map"][strata["one_way"]]):+.3f}; '
              f'{name} - GP 1/2-1/2: {np.mean(cat[name] - cat["GP 1/2-1/2"]):+.3f}')
    print('    per fold (test block 0..4), GP sense + spread - GP 1/2-1/2: ' + ', '.join(
        f'{np.mean(f["ll"]["GP sense + spread"] - f["ll"]["GP 1/2-1/2"]):+.3f}' for f in folds)
        + '; - CLiFF-map: ' + ', '.join(
        f'{np.mean(f["ll"]["GP sense + spread"] - f["ll"]["CLiFF-map"]):+.3f}' for f in folds))
    for name in folds[0]['err']:
        values = np.concatenate([f['err'][name] for f in folds])
        print(f'    direction error, {name:31s} (deg): {_pct(values[np.isfinite(values)])}')
    for key in ('fit_s', 'predict_s'):
        print(f'    {key[:-2]} time per fold (s): ' + ', '.join(
            f'{name} {np.mean([f[key][name] for f in folds]):.2f}' for name in folds[0][key]))


def run_real(args: argparse.Namespace) -> None:
    """Time-block 5-fold held-out comparison on each real scene (module docstring)."""
    for scene in args.scenes:
        path = Path(args.tracks_dir) / scene / 'obsmat.txt'
        if not path.exists():
            print(f'{scene}: {path} not found, skipped')
            continue
        tracks = load_obsmat_tracks(path)
        model = ActivityModel().fit(tracks)
        s = model.summary()
        print(f'\n{scene}: {s["tracks_total"]} tracks -> moving {s["moving"]}, static {s["static"]}, '
              f'noisy {s["noisy"]}; clusters A {s["cluster_a"]} / B {s["cluster_b"]}; {s["tuples"]} tuples; '
              f'learned in {s["learn_seconds"]:.1f} s; travel-sense bandwidth {s["travel_sense_bandwidth"]:.2f} m')
        folds = [real_fold(train, test) for train, test in time_block_folds(model.moving_tracks_, args.folds)]
        print('  tuned on validation: histogram ' + '; '.join(str(f['hist_settings']) for f in folds))
        print('                       axial mean ' + '; '.join(str(f['axial_settings']) for f in folds))
        _summarise(folds, f'{len(folds)} time-block folds')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='what', required=True)
    sim = sub.add_parser('sim')
    sim.add_argument('--world', default='campus')
    sim.add_argument('--hours', type=float, default=2.0)
    sim.add_argument('--heldout-hours', type=float, default=1.0)
    sim.add_argument('--seed', type=int, default=1)
    real = sub.add_parser('real')
    real.add_argument('tracks_dir', type=Path)
    real.add_argument('--folds', type=int, default=5)
    real.add_argument('--scenes', nargs='*', default=list(SCENES))
    args = parser.parse_args()
    if args.what == 'sim':
        run_sim(args)
    else:
        run_real(args)


if __name__ == '__main__':
    main()
