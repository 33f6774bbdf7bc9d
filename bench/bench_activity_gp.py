"""GP activity learning at campus scale: time and peak memory, against scikit-learn's exact GP.

Training tuples come from the track-level simulator of the campus world, through the real
pipeline: classification, bidirectional clustering, cluster B turned by 180 deg. The grid is the
paper's: 1099 x 973 cells at 0.5 m (1.07 M cells) around the campus. Each case runs in its own
process, so that its peak resident memory (``ru_maxrss``) is its own:

* ``sklearn``: a random subsample of ``--sklearn-points`` tuples of the ``v_x`` target; scikit-learn's
  exact ``GaussianProcessRegressor`` (C * RBF + White, L-BFGS-B from the same start) is fitted and
  predicts mean and std on the full grid (in chunks, it cannot hold the whole cross-covariance);
  then :class:`SparseGPRegressor` does the same on the same data. Printed: both times, their
  ratio and the differences of the hyperparameters, means and latent variances.
* ``paper``: ``--hours`` of simulation (~20,000 tuples): the three GPs learned and predicted on
  the full grid with variances (``ActivityModel`` with ``n_jobs`` threads), and the whole pipeline
  (classification, clustering, GPs, directions, track counts) on top.
* ``large``: the same with ``--large-hours`` (~100,000 tuples).

    .venv/bin/python bench/bench_activity_gp.py [--cases sklearn paper large] [--n-jobs 2]
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

PAPER_GRID = dict(resolution=0.5, width=1099, height=973, origin_x=-135.0, origin_y=-155.0)


def training_data(hours: float, seed: int):
    from pedsem_ros.activity.activity_model import training_tuples
    from pedsem_ros.activity.clustering import BidirectionalClustering
    from pedsem_ros.activity.track_classification import TrackClass, TrackClassifier
    from pedsem_ros.sim.track_level import simulate_tracks
    tracks, _ = simulate_tracks('campus', hours * 3600.0, seed=seed)
    moving = [t for t, c in zip(tracks, TrackClassifier().predict(tracks)) if c == TrackClass.MOVING]
    clusters = BidirectionalClustering().fit(moving).labels_
    X, targets = training_tuples(moving, clusters)
    return tracks, X, targets


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def case_sklearn(args) -> dict:
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
    from threadpoolctl import threadpool_limits

    from pedsem_ros.activity.gp import SparseGPRegressor
    from pedsem_ros.core.grid import GridGeometry
    _, X, targets = training_data(args.hours, args.seed)
    rng = np.random.default_rng(args.seed)
    pick = np.sort(rng.choice(len(X), size=args.sklearn_points, replace=False))
    X, y = X[pick], targets['vx'][pick]
    geometry = GridGeometry(frame_id='map', **PAPER_GRID)
    rms = float(np.sqrt(np.mean(y * y)))
    out = {'n': len(X), 'cells': geometry.size}
    with threadpool_limits(args.blas_threads, 'blas'):
        t0 = time.perf_counter()
        kernel = (ConstantKernel(rms ** 2, (1e-6, 100.0)) * RBF(2.0, (0.25, 50.0))
                  + WhiteKernel((0.3 * rms) ** 2, (1e-6, 100.0)))
        sk = GaussianProcessRegressor(kernel).fit(X, y)
        out['sk_fit_s'] = time.perf_counter() - t0
        ell = float(sk.kernel_.k1.k2.length_scale)
        sy = float(np.sqrt(sk.kernel_.k1.k1.constant_value))
        sn = float(np.sqrt(sk.kernel_.k2.noise_level))
        latent = GaussianProcessRegressor(ConstantKernel(sy ** 2, 'fixed') * RBF(ell, 'fixed'), alpha=sn ** 2,
                                          optimizer=None).fit(X, y)
        sk_mean = np.empty(geometry.size, dtype=np.float32)
        sk_var = np.empty(geometry.size, dtype=np.float32)
        t0 = time.perf_counter()
        chunk = 20000
        for start in range(0, geometry.size, chunk):
            m, s = latent.predict(geometry.cell_centres_flat(start, start + chunk), return_std=True)
            sk_mean[start:start + chunk] = m
            sk_var[start:start + chunk] = s * s
        out['sk_predict_s'] = time.perf_counter() - t0
        t0 = time.perf_counter()
        ours = SparseGPRegressor(2.0, rms, 0.3 * rms, signal_std_bounds=(1e-3, 10.0),
                                 noise_std_bounds=(1e-3, 10.0), max_hyper_points=len(X) + 1,
                                 hyper_block_size=len(X) + 1).fit(X, y)
        out['ours_fit_s'] = time.perf_counter() - t0
        t0 = time.perf_counter()
        mean, var = ours.predict_grid(geometry)
        out['ours_predict_s'] = time.perf_counter() - t0
        same = SparseGPRegressor(ell, sy, sn, optimize=False).fit(X, y)
        mean_same, var_same = same.predict_grid(geometry)
    hp = ours.hyperparameters_
    out['hyper_sklearn'] = [ell, sy, sn]
    out['hyper_ours'] = [hp.length_scale, hp.signal_std, hp.noise_std]
    out['max_abs_mean_diff_same_hyper'] = float(np.max(np.abs(mean_same.ravel() - sk_mean)))
    out['max_abs_var_diff_same_hyper'] = float(np.max(np.abs(var_same.ravel() - sk_var)))
    out['max_abs_mean_diff_own_hyper'] = float(np.max(np.abs(mean.ravel() - sk_mean)))
    out['signal_var'] = sy ** 2
    out['peak_mb'] = peak_mb()
    return out


def case_pipeline(args, hours: float) -> dict:
    from concurrent.futures import ThreadPoolExecutor

    from threadpoolctl import threadpool_limits

    from pedsem_ros.activity.activity_model import ActivityModel
    from pedsem_ros.activity.gp import SparseGPRegressor
    from pedsem_ros.core.grid import GridGeometry
    tracks, X, targets = training_data(hours, args.seed)
    geometry = GridGeometry(frame_id='map', **PAPER_GRID)
    out = {'tracks': len(tracks), 'tuples': len(X), 'cells': geometry.size}
    base_mb = peak_mb()

    def one(target: str):
        gp = SparseGPRegressor(random_state=args.seed).fit(X, targets[target])
        mean, var = gp.predict_grid(geometry)
        return gp

    with threadpool_limits(args.blas_threads, 'blas'):
        t0 = time.perf_counter()
        with ThreadPoolExecutor(max_workers=args.n_jobs) as pool:
            gps = list(pool.map(one, ('speed', 'vx', 'vy')))
        out['gp_s'] = time.perf_counter() - t0
    out['hyper'] = {t: [round(g.hyperparameters_.length_scale, 3), round(g.hyperparameters_.signal_std, 3),
                        round(g.hyperparameters_.noise_std, 3)] for t, g in zip(('speed', 'vx', 'vy'), gps)}
    out['gp_peak_mb'] = peak_mb()
    t0 = time.perf_counter()
    model = ActivityModel(n_jobs=args.n_jobs, blas_threads=args.blas_threads).fit(tracks)
    layers = model.predict_layers(geometry)
    out['pipeline_s'] = time.perf_counter() - t0
    out['pipeline_fit_s'] = model.fit_seconds_
    out['pipeline_predict_s'] = model.predict_seconds_
    out['observed_cells'] = int(layers['observed'].sum())
    out['peak_mb'] = peak_mb()
    out['data_mb'] = base_mb
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--cases', nargs='+', default=['sklearn', 'paper', 'large'])
    parser.add_argument('--hours', type=float, default=2.0, help='simulated hours of the paper-scale case')
    parser.add_argument('--large-hours', type=float, default=11.0)
    parser.add_argument('--sklearn-points', type=int, default=1000)
    parser.add_argument('--n-jobs', type=int, default=2)
    parser.add_argument('--blas-threads', type=int, default=1)
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--run-case', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.run_case:
        result = {'sklearn': lambda: case_sklearn(args), 'paper': lambda: case_pipeline(args, args.hours),
                  'large': lambda: case_pipeline(args, args.large_hours)}[args.run_case]()
        print('RESULT ' + json.dumps(result))
        return
    for case in args.cases:
        cmd = [sys.executable, __file__, '--run-case', case] + [
            f'--{k.replace("_", "-")}={v}' for k, v in vars(args).items() if k not in ('cases', 'run_case')]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith('RESULT ')]
        if proc.returncode != 0 or not lines:
            print(f'{case}: failed\n{proc.stderr[-3000:]}')
            continue
        r = json.loads(lines[-1][len('RESULT '):])
        if case == 'sklearn':
            sk = r['sk_fit_s'] + r['sk_predict_s']
            ours = r['ours_fit_s'] + r['ours_predict_s']
            print(f'\nsklearn exact vs ours, {r["n"]} tuples (v_x), {r["cells"]} cells with variances:')
            print(f'  sklearn: fit {r["sk_fit_s"]:.1f} s + grid {r["sk_predict_s"]:.1f} s = {sk:.1f} s')
            print(f'  ours:    fit {r["ours_fit_s"]:.1f} s + grid {r["ours_predict_s"]:.1f} s = {ours:.1f} s')
            print(f'  ratio sklearn / ours: {sk / ours:.1f}x (fit {r["sk_fit_s"] / r["ours_fit_s"]:.1f}x, '
                  f'grid {r["sk_predict_s"] / r["ours_predict_s"]:.1f}x)')
            print(f'  hyperparameters (l, sigma_y, sigma_n): sklearn {np.round(r["hyper_sklearn"], 4).tolist()}, '
                  f'ours {np.round(r["hyper_ours"], 4).tolist()}')
            print(f'  same hyperparameters: max |mean diff| {r["max_abs_mean_diff_same_hyper"]:.2e} m/s, '
                  f'max |var diff| {r["max_abs_var_diff_same_hyper"]:.2e} (sigma_y^2 = {r["signal_var"]:.3f}); '
                  f'own hyperparameters: max |mean diff| {r["max_abs_mean_diff_own_hyper"]:.2e}')
            print(f'  peak memory of the process {r["peak_mb"]:.0f} MB')
        else:
            print(f'\n{case}: {r["tracks"]} tracks, {r["tuples"]} training tuples, {r["cells"]} cells')
            print(f'  three GPs, learned + full grid with variances ({args.n_jobs} threads): {r["gp_s"]:.1f} s, '
                  f'peak memory {r["gp_peak_mb"]:.0f} MB (of which data and simulation {r["data_mb"]:.0f} MB)')
            print(f'  hyperparameters (l, sigma_y, sigma_n): {r["hyper"]}')
            print(f'  whole pipeline (classify, cluster, 3 GPs, directions, counts): {r["pipeline_s"]:.1f} s '
                  f'(fit {r["pipeline_fit_s"]:.1f} s, layers {r["pipeline_predict_s"]:.1f} s), '
                  f'{r["observed_cells"]} observed cells, peak memory {r["peak_mb"]:.0f} MB')


if __name__ == '__main__':
    main()
