"""PointCloud2 ⇄ numpy: every datatype, both byte orders, gaps, row padding, checked independently."""
import struct

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import PointCloud2, PointField

from pedsem_ros.conversions.pointcloud import (
    PointCloudError,
    array_to_pointcloud2,
    fields_to_dtype,
    pointcloud2_to_array,
    points_xyz,
)

ALL_TYPES = [('i8', 'i1', PointField.INT8, 'b'), ('u8', 'u1', PointField.UINT8, 'B'),
             ('i16', 'i2', PointField.INT16, 'h'), ('u16', 'u2', PointField.UINT16, 'H'),
             ('i32', 'i4', PointField.INT32, 'i'), ('u32', 'u4', PointField.UINT32, 'I'),
             ('f32', 'f4', PointField.FLOAT32, 'f'), ('f64', 'f8', PointField.FLOAT64, 'd')]


def random_cloud(order: str, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    dtype = np.dtype([(name, order + code) for name, code, _, _ in ALL_TYPES])
    cloud = np.zeros(n, dtype=dtype)
    for name, code, _, _ in ALL_TYPES:
        info = np.iinfo(code) if code[0] in 'iu' else None
        cloud[name] = rng.integers(info.min, info.max, n, endpoint=True) if info else rng.normal(size=n) * 1e3
    return cloud


def reference_decode(msg: PointCloud2) -> dict:
    """Decode with struct.unpack_from, point by point: an implementation independent of numpy views."""
    prefix = '>' if msg.is_bigendian else '<'
    data = bytes(msg.data)
    out = {f.name: [] for f in msg.fields}
    codes = {t[2]: t[3] for t in ALL_TYPES}
    for row in range(msg.height):
        for col in range(msg.width):
            base = row * msg.row_step + col * msg.point_step
            for f in msg.fields:
                out[f.name].append(struct.unpack_from(prefix + codes[f.datatype], data, base + f.offset)[0])
    return out


@pytest.mark.parametrize('order', ['<', '>'])
def test_round_trip_all_types_both_orders(order):
    cloud = random_cloud(order, 37, seed=1)
    msg = array_to_pointcloud2(cloud, frame_id='lidar')
    assert msg.is_bigendian == (order == '>') and msg.point_step == cloud.dtype.itemsize
    back = pointcloud2_to_array(msg)
    assert back.dtype == cloud.dtype
    np.testing.assert_array_equal(back, cloud)
    ref = reference_decode(msg)
    for name in cloud.dtype.names:
        np.testing.assert_array_equal(np.asarray(ref[name], dtype=cloud.dtype[name].newbyteorder('=')), cloud[name])
    native = pointcloud2_to_array(msg, native=True)
    assert all(native.dtype[n].byteorder in ('=', '|') for n in native.dtype.names)


def test_gaps_in_point_step_and_row_padding():
    # x at 0, intensity at 8 (gap 4..8), ring at 14, point_step 20 (padding at the end).
    dtype = np.dtype({'names': ['x', 'intensity', 'ring'], 'formats': ['<f4', '<f4', '<u2'],
                      'offsets': [0, 8, 14], 'itemsize': 20})
    cloud = np.zeros((3, 4), dtype=dtype)
    cloud['x'] = np.arange(12).reshape(3, 4)
    cloud['intensity'] = -np.arange(12).reshape(3, 4)
    cloud['ring'] = np.arange(12).reshape(3, 4) % 4
    msg = array_to_pointcloud2(cloud)
    assert (msg.height, msg.width, msg.point_step) == (3, 4, 20)
    # Rebuild the message with 7 bytes of padding at the end of every row.
    padded = PointCloud2(height=3, width=4, fields=msg.fields, point_step=20, row_step=87, is_dense=True)
    raw = bytes(msg.data)
    padded.data = b''.join(raw[r * 80:(r + 1) * 80] + b'\xAA' * 7 for r in range(3))
    back = pointcloud2_to_array(padded)
    assert back.shape == (3, 4)
    np.testing.assert_array_equal(back['x'], cloud['x'])
    np.testing.assert_array_equal(back['ring'], cloud['ring'])
    ref = reference_decode(padded)
    np.testing.assert_array_equal(np.array(ref['intensity']).reshape(3, 4), cloud['intensity'])


def test_multi_count_field():
    msg = PointCloud2(height=1, width=2, point_step=16, row_step=32, is_dense=True,
                      fields=[PointField(name='rgb3', offset=0, datatype=PointField.FLOAT32, count=3),
                              PointField(name='id', offset=12, datatype=PointField.UINT32, count=1)])
    msg.data = struct.pack('<fffIfffI', 1, 2, 3, 7, 4, 5, 6, 9)
    cloud = pointcloud2_to_array(msg)
    np.testing.assert_array_equal(cloud['rgb3'], [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(cloud['id'], [7, 9])
    np.testing.assert_array_equal(pointcloud2_to_array(array_to_pointcloud2(cloud)), cloud)


def test_rosbags_decodes_our_messages_identically():
    store = get_typestore(Stores.ROS2_JAZZY)
    cloud = random_cloud('<', 11, seed=2)
    msg = array_to_pointcloud2(cloud, frame_id='lidar')
    msg.header.stamp.sec = 12
    theirs = store.deserialize_cdr(bytes(serialize_message(msg)), 'sensor_msgs/msg/PointCloud2')
    assert theirs.header.frame_id == 'lidar' and theirs.header.stamp.sec == 12
    assert (theirs.width, theirs.height, theirs.point_step, theirs.row_step) == (11, 1, msg.point_step, msg.row_step)
    assert [(f.name, f.offset, f.datatype, f.count) for f in theirs.fields] == \
        [(f.name, f.offset, f.datatype, f.count) for f in msg.fields]
    assert bytes(theirs.data) == bytes(msg.data)


def test_errors_are_clear():
    ok = array_to_pointcloud2(np.zeros(4, dtype=[('x', '<f4'), ('y', '<f4'), ('z', '<f4')]))
    short = PointCloud2(height=1, width=4, fields=ok.fields, point_step=12, row_step=48, data=bytes(20))
    with pytest.raises(PointCloudError, match='bytes'):
        pointcloud2_to_array(short)
    with pytest.raises(PointCloudError, match='datatype'):
        fields_to_dtype([PointField(name='x', offset=0, datatype=42, count=1)], 4, False)
    with pytest.raises(PointCloudError, match='overlap'):
        fields_to_dtype([PointField(name='a', offset=0, datatype=PointField.FLOAT32, count=1),
                         PointField(name='b', offset=2, datatype=PointField.FLOAT32, count=1)], 8, False)
    with pytest.raises(PointCloudError, match='beyond'):
        fields_to_dtype([PointField(name='a', offset=6, datatype=PointField.FLOAT32, count=1)], 8, False)
    bad_step = PointCloud2(height=1, width=4, fields=ok.fields, point_step=12, row_step=40, data=bytes(48))
    with pytest.raises(PointCloudError, match='row_step'):
        pointcloud2_to_array(bad_step)
    with pytest.raises(PointCloudError):
        array_to_pointcloud2(np.zeros(3))


def test_points_xyz_drops_nonfinite_and_empty_cloud():
    cloud = np.zeros(3, dtype=[('x', '<f4'), ('y', '<f4'), ('z', '<f4')])
    cloud['x'] = [1.0, np.nan, np.inf]
    assert points_xyz(cloud).shape == (1, 3)
    empty = pointcloud2_to_array(array_to_pointcloud2(cloud[:0]))
    assert empty.shape == (0,) and empty.dtype.names == ('x', 'y', 'z')
