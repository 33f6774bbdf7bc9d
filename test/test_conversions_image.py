"""Image ⇄ numpy: every supported encoding, byte order, row padding, compressed images, errors."""
import numpy as np
import pytest
from sensor_msgs.msg import CompressedImage, Image

from pedsem_ros.conversions.image import (
    ImageError,
    array_to_compressed,
    array_to_image,
    compressed_to_array,
    image_to_array,
    to_bgr8,
)

CASES = [('mono8', np.uint8, ()), ('rgb8', np.uint8, (3,)), ('bgr8', np.uint8, (3,)),
         ('16UC1', np.uint16, ()), ('32FC1', np.float32, ())]


@pytest.mark.parametrize('encoding,dtype,channels', CASES)
def test_round_trip(encoding, dtype, channels):
    rng = np.random.default_rng(0)
    shape = (5, 7) + channels
    pixels = (rng.random(shape) * 1000).astype(dtype) if dtype != np.float32 else rng.normal(size=shape).astype(dtype)
    msg = array_to_image(pixels, encoding, frame_id='camera_optical')
    assert msg.step == 7 * pixels.itemsize * (channels[0] if channels else 1)
    back = image_to_array(msg)
    assert back.dtype == pixels.dtype
    np.testing.assert_array_equal(back, pixels)


def test_big_endian_and_padded_rows():
    values = np.array([[1, 256, 65535], [2, 3, 4]], dtype='>u2')
    msg = Image(height=2, width=3, encoding='16UC1', is_bigendian=1, step=8)
    msg.data = b''.join(values[r].tobytes() + b'\x00\x00' for r in range(2))
    np.testing.assert_array_equal(image_to_array(msg), values.astype(np.uint16))


def test_rgb_to_bgr_and_mono():
    rgb = np.zeros((2, 2, 3), np.uint8)
    rgb[..., 0] = 200
    assert to_bgr8(rgb, 'rgb8')[0, 0, 2] == 200
    assert to_bgr8(np.full((2, 2), 9, np.uint8), 'mono8').shape == (2, 2, 3)


def test_compressed_png_is_lossless_and_jpeg_close():
    rng = np.random.default_rng(1)
    bgr = rng.integers(0, 255, (24, 32, 3), dtype=np.uint8)
    png = array_to_compressed(bgr, 'bgr8', image_format='png')
    assert png.format == 'bgr8; png compressed bgr8'
    back, encoding = compressed_to_array(png)
    assert encoding == 'bgr8'
    np.testing.assert_array_equal(back, bgr)
    smooth = np.tile(np.linspace(0, 255, 32, dtype=np.uint8), (24, 1))[..., None].repeat(3, 2)
    jpeg, _ = compressed_to_array(array_to_compressed(smooth, 'bgr8', quality=95))
    assert np.abs(jpeg.astype(int) - smooth).mean() < 3


@pytest.mark.parametrize('msg,match', [
    (Image(height=2, width=2, encoding='yuv422', step=4, data=bytes(8)), 'unsupported'),
    (Image(height=2, width=2, encoding='rgb8', step=6, data=bytes(7)), 'bytes'),
    (Image(height=2, width=2, encoding='rgb8', step=5, data=bytes(12)), 'step'),
    (Image(height=0, width=2, encoding='mono8', step=2), 'empty'),
])
def test_bad_images_raise(msg, match):
    with pytest.raises(ImageError, match=match):
        image_to_array(msg)


def test_bad_arrays_and_compressed_raise():
    with pytest.raises(ImageError, match='dtype'):
        array_to_image(np.zeros((2, 2), np.float64), 'mono8')
    with pytest.raises(ImageError, match='shape'):
        array_to_image(np.zeros((2, 2), np.uint8), 'rgb8')
    with pytest.raises(ImageError, match='decode'):
        compressed_to_array(CompressedImage(format='jpeg', data=b'not a jpeg'))
    with pytest.raises(ImageError, match='format'):
        compressed_to_array(CompressedImage(format='theora', data=b'x'))
