"""End-to-end detection core (pedsem_ros.perception.detector) on synthetic scans, with the shipped models."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from pedsem_ros.core.geometry import Transform3D
from pedsem_ros.perception.camera_verification import CameraError, CameraModel, HogVerifier, OutOfOrderError
from pedsem_ros.perception.detector import (
    DETECTION_DTYPE,
    DetectionEngine,
    DetectorError,
    Hypotheses,
    LaserDetectorParams,
    LaserPersonDetector,
    LidarDetectorParams,
    LidarPersonDetector,
    non_maximum_suppression,
    to_detections,
)
from pedsem_ros.perception.leg_classifier import TreeEnsembleClassifier, model_to_dict, train_gradient_boosting
from pedsem_ros.perception.segmentation import ScanError

MODELS = Path(__file__).resolve().parents[1] / 'models'
INC = math.radians(0.25)
N_BEAMS = 1081
ANGLE_MIN = -math.radians(135.0)


def cast(circles: np.ndarray, segments: np.ndarray, angles: np.ndarray, range_max: float = 30.0) -> np.ndarray:
    """Ranges of rays from the origin against circles (cx, cy, r) and wall segments (x0, y0, x1, y1)."""
    u = np.column_stack((np.cos(angles), np.sin(angles)))
    best = np.full(angles.size, np.inf)
    for cx, cy, r in circles:
        b = u @ np.array([cx, cy])
        disc = b * b - (cx * cx + cy * cy - r * r)
        t = np.where(disc >= 0, b - np.sqrt(np.maximum(disc, 0)), np.inf)
        best = np.minimum(best, np.where(t > 0, t, np.inf))
    for x0, y0, x1, y1 in segments:
        e = np.array([x1 - x0, y1 - y0])
        denom = u[:, 0] * e[1] - u[:, 1] * e[0]
        with np.errstate(divide='ignore', invalid='ignore'):
            t = (x0 * e[1] - y0 * e[0]) / denom
            s = (x0 * u[:, 1] - y0 * u[:, 0]) / denom
        ok = (np.abs(denom) > 1e-12) & (t > 0) & (s >= 0) & (s <= 1)
        best = np.minimum(best, np.where(ok, t, np.inf))
    return np.where(best < range_max, best, np.inf)


def person_scan(people_xy, rng: np.random.Generator, noise: float = 0.01, clutter=True) -> np.ndarray:
    """A 1081-beam scan of people (two legs of 0.06 m radius, 0.25 m apart) in front of walls."""
    angles = ANGLE_MIN + INC * np.arange(N_BEAMS)
    circles = []
    for x, y in people_xy:
        d = np.array([-y, x]) / math.hypot(x, y)  # legs side by side as seen from the sensor
        for side in (-1, 1):
            circles.append((x + side * 0.125 * d[0], y + side * 0.125 * d[1], 0.06))
    walls = np.array([[8.0, -10.0, 8.0, 10.0], [-5.0, 6.0, 8.0, 6.0]]) if clutter else np.zeros((0, 4))
    r = cast(np.array(circles).reshape(-1, 3), walls, angles)
    return r + rng.normal(0.0, noise, r.shape)


@pytest.fixture(scope='module')
def leg_detector() -> LaserPersonDetector:
    return LaserPersonDetector(TreeEnsembleClassifier.load(MODELS / 'leg_detector.json'), LaserDetectorParams())


def test_people_in_a_synthetic_scan_are_detected_at_their_positions(leg_detector):
    rng = np.random.default_rng(0)
    people = np.array([[2.0, 0.5], [3.5, -1.5], [1.5, -2.0]])
    r = person_scan(people, rng)
    hyp = leg_detector.detect(r, ANGLE_MIN, INC, 0.05, 30.0)
    confident = hyp.xy[hyp.score >= 0.5]
    d = np.hypot(confident[:, None, 0] - people[None, :, 0], confident[:, None, 1] - people[None, :, 1])
    assert np.all(d.min(axis=0) < 0.15), 'every person found close to the midpoint of the legs'
    assert np.all(d.min(axis=1) < 0.5), 'no confident detection away from the people'
    # the walls alone give nothing confident
    walls_only = leg_detector.detect(person_scan(np.zeros((0, 2)), rng), ANGLE_MIN, INC, 0.05, 30.0)
    assert np.all(walls_only.score < 0.5)


@pytest.mark.parametrize('value', [np.nan, np.inf, 0.0, 30.0, -1.0])
def test_bad_returns_do_not_break_detection(leg_detector, value):
    rng = np.random.default_rng(1)
    people = np.array([[2.5, 0.0]])
    r = person_scan(people, rng)
    r[rng.random(r.size) < 0.3] = value
    r[rng.random(r.size) < 0.3] = np.nan
    hyp = leg_detector.detect(r, ANGLE_MIN, INC, 0.05, 30.0)
    assert np.all(np.isfinite(hyp.xy)) and np.all((hyp.score >= 0) & (hyp.score <= 1))


@pytest.mark.parametrize('ranges', [np.zeros(0), np.full(1081, np.nan), np.full(1081, np.inf), np.zeros(1081)])
def test_empty_scans_give_no_detections(leg_detector, ranges):
    assert len(leg_detector.detect(ranges, ANGLE_MIN, INC, 0.05, 30.0)) == 0


def test_bad_geometry_raises_scan_error(leg_detector):
    with pytest.raises(ScanError):
        leg_detector.detect(np.ones(10), ANGLE_MIN, 0.0, 0.05, 30.0)


def test_model_with_unknown_features_is_rejected():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(200, 2))
    model = train_gradient_boosting(x, (x[:, 0] > 0).astype(int), n_estimators=2, max_depth=1)
    with pytest.raises(DetectorError):
        LaserPersonDetector(TreeEnsembleClassifier(model_to_dict(model, ['width', 'colour'])))


def test_non_maximum_suppression():
    xy = np.array([[0.0, 0.0], [0.2, 0.0], [0.5, 0.0], [3.0, 0.0]])
    score = np.array([0.5, 0.9, 0.8, 0.1])
    keep = non_maximum_suppression(xy, score, 0.45)
    # 0.9 removes 0.5 (0.2 m) and 0.8 (0.3 m); the far one stays
    np.testing.assert_array_equal(keep, [1, 3])
    # chains: 0.9 removes its neighbour only, which then cannot remove the third
    xy = np.array([[0.0, 0.0], [0.4, 0.0], [0.8, 0.0]])
    keep = non_maximum_suppression(xy, np.array([0.9, 0.8, 0.7]), 0.45)
    np.testing.assert_array_equal(keep, [0, 2])
    assert non_maximum_suppression(np.zeros((0, 2)), np.zeros(0), 0.4).size == 0


def test_to_detections_transforms_into_base_link():
    hyp = Hypotheses(np.array([[1.0, 0.0]]), np.zeros(1), np.array([0.7]), np.array([0.3]), np.array([12]),
                     np.array([1]))
    det = to_detections(hyp, [2.0, 1.0, 0.4, 0.0, 0.0, math.pi / 2])
    assert det.dtype == DETECTION_DTYPE
    assert (det['x'][0], det['y'][0], det['z'][0]) == pytest.approx((2.0, 2.0, 0.4))
    assert det['score'][0] == pytest.approx(0.7) and det['confidence'][0] == pytest.approx(0.7)
    assert det['camera'][0] == -1 and det['n_points'][0] == 12 and det['n_layers'][0] == 1


def lidar_body_cloud(rng: np.random.Generator, people_xy, walking: bool = True):
    """A 4-layer cloud (lidar frame) of simulated people, from the simulator's LD-MRS model."""
    sim = pytest.importorskip('pedsem_ros.sim.raycast')
    from pedsem_ros.core.geometry import Pose2D
    from pedsem_ros.sim.body import PeopleState

    people = np.asarray(people_xy, dtype=np.float64).reshape(-1, 2)
    state = PeopleState(np.arange(1, len(people) + 1), people, np.tile([0.0, 1.3 if walking else 0.0], (len(people), 1)),
                        np.full(len(people), np.pi / 2), rng.uniform(0, 2 * np.pi, len(people)),
                        np.full(len(people), 1.75), np.zeros(len(people), dtype=np.uint8))
    lidar = sim.MultiLayerLidar(sim.LidarConfig(pose=(0.0, 0.0, 0.9, 0.0, 0.0, 0.0)))
    points, _ = lidar.scan(sim.Scene.empty(), state, Pose2D(0.0, 0.0, 0.0), rng)
    xyz = np.column_stack((points['x'], points['y'], points['z'])).astype(np.float64)
    return xyz, points['ring'].astype(np.int64)


def test_lidar_detector_finds_bodies():
    path = MODELS / 'body_detector.json'
    if not path.exists():
        pytest.skip('no body model shipped')
    det = LidarPersonDetector(TreeEnsembleClassifier.load(path), LidarDetectorParams())
    rng = np.random.default_rng(2)
    people = np.array([[6.0, 1.0], [12.0, -3.0], [20.0, 4.0]])
    xyz, ring = lidar_body_cloud(rng, people)
    hyp = det.detect(xyz, ring)
    confident = hyp.score >= 0.5
    assert confident.sum() == 3
    d = np.hypot(hyp.xy[confident, None, 0] - people[None, :, 0], hyp.xy[confident, None, 1] - people[None, :, 1])
    assert np.all(d.min(axis=0) < 0.3)
    assert np.all(hyp.n_layers[confident] >= 3)  # a far layer may lose its returns
    # empty and all-NaN clouds
    assert len(det.detect(np.zeros((0, 3)), np.zeros(0))) == 0
    assert len(det.detect(np.full((10, 3), np.nan), np.zeros(10))) == 0


def test_engine_laser_only_releases_at_once_and_checks_order(leg_detector):
    engine = DetectionEngine(laser=leg_detector, laser_pose=[1.9, 0.0, 0.35, 0.0, 0.0, 0.0], min_confidence=0.5)
    rng = np.random.default_rng(3)
    out = engine.process_scan(10.0, person_scan(np.array([[2.0, 0.0]]), rng), ANGLE_MIN, INC, 0.05, 30.0)
    assert len(out) == 1 and out[0][0] == 10.0
    det = out[0][1]
    assert len(det) >= 1 and np.all(det['confidence'] >= 0.5)
    assert det['x'][0] == pytest.approx(3.9, abs=0.15) and det['z'][0] == pytest.approx(0.35)
    with pytest.raises(OutOfOrderError):
        engine.process_scan(9.0, np.full(N_BEAMS, np.inf), ANGLE_MIN, INC, 0.05, 30.0)
    with pytest.raises(DetectorError):
        engine.process_points(11.0, np.zeros((0, 3)), np.zeros(0))


def test_engine_with_camera_waits_for_the_nearest_image(leg_detector):
    fx = 160.0 / math.tan(math.radians(30.0))
    cam = CameraModel.from_camera_info([fx, 0, 159.5, 0, fx, 119.5, 0, 0, 1], [], 320, 240,
                                       [1.8, 0.0, 1.25, -math.pi / 2, 0.0, -math.pi / 2])
    engine = DetectionEngine(laser=leg_detector, laser_pose=[1.9, 0.0, 0.35, 0.0, 0.0, 0.0], verifier=HogVerifier(),
                             max_time_offset=0.1, camera_timeout=1.0)
    engine.camera = cam
    rng = np.random.default_rng(4)
    scan = person_scan(np.array([[3.0, 0.0]]), rng)
    grey = np.full((240, 320, 3), 100, dtype=np.uint8)
    assert engine.add_image(0.95, grey) == []
    assert engine.process_scan(1.0, scan, ANGLE_MIN, INC, 0.05, 30.0) == []  # waits for a later image
    out = engine.add_image(1.02, grey)
    assert len(out) == 1
    det = out[0][1]
    best = int(np.argmax(det['score']))
    # a flat grey image has nobody in it: the person right ahead is rejected, confidence lowered
    assert det['camera'][best] == 0 and det['confidence'][best] < det['score'][best]
    with pytest.raises(CameraError):
        engine.add_image(1.1, np.zeros((100, 100, 3), dtype=np.uint8))
    with pytest.raises(CameraError):
        engine.add_image(1.1, np.zeros((240, 320), dtype=np.float32))
    with pytest.raises(OutOfOrderError):
        engine.add_image(1.0, grey)
    # a scan long after the last image: the camera is considered silent, no waiting
    out = engine.process_scan(5.0, scan, ANGLE_MIN, INC, 0.05, 30.0)
    assert len(out) == 1 and np.all(out[0][1]['camera'] == -1)


def test_laser_pose_default_transform_identity(leg_detector):
    engine = DetectionEngine(laser=leg_detector)
    assert np.allclose(engine.laser_pose.translation, 0.0)
    assert isinstance(engine.lidar_pose, Transform3D)


def test_max_and_min_range_keep_only_the_people_inside_the_interval(leg_detector):
    rng = np.random.default_rng(3)
    people = np.array([[1.0, 0.3], [2.5, -1.0], [4.5, 1.0]])  # 1.04, 2.69 and 4.61 m away
    r = person_scan(people, rng, clutter=False)

    def found(detector):
        hyp = detector.detect(r, ANGLE_MIN, INC, 0.05, 30.0)
        confident = hyp.xy[hyp.score >= 0.5]
        d = np.hypot(confident[:, None, 0] - people[None, :, 0], confident[:, None, 1] - people[None, :, 1])
        return (d.min(axis=0) < 0.15).tolist() if confident.size else [False] * len(people)

    model = leg_detector.model
    assert found(leg_detector) == [True, True, True]
    # Default 0 = the scan's range_max: the same detections as a limit at the scan's own 30 m.
    same = LaserPersonDetector(model, LaserDetectorParams(max_range=30.0)).detect(r, ANGLE_MIN, INC, 0.05, 30.0)
    ref = leg_detector.detect(r, ANGLE_MIN, INC, 0.05, 30.0)
    np.testing.assert_array_equal(same.xy, ref.xy)
    np.testing.assert_array_equal(same.score, ref.score)
    assert found(LaserPersonDetector(model, LaserDetectorParams(max_range=4.0))) == [True, True, False]
    assert found(LaserPersonDetector(model, LaserDetectorParams(min_range=2.0))) == [False, True, True]
    assert found(LaserPersonDetector(model, LaserDetectorParams(min_range=2.0, max_range=4.0))) == [False, True, False]
    # No return of the farthest person is used: nothing at all is hypothesised beyond 4 m.
    far = LaserPersonDetector(model, LaserDetectorParams(max_range=4.0)).detect(r, ANGLE_MIN, INC, 0.05, 30.0)
    assert np.all(np.hypot(far.xy[:, 0], far.xy[:, 1]) < 4.0)
    # The scan's own limit still applies when it is the nearer one.
    det = LaserPersonDetector(model, LaserDetectorParams(max_range=40.0))
    assert det.range_interval(0.05, 30.0) == (0.05, 30.0)
    assert det.range_interval(0.05, 3.0) == (0.05, 3.0)


def test_range_interval_parameters_are_checked(leg_detector):
    with pytest.raises(ValueError, match='min_range'):
        LaserDetectorParams(min_range=5.0, max_range=3.0)
    with pytest.raises(ValueError, match='max_range'):
        LaserDetectorParams(max_range=-1.0)
    det = LaserPersonDetector(leg_detector.model, LaserDetectorParams(min_range=40.0))
    with pytest.raises(ScanError, match='does not meet'):
        det.detect(np.full(N_BEAMS, 5.0), ANGLE_MIN, INC, 0.05, 30.0)


def test_lidar_range_interval_keeps_only_the_bodies_inside_it():
    path = MODELS / 'body_detector.json'
    if not path.exists():
        pytest.skip('no body model shipped')
    model = TreeEnsembleClassifier.load(path)
    rng = np.random.default_rng(2)
    people = np.array([[6.0, 1.0], [12.0, -3.0], [20.0, 4.0]])  # 6.1, 12.4 and 20.4 m away
    xyz, ring = lidar_body_cloud(rng, people)

    def found(params):
        hyp = LidarPersonDetector(model, params).detect(xyz, ring)
        xy = hyp.xy[hyp.score >= 0.5]
        d = np.hypot(xy[:, None, 0] - people[None, :, 0], xy[:, None, 1] - people[None, :, 1])
        return (d.min(axis=0) < 0.3).tolist() if xy.size else [False] * len(people)

    assert found(LidarDetectorParams()) == [True, True, True]
    assert found(LidarDetectorParams(max_range=15.0)) == [True, True, False]
    assert found(LidarDetectorParams(min_range=10.0)) == [False, True, True]
    assert found(LidarDetectorParams(min_range=10.0, max_range=15.0)) == [False, True, False]
    with pytest.raises(ValueError, match='min_range'):
        LidarDetectorParams(min_range=15.0, max_range=10.0)
