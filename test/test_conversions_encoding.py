"""The interface codecs of docs/interfaces.md and OccupancyGrid conversion."""
import array

import numpy as np
import pytest
from nav_msgs.msg import OccupancyGrid
from sensor_msgs.msg import PointField

from pedsem_ros.conversions.encoding import (
    DETECTION_DTYPE,
    GROUND_TRUTH_DTYPE,
    TRACK_DTYPE,
    EncodingError,
    decode_completed_tracks,
    decode_detections,
    decode_grid_layers,
    decode_ground_truth,
    decode_tracks,
    encode_completed_tracks,
    encode_detections,
    encode_grid_layers,
    encode_ground_truth,
    encode_tracks,
)
from pedsem_ros.conversions.occupancy import (
    OccupancyError,
    grid_to_occupancy_msg,
    occupancy_msg_to_grid,
    probability_to_occupancy_msg,
)
from pedsem_ros.conversions.pointcloud import array_to_pointcloud2
from pedsem_ros.conversions.time import ns_to_time_msg, time_msg_to_ns, time_msg_to_sec, to_time_msg
from pedsem_ros.core.grid import GridGeometry, GridMap
from pedsem_ros.core.tracks import Track, points_to_tracks, tracks_to_points


def filled(dtype, n, seed):
    rng = np.random.default_rng(seed)
    out = np.zeros(n, dtype=dtype)
    for name in dtype.names:
        kind = dtype[name].kind
        out[name] = rng.normal(size=n) if kind == 'f' else rng.integers(0, 100, n)
    return out


@pytest.mark.parametrize('dtype,encode,decode,frame', [
    (DETECTION_DTYPE, encode_detections, decode_detections, 'base_link'),
    (TRACK_DTYPE, encode_tracks, decode_tracks, 'odom'),
    (GROUND_TRUTH_DTYPE, encode_ground_truth, decode_ground_truth, 'map'),
])
def test_point_codecs_round_trip(dtype, encode, decode, frame):
    rows = filled(dtype, 9, seed=3)
    msg = encode(rows, frame_id=frame, stamp=to_time_msg(12.5))
    assert msg.header.frame_id == frame and msg.height == 1 and msg.width == 9
    np.testing.assert_array_equal(decode(msg), rows)
    assert decode(encode(rows[:0])).shape == (0,)


def test_decoder_rejects_missing_and_mistyped_fields():
    rows = filled(DETECTION_DTYPE, 3, seed=4)
    missing = array_to_pointcloud2(rows[['x', 'y', 'z', 'score']])
    with pytest.raises(EncodingError, match='confidence'):
        decode_detections(missing)
    retyped = rows.astype([(n, '<f8') if n == 'score' else (n, DETECTION_DTYPE[n]) for n in DETECTION_DTYPE.names])
    with pytest.raises(EncodingError, match='score'):
        decode_detections(array_to_pointcloud2(retyped))
    bad = encode_detections(rows)
    bad.fields[0] = PointField(name='x', offset=0, datatype=99, count=1)
    with pytest.raises(EncodingError):
        decode_detections(bad)


def test_completed_tracks_round_trip_through_tracks():
    rng = np.random.default_rng(5)
    tracks = [Track.from_positions(i, np.arange(5) * 0.4 + i, rng.normal(size=(5, 2)) * 10) for i in (3, 1, 8)]
    msg = encode_completed_tracks(tracks_to_points(tracks))
    back = points_to_tracks(decode_completed_tracks(msg))
    assert [t.track_id for t in back] == [1, 3, 8]
    original = {t.track_id: t for t in tracks}
    for t in back:
        np.testing.assert_allclose(t.xy, original[t.track_id].xy, rtol=1e-6, atol=1e-5)
        np.testing.assert_allclose(t.t, original[t.track_id].t)


def test_grid_layers_lossless_with_exact_geometry():
    g = GridGeometry(0.1, 13, 7, origin_x=-123.456789, origin_y=45.000001)
    rng = np.random.default_rng(6)
    grid = GridMap(g, {'speed_mean': rng.normal(size=g.shape), 'direction_mean': rng.uniform(-3, 3, g.shape)})
    grid['speed_mean'][2, 3] = np.nan
    msg = encode_grid_layers(grid, stamp=to_time_msg(3.0))
    assert (msg.height, msg.width) == (7, 13) and msg.header.frame_id == 'map'
    back = decode_grid_layers(msg, required=['speed_mean'])
    assert back.geometry.same_as(g, tol=1e-9)
    assert back.layer_names == ['speed_mean', 'direction_mean']
    np.testing.assert_array_equal(back['direction_mean'], grid['direction_mean'])
    assert np.isnan(back['speed_mean'][2, 3])
    with pytest.raises(EncodingError, match='required'):
        decode_grid_layers(msg, required=['track_count'])
    with pytest.raises(EncodingError, match='2x2'):
        encode_grid_layers(GridMap(GridGeometry(1.0, 1, 5), {'a': np.zeros((5, 1))}))
    with pytest.raises(EncodingError, match='organised'):
        decode_grid_layers(encode_detections(filled(DETECTION_DTYPE, 4, 1)))


def test_occupancy_round_trip_and_errors():
    g = GridGeometry(0.5, 6, 4, origin_x=-3.0, origin_y=2.0)
    values = np.random.default_rng(7).integers(-1, 101, g.shape).astype(np.int8)
    msg = grid_to_occupancy_msg(values, g, stamp=to_time_msg(1.0))
    assert isinstance(msg.data, array.array) and len(msg.data) == 24
    assert msg.info.origin.position.x == -3.0 and msg.header.frame_id == 'map'
    back, g2 = occupancy_msg_to_grid(msg)
    np.testing.assert_array_equal(back, values)
    assert g2 == g
    assert list(probability_to_occupancy_msg(np.array([[0.25, np.nan]] * 2), GridGeometry(1.0, 2, 2)).data) == \
        [25, -1, 25, -1]
    short = OccupancyGrid()
    short.info.width, short.info.height, short.info.resolution = 3, 3, 1.0
    short.data = array.array('b', bytes(4))
    with pytest.raises(OccupancyError, match='cells'):
        occupancy_msg_to_grid(short)
    msg.info.origin.orientation.z, msg.info.origin.orientation.w = 0.3, 0.95
    with pytest.raises(OccupancyError, match='rotated'):
        occupancy_msg_to_grid(msg)
    with pytest.raises(OccupancyError):
        grid_to_occupancy_msg(np.full(g.shape, 300), g)


def test_time_conversions():
    assert time_msg_to_ns(to_time_msg(1.5)) == 1_500_000_000
    assert time_msg_to_sec(ns_to_time_msg(2_000_000_001)) == pytest.approx(2.000000001)
    with pytest.raises(ValueError):
        to_time_msg(float('nan'))
    with pytest.raises(ValueError):
        ns_to_time_msg(-1)
