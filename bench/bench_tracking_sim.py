"""Tracking and the odom -> map transform on the simulator's motion models (object level).

The campus simulator (``pedsem_ros.sim``) provides the true vehicle drive, its drifting wheel
odometry (50 Hz), the localisation with its correlated noise, jumps and drop-outs, and the crowd.
This benchmark skips the sensors and the detector: at every scan (12.5 Hz) each person within
``--range`` m and the sensor's field of view becomes a detection in ``base_link`` with Gaussian
noise ``--noise`` m, missed with probability ``1 - --p-detect``, plus ``--clutter`` false
detections per scan. Then the chain runs as in the nodes, message by message in arrival order:
tracker in ``odom`` -> ``GlobalFrameTransformer`` (localisation delayed by ``--loc-latency`` s) ->
``TrackAggregator``. It reports:

* MOTA / IDF1 / ID switches of the tracked pedestrians in ``map`` against the true positions;
* the position error of the completed tracks in ``map`` against the person each follows;
* the localisation events (jumps accepted, transient jumps rejected, messages dropped),

once for each ``--settings`` entry ``jump_distance,jump_angle,jump_confirm_time`` (confirm time 0 =
split at every jump).

    .venv/bin/python bench/bench_tracking_sim.py [--duration 300] [--seed 0] [--jump-rate 2.0]
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pedsem_ros.core.geometry import Pose2D  # noqa: E402
from pedsem_ros.core.pose_buffer import PlanarPoseBuffer  # noqa: E402
from pedsem_ros.evaluation.track_errors import completed_track_errors  # noqa: E402
from pedsem_ros.evaluation.tracking_metrics import evaluate_mot, pair_frames_by_stamp  # noqa: E402
from pedsem_ros.perception.aggregation import TrackAggregator  # noqa: E402
from pedsem_ros.perception.global_frame import GlobalFrameTransformer  # noqa: E402
from pedsem_ros.perception.tracking import MultiTargetTracker, base_to_odom  # noqa: E402
from pedsem_ros.sim.pedestrians import simulate_crowd  # noqa: E402
from pedsem_ros.sim.vehicle import (  # noqa: E402
    LocalisationParams,
    simulate_localisation,
    simulate_odometry,
    simulate_vehicle,
)
from pedsem_ros.sim.world import load_world  # noqa: E402


def simulate(args: argparse.Namespace):
    world = load_world(args.world)
    veh = simulate_vehicle(world, 0.0, args.duration, args.seed)
    odo = simulate_odometry(veh, args.seed + 1)
    loc = simulate_localisation(veh, args.seed + 2, LocalisationParams(
        jump_rate_per_min=args.jump_rate, dropout_rate_per_min=args.dropout_rate))
    crowd = simulate_crowd(world, 0.0, args.duration, args.seed + 3)
    return veh, odo, loc, crowd


def scans(args, veh, crowd):
    """Per scan: (t, gt ids, gt xy in map, detections in base_link)."""
    rng = np.random.default_rng(args.seed + 4)
    half_fov = math.radians(args.fov) / 2.0
    out = []
    for t in np.arange(0.5, args.duration - 0.5, 1.0 / args.rate):
        people = crowd.state_at(t)
        pose = veh.pose_at(t)
        base = pose.inverse().apply(people.xy) if len(people.xy) else np.zeros((0, 2))
        r = np.hypot(base[:, 0], base[:, 1])
        visible = (r < args.range) & (np.abs(np.arctan2(base[:, 1], base[:, 0])) <= half_fov) & (r > 0.5)
        ids, xy = people.person_id[visible].astype(np.int64), people.xy[visible]
        seen = rng.random(len(ids)) < args.p_detect
        det = base[visible][seen] + rng.normal(0.0, args.noise, (int(seen.sum()), 2))
        n_c = rng.poisson(args.clutter)
        rc, ac = rng.uniform(1.0, args.range, n_c), rng.uniform(-half_fov, half_fov, n_c)
        det = np.concatenate([det, np.column_stack([rc * np.cos(ac), rc * np.sin(ac)])])
        conf = np.concatenate([rng.uniform(0.7, 1.0, int(seen.sum())), rng.uniform(0.6, 0.9, n_c)])
        out.append((float(t), ids, xy, det, conf))
    return out


def run_chain(args, odo, loc, scan_list, jump_confirm_time: float, jump_distance: float, jump_angle: float) -> dict:
    odom_buffer = PlanarPoseBuffer(max_duration=10.0, max_extrapolation=0.05)
    trk = MultiTargetTracker()
    gf = GlobalFrameTransformer(jump_confirm_time=jump_confirm_time, jump_distance=jump_distance, jump_angle=jump_angle,
                                max_localisation_age=max(4.0, jump_confirm_time + 1.0))
    agg = TrackAggregator()
    # events in arrival order: odometry at its stamp, tracked messages 20 ms after the scan,
    # localisation fixes --loc-latency after their stamp
    events = [(t, 0, i) for i, t in enumerate(odo.t)]
    events += [(s[0] + 0.02, 1, i) for i, s in enumerate(scan_list)]
    events += [(t + args.loc_latency, 2, i) for i, t in enumerate(loc.t)]
    events.sort()
    hyp, fresh, completed = [], [], []
    last_hits: dict[int, int] = {}

    def consume(released):
        for r in released:
            if r.kind == 'data':
                conf = r.rows[r.rows['status'] == 1]
                ids = conf['track_id'].astype(np.int64)
                xy = np.column_stack([conf['x'], conf['y']])
                hyp.append((r.stamp, ids, xy))
                new = np.array([last_hits.get(int(i), -1) != int(h) for i, h in zip(ids, conf['hits'])], dtype=bool)
                last_hits.update({int(i): int(h) for i, h in zip(ids, conf['hits'])})
                fresh.append((r.stamp, ids[new], xy[new]))
            completed.extend(c.track for c in agg.update(r.stamp, r.rows))

    for _, kind, i in events:
        if kind == 0:
            pose = Pose2D(odo.x[i], odo.y[i], odo.yaw[i])
            odom_buffer.add(odo.t[i], pose)
            gf.add_odometry(odo.t[i], pose)
        elif kind == 2:
            gf.add_localisation(loc.t[i], Pose2D(loc.x[i], loc.y[i], loc.yaw[i]))
        else:
            t, _, _, det, conf = scan_list[i]
            p = odom_buffer.lookup(t)
            rows = trk.step(t, base_to_odom(det, p.x, p.y, p.yaw), confidence=conf,
                            ranges=np.hypot(det[:, 0], det[:, 1]))
            gf.add_tracks(t, rows)
        consume(gf.process())
    consume(gf.process(force=True))
    completed.extend(c.track for c in agg.flush())
    gt = [(s[0], s[1], s[2]) for s in scan_list]
    mot = evaluate_mot(pair_frames_by_stamp(gt, hyp, max_offset=1e-6), threshold=0.5)
    mot_fresh = evaluate_mot(pair_frames_by_stamp(gt, fresh, max_offset=1e-6), threshold=0.5)
    mot_fresh_1m = evaluate_mot(pair_frames_by_stamp(gt, fresh, max_offset=1e-6), threshold=1.0)
    errors = completed_track_errors(completed, gt, threshold=1.0, max_offset=1e-6)
    return dict(mot=mot, fresh=mot_fresh, fresh_1m=mot_fresh_1m, errors=errors, completed=len(completed),
                counts=dict(gf.counts))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--world', default='campus')
    parser.add_argument('--duration', type=float, default=300.0, help='simulated seconds')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--rate', type=float, default=12.5, help='scans per second')
    parser.add_argument('--range', type=float, default=30.0, help='sensor range, m')
    parser.add_argument('--fov', type=float, default=110.0, help='field of view, degrees (LD-MRS: 110)')
    parser.add_argument('--noise', type=float, default=0.08)
    parser.add_argument('--p-detect', type=float, default=0.85)
    parser.add_argument('--clutter', type=float, default=0.5)
    parser.add_argument('--loc-latency', type=float, default=0.1)
    parser.add_argument('--jump-rate', type=float, default=2.0, help='localisation jumps per minute')
    parser.add_argument('--dropout-rate', type=float, default=1.0, help='localisation drop-outs per minute')
    parser.add_argument('--settings', nargs='+', default=['1.0,0.2,0', '0.5,0.05,0', '0.5,0.05,3'],
                        help='global-frame settings to compare: jump_distance,jump_angle,jump_confirm_time')
    args = parser.parse_args(argv)
    veh, odo, loc, crowd = simulate(args)
    scan_list = scans(args, veh, crowd)
    jumps_true = int(np.sum(np.diff(loc.jumping.astype(int)) == 1))
    print(f'world {args.world}, {args.duration:.0f} s, seed {args.seed}: {len(crowd)} people, {len(scan_list)} scans, '
          f'{np.mean([len(s[1]) for s in scan_list]):.1f} people in view per scan; localisation '
          f'{len(loc.t)} fixes, {jumps_true} jumps ({args.jump_rate}/min), {len(loc.dropouts)} drop-outs')
    print('MOT in map: "all" = every confirmed row at 0.5 m; "fresh" = rows with a new detection (what is '
          'aggregated) at 0.5 m and at 1.0 m')
    print(f'{"jump m":>6} {"rad":>5} {"confirm s":>9} | {"all MOTA IDF1 IDSW":>18} | {"fresh MOTA IDF1 IDSW":>20} | '
          f'{"1 m MOTA IDF1":>13} {"MOTP":>5} | {"tracks":>6} {"err med":>7} '
          f'{"p95":>5} {"p99":>5} {"max":>5} {"purity":>6} | {"jumps":>5} {"rejected":>8} {"dropped":>7}')
    for setting in args.settings:
        jump_distance, jump_angle, confirm = (float(v) for v in setting.split(','))
        r = run_chain(args, odo, loc, scan_list, confirm, jump_distance, jump_angle)
        m, f, f1, e, c = r['mot'], r['fresh'], r['fresh_1m'], r['errors'].errors, r['counts']
        dropped = sum(v for k, v in c.items() if k.startswith('dropped_'))
        print(f'{jump_distance:>6.2f} {jump_angle:>5.2f} {confirm:>9.1f} | {m.mota:>5.3f} {m.idf1:>5.3f} {m.id_switches:>4} | '
              f'{f.mota:>7.3f} {f.idf1:>5.3f} {f.id_switches:>4} | {f1.mota:>7.3f} {f1.idf1:>5.3f} {f.motp:>5.3f} | '
              f'{r["completed"]:>6} {np.median(e):>7.3f} {np.percentile(e, 95):>5.2f} {np.percentile(e, 99):>5.2f} '
              f'{e.max():>5.2f} {np.median(r["errors"].purity):>6.2f} | {c.get("jumps", 0):>5} '
              f'{c.get("jumps_rejected", 0):>8} {dropped:>7}')
    print('errors in m: completed-track observations against the true position of the person each track follows')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
