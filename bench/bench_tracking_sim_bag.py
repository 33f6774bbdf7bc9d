"""Detection + tracking + odom -> map on a sensor-level simulator bag: MOT against ground truth, and time.

    .venv/bin/python bench/bench_tracking_sim_bag.py DATASET [--models models] [--generate 120 --seed 0]
        [--resolution-deg 0.5]

DATASET is a directory written by ``pedsem_ros.sim.sensor_level.generate_sensor_dataset`` (``DATASET/bag``
with ``scan``, ``odom``, ``localization/pose``, ``ground_truth/pedestrians`` and ``ground_truth/vehicle``).
With ``--generate S`` the dataset is first generated there (S simulated seconds, laser only;
``--resolution-deg 0.25`` gives a 1081-beam scan). The bag is read once, and the cores run on it
in bag order, exactly as the nodes do:

    scan -> DetectionEngine (leg detector) -> base_link -> odom (odometry at the scan stamp)
         -> MultiTargetTracker -> GlobalFrameTransformer (bag localisation, or perfect: fixes from
            ground_truth/vehicle) -> TrackAggregator

It prints CLEAR-MOT / identity measures of the tracked pedestrians in ``map`` against
``ground_truth/pedestrians`` (every confirmed row; only rows with a new detection; and moving
people only) for people within ``--far`` m and the laser's field of view. It also prints the position error of the
completed tracks, and the per-scan time of detection and of tracking against the scan period.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pedsem_ros import topics  # noqa: E402
from pedsem_ros.bag import BagReader  # noqa: E402
from pedsem_ros.conversions.encoding import decode_ground_truth  # noqa: E402
from pedsem_ros.conversions.time import time_msg_to_sec  # noqa: E402
from pedsem_ros.core.geometry import Pose2D, quaternion_to_yaw  # noqa: E402
from pedsem_ros.core.pose_buffer import PlanarPoseBuffer
from pedsem_ros.evaluation.track_errors import completed_track_errors  # noqa: E402
from pedsem_ros.evaluation.tracking_metrics import evaluate_mot, pair_frames_by_stamp  # noqa: E402
from pedsem_ros.perception.aggregation import TrackAggregator  # noqa: E402
from pedsem_ros.perception.detector import DetectionEngine, LaserDetectorParams, LaserPersonDetector  # noqa: E402
from pedsem_ros.perception.global_frame import GlobalFrameTransformer  # noqa: E402
from pedsem_ros.perception.leg_classifier import TreeEnsembleClassifier  # noqa: E402
from pedsem_ros.perception.tracking import MultiTargetTracker, base_to_odom  # noqa: E402

LASER_POSE = (1.9, 0.0, 0.35, 0.0, 0.0, 0.0)     # the simulator's and detector_node's default


def _pose(msg) -> Pose2D:
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return Pose2D(p.x, p.y, float(quaternion_to_yaw(np.array([q.x, q.y, q.z, q.w]))))


def read_bag(bag_dir: Path):
    stream, gt_map = [], []
    vehicle = None
    wanted = (topics.SCAN, topics.ODOM, topics.LOCALIZATION_POSE, topics.GT_PEDESTRIANS, topics.GT_VEHICLE)
    scan_info = None
    with BagReader(bag_dir) as bag:
        duration = (bag.end_ns - bag.start_ns) * 1e-9
        vehicle = PlanarPoseBuffer(max_duration=duration + 10.0, max_extrapolation=0.05,
                                    capacity=int(60 * duration) + 1000)
        for item in bag.messages(topics=wanted):
            msg = item.msg
            t = time_msg_to_sec(msg.header.stamp)
            if item.topic == topics.GT_PEDESTRIANS:
                p = decode_ground_truth(msg)
                gt_map.append((t, p['person_id'].astype(np.int64), np.column_stack([p['x'], p['y']]).astype(np.float64),
                               p['kind'].astype(np.int64)))
            elif item.topic == topics.GT_VEHICLE:
                vehicle.add(t, _pose(msg))
            elif item.topic == topics.SCAN:
                data = (np.asarray(msg.ranges, dtype=np.float64), float(msg.angle_min), float(msg.angle_increment),
                        float(msg.range_min), float(msg.range_max))
                scan_info = (len(msg.ranges), msg.angle_min, msg.angle_max)
                stream.append(('scan', t, data))
            elif item.topic == topics.ODOM:
                stream.append(('odom', t, _pose(msg)))
            else:
                stream.append(('loc', t, _pose(msg)))
    return stream, gt_map, vehicle, scan_info


def run(stream, vehicle, models: Path, perfect_localisation: bool):
    detector = LaserPersonDetector(TreeEnsembleClassifier.load(models / 'leg_detector.json'), LaserDetectorParams())
    engine = DetectionEngine(detector, None, LASER_POSE, LASER_POSE)
    odom = PlanarPoseBuffer(max_duration=10.0, max_extrapolation=0.05)
    trk, gf, agg = MultiTargetTracker(), GlobalFrameTransformer(), TrackAggregator()
    hyp, fresh, completed, det_map = [], [], [], []
    last_hits: dict[int, int] = {}
    t_det, t_trk = [], []

    def consume(released):
        for r in released:
            if r.kind == 'data':
                rows = r.rows[r.rows['status'] == 1]
                ids, xy = rows['track_id'].astype(np.int64), np.column_stack([rows['x'], rows['y']])
                speed = np.hypot(rows['vx'], rows['vy'])
                new = np.array([last_hits.get(int(i), -1) != int(h) for i, h in zip(ids, rows['hits'])], dtype=bool)
                last_hits.update({int(i): int(h) for i, h in zip(ids, rows['hits'])})
                hyp.append((r.stamp, ids, xy, speed))
                fresh.append((r.stamp, ids[new], xy[new], speed[new]))
            completed.extend(c.track for c in agg.update(r.stamp, r.rows))

    for kind, t, data in stream:
        if kind == 'odom':
            odom.add(t, data)
            gf.add_odometry(t, data)
        elif kind == 'loc':
            gf.add_localisation(t, vehicle.lookup(t) if perfect_localisation else data)
        else:
            a = time.perf_counter()
            out = engine.process_scan(t, *data)
            b = time.perf_counter()
            for stamp, det in out:
                xy = np.column_stack([det['x'], det['y']]).astype(np.float64)
                det_map.append((stamp, xy[det['confidence'] >= trk.min_confidence], vehicle.lookup(stamp)))
                p = odom.lookup(stamp)
                gf.add_tracks(stamp, trk.step(stamp, base_to_odom(xy, p.x, p.y, p.yaw),
                                              confidence=det['confidence'].astype(np.float64),
                                              ranges=np.hypot(xy[:, 0], xy[:, 1])))
            c = time.perf_counter()
            t_det.append(b - a)
            t_trk.append(c - b)
        consume(gf.process())
    consume(gf.process(force=True))
    completed.extend(c.track for c in agg.flush())
    return dict(hyp=hyp, fresh=fresh, completed=completed, counts=dict(gf.counts), t_det=np.array(t_det),
                t_trk=np.array(t_trk), tracker=trk, det_map=det_map)


def detector_recall(det_map, gt_frames, threshold: float) -> float:
    """Share of the ground truth (already restricted to the region) with a detection (confidence
    at least the tracker's ``min_confidence``) within ``threshold`` m at that scan: what bounds the
    tracker's recall. Detections are put in ``map`` with the true vehicle pose."""
    gt_t = np.array([g[0] for g in gt_frames])
    found = total = 0
    for stamp, xy, pose in det_map:
        j = int(np.argmin(np.abs(gt_t - stamp)))
        people = gt_frames[j][2]
        total += len(people)
        if len(people) and len(xy):
            d = np.hypot(*(people[:, None, :] - pose.apply(xy)[None, :, :]).transpose(2, 0, 1))
            found += int((d.min(axis=1) <= threshold).sum())
    return found / total if total else float('nan')


def _in_view(vehicle: PlanarPoseBuffer, t: float, xy: np.ndarray, far: float, half_fov: float) -> np.ndarray:
    """Points (map) within ``far`` m of the laser and inside its field of view at ``t``."""
    if not len(xy):
        return np.zeros(0, dtype=bool)
    rel = vehicle.lookup(t).inverse().apply(xy) - [LASER_POSE[0], 0.0]
    return (np.hypot(rel[:, 0], rel[:, 1]) <= far) & (np.abs(np.arctan2(rel[:, 1], rel[:, 0])) <= half_fov)


def in_region(frames, vehicle, far, half_fov, moving_only=False):
    """``(t, ids, xy)`` frames restricted to the evaluated region; with ``moving_only``, ground
    truth without standing people (kind 1) and hypotheses without rows slower than 0.3 m/s."""
    out = []
    for t, ids, xy, extra in frames:
        keep = _in_view(vehicle, t, xy, far, half_fov)
        if moving_only:
            keep &= (extra != 1) if extra.dtype.kind in 'iu' else (extra >= 0.3)
        out.append((t, ids[keep], xy[keep]))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('dataset', type=Path)
    parser.add_argument('--models', type=Path, default=ROOT / 'models')
    parser.add_argument('--generate', type=float, default=0.0, help='first generate this many simulated seconds')
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--resolution-deg', type=float, default=0.5, help='laser resolution when generating')
    parser.add_argument('--far', type=float, default=15.0, help='evaluate people within this range, m')
    parser.add_argument('--threshold', type=float, default=0.5, help='MOT match distance, m')
    args = parser.parse_args(argv)
    if args.generate > 0:
        from pedsem_ros.sim.raycast import LaserConfig
        from pedsem_ros.sim.sensor_level import SensorSimConfig, generate_sensor_dataset
        cfg = SensorSimConfig(camera=None, lidar=None, laser=LaserConfig(resolution_deg=args.resolution_deg),
                              compress=False)
        s = generate_sensor_dataset('campus', args.dataset, duration_s=args.generate, seed=args.seed, config=cfg,
                                    overwrite=True)
        print(f'generated {args.dataset}: {s.duration_s:.0f} s, {s.n_agents} people, {s.counts.get("scan", 0)} scans')
    stream, gt_map, vehicle, scan_info = read_bag(args.dataset / 'bag')
    n_beams, a_min, a_max = scan_info
    half_fov = 0.5 * (a_max - a_min)
    scans = [s for s in stream if s[0] == 'scan']
    period = (scans[-1][1] - scans[0][1]) / max(1, len(scans) - 1)
    gt_vis = in_region(gt_map, vehicle, args.far, half_fov)
    gt_moving = in_region(gt_map, vehicle, args.far, half_fov, moving_only=True)
    gt_plain = [(t, ids, xy) for t, ids, xy, _ in gt_map]
    print(f'{args.dataset}: {len(scans)} scans of {n_beams} beams at {1.0 / period:.1f} Hz, '
          f'{np.mean([len(g[1]) for g in gt_vis]):.1f} people within {args.far} m in view per scan; '
          f'threshold {args.threshold} m; "fresh" = rows with a new detection; "moving" = without standing '
          f'people and without rows slower than 0.3 m/s (static objects the leg detector takes for legs)')
    print(f'{"localisation":<13} | {"all MOTA IDF1 IDSW":>18} | {"fresh MOTA IDF1 IDSW  MOTP":>26} | {"FP":>5} {"FN":>5} | '
          f'{"moving MOTA IDF1 IDSW":>21} | {"tracks":>6} {"err med":>7} {"p95":>5} {"purity":>6} | '
          f'{"det ms":>6} {"trk ms":>6} {"x real time":>11}')
    for perfect in (False, True):
        r = run(stream, vehicle, args.models, perfect)
        pair = lambda gt, hyp: pair_frames_by_stamp(gt, hyp, max_offset=1e-3)  # noqa: E731
        m = evaluate_mot(pair(gt_vis, in_region(r['hyp'], vehicle, args.far, half_fov)), threshold=args.threshold)
        f = evaluate_mot(pair(gt_vis, in_region(r['fresh'], vehicle, args.far, half_fov)), threshold=args.threshold)
        mv = evaluate_mot(pair(gt_moving, in_region(r['fresh'], vehicle, args.far, half_fov, moving_only=True)),
                          threshold=args.threshold)
        e = completed_track_errors(r['completed'], gt_plain, threshold=1.0, max_offset=1e-3)
        s = e.summary()
        det_ms, trk_ms = 1e3 * r['t_det'].mean(), 1e3 * r['t_trk'].mean()
        print(f'{"perfect" if perfect else "bag":<13} | {m.mota:>8.3f} {m.idf1:>5.3f} {m.id_switches:>3} | '
              f'{f.mota:>10.3f} {f.idf1:>5.3f} {f.id_switches:>4} {f.motp:>5.3f} | {f.false_positives:>5} '
              f'{f.misses:>5} | {mv.mota:>11.3f} {mv.idf1:>5.3f} {mv.id_switches:>4} | {s["tracks"]:>6} '
              f'{s["median_m"]:>7.3f} {s["p95_m"]:>5.2f} {s["median_purity"]:>6.2f} | '
              f'{det_ms:>6.2f} {trk_ms:>6.3f} {1e3 * period / (det_ms + trk_ms):>11.0f}')
        if not perfect:
            static = int(sum(np.median(tr.speed) < 0.2 for tr in r['completed']))
            print(f'{"":<13}   {static} of {len(r["completed"])} completed tracks are static (median speed < 0.2 m/s); '
                  f'detector recall in the region {detector_recall(r["det_map"], gt_vis, args.threshold):.3f} '
                  f'(moving people {detector_recall(r["det_map"], gt_moving, args.threshold):.3f}); tracker recall '
                  f'(fresh rows) {f.matches / max(1, f.num_gt):.3f} (moving {mv.matches / max(1, mv.num_gt):.3f})')
    print('"x real time" = scan period / mean (detection + tracking) time per scan')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
