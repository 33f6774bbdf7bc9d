"""Per-message processing time of the detection core (and of tracking on its output) vs the real-time budget.

    python bench/bench_detection_speed.py --leg-scans DIR [--eval-scans DIR] [--sim-dataset DIR] [--repeat 3]

Inputs (real data where there is some):

* ``1080-beam LaserScan``: the real scans of ``leg_training_scans/`` (Hokuyo UTM-30LX-like, 768 beams
  over 270 deg, indoor rooms with people), resampled to 1080 beams over 270 deg (0.25 deg, nearest
  beam) as a UTM-30LX delivers them at 40 Hz;
* ``245-beam LaserScan``: the outdoor scans of ``person_following_outdoor_1/`` (10 Hz), if given;
* ``4-layer PointCloud2``: the LD-MRS-like clouds (12.5 Hz) of a simulator dataset if given, else
  sweeps simulated here from the campus world.

Times are per message on this machine (wall clock, ``time.perf_counter``), median and 95th
percentile over every message, best of ``--repeat`` passes to reduce the effect of other processes.
The budget of a sensor is its period; the target is detection plus tracking at least 20x faster
than real time, i.e. within period / 20. Tracking is ``MultiTargetTracker.step`` (the tracker
core, default parameters) fed with the detections, the vehicle held still.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pedsem_ros.perception.detector import (  # noqa: E402
    DetectionEngine,
    LaserPersonDetector,
    LidarDetectorParams,
    LidarPersonDetector,
)
from pedsem_ros.perception.leg_classifier import TreeEnsembleClassifier  # noqa: E402
from pedsem_ros.perception.tracking import MultiTargetTracker  # noqa: E402
from pedsem_ros.perception.train_detector import load_leg_training_scans  # noqa: E402


def resample(ranges: np.ndarray, angle_min: float, angle_increment: float, n_out: int,
             fov: float) -> tuple[np.ndarray, float, float]:
    """Nearest-beam resampling of a scan to n_out beams over fov (rad) centred like the input."""
    centre = angle_min + angle_increment * (len(ranges) - 1) / 2.0
    inc = fov / (n_out - 1)
    angles = centre - fov / 2.0 + inc * np.arange(n_out)
    idx = np.clip(np.rint((angles - angle_min) / angle_increment).astype(int), 0, len(ranges) - 1)
    return ranges[idx], float(angles[0]), inc


def time_stream(messages, make_process, track: bool, repeat: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(detection ms per message, detection + tracking ms per message, mean detections) of the best pass.

    make_process() returns a fresh ``process(index, message) -> released`` for each pass.
    """
    best_det, best_total, n_det = None, None, 0.0
    for _ in range(repeat):
        process = make_process()
        tracker = MultiTargetTracker(min_confidence=0.5, birth_min_confidence=0.6)
        det_ms, total_ms, counts = [], [], []
        for k, msg in enumerate(messages):
            t0 = time.perf_counter()
            released = process(k, msg)
            t1 = time.perf_counter()
            if track:
                for stamp, det in released:
                    xy = np.column_stack((det['x'], det['y'])).astype(np.float64)
                    tracker.step(stamp, xy, confidence=det['confidence'].astype(np.float64),
                                 ranges=np.hypot(xy[:, 0], xy[:, 1]))
            t2 = time.perf_counter()
            det_ms.append(1e3 * (t1 - t0))
            total_ms.append(1e3 * (t2 - t0))
            counts.append(sum(len(d) for _, d in released))
        det_ms, total_ms = np.array(det_ms), np.array(total_ms)
        if best_total is None or np.median(total_ms) < np.median(best_total):
            best_det, best_total, n_det = det_ms, total_ms, float(np.mean(counts))
    return best_det, best_total, n_det


def report(name: str, rate_hz: float, det_ms: np.ndarray, total_ms: np.ndarray, n_det: float) -> None:
    period = 1e3 / rate_hz
    med_d, p95_d = np.median(det_ms), np.percentile(det_ms, 95)
    med_t, p95_t = np.median(total_ms), np.percentile(total_ms, 95)
    print(f'{name:34s} {rate_hz:5.1f} Hz  budget/20 {period / 20:6.2f} ms | detect median {med_d:6.2f} ms '
          f'p95 {p95_d:6.2f} | +track median {med_t:6.2f} ms p95 {p95_t:6.2f} | '
          f'x real time (median) {period / med_t:6.1f}  ({len(det_ms)} msgs, {n_det:.1f} det/msg)')


def simulated_clouds(n: int, seed: int = 0):
    from pedsem_ros.perception.train_detector import simulated_scans, sweep_to_points

    _, lidar = simulated_scans('campus', n / 12.5 * 2.0 + 1.0, seed, laser_every=10 ** 9, lidar_every=2)
    out = []
    for ranges, angles, _, _, _, pitches in lidar[:n]:
        pts, ring, _ = sweep_to_points(ranges, angles, pitches)
        out.append((pts, ring))
    return out


def dataset_clouds(directory: Path, n: int):
    from pedsem_ros import topics
    from pedsem_ros.bag import BagReader
    from pedsem_ros.nodes.detector import cloud_arrays

    out = []
    with BagReader(directory / 'bag') as bag:
        for m in bag.messages([topics.LIDAR_POINTS]):
            out.append(cloud_arrays(m.msg))
            if len(out) >= n:
                break
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--leg-scans', type=Path, required=True, help='leg_training_scans directory')
    ap.add_argument('--eval-scans', type=Path, help='person_following_outdoor_1 directory')
    ap.add_argument('--sim-dataset', type=Path, help='simulator dataset directory (for the 4-layer clouds)')
    ap.add_argument('--models', type=Path, default=ROOT / 'models')
    ap.add_argument('--max-messages', type=int, default=1500)
    ap.add_argument('--repeat', type=int, default=3)
    args = ap.parse_args()

    leg_model = TreeEnsembleClassifier.load(args.models / 'leg_detector.json')
    body_model = TreeEnsembleClassifier.load(args.models / 'body_detector.json')
    print(f'leg model: {leg_model.n_trees} trees of depth {leg_model.max_depth}; '
          f'body model: {body_model.n_trees} trees of depth {body_model.max_depth}')

    scans = load_leg_training_scans(args.leg_scans)
    rng = np.random.default_rng(0)
    pick = np.sort(rng.choice(len(scans), size=min(args.max_messages, len(scans)), replace=False))
    resampled = [resample(scans[i].ranges.astype(np.float64), scans[i].angle_min, scans[i].angle_increment,
                          1080, np.deg2rad(270.0)) + (scans[i].range_min, scans[i].range_max) for i in pick]

    # The node's publication threshold (config/detector.yaml), so the tracker gets what it would get.
    min_confidence = 0.1

    def laser(period: float):
        def make():
            engine = DetectionEngine(laser=LaserPersonDetector(leg_model), min_confidence=min_confidence)
            return lambda k, m: engine.process_scan(k * period, *m)
        return make

    def lidar():
        engine = DetectionEngine(lidar=LidarPersonDetector(body_model, LidarDetectorParams()),
                                 min_confidence=min_confidence)
        return lambda k, m: engine.process_points(k * 0.08, *m)

    results = [('1080-beam LaserScan (UTM-30LX)', 40.0, time_stream(resampled, laser(0.025), True, args.repeat))]

    if args.eval_scans is not None:
        from pedsem_ros.evaluation.detection_metrics import load_person_following_benchmark

        seq = load_person_following_benchmark(str(args.eval_scans))
        msgs = [(seq.ranges[i].astype(np.float64), seq.angle_min, seq.angle_increment, seq.range_min,
                 seq.range_max) for i in range(min(args.max_messages, len(seq.ranges)))]
        results.append(('245-beam LaserScan (URG-04LX)', 10.0, time_stream(msgs, laser(0.1), True, args.repeat)))

    n_clouds = min(args.max_messages, 600)
    clouds = dataset_clouds(args.sim_dataset, n_clouds) if args.sim_dataset else simulated_clouds(n_clouds)
    mean_points = np.mean([len(c[0]) for c in clouds])
    results.append((f'4-layer PointCloud2 ({mean_points:.0f} pts)', 12.5,
                    time_stream(clouds, lidar, True, args.repeat)))

    print()
    a = np.random.default_rng(1).random(1000)
    reps = 20000
    t0 = time.perf_counter()
    for _ in range(reps):
        np.add(a, a)
    print(f'machine check: numpy add of 1000 doubles takes {1e6 * (time.perf_counter() - t0) / reps:.2f} us '
          f'(about 1 us on an idle desktop core); load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs')
    for name, rate, (det_ms, total_ms, n_det) in results:
        report(name, rate, det_ms, total_ms, n_det)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
