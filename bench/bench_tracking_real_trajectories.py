"""The tracker on real pedestrian motion: ETH/UCY trajectories turned into noisy detections.

The annotated positions of the ETH (``eth_seq_eth``, ``eth_seq_hotel``; Pellegrini et al., ICCV
2009) and UCY (``ucy_zara01``; Lerner et al., 2007) scenes, sampled every 0.4 s, become
detections of a static sensor: Gaussian noise ``--noise`` (m), each missed with probability
``1 - --p-detect``, plus ``--clutter`` false detections per frame over the scene. The tracker
runs with its coast times scaled to the 2.5 Hz rate. Real crowds (groups walking side by side,
people crossing, standing) are what the synthetic scenarios lack.

    .venv/bin/python bench/bench_tracking_real_trajectories.py ../shared/data/tracks [--seed 0]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pedsem_ros.evaluation.tracking_data import load_obsmat  # noqa: E402
from pedsem_ros.evaluation.tracking_metrics import evaluate_mot, frames_from_states  # noqa: E402
from pedsem_ros.perception.tracking import MultiTargetTracker  # noqa: E402

SCENES = ('eth_seq_eth', 'eth_seq_hotel', 'ucy_zara01')
#: tracker settings for 2.5 Hz input (the defaults are meant for 10-40 Hz scans)
RATE_2_5_HZ = dict(tentative_max_coast_time=0.9, max_coast_time=1.6)


def run_scene(path: Path, seed: int, noise: float, p_detect: float, clutter: float) -> dict:
    t, samples = load_obsmat(path)
    rng = np.random.default_rng(seed)
    all_xy = np.concatenate([xy for _, xy in samples if len(xy)])
    lo, hi = all_xy.min(axis=0), all_xy.max(axis=0)
    trk = MultiTargetTracker(**RATE_2_5_HZ)
    gt, states = [], []
    elapsed = 0.0
    for k, (ids, xy) in enumerate(samples):
        seen = rng.random(len(ids)) < p_detect
        z = xy[seen] + rng.normal(0.0, noise, (int(seen.sum()), 2))
        z = np.concatenate([z, rng.uniform(lo, hi, (rng.poisson(clutter), 2))])
        conf = rng.uniform(0.7, 1.0, len(z))
        a = time.perf_counter()
        states.append(trk.step(t[k], z, confidence=conf))
        elapsed += time.perf_counter() - a
        gt.append((ids, xy))
    every = evaluate_mot(frames_from_states(gt, states), threshold=0.5)
    fresh = evaluate_mot(frames_from_states(gt, states, updated_only=True), threshold=0.5)
    return dict(frames=len(samples), people=every.gt_tracks, every=every, fresh=fresh,
                ms=1e3 * elapsed / len(samples))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('tracks_dir', type=Path, help='the shared data folder tracks/ (ETH/UCY scenes)')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--noise', type=float, default=0.05)
    parser.add_argument('--p-detect', type=float, default=0.9)
    parser.add_argument('--clutter', type=float, default=0.5)
    args = parser.parse_args(argv)
    print(f'noise {args.noise} m, p_detect {args.p_detect}, clutter {args.clutter}/frame, seed {args.seed}, '
          f'threshold 0.5 m; "all" = every confirmed row, "fresh" = rows with a new detection (what is aggregated)')
    print(f'{"scene":<14} {"frames":>6} {"people":>6} | {"MOTA":>5} {"IDF1":>5} {"IDSW":>4} {"FP":>5} {"FN":>5} | '
          f'{"MOTA":>5} {"IDF1":>5} {"IDSW":>4} {"FP":>5} {"FN":>5} | {"MOTP m":>6} {"ms/frame":>8}')
    for scene in SCENES:
        path = args.tracks_dir / scene / 'obsmat.txt'
        if not path.exists():
            print(f'{scene:<14} missing ({path})')
            continue
        r = run_scene(path, args.seed, args.noise, args.p_detect, args.clutter)
        e, f = r['every'], r['fresh']
        print(f'{scene:<14} {r["frames"]:>6} {r["people"]:>6} | {e.mota:>5.3f} {e.idf1:>5.3f} {e.id_switches:>4} '
              f'{e.false_positives:>5} {e.misses:>5} | {f.mota:>5.3f} {f.idf1:>5.3f} {f.id_switches:>4} '
              f'{f.false_positives:>5} {f.misses:>5} | {f.motp:>6.3f} {r["ms"]:>8.3f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
