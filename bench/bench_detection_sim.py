"""Detection precision/recall at 0.5 m on a sensor-level simulator dataset: laser alone vs laser + camera.

    python bench/bench_detection_sim.py --dataset DIR [--models models] [--radius 0.5] [--threshold 0.5]

DIR is a dataset written by ``pedsem simulate`` / :func:`pedsem_ros.sim.sensor_level.generate_sensor_dataset`
(``DIR/bag`` holds ``scan``, ``lidar/points``, camera images, ``camera/camera_info`` and
``ground_truth/pedestrians_base``). The bag is read once; every configuration is run on the same
messages with :class:`pedsem_ros.perception.detector.DetectionEngine`, fed in bag order as the
node would be. Ground truth is interpolated per person to each scan's stamp.

Regions (base_link): *camera view* = within the camera's horizontal field of view and at most
``--near`` m from the camera, where camera verification can act; *sensor view* = within the
sensor's field of view and at most ``--far`` m. Detections and people outside a region are left
out of its figures. Without the camera, precision and recall are also printed per range band from
the sensor (sensor region). Occluded people are not removed from the ground truth (the bag does not say who
is visible), so recall is a lower bound.
"""
from __future__ import annotations

import argparse
import math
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
from pedsem_ros.evaluation.detection_metrics import pr_curve, precision_recall, range_bands  # noqa: E402
from pedsem_ros.nodes.detector import DetectorNode, camera_model, cloud_arrays, image_pixels, scan_arrays  # noqa: E402
from pedsem_ros.perception.camera_verification import HogVerifier, VerificationParams  # noqa: E402
from pedsem_ros.perception.detector import (  # noqa: E402
    DetectionEngine,
    LaserDetectorParams,
    LaserPersonDetector,
    LidarDetectorParams,
    LidarPersonDetector,
)
from pedsem_ros.perception.leg_classifier import TreeEnsembleClassifier  # noqa: E402

DEFAULTS = {p.name: p.default for p in DetectorNode.PARAMETERS}
#: Range bands (m from the sensor) of the per-range figures of each sensor.
BANDS = {'scan': [0.0, 3.0, 5.0, 7.0, 10.0, 20.0], 'points': [0.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0]}


def read_dataset(bag_dir: Path):
    """Messages needed by the detector, in bag order, and the ground truth."""
    wanted = {topics.SCAN, topics.LIDAR_POINTS, topics.CAMERA_IMAGE, topics.CAMERA_IMAGE_COMPRESSED,
              topics.CAMERA_INFO, topics.GT_PEDESTRIANS_BASE}
    stream, gt_t, gt = [], [], []
    info = None
    with BagReader(bag_dir) as bag:
        for m in bag.messages(wanted):
            if m.topic == topics.GT_PEDESTRIANS_BASE:
                gt_t.append(time_msg_to_sec(m.msg.header.stamp))
                gt.append(decode_ground_truth(m.msg))
            elif m.topic == topics.CAMERA_INFO:
                info = m.msg
            elif m.topic == topics.SCAN:
                stream.append(('scan', time_msg_to_sec(m.msg.header.stamp), scan_arrays(m.msg)))
            elif m.topic == topics.LIDAR_POINTS:
                stream.append(('points', time_msg_to_sec(m.msg.header.stamp), cloud_arrays(m.msg)))
            else:
                stream.append(('image', time_msg_to_sec(m.msg.header.stamp), image_pixels(m.msg)))
    return stream, np.asarray(gt_t), gt, info


def ground_truth_at(t: float, gt_t: np.ndarray, gt: list[np.ndarray]) -> np.ndarray:
    """People positions (n, 2) in base_link at time t, interpolated per person id between GT messages."""
    i = int(np.searchsorted(gt_t, t))
    if i < len(gt_t) and abs(gt_t[i] - t) < 1e-6:
        g = gt[i]
        return np.column_stack((g['x'], g['y'])).astype(np.float64)
    if i == 0 or i >= len(gt_t):
        return np.zeros((0, 2))
    a, b = gt[i - 1], gt[i]
    w = (t - gt_t[i - 1]) / (gt_t[i] - gt_t[i - 1])
    common, ia, ib = np.intersect1d(a['person_id'], b['person_id'], return_indices=True)
    xa = np.column_stack((a['x'][ia], a['y'][ia])).astype(np.float64)
    xb = np.column_stack((b['x'][ib], b['y'][ib])).astype(np.float64)
    return (1.0 - w) * xa + w * xb


def in_view(xy: np.ndarray, origin: np.ndarray, yaw: float, half_fov: float, max_range: float) -> np.ndarray:
    d = xy - origin[:2]
    rng = np.hypot(d[:, 0], d[:, 1])
    bearing = np.arctan2(d[:, 1], d[:, 0]) - yaw
    bearing = np.arctan2(np.sin(bearing), np.cos(bearing))
    return (rng <= max_range) & (np.abs(bearing) <= half_fov)


def run(stream, info, sensor: str, use_camera: bool, models: Path):
    p = DEFAULTS
    laser = lidar = None
    if sensor == 'scan':
        laser = LaserPersonDetector(TreeEnsembleClassifier.load(models / 'leg_detector.json'), LaserDetectorParams())
    else:
        lidar = LidarPersonDetector(TreeEnsembleClassifier.load(models / 'body_detector.json'), LidarDetectorParams())
    verifier = HogVerifier(VerificationParams()) if use_camera else None
    engine = DetectionEngine(laser, lidar, p['laser_pose'], p['lidar_pose'], verifier,
                             max_time_offset=p['camera_max_time_offset'], camera_timeout=p['camera_timeout'],
                             min_confidence=0.0)
    if use_camera:
        engine.camera = camera_model(info, p['camera_pose'])
    out = []
    t0 = time.perf_counter()
    for kind, stamp, data in stream:
        if kind == 'image':
            if use_camera:
                out += engine.add_image(stamp, data)
        elif kind == sensor:
            out += engine.process_scan(stamp, *data) if kind == 'scan' else engine.process_points(stamp, *data)
    out += engine.flush()
    return out, time.perf_counter() - t0


def evaluate(results, gt_t, gt, region, radius, threshold):
    det_f, det_xy, det_s, gt_f, gt_xy = [], [], [], [], []
    for k, (stamp, det) in enumerate(results):
        xy = np.column_stack((det['x'], det['y'])).astype(np.float64)
        keep = region(xy)
        det_f.append(np.full(int(keep.sum()), k))
        det_xy.append(xy[keep])
        det_s.append(det['confidence'][keep].astype(np.float64))
        g = ground_truth_at(stamp, gt_t, gt)
        g = g[region(g)]
        gt_f.append(np.full(len(g), k))
        gt_xy.append(g)
    args = [np.concatenate(det_f), np.concatenate(det_xy), np.concatenate(det_s), np.concatenate(gt_f),
            np.concatenate(gt_xy)]
    pr = precision_recall(*args, radius=radius, threshold=threshold)
    curve = pr_curve(*args, radius=radius)
    verdicts = np.concatenate([d['camera'] for _, d in results]) if results else np.zeros(0)
    return pr, curve, verdicts, args


def band_line(args, origin, edges, radius, threshold) -> str:
    """Precision / recall per range band from the sensor at ``origin`` (base_link, m)."""
    f, xy, s, gf, gxy = args
    bands = range_bands(f, xy - origin[:2], s, gf, gxy - origin[:2], edges=edges, radius=radius, threshold=threshold)
    cells = []
    for b in bands:
        p = f'{b.precision:.2f}' if b.n_det else '-'
        r = f'{b.recall:.2f}' if b.n_gt else '-'
        cells.append(f'{b.low:g}-{b.high:g} m {p}/{r}')
    return '  '.join(cells)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--dataset', type=Path, required=True)
    ap.add_argument('--models', type=Path, default=ROOT / 'models')
    ap.add_argument('--radius', type=float, default=0.5)
    ap.add_argument('--threshold', type=float, default=0.5)
    ap.add_argument('--near', type=float, default=10.0, help='camera-view region range, m')
    ap.add_argument('--far', type=float, default=20.0, help='sensor-view region range, m')
    ap.add_argument('--sensors', nargs='*', default=['scan', 'points'])
    args = ap.parse_args()
    t0 = time.perf_counter()
    stream, gt_t, gt, info = read_dataset(args.dataset / 'bag')
    print(f'read {len(stream)} messages, {len(gt_t)} ground-truth messages in {time.perf_counter() - t0:.1f} s')
    p = DEFAULTS
    cam = np.asarray(p['camera_pose'])
    cam_yaw = cam[5] + math.pi / 2.0  # optical z axis heading in base_link for roll -pi/2, pitch 0
    half_fov = math.atan2(info.width / 2.0, info.k[0]) if info is not None else 0.0
    print(f'camera: {info.width} x {info.height}, horizontal FOV {math.degrees(2 * half_fov):.0f} deg' if info else
          'no camera in the dataset')
    fovs = {'scan': (np.asarray(p['laser_pose']), math.radians(135.0)),
            'points': (np.asarray(p['lidar_pose']), math.radians(50.0))}
    print(f'\nmatch radius {args.radius} m, P/R at confidence >= {args.threshold} (Hungarian); AP greedy by score')
    print(f"{'sensor':8s} {'camera':7s} {'region':12s} {'P':>6s} {'R':>6s} {'AP':>6s} {'TP':>6s} {'FP':>6s} "
          f"{'FN':>6s}  verdicts(+1/0/-1)  time")
    band_text = []
    for sensor in args.sensors:
        pose, half = fovs[sensor]
        regions = {
            f'camera<={args.near:g}m': lambda xy: in_view(xy, cam, cam_yaw, half_fov, args.near)
            & in_view(xy, pose, pose[5], half, args.far),
            f'sensor<={args.far:g}m': lambda xy, pose=pose, half=half: in_view(xy, pose, pose[5], half, args.far),
        }
        for use_camera in ([False, True] if info is not None else [False]):
            results, seconds = run(stream, info, sensor, use_camera, args.models)
            for name, region in regions.items():
                pr, curve, v, a = evaluate(results, gt_t, gt, region, args.radius, args.threshold)
                counts = f'{(v == 1).sum()}/{(v == 0).sum()}/{(v == -1).sum()}'
                best = curve.best_f1()
                print(f"{sensor:8s} {'yes' if use_camera else 'no':7s} {name:12s} {pr.precision:6.3f} "
                      f"{pr.recall:6.3f} {curve.ap:6.3f} {pr.tp:6d} {pr.fp:6d} {pr.fn:6d}  {counts:17s}  "
                      f"{seconds:.1f} s   best F1 {best.f1:.3f} at {best.threshold:.3f} (F1 at the threshold "
                      f"{pr.f1:.3f})")
                if not use_camera and name.startswith('sensor'):
                    band_text.append(f'{sensor:8s} P/R by range from the sensor: '
                                     f'{band_line(a, pose, BANDS[sensor], args.radius, args.threshold)}')
    print('\nwithout the camera, sensor region, at the threshold (P/R; - = nothing in the band):')
    print('\n'.join(band_text))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
