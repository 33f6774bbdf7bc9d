"""Bidirectional clustering (Algorithm 1): the incremental, bound-pruned implementation against the plain one.

Moving tracks come from the track-level simulator of the campus world (classified by the
default :class:`TrackClassifier`); the first ``N`` of them are clustered. For each size the
incremental clustering runs to the end. The plain implementation (:func:`reference_clustering`,
every iteration recomputes every similarity) is run

* to the end on a ``--subset`` of the tracks, where both results are compared and the measured
  time ratio is printed, and
* on the full input for ``--plain-budget`` seconds of iterations; its total time is then
  extrapolated from the measured cost per tuple pair and the exact number of tuple pairs the
  plain algorithm evaluates over the whole run (``pairs_naive_``, known from the incremental
  run, which takes the same decisions in the same order). The extrapolation is printed as such.

Times are wall-clock seconds on one core (BLAS plays no part here).

    .venv/bin/python bench/bench_activity_clustering.py [--sizes 2000 20000] [--plain-budget 30]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pedsem_ros.activity.clustering import BidirectionalClustering, reference_clustering  # noqa: E402
from pedsem_ros.activity.track_classification import TrackClass, TrackClassifier  # noqa: E402


def moving_tracks(n: int, world: str, seed: int) -> list:
    from pedsem_ros.sim.track_level import simulate_tracks
    out: list = []
    hour = 0
    classifier = TrackClassifier()
    while len(out) < n:
        tracks, _ = simulate_tracks(world, 3600.0 * 4, seed=seed + hour)
        out += [t for t, c in zip(tracks, classifier.predict(tracks)) if c == TrackClass.MOVING]
        hour += 1
    return out[:n]


def plain_pairs(tracks: list, order: np.ndarray, labels: np.ndarray, iterations: int) -> int:
    """Tuple pairs the plain algorithm evaluates in its seeds and first ``iterations`` loop steps."""
    lengths = np.array([len(t) for t in tracks])
    remaining = int(lengths.sum())
    size = [0, 0]
    pairs = 0
    for step, k in enumerate(order[:iterations + 2]):
        if step >= 1:                           # seed B and every loop step score all remaining tracks
            pairs += remaining * (size[0] + size[1])
        size[int(labels[k])] += int(lengths[k])
        remaining -= int(lengths[k])
    return pairs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--sizes', type=int, nargs='+', default=[2000, 20000])
    parser.add_argument('--subset', type=int, default=150)
    parser.add_argument('--plain-budget', type=float, default=30.0, help='seconds of plain iterations per size')
    parser.add_argument('--world', default='campus')
    parser.add_argument('--seed', type=int, default=11)
    parser.add_argument('--distance-const', type=float, default=1.0)
    args = parser.parse_args()
    c = args.distance_const
    t0 = time.perf_counter()
    pool = moving_tracks(max(args.sizes), args.world, args.seed)
    print(f'{len(pool)} moving tracks, {sum(len(t) for t in pool)} tuples, simulated in '
          f'{time.perf_counter() - t0:.0f} s')

    subset = pool[:args.subset]
    t0 = time.perf_counter()
    fast = BidirectionalClustering(c).fit(subset)
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    plain = reference_clustering(subset, c)
    t_plain = time.perf_counter() - t0
    same = np.array_equal(plain, fast.labels_)
    print(f'\nsubset of {len(subset)} tracks ({sum(len(t) for t in subset)} tuples): plain {t_plain:.2f} s, '
          f'incremental {t_fast:.3f} s, ratio {t_plain / t_fast:.0f}x, identical clusters: {same}')

    for n in args.sizes:
        tracks = pool[:n]
        n_tuples = sum(len(t) for t in tracks)
        t0 = time.perf_counter()
        fast = BidirectionalClustering(c).fit(tracks)
        t_fast = time.perf_counter() - t0
        # Plain, for a time budget: find how many iterations fit, then time exactly those.
        iterations, t_plain_part = 1, 0.0
        while True:
            t0 = time.perf_counter()
            partial = reference_clustering(tracks, c, max_iterations=iterations)
            t_plain_part = time.perf_counter() - t0
            if t_plain_part > 0.25 * args.plain_budget or iterations >= n - 2:
                break
            iterations *= 2
        done = partial >= 0
        agree = bool(np.array_equal(partial[done], fast.labels_[done]))
        pairs_part = plain_pairs(tracks, fast.order_, fast.labels_, iterations)
        per_pair = t_plain_part / max(1, pairs_part)
        t_plain_total = per_pair * fast.pairs_naive_
        print(f'\n{n} tracks, {n_tuples} tuples: clusters A {int(np.sum(fast.labels_ == 0))} / '
              f'B {int(np.sum(fast.labels_ == 1))}')
        print(f'  incremental: {t_fast:.1f} s, {fast.pairs_evaluated_:.3g} tuple pairs evaluated')
        print(f'  plain: {iterations} iterations in {t_plain_part:.1f} s ({per_pair * 1e9:.2f} ns per pair), '
              f'same decisions so far: {agree}; the whole run evaluates {fast.pairs_naive_:.3g} pairs, '
              f'extrapolated {t_plain_total:.3g} s = {t_plain_total / 3600:.3g} h')
        print(f'  ratio plain / incremental: {t_plain_total / t_fast:.3g}x (time, extrapolated), '
              f'{fast.pairs_naive_ / fast.pairs_evaluated_:.3g}x (pairs)')


if __name__ == '__main__':
    main()
