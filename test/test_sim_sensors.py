"""Simulated sensors: ray casting against known scenes, and a person seen by the scan, the cloud and the camera."""
from __future__ import annotations

import math

import numpy as np
import pytest

from pedsem_ros.conversions.image import array_to_compressed, compressed_to_array
from pedsem_ros.core.geometry import Pose2D
from pedsem_ros.sim.body import PeopleState, skeleton
from pedsem_ros.sim.camera import Camera, CameraConfig, hog_people_detector
from pedsem_ros.sim.raycast import (
    LaserConfig,
    LaserScanner,
    LidarConfig,
    MultiLayerLidar,
    Scene,
    cast_rays,
    ray_hit_distances,
)
from pedsem_ros.sim.world import World, load_world


def _scene(segments=(), seg_z=(), circles=(), circ_z=()) -> Scene:
    seg = np.asarray(segments, dtype=float).reshape(-1, 4)
    circ = np.asarray(circles, dtype=float).reshape(-1, 3)
    return Scene(seg, np.asarray(seg_z, dtype=float).reshape(-1, 2), np.zeros(len(seg)), np.zeros((len(seg), 3)),
                 circ, np.asarray(circ_z, dtype=float).reshape(-1, 2), np.full(len(circ), Scene.POLE),
                 np.zeros((len(circ), 3)))


def _noiseless_laser(**kw) -> LaserScanner:
    return LaserScanner(LaserConfig(pose=(0.0, 0.0, 0.4, 0.0, 0.0, 0.0), range_noise_std=0.0, dropout_prob=0.0,
                                    far_dropout=0.0, range_resolution=0.0, **kw))


def test_scan_of_a_wall_and_a_pole_matches_geometry():
    # a wall across x = 6 m from y = -10 to 10, and a pole of radius 0.1 m at (3, 2)
    scene = _scene([[6.0, -10.0, 6.0, 10.0]], [[0.0, 3.0]], [[3.0, 2.0, 0.1]], [[0.0, 4.0]])
    laser = _noiseless_laser(fov_deg=180.0, resolution_deg=0.25)
    ranges, _, raw = laser.scan(scene, PeopleState.empty(), Pose2D(0.0, 0.0, 0.0), np.random.default_rng(0))
    a = laser.config.angles
    expected = np.full(len(a), np.inf)
    with np.errstate(divide='ignore'):
        wall = 6.0 / np.cos(a)
    hits_wall = (np.cos(a) > 0) & (np.abs(6.0 * np.tan(a)) <= 10.0) & (wall <= 30.0)
    expected[hits_wall] = wall[hits_wall]
    # the pole: analytic ray-circle entry distance
    d = np.array([3.0, 2.0])
    proj = np.cos(a) * d[0] + np.sin(a) * d[1]
    disc = proj ** 2 - (d @ d - 0.1 ** 2)
    pole = np.where(disc >= 0, proj - np.sqrt(np.maximum(disc, 0)), np.inf)
    expected = np.minimum(expected, np.where(pole > 0, pole, np.inf))
    finite = np.isfinite(expected)
    np.testing.assert_allclose(ranges[finite], expected[finite], atol=1e-4)
    assert np.all(~np.isfinite(ranges[~finite]))
    assert np.sum(np.abs(ranges - np.hypot(3.0, 2.0) + 0.1) < 0.01) >= 1   # the pole is there


def test_ellipse_intersection_against_brute_force():
    rng = np.random.default_rng(4)
    ellipses = np.column_stack([rng.uniform(2, 8, 6), rng.uniform(-4, 4, 6), rng.uniform(0.1, 0.6, 6),
                                rng.uniform(0.1, 0.6, 6), rng.uniform(-np.pi, np.pi, 6)])
    az = np.linspace(-1.2, 1.2, 200)
    _, t = ray_hit_distances(np.zeros(2), az, np.zeros((0, 4)), ellipses)
    # reference: march along each ray and find the first point inside each ellipse
    steps = np.arange(0.0, 12.0, 0.001)
    for j, (cx, cy, ea, eb, ang) in enumerate(ellipses):
        px = steps[None, :] * np.cos(az)[:, None] - cx
        py = steps[None, :] * np.sin(az)[:, None] - cy
        u = (px * np.cos(ang) + py * np.sin(ang)) / ea
        v = (-px * np.sin(ang) + py * np.cos(ang)) / eb
        inside = u * u + v * v <= 1.0
        ref = np.where(inside.any(axis=1), steps[np.argmax(inside, axis=1)], np.inf)
        hit = np.isfinite(ref)
        np.testing.assert_array_equal(np.isfinite(t[:, j]), hit)
        np.testing.assert_allclose(t[hit, j], ref[hit], atol=2e-3)


def test_layers_see_the_ground_and_low_objects_by_height():
    # a low box (0-0.5 m) at 8 m and nothing else: only downward planes that are low enough hit it
    scene = _scene([[8.0, -5.0, 8.0, 5.0]], [[0.0, 0.5]])
    lidar = MultiLayerLidar(LidarConfig(pose=(0.0, 0.0, 0.9, 0.0, 0.0, 0.0), fov_deg=20.0, resolution_deg=1.0,
                                        layer_pitch_deg=(-4.0, -2.0, 0.0, 2.0), range_noise_std=0.0,
                                        range_resolution=0.0, dropout_prob=0.0, far_dropout=0.0, point_resolution=0.0))
    _, raw = lidar.scan(scene, PeopleState.empty(), Pose2D(0.0, 0.0, 0.0), np.random.default_rng(0))
    centre = raw.ranges.shape[1] // 2
    # -4 deg: ground at 0.9 / tan(4 deg) = 12.9 m, but the box at 8 m is hit at height 0.34 m
    np.testing.assert_allclose(raw.ranges[0, centre], 8.0 / math.cos(math.radians(4.0)), atol=1e-6)
    assert raw.material[0, centre] == Scene.BUILDING
    # -2 deg: at 8 m the plane is at 0.62 m, above the box: it reaches the ground at 25.8 m
    np.testing.assert_allclose(raw.ranges[1, centre], 0.9 / math.sin(math.radians(2.0)), rtol=1e-9)
    assert raw.material[1, centre] == Scene.GROUND
    # level and upward planes see nothing
    assert not np.isfinite(raw.ranges[2:, centre]).any()
    # the same with cast_rays directly
    t, idx = cast_rays(np.zeros(2), 0.9, np.zeros(1), np.array([math.tan(math.radians(-4.0))]),
                       scene.segments, scene.segment_z, np.zeros((0, 5)), np.zeros((0, 2)))
    assert idx[0] == 0 and abs(t[0] - 8.0) < 1e-9


def test_range_noise_and_missing_returns():
    scene = _scene([[10.0, -50.0, 10.0, 50.0]], [[0.0, 3.0]])
    cfg = LaserConfig(pose=(0.0, 0.0, 0.4, 0.0, 0.0, 0.0), fov_deg=90.0, resolution_deg=0.1, range_noise_std=0.02,
                      dropout_prob=0.05, far_dropout=0.0)
    ranges, _, _ = LaserScanner(cfg).scan(scene, PeopleState.empty(), Pose2D(0, 0, 0), np.random.default_rng(1))
    a = cfg.angles
    ok = np.isfinite(ranges)
    assert 0.02 < np.mean(np.isnan(ranges)) < 0.09               # lost returns read NaN (REP-117)
    np.testing.assert_allclose(np.std(ranges[ok] - 10.0 / np.cos(a[ok])), 0.02, rtol=0.2)
    # ranges are quantised to a binary fraction of a metre
    q = cfg.range_resolution
    np.testing.assert_allclose(ranges[ok] / q, np.round(ranges[ok] / q), atol=1e-3)


@pytest.fixture(scope='module')
def open_world() -> World:
    """A straight road with one building far away: a clean background."""
    return World.from_dict({
        'name': 'open', 'bounds': [-20, -30, 80, 30],
        'roads': [{'id': 'road', 'width': 8.0, 'points': [[-15.0, 0.0], [75.0, 0.0]]}],
        'buildings': [{'id': 'far', 'polygon': [[60, 8], [75, 8], [75, 25], [60, 25]], 'height': 12.0}],
    })


def test_a_walking_person_appears_in_the_scan_as_two_legs(open_world):
    person = PeopleState.single(6.0, 0.3, heading=np.pi / 2, speed=1.3, phase=np.pi / 2, person_id=42)
    laser = _noiseless_laser(fov_deg=270.0, resolution_deg=0.25)
    ranges, _, raw = laser.scan(open_world.static_scene(), person, Pose2D(0.0, 0.0, 0.0), np.random.default_rng(0))
    hit = raw.person_id[0] == 42
    assert hit.sum() >= 4
    a = laser.config.angles[hit]
    xy = np.column_stack([ranges[hit] * np.cos(a), ranges[hit] * np.sin(a)])
    assert np.all(np.hypot(xy[:, 0] - 6.0, xy[:, 1] - 0.3) < 0.5)
    # walking across the beam: the legs are split along y; two clusters with a gap between them
    ys = np.sort(xy[:, 1])
    assert np.max(np.diff(ys)) > 0.1
    assert np.all(ranges[hit] > 5.85) and np.all(ranges[hit] < 6.2)


def test_a_person_appears_in_every_layer_of_the_cloud(open_world):
    person = PeopleState.single(8.0, -0.5, heading=0.0, speed=0.0, person_id=7)
    lidar = MultiLayerLidar(LidarConfig(pose=(0.0, 0.0, 0.9, 0.0, 0.0, 0.0), dropout_prob=0.0, far_dropout=0.0))
    points, raw = lidar.scan(open_world.static_scene(), person, Pose2D(0.0, 0.0, 0.0), np.random.default_rng(0))
    near = np.hypot(points['x'] - 8.0, points['y'] + 0.5) < 0.6
    assert set(np.unique(points['ring'][near])) == {0, 1, 2, 3}
    per_ring = [(raw.person_id[r] == 7).sum() for r in range(4)]
    assert min(per_ring) >= 5                   # about 0.35 m at 8 m in 0.25 degree steps
    # the planes cut the person at waist height: z within 0.2 m of the mounting height
    assert np.all(np.abs(points['z'][near]) < 0.2)
    assert points.dtype.names == ('x', 'y', 'z', 'intensity', 'ring')


@pytest.fixture(scope='module')
def campus_camera():
    return Camera(load_world('campus'), CameraConfig())


def _person_box(camera: Camera, base: Pose2D, person: PeopleState) -> np.ndarray:
    uv, _ = camera.project(base, skeleton(person)[0])
    return np.concatenate([uv.min(axis=0), uv.max(axis=0)])


def _hog_finds(image: np.ndarray, box: np.ndarray) -> bool:
    rects, _ = hog_people_detector().detectMultiScale(image, winStride=(4, 4), padding=(8, 8), scale=1.05)
    for x, y, w, h in rects:
        cx, cy = x + w / 2.0, y + h / 2.0
        if box[0] - 5 <= cx <= box[2] + 5 and box[1] <= cy <= box[3] and 0.8 <= h / (box[3] - box[1]) <= 2.2:
            return True
    return False


@pytest.mark.parametrize('distance, heading', [(3.5, np.pi), (4.0, np.pi / 2), (4.5, 0.0)])
def test_hog_finds_a_person_at_close_range(campus_camera, distance, heading):
    base = Pose2D(90.0, 41.2, 0.0)
    person = PeopleState.single(base.x + 1.8 + distance, 41.4, heading=heading, speed=1.3, phase=1.0, person_id=3)
    image = campus_camera.render(base, person, np.random.default_rng(0))
    box = _person_box(campus_camera, base, person)
    assert box[3] - box[1] > 90                              # tall enough for the 64 x 128 window
    assert _hog_finds(image, box)
    # and through jpeg, the image_transport form the bag carries
    decoded, encoding = compressed_to_array(array_to_compressed(image, 'bgr8', 'jpeg', 65))
    assert encoding == 'bgr8' and _hog_finds(decoded, box)
    # without the person, nothing is found there
    empty = campus_camera.render(base, PeopleState.empty(), np.random.default_rng(0))
    assert not _hog_finds(empty, box)


def test_camera_projection_matches_camera_info(campus_camera):
    cfg = campus_camera.config
    K = cfg.K
    base = Pose2D(50.0, 41.0, 0.3)
    point = np.array([[base.x + 10 * math.cos(0.3), base.y + 10 * math.sin(0.3), cfg.pose[2]]])
    uv, depth = campus_camera.project(base, point)
    # a point straight ahead at the camera's height projects onto the principal point
    offset = cfg.pose[0]
    np.testing.assert_allclose(uv[0], [K[0, 2], K[1, 2]], atol=1e-6)
    np.testing.assert_allclose(depth[0], 10.0 - offset, atol=1e-9)
    image = campus_camera.render(base, PeopleState.empty())
    assert image.shape == (cfg.height, cfg.width, 3) and image.dtype == np.uint8
    # sky above the horizon, ground below
    assert image[5, :, 0].mean() > image[-5, :, 0].mean()
