"""Retrain the pedestrian detector models: ``python -m pedsem_ros.perception.train_detector ...``.

Two models are written, both JSON tree ensembles (:mod:`pedsem_ros.perception.leg_classifier`):

* the **leg model** (2D LaserScan at leg height), trained on the real labelled leg scans of
  leg_tracker (Leigh et al., ICRA 2015; ``leg_training_scans/``, ROS 1 bags read with
  ``rosbags.highlevel.AnyReader``) and, when the simulator is available, on simulated scans;
* the **body model** (multi-layer LIDAR at waist height), trained on simulated point clouds only
  (no real multi-layer data is available).

Labels. In a ``positive_*`` bag each ``/training_scan`` comes with a ``/leg_cluster_positions``
PoseArray of the labelled legs (the centroids of leg clusters, laser frame). Per labelled leg
the nearest cluster within ``positive_radius`` is a positive; other clusters within
``ignore_radius`` of a labelled leg are left out (split legs, the partner leg); the remaining
clusters are negatives (the scans were taken with people only in the labelled area). Every cluster
of ``negative_*`` bags is a negative. In simulated data a cluster is a positive when most of its
returns hit a person (the ray caster reports the person hit by every beam).

Augmentation: each real scan is used once clean and once per level of ``--noise`` (Gaussian range
noise, m), which makes the model robust to noisier sensors than the training one. Training uses
balanced class weights and keeps a seeded random fraction (``--negative-fraction``) of the
negatives, reweighted, to bound the training time.

Calibration (``--calibration-data``): the leg model's person scores are then calibrated on real
labelled people, time blocks of the data held out (:mod:`pedsem_ros.perception.calibrate_detector`).

Features: the leg model uses :data:`LEG_MODEL_FEATURES`, i.e. every cluster feature except the
number of points (it depends on the sensor's angular resolution) and the range jumps to the
neighbouring returns (they describe the training rooms' background, not the legs, and hurt on
outdoor scans; docs/perception_detection.md).
"""
from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pedsem_ros.perception.features import CLUSTER_FEATURE_NAMES, GROUP_FEATURE_NAMES, cluster_features, group_features
from pedsem_ros.perception.leg_classifier import export_model, train_gradient_boosting
from pedsem_ros.perception.segmentation import SegmentationParams, merge_layers, segment_layered_points, segment_scan

#: Features of the 2D leg model (see the module docstring for the ones left out).
LEG_MODEL_FEATURES: tuple[str, ...] = tuple(
    n for n in CLUSTER_FEATURE_NAMES if n not in ('n_points', 'jump_near', 'jump_far'))
#: Features of the multi-layer body model.
BODY_MODEL_FEATURES: tuple[str, ...] = GROUP_FEATURE_NAMES

LEG_MODEL_FILE = 'leg_detector.json'
BODY_MODEL_FILE = 'body_detector.json'


@dataclass
class LabelledScan:
    """One 2D scan (laser frame; ranges m, angles rad) and its labelled leg positions (L, 2), m.

    legs is None for a scan of a negative bag (every cluster is a negative).
    """

    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float
    legs: np.ndarray | None
    source: str


def read_leg_bag(path: str | Path) -> list[LabelledScan]:
    """Scans of one leg_tracker training bag (ROS 1 or ROS 2, read with rosbags' AnyReader).

    A bag with a ``/leg_cluster_positions`` topic is a positive bag: each scan of
    ``/training_scan`` is paired with the PoseArray just before it (at most 10 ms earlier).
    Any other bag is a negative bag: all its LaserScan topics are read, without labels.
    """
    from rosbags.highlevel import AnyReader

    path = Path(path)
    scans: list[LabelledScan] = []
    with AnyReader([path]) as reader:
        topics = {c.topic for c in reader.connections}
        positive = '/leg_cluster_positions' in topics
        wanted = [c for c in reader.connections
                  if c.msgtype == 'sensor_msgs/msg/LaserScan' and (not positive or c.topic == '/training_scan')
                  or (positive and c.topic == '/leg_cluster_positions')]
        last_legs: tuple[int, np.ndarray] | None = None
        for connection, t_ns, raw in reader.messages(connections=wanted):
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.msgtype == 'geometry_msgs/msg/PoseArray':
                legs = np.array([(p.position.x, p.position.y) for p in msg.poses], dtype=np.float64).reshape(-1, 2)
                last_legs = (t_ns, legs)
                continue
            legs = None
            if positive:
                if last_legs is None or t_ns - last_legs[0] > 10_000_000:
                    continue  # a training scan without its labels
                legs = last_legs[1]
                last_legs = None
            scans.append(LabelledScan(np.asarray(msg.ranges, dtype=np.float32), float(msg.angle_min),
                                      float(msg.angle_increment), float(msg.range_min), float(msg.range_max),
                                      legs, path.stem))
    return scans


def load_leg_training_scans(directory: str | Path) -> list[LabelledScan]:
    """Every ``*.bag`` of a leg_tracker training directory (sorted by name)."""
    directory = Path(directory)
    bags = sorted(directory.glob('*.bag'))
    if not bags:
        raise FileNotFoundError(f'no .bag files in {directory}')
    scans: list[LabelledScan] = []
    for bag in bags:
        scans.extend(read_leg_bag(bag))
    return scans


def label_clusters(centroids: np.ndarray, legs: np.ndarray | None, positive_radius: float = 0.2,
                   ignore_radius: float = 1.0) -> np.ndarray:
    """Labels of clusters (K, 2 centroids, m) given labelled legs (L, 2): 1 leg, 0 not, -1 ignored.

    Each labelled leg makes its nearest cluster (if within positive_radius) a positive; other
    clusters within ignore_radius of a labelled leg are ignored. legs None: all negatives.
    """
    k = centroids.shape[0]
    if legs is None:
        return np.zeros(k, dtype=np.int64)
    labels = np.zeros(k, dtype=np.int64)
    if k == 0 or legs.shape[0] == 0:
        return labels
    d = np.sqrt(((centroids[:, None, :] - legs[None, :, :]) ** 2).sum(axis=2))
    labels[d.min(axis=1) <= ignore_radius] = -1
    nearest = d.argmin(axis=0)
    hit = d[nearest, np.arange(legs.shape[0])] <= positive_radius
    labels[nearest[hit]] = 1
    return labels


def leg_training_set(scans: Iterable[LabelledScan], seg_params: SegmentationParams,
                     max_cluster_width: float = 0.6, noise_levels: Sequence[float] = (0.0,),
                     seed: int = 0, positive_radius: float = 0.2,
                     ignore_radius: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(features (N, len(CLUSTER_FEATURE_NAMES)), labels 0/1, source index) of the clusters.

    Every scan is segmented once per noise level (range noise std, m; 0 = the clean scan).
    Clusters wider than max_cluster_width (never classified by the detector) and ignored
    clusters are left out.
    """
    rng = np.random.default_rng(seed)
    feats, labels, groups = [], [], []
    sources: dict[str, int] = {}
    for scan in scans:
        group = sources.setdefault(scan.source, len(sources))
        for noise in noise_levels:
            ranges = scan.ranges.astype(np.float64)
            if noise > 0.0:
                ranges = ranges + rng.normal(0.0, noise, ranges.shape)
            seg = segment_scan(ranges, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max,
                               seg_params)
            f = cluster_features(seg)
            y = label_clusters(seg.centroids(), scan.legs, positive_radius, ignore_radius)
            keep = (y >= 0) & (f[:, CLUSTER_FEATURE_NAMES.index('width')] <= max_cluster_width)
            feats.append(f[keep])
            labels.append(y[keep])
            groups.append(np.full(int(keep.sum()), group))
    if not feats:
        return np.zeros((0, len(CLUSTER_FEATURE_NAMES))), np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(feats), np.concatenate(labels), np.concatenate(groups)


def balanced_weights(labels: np.ndarray, negative_fraction: float = 1.0,
                     seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(kept sample indices, weights): a seeded random fraction of the negatives, balanced classes."""
    rng = np.random.default_rng(seed)
    pos = np.flatnonzero(labels == 1)
    neg = np.flatnonzero(labels == 0)
    if pos.size == 0 or neg.size == 0:
        raise ValueError('training data needs positives and negatives')
    if negative_fraction < 1.0:
        neg = np.sort(rng.choice(neg, size=max(1, int(round(negative_fraction * neg.size))), replace=False))
    keep = np.concatenate((pos, neg))
    w = np.where(labels[keep] == 1, 0.5 / pos.size, 0.5 / neg.size) * keep.size
    return keep, w


# --- simulator data ------------------------------------------------------------------------------

def simulated_scans(world: str = 'campus', duration_s: float = 120.0, seed: int = 0, laser_every: int = 3,
                    lidar_every: int = 2):
    """Simulated sensor sweeps with per-beam person ids, from :mod:`pedsem_ros.sim` (no bags).

    Returns (laser sweeps, lidar sweeps), each a list of (ranges (layers, beams) m, beam angles
    rad, person id per beam, range_min, range_max, pitches rad). Raises ImportError if the
    simulator is not available.
    """
    from pedsem_ros.sim.pedestrians import simulate_crowd
    from pedsem_ros.sim.raycast import LaserScanner, MultiLayerLidar
    from pedsem_ros.sim.vehicle import simulate_vehicle
    from pedsem_ros.sim.world import load_world

    w = load_world(world)
    scene = w.static_scene()
    crowd = simulate_crowd(w, 0.0, duration_s, seed)
    vehicle = simulate_vehicle(w, 0.0, duration_s, seed)
    laser, lidar = LaserScanner(), MultiLayerLidar()
    rng = np.random.default_rng(seed)
    laser_out, lidar_out = [], []
    times = np.arange(0.0, duration_s, 1.0 / laser.config.rate_hz)
    for i, t in enumerate(times):  # loop over sweeps
        people = crowd.state_at(float(t))
        base = vehicle.pose_at(float(t))
        if i % laser_every == 0:
            r = laser.sweep(scene, people, base, rng)
            laser_out.append((r.ranges, laser.config.angles, r.person_id, laser.config.range_min,
                              laser.config.range_max, np.zeros(1)))
        if i % lidar_every == 0:
            r = lidar.sweep(scene, people, base, rng)
            lidar_out.append((r.ranges, lidar.config.angles, r.person_id, lidar.config.range_min,
                              lidar.config.range_max, np.deg2rad(np.asarray(lidar.config.layer_pitch_deg))))
    return laser_out, lidar_out


def _majority_person(point_person: np.ndarray, counts: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """1 where more than half of a cluster's returns hit a person, else 0."""
    hits = np.add.reduceat((point_person > 0).astype(np.float64), starts) if starts.size else np.zeros(0)
    return (hits > 0.5 * counts).astype(np.int64)


def simulated_leg_set(laser_sweeps, seg_params: SegmentationParams,
                      max_cluster_width: float = 0.6) -> tuple[np.ndarray, np.ndarray]:
    """(cluster features, labels) of simulated 2D scans (label 1: mostly returns from a person)."""
    feats, labels = [], []
    for ranges, angles, person, r_min, r_max, _ in laser_sweeps:
        r = ranges[0]
        inc = float(angles[1] - angles[0])
        seg = segment_scan(r, float(angles[0]), inc, r_min, r_max, seg_params)
        point_person = person[0][seg.source_index]
        f = cluster_features(seg)
        y = _majority_person(point_person, seg.counts, seg.starts)
        keep = f[:, CLUSTER_FEATURE_NAMES.index('width')] <= max_cluster_width
        feats.append(f[keep])
        labels.append(y[keep])
    return np.concatenate(feats), np.concatenate(labels)


def sweep_to_points(ranges: np.ndarray, angles: np.ndarray, pitches: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points (M, 3) sensor frame m, ring (M,), flat beam index (M,)) of the finite returns of a sweep."""
    ce, se = np.cos(pitches)[:, None], np.sin(pitches)[:, None]
    valid = np.isfinite(ranges)
    r = np.where(valid, ranges, 0.0)
    x = r * ce * np.cos(angles)[None, :]
    y = r * ce * np.sin(angles)[None, :]
    z = r * se * np.ones_like(angles)[None, :]
    ring = np.broadcast_to(np.arange(ranges.shape[0])[:, None], ranges.shape)
    flat = np.arange(ranges.size).reshape(ranges.shape)
    return np.column_stack((x[valid], y[valid], z[valid])), ring[valid], flat[valid]


def simulated_body_set(lidar_sweeps, seg_params: SegmentationParams, angle_increment: float,
                       layer_merge_distance: float = 0.4,
                       max_object_width: float = 1.2) -> tuple[np.ndarray, np.ndarray]:
    """(group features, labels) of simulated multi-layer sweeps (label 1: mostly returns from a person)."""
    feats, labels = [], []
    for ranges, angles, person, _, _, pitches in lidar_sweeps:
        pts, ring, flat = sweep_to_points(ranges, angles, pitches)
        pid = person.reshape(-1)[flat]
        seg = segment_layered_points(pts, ring, angle_increment, seg_params)
        if seg.n_clusters == 0:
            continue
        point_person = pid[seg.source_index]
        f = cluster_features(seg)
        group, n_groups = merge_layers(seg, layer_merge_distance)
        gfeat, _ = group_features(seg, f, group, n_groups)
        point_group = np.repeat(group, seg.counts)
        hits = np.bincount(point_group, weights=(point_person > 0).astype(np.float64), minlength=n_groups)
        y = (hits > 0.5 * gfeat[:, GROUP_FEATURE_NAMES.index('n_points')]).astype(np.int64)
        keep = gfeat[:, GROUP_FEATURE_NAMES.index('width')] <= max_object_width
        feats.append(gfeat[keep])
        labels.append(y[keep])
    return np.concatenate(feats), np.concatenate(labels)


# --- training ------------------------------------------------------------------------------------

def fit_and_export(features: np.ndarray, labels: np.ndarray, all_names: Sequence[str],
                   model_names: Sequence[str], path: Path, metadata: dict, negative_fraction: float,
                   seed: int, n_estimators: int, max_depth: int, learning_rate: float) -> Path:
    """Train a balanced gradient-boosting model on the named columns and write it as JSON."""
    columns = [list(all_names).index(n) for n in model_names]
    keep, weights = balanced_weights(labels, negative_fraction, seed)
    t0 = time.perf_counter()
    model = train_gradient_boosting(features[keep][:, columns], labels[keep], weights,
                                    n_estimators=n_estimators, max_depth=max_depth,
                                    learning_rate=learning_rate, subsample=0.8, random_state=seed)
    import sklearn

    meta = dict(metadata)
    meta.update({
        'sklearn_version': sklearn.__version__,
        'n_estimators': n_estimators, 'max_depth': max_depth, 'learning_rate': learning_rate,
        'subsample': 0.8, 'class_weight': 'balanced', 'negative_fraction': negative_fraction,
        'seed': seed, 'n_positive': int((labels[keep] == 1).sum()), 'n_negative': int((labels[keep] == 0).sum()),
        'fit_seconds': round(time.perf_counter() - t0, 1),
    })
    return export_model(model, model_names, path, meta)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m pedsem_ros.perception.train_detector',
                                     description='Retrain the pedestrian detector models (JSON).')
    parser.add_argument('--leg-scans', type=Path, help='directory of leg_tracker training bags (*.bag)')
    parser.add_argument('--sim-world', default=None, help='simulator world for simulated training data (e.g. campus)')
    parser.add_argument('--sim-duration', type=float, default=120.0, help='simulated seconds (default 120)')
    parser.add_argument('--out-dir', type=Path, default=Path('models'), help='output directory (default models/)')
    parser.add_argument('--noise', type=float, nargs='*', default=[0.01, 0.02],
                        help='range-noise augmentation levels, m (the clean scan is always used)')
    parser.add_argument('--negative-fraction', type=float, default=0.3, help='fraction of negatives kept')
    parser.add_argument('--n-estimators', type=int, default=60)
    parser.add_argument('--max-depth', type=int, default=4)
    parser.add_argument('--learning-rate', type=float, default=0.15)
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--jump-distance', type=float, default=0.13, help='leg segmentation jump distance, m')
    parser.add_argument('--max-cluster-width', type=float, default=0.6, help='widest leg candidate, m')
    parser.add_argument('--calibration-data', type=Path, default=None,
                        help='labelled person scans (person_following_outdoor_1) to calibrate the leg model\'s '
                             'person scores on (pedsem_ros.perception.calibrate_detector); none: uncalibrated')
    parser.add_argument('--calibration-block-seconds', type=float, default=60.0,
                        help='time-block length of the calibration / held-out split, s')
    args = parser.parse_args(argv)
    if args.leg_scans is None and args.sim_world is None:
        parser.error('give --leg-scans and/or --sim-world')

    seg = SegmentationParams(jump_distance=args.jump_distance, min_points=3)
    noise = [0.0] + [float(n) for n in args.noise if n > 0.0]
    leg_x, leg_y, sources = [], [], []
    if args.leg_scans is not None:
        scans = load_leg_training_scans(args.leg_scans)
        x, y, _ = leg_training_set(scans, seg, args.max_cluster_width, noise, args.seed)
        leg_x.append(x)
        leg_y.append(y)
        sources.append({'real_leg_scans': args.leg_scans.name, 'scans': len(scans),
                        'clusters_all_noise_levels': int(y.size), 'positives_all_noise_levels': int(y.sum()),
                        'noise_levels_m': noise})
        print(f'real leg scans: {len(scans)} scans, {y.size} clusters, {int(y.sum())} legs', flush=True)
    lidar_sweeps = None
    if args.sim_world is not None:
        laser_sweeps, lidar_sweeps = simulated_scans(args.sim_world, args.sim_duration, args.seed)
        x, y = simulated_leg_set(laser_sweeps, seg, args.max_cluster_width)
        leg_x.append(x)
        leg_y.append(y)
        sources.append({'simulator_world': args.sim_world, 'sim_seconds': args.sim_duration,
                        'scans': len(laser_sweeps), 'clusters': int(y.size), 'positives': int(y.sum())})
        print(f'simulated laser: {len(laser_sweeps)} scans, {y.size} clusters, {int(y.sum())} person clusters',
              flush=True)
    x = np.concatenate(leg_x)
    y = np.concatenate(leg_y)
    meta = {'model': 'leg', 'sensor': '2D LaserScan at leg height', 'training_data': sources,
            'segmentation': {'jump_distance': seg.jump_distance, 'jump_distance_per_m': seg.jump_distance_per_m,
                             'max_beam_gap': seg.max_beam_gap, 'min_points': seg.min_points},
            'max_cluster_width': args.max_cluster_width}
    path = fit_and_export(x, y, CLUSTER_FEATURE_NAMES, LEG_MODEL_FEATURES, args.out_dir / LEG_MODEL_FILE, meta,
                          args.negative_fraction, args.seed, args.n_estimators, args.max_depth, args.learning_rate)
    print(f'wrote {path}', flush=True)
    if args.calibration_data is not None:
        from pedsem_ros.perception.calibrate_detector import calibrate_model_file
        from pedsem_ros.perception.detector import LaserDetectorParams

        params = LaserDetectorParams(segmentation=seg, max_cluster_width=args.max_cluster_width)
        path, cal = calibrate_model_file(path, args.calibration_data, block_seconds=args.calibration_block_seconds,
                                         detector_params=params)
        info = cal.info or {}
        print(f"calibrated on {info.get('labelled_scans')} labelled scans of {args.calibration_data.name} "
              f"(best F1 {info.get('best_f1')}, {info.get('held_out_labelled_scans')} scans held out): {path}",
              flush=True)

    if lidar_sweeps is not None:
        from pedsem_ros.perception.detector import LidarDetectorParams

        lp = LidarDetectorParams()
        bx, by = simulated_body_set(lidar_sweeps, lp.segmentation, lp.angle_increment, lp.layer_merge_distance,
                                    lp.max_object_width)
        meta = {'model': 'body', 'sensor': 'multi-layer LIDAR at waist height',
                'training_data': [{'simulator_world': args.sim_world, 'sim_seconds': args.sim_duration,
                                   'sweeps': len(lidar_sweeps), 'objects': int(by.size), 'positives': int(by.sum())}],
                'segmentation': {'jump_distance': lp.segmentation.jump_distance,
                                 'jump_distance_per_m': lp.segmentation.jump_distance_per_m,
                                 'max_beam_gap': lp.segmentation.max_beam_gap,
                                 'min_points': lp.segmentation.min_points},
                'layer_merge_distance': lp.layer_merge_distance, 'max_object_width': lp.max_object_width}
        print(f'simulated lidar: {len(lidar_sweeps)} sweeps, {by.size} objects, {int(by.sum())} people', flush=True)
        path = fit_and_export(bx, by, GROUP_FEATURE_NAMES, BODY_MODEL_FEATURES, args.out_dir / BODY_MODEL_FILE,
                              meta, 1.0, args.seed, args.n_estimators, args.max_depth, args.learning_rate)
        print(f'wrote {path}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
