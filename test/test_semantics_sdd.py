"""The real Stanford Drone Dataset bookstore scene: grid loading, road prior from the labelled road."""
import numpy as np
import pytest

from pedsem_ros.semantics.centrelines import centreline_links_from_mask
from pedsem_ros.semantics.road_prior import build_road_prior
from pedsem_ros.semantics.scenes import SDD_LABELS, load_sdd_scene


@pytest.fixture
def scene_dir(shared_data):
    path = shared_data / 'scenes' / 'sdd_bookstore_video0'
    if not path.is_dir():
        pytest.skip(f'SDD bookstore scene not found at {path}')
    return path


def test_scene_grid_matches_the_frame_and_the_pixel_tracks(scene_dir):
    import cv2
    scene = load_sdd_scene(scene_dir, 0.5)
    g = scene.geometry
    assert scene.scale == pytest.approx(0.0384, abs=2e-4)
    # 1424 x 1088 px at 0.0384 m/px -> 54.7 x 41.8 m -> 110 x 84 cells of 0.5 m.
    assert (g.width, g.height) == (110, 84)
    assert len(scene.tracks) == 805
    labels_px = cv2.imread(str(scene_dir / 'labels.png'), cv2.IMREAD_UNCHANGED)
    # Label shares on the grid follow the image's (area resampling).
    for value in SDD_LABELS.values():
        assert np.mean(scene.labels == value) == pytest.approx(np.mean(labels_px == value), abs=0.02)
    # Map frame: x kept, y flipped; a track position and its pixel see the same label.
    pixels = np.genfromtxt(scene_dir / 'pedestrians_px.csv', delimiter=',', names=True)
    sample = pixels[::50]
    rows, cols = g.world_to_cell(sample['x_m'], -sample['y_m'])
    on_grid = scene.labels[rows, cols]
    in_image = labels_px[np.clip(sample['v_px'].astype(int), 0, 1087), np.clip(sample['u_px'].astype(int), 0, 1423)]
    assert np.mean(on_grid == in_image) > 0.85
    first = scene.tracks[0]
    assert np.all(np.diff(first.t) > 0) and first.v.shape == first.xy.shape


def test_centre_lines_of_the_labelled_road(scene_dir):
    scene = load_sdd_scene(scene_dir, 0.5)
    road = scene.mask('road')
    links = centreline_links_from_mask(road, scene.geometry, min_branch_length=6.0, control_spacing=2.0,
                                       min_link_length=3.0)
    assert len(links) >= 5
    prior = build_road_prior(road, scene.geometry, links)
    # Link samples lie on the road, and the measured widths are plausible lane widths.
    samples = np.concatenate([s.xy for s in prior.samples])
    rows, cols = scene.geometry.world_to_cell(samples[:, 0], samples[:, 1])
    inside = scene.geometry.in_bounds(rows, cols)
    assert np.mean(road[rows[inside], cols[inside]]) > 0.95
    assert 1.0 < np.median(prior.road_width[road]) < 15.0
