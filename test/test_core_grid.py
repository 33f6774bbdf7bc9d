"""Grid geometry, layers, npz and map_server PGM/YAML I/O."""
import numpy as np
import pytest
import yaml

from pedsem_ros.core.grid import (
    GridGeometry,
    GridMap,
    MapFileError,
    load_map_server,
    probability_to_occupancy,
    save_map_server,
)


def test_world_cell_round_trip_and_centres():
    g = GridGeometry(0.5, 10, 6, origin_x=-2.0, origin_y=3.0)
    rng = np.random.default_rng(0)
    rows = rng.integers(0, g.height, 50)
    cols = rng.integers(0, g.width, 50)
    x, y = g.cell_to_world(rows, cols)
    r2, c2 = g.world_to_cell(x, y)
    np.testing.assert_array_equal(r2, rows)
    np.testing.assert_array_equal(c2, cols)
    # Cell (0, 0) spans [-2, -1.5) x [3, 3.5); its centre is (-1.75, 3.25).
    assert g.cell_to_world(0, 0) == (-1.75, 3.25)
    assert tuple(int(v) for v in g.world_to_cell(-1.5001, 3.4999)) == (0, 0)
    assert tuple(int(v) for v in g.world_to_cell(-1.5, 3.5)) == (1, 1)
    cx, cy = g.cell_centres()
    assert cx.shape == g.shape and cx[0, 1] - cx[0, 0] == 0.5 and cy[1, 0] - cy[0, 0] == 0.5
    flat = g.cell_centres_flat(7, 9)
    np.testing.assert_allclose(flat, [[cx.ravel()[7], cy.ravel()[7]], [cx.ravel()[8], cy.ravel()[8]]])
    assert not g.in_bounds(np.array([-1]), np.array([0]))[0]
    assert g.extent == (-2.0, 3.0, 3.0, 6.0)


def test_from_bounds_covers_box():
    g = GridGeometry.from_bounds(0.0, 0.0, 10.1, 5.0, 0.5)
    assert (g.width, g.height) == (21, 10)
    assert g.extent[2] >= 10.1


@pytest.mark.parametrize('bad', [dict(resolution=0.0), dict(resolution=float('nan')), dict(width=0), dict(height=-1)])
def test_invalid_geometry_rejected(bad):
    kwargs = dict(resolution=0.5, width=3, height=3) | bad
    with pytest.raises(ValueError):
        GridGeometry(**kwargs)


def test_layers_and_sampling():
    grid = GridMap(GridGeometry(1.0, 4, 3))
    speed = grid.add_layer('speed', fill=0.0)
    speed[1, 2] = 1.5
    assert grid.sample('speed', np.array([2.5, 99.0]), np.array([1.5, 0.0]))[0] == 1.5
    assert np.isnan(grid.sample('speed', np.array([99.0]), np.array([0.0]))[0])
    with pytest.raises(ValueError):
        grid['bad'] = np.zeros((2, 2))
    with pytest.raises(KeyError, match='speed'):
        grid['missing']
    assert grid['speed'].dtype == np.float32 and 'speed' in grid and len(grid) == 1


def test_npz_round_trip(tmp_path):
    g = GridGeometry(0.1, 7, 5, origin_x=-12.345678, origin_y=0.987654321, frame_id='map')
    rng = np.random.default_rng(1)
    grid = GridMap(g, {'a': rng.normal(size=g.shape), 'b': np.full(g.shape, np.nan)})
    grid.save_npz(tmp_path / 'layers.npz')
    back = GridMap.load_npz(tmp_path / 'layers.npz')
    assert back.geometry == g
    np.testing.assert_array_equal(back['a'], grid['a'])
    assert np.all(np.isnan(back['b']))
    with pytest.raises(MapFileError):
        GridMap.load_npz(tmp_path / 'absent.npz')


def test_map_server_trinary_round_trip_and_orientation(tmp_path):
    g = GridGeometry(0.5, 5, 4, origin_x=1.0, origin_y=-2.0)
    occ = np.zeros(g.shape, dtype=np.int8)
    occ[0, 0] = 100   # lowest row (y min): must be the *last* PGM row
    occ[3, 4] = -1
    path = save_map_server(tmp_path / 'layer.yaml', occ, g)
    meta = yaml.safe_load(path.read_text())
    assert meta['image'] == 'layer.pgm' and meta['origin'] == [1.0, -2.0, 0.0] and meta['mode'] == 'trinary'
    raw = (tmp_path / 'layer.pgm').read_bytes()
    pixels = np.frombuffer(raw[-20:], dtype=np.uint8).reshape(4, 5)
    assert pixels[3, 0] == 0 and pixels[0, 4] == 205 and pixels[1, 1] == 254
    back, g2 = load_map_server(path)
    assert g2 == g
    np.testing.assert_array_equal(back, occ)


def test_map_server_raw_mode_is_lossless(tmp_path):
    g = GridGeometry(0.25, 6, 3)
    rng = np.random.default_rng(2)
    occ = rng.integers(-1, 101, g.shape).astype(np.int8)
    back, _ = load_map_server(save_map_server(tmp_path / 'p.yaml', occ, g, mode='raw'))
    np.testing.assert_array_equal(back, occ)


def test_map_server_reads_negate_and_scale(tmp_path):
    # A 1x3 image written by hand: pixels 0, 128, 255 with negate=1 and scale mode.
    (tmp_path / 'm.pgm').write_bytes(b'P5\n3 1\n255\n' + bytes([0, 128, 255]))
    (tmp_path / 'm.yaml').write_text(yaml.safe_dump({
        'image': 'm.pgm', 'resolution': 1.0, 'origin': [0.0, 0.0, 0.0], 'negate': 1,
        'occupied_thresh': 0.65, 'free_thresh': 0.25, 'mode': 'scale'}))
    occ, _ = load_map_server(tmp_path / 'm.yaml')
    # negate: occ = p / 255 -> 0.0 (free), 0.502 (scaled), 1.0 (occupied)
    expected_mid = round(99 * (128 / 255 - 0.25) / 0.4)
    np.testing.assert_array_equal(occ[0], [0, expected_mid, 100])


def test_map_server_errors(tmp_path):
    (tmp_path / 'short.pgm').write_bytes(b'P5\n10 10\n255\n' + bytes(5))
    (tmp_path / 'short.yaml').write_text('image: short.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\n')
    with pytest.raises(MapFileError, match='pixels'):
        load_map_server(tmp_path / 'short.yaml')
    (tmp_path / 'rot.yaml').write_text('image: short.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.3]\n')
    with pytest.raises(MapFileError, match='rotated'):
        load_map_server(tmp_path / 'rot.yaml')
    (tmp_path / 'nokey.yaml').write_text('image: short.pgm\n')
    with pytest.raises(MapFileError, match='resolution'):
        load_map_server(tmp_path / 'nokey.yaml')
    with pytest.raises(MapFileError):
        load_map_server(tmp_path / 'absent.yaml')
    with pytest.raises(ValueError):
        save_map_server(tmp_path / 'x.yaml', np.zeros((2, 2)), GridGeometry(1.0, 3, 3))


def test_probability_to_occupancy():
    np.testing.assert_array_equal(probability_to_occupancy(np.array([0.0, 0.504, 1.0, np.nan, 1.7])),
                                  [0, 50, 100, -1, 100])
