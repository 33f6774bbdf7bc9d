"""Per-message processing time of the tracking chain cores against the sensors' real-time budgets.

Synthetic walkers and clutter seen from a moving vehicle (``synthetic_scenario``) are fed through
the pure cores, message by message, exactly as the nodes do:

* ``tracker``: base_link -> odom + :meth:`MultiTargetTracker.step` (predict, gate, GNN, update,
  births/deletions);
* ``global frame``: :func:`transform_track_rows` of that cycle's rows (odom -> map);
* ``aggregator``: :meth:`TrackAggregator.update`.

Budgets: a 12.5 Hz 4-layer scan gives 80 ms per message, a 1080-beam LaserScan at 40 Hz
(Hokuyo UTM-30LX class) 25 ms. The project's target is detection *plus* tracking at least 20x
faster than real time, i.e. at most 4.0 ms (12.5 Hz) and 1.25 ms (40 Hz) per message together;
this benchmark prints the tracking share and what is left of that for the detector.

    .venv/bin/python bench/bench_tracking.py [--people 10 30 100] [--seconds 40] [--seed 0]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pedsem_ros.core.geometry import Pose2D  # noqa: E402
from pedsem_ros.evaluation.tracking_data import synthetic_scenario  # noqa: E402
from pedsem_ros.evaluation.tracking_metrics import evaluate_mot, frames_from_states  # noqa: E402
from pedsem_ros.perception.aggregation import TrackAggregator  # noqa: E402
from pedsem_ros.perception.global_frame import transform_track_rows  # noqa: E402
from pedsem_ros.perception.tracking import MultiTargetTracker, base_to_odom  # noqa: E402

BUDGETS = {'4-layer scan, 12.5 Hz': 1.0 / 12.5, '1080-beam LaserScan, 40 Hz': 1.0 / 40.0}
SPEED_UP = 20.0


def run(n_people: int, seconds: float, seed: int, rate: float, clutter: float) -> dict:
    sc = synthetic_scenario(seed, n_people=n_people, duration=seconds, rate=rate, clutter_rate=clutter,
                            sensor_range=40.0)
    trk = MultiTargetTracker()
    agg = TrackAggregator()
    map_from_odom = Pose2D(100.0, -50.0, 0.3)
    t_trk, t_gf, t_agg, states = [], [], [], []
    for k, t in enumerate(sc.t):
        d = sc.detections_base[k]
        a = time.perf_counter()
        xy = base_to_odom(d, *sc.vehicle[k])
        rows = trk.step(t, xy, confidence=sc.confidence[k], ranges=np.hypot(d[:, 0], d[:, 1]))
        b = time.perf_counter()
        rows_map = transform_track_rows(rows, map_from_odom)
        c = time.perf_counter()
        agg.update(t, rows_map)
        e = time.perf_counter()
        t_trk.append(b - a)
        t_gf.append(c - b)
        t_agg.append(e - c)
        states.append(rows)
    mot = evaluate_mot(frames_from_states(sc.gt, states), threshold=0.5)
    n_det = np.array([len(d) for d in sc.detections_base])
    return dict(people=n_people, messages=len(sc.t), mean_detections=float(n_det.mean()),
                max_tracks=int(max(len(s) for s in states)),
                tracker=np.array(t_trk), global_frame=np.array(t_gf), aggregator=np.array(t_agg),
                mota=mot.mota, idf1=mot.idf1, idsw=mot.id_switches)


def machine_reference_us() -> float:
    """Median time of one 30-element numpy addition, us (about 0.5 us on an idle core of this class):
    the per-call overhead that dominates small-array code, printed so that a loaded machine shows."""
    a = np.zeros(30)
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(2000):
            a + a
        runs.append((time.perf_counter() - t0) / 2000)
    return float(np.median(runs) * 1e6)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--people', type=int, nargs='+', default=[10, 30, 100])
    parser.add_argument('--seconds', type=float, default=40.0)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--rate', type=float, default=12.5, help='detection messages per second of the scenario')
    parser.add_argument('--clutter', type=float, default=2.0, help='false detections per message (Poisson mean)')
    args = parser.parse_args(argv)
    run(5, 2.0, args.seed, args.rate, args.clutter)            # warm up imports and caches
    print(f'tracking chain cores, synthetic scenario seed {args.seed}, {args.seconds:.0f} s at {args.rate} Hz, '
          f'{args.clutter} clutter/message; machine reference: numpy add of 30 floats = '
          f'{machine_reference_us():.2f} us')
    print(f'{"people":>6} {"msgs":>5} {"det/msg":>7} {"tracks":>6} | {"tracker ms median/mean/p95":>27} | '
          f'{"map ms":>6} {"agg ms":>6} | {"MOTA":>5} {"IDF1":>5} {"IDSW":>4}')
    results = []
    for n in args.people:
        r = run(n, args.seconds, args.seed, args.rate, args.clutter)
        results.append(r)
        tr = r['tracker'] * 1e3
        print(f'{n:>6} {r["messages"]:>5} {r["mean_detections"]:>7.1f} {r["max_tracks"]:>6} | '
              f'{np.median(tr):>9.3f} {tr.mean():>8.3f} {np.percentile(tr, 95):>8.3f} | '
              f'{np.median(r["global_frame"]) * 1e3:>6.3f} {np.median(r["aggregator"]) * 1e3:>6.3f} | '
              f'{r["mota"]:>5.3f} {r["idf1"]:>5.3f} {r["idsw"]:>4d}')
    print()
    for name, budget in BUDGETS.items():
        target = budget / SPEED_UP
        print(f'{name}: budget {budget * 1e3:.1f} ms/message; {SPEED_UP:.0f}x real time leaves '
              f'{target * 1e3:.2f} ms for detection + tracking')
        for r in results:
            mean = r['tracker'].mean()
            print(f'  {r["people"]:>4} people: tracker mean {mean * 1e3:.3f} ms = {budget / mean:,.0f}x faster '
                  f'than real time; {100 * mean / target:.0f}% of the 20x share, '
                  f'{(target - mean) * 1e3:.2f} ms left for the detector')
    print('(the odom->map transform and the aggregation run in their own nodes, after the tracker)')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
