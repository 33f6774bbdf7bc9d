"""The SDD scene loader on a fake scene directory (no file name or scale hard-coded), and real-scene truth."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy import ndimage

from pedsem_ros.evaluation.map_quality import real_scene_truth
from pedsem_ros.semantics.road_prior import RoadLink, build_road_prior
from pedsem_ros.semantics.scenes import SDD_LABELS, SceneError, load_sdd_scene

SCALE, U0, V0 = 0.05, 100.0, 80.0        # m/px and the pixel of trajnet (0, 0): not the bookstore's
WIDTH_PX, HEIGHT_PX = 400, 240            # 20 x 12 m


def _write_scene(directory, with_csv: bool = True, homography: bool = False):
    directory.mkdir()
    labels = np.zeros((HEIGHT_PX, WIDTH_PX), dtype=np.uint8)
    labels[100:160, :] = SDD_LABELS['road']        # trajnet y in [1, 4] m
    labels[60:90, :] = SDD_LABELS['sidewalk']      # trajnet y in [-1, 0.5] m
    cv2.imwrite(str(directory / 'labels.png'), labels)
    cv2.imwrite(str(directory / 'reference.jpg'), np.full((HEIGHT_PX, WIDTH_PX, 3), 90, dtype=np.uint8))
    rows = []
    step = 1.2 / 2.5                                # 1.2 m/s at 2.5 Hz (every 12th frame at 30 fps)
    for k, x in enumerate([2.0, 3.0, 4.0, 5.0, 6.0]):   # cross the road, north to south in the image
        for i, y in enumerate(np.arange(-2.0, 7.0, step)):
            rows.append((12 * i, 10 + k, x, y))
    for i, x in enumerate(np.arange(-4.0, 14.0, step)):  # along the sidewalk
        rows.append((12 * i, 20, x, -0.25))
    for i, x in enumerate(np.arange(-4.0, 14.0, step)):  # along the road, on it
        rows.append((12 * i, 21, x, 2.5))
    rows = np.array(rows)
    np.savetxt(directory / 'trajnet_fake_3.txt', rows, fmt='%d %d %.3f %.3f')
    if with_csv:
        with open(directory / 'pedestrians_px.csv', 'w') as f:
            f.write('frame,ped_id,x_m,y_m,u_px,v_px\n')
            for frame, ped, x, y in rows:
                f.write(f'{int(frame)},{int(ped)},{x:.3f},{y:.3f},{x / SCALE + U0:.1f},{y / SCALE + V0:.1f}\n')
    if homography:
        np.savetxt(directory / 'H.txt', np.array([[1 / SCALE, 0, U0], [0, 1 / SCALE, V0], [0, 0, 1]]))
    return directory


def test_scale_centre_and_track_file_come_from_the_directory(tmp_path):
    scene = load_sdd_scene(_write_scene(tmp_path / 'scene_a'), 0.5)
    assert scene.scale == pytest.approx(SCALE, rel=1e-3)
    assert scene.centre_px == pytest.approx((U0, V0), abs=0.1)
    assert scene.name == 'scene_a'
    assert len(scene.tracks) == 7
    g = scene.geometry
    assert (g.width, g.height) == (40, 24)
    # the road band is trajnet y in [1, 4] m, i.e. map y in [-4, -1] m
    _, y = g.cell_centres()
    np.testing.assert_array_equal(scene.mask('road')[:, 0], (y[:, 0] > -4.0) & (y[:, 0] < -1.0))
    # the same scene from a homography instead of the pixel csv
    other = load_sdd_scene(_write_scene(tmp_path / 'scene_b', with_csv=False, homography=True), 0.5)
    assert other.scale == pytest.approx(SCALE) and other.centre_px == pytest.approx((U0, V0))
    np.testing.assert_array_equal(other.labels, scene.labels)


@pytest.mark.parametrize('damage, message', [
    (lambda d: (d / 'trajnet_fake_3.txt').unlink(), 'no track file'),
    (lambda d: (d / 'pedestrians_px.csv').unlink(), 'no pedestrians_px.csv or homography'),
    (lambda d: (d / 'labels.png').unlink(), 'labels.png or reference.jpg'),
    (lambda d: (d / 'trajnet_fake_3.txt').write_text('1 2 3\n4 5 6\n'), 'expected rows'),
])
def test_a_broken_scene_gives_one_clear_line(tmp_path, damage, message):
    directory = _write_scene(tmp_path / 'scene')
    damage(directory)
    with pytest.raises(SceneError, match=message) as err:
        load_sdd_scene(directory, 0.5)
    assert '\n' not in str(err.value) and str(directory) in str(err.value)


def test_real_scene_truth_on_the_fake_scene(tmp_path):
    scene = load_sdd_scene(_write_scene(tmp_path / 'scene'), 0.5)
    g = scene.geometry
    road = scene.mask('road')
    prior = build_road_prior(road, g, [RoadLink('r', 3.0, np.array([[-5.0, -2.5], [15.0, -2.5]]))])
    truth = real_scene_truth(scene, prior)
    x, y = g.cell_centres()
    # crossing truth: road cells walked across (the five crossers), not the walker along the road
    assert truth.crossing.sum() > 0
    assert np.all(road[truth.crossing])
    assert np.all((x[truth.crossing] > 1.5) & (x[truth.crossing] < 6.5))
    walked_along = truth.walked_path & road & (x > 8.0)
    assert walked_along.sum() > 0 and not np.any(truth.crossing & walked_along)
    assert len(truth.crossings) == 1                       # one connected piece, the crossers' band
    # sidewalk truth: the walked labelled sidewalk only
    assert np.all(scene.mask('sidewalk')[truth.sidewalk])
    assert truth.sidewalk[:, (x[0] > -3.5) & (x[0] < 13.5)].any(axis=0).all()
    # entrances/exits: where the crossers pass the road's two edges, at their mean x = 4 m
    order = np.argsort(truth.ee_points[:, 1])
    np.testing.assert_allclose(truth.ee_points[order], [[4.0, -4.0], [4.0, -1.0]], atol=0.3)
    # walked direction: across the road (|theta| = 90 deg) on the crossing, along it on the road walker
    assert np.nanmedian(np.abs(truth.walked_direction[truth.crossing])) == pytest.approx(np.pi / 2, abs=0.05)
    assert np.nanmedian(np.abs(truth.walked_direction[walked_along])) == pytest.approx(0.0, abs=0.05)


def test_real_scene_truth_of_the_bookstore(shared_data):
    try:
        from pedsem_ros.semantics.centrelines import centreline_links_from_mask
    except ImportError:  # before centre-line extraction moved out of road_prior (main after the semantics merge)
        from pedsem_ros.semantics.road_prior import centreline_links_from_mask

    directory = shared_data / 'scenes' / 'sdd_bookstore_video0'
    if not directory.is_dir():
        pytest.skip(f'SDD bookstore scene not found at {directory}')
    scene = load_sdd_scene(directory, 0.5)
    road = scene.mask('road')
    links = centreline_links_from_mask(road, scene.geometry, min_branch_length=6.0, control_spacing=2.0,
                                       min_link_length=3.0)
    truth = real_scene_truth(scene, build_road_prior(road, scene.geometry, links))
    walked_road = truth.walked_path & road
    # people cross the road: a real share of the walked road cells, but not all of them
    share = truth.crossing.sum() / walked_road.sum()
    assert 0.05 < share < 0.9
    assert np.all(road[truth.crossing]) and np.all(scene.mask('sidewalk')[truth.sidewalk])
    # entrances/exits lie within a cell or so of the labelled road's boundary
    boundary = road & ~ndimage.binary_erosion(road)
    rows, cols = np.nonzero(boundary)
    bx, by = scene.geometry.cell_to_world(rows, cols)
    d = np.min(np.hypot(truth.ee_points[:, None, 0] - bx[None], truth.ee_points[:, None, 1] - by[None]), axis=1)
    assert len(truth.ee_points) >= 5 and np.median(d) < 1.0
