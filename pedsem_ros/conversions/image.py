"""``sensor_msgs/Image`` and ``CompressedImage`` ⇄ numpy (the small part of cv_bridge we need).

Supported raw encodings: ``mono8``/``8UC1``, ``rgb8``, ``bgr8``, ``8UC3``, ``rgba8``, ``bgra8``,
``mono16``/``16UC1``, ``32FC1``. Either byte order is accepted for multi-byte pixels. Rows may
be padded (``step`` > width × pixel size). Compressed images follow the image_transport
convention (``format`` such as ``"bgr8; jpeg compressed bgr8"`` or just ``"jpeg"``) and are
decoded with OpenCV.
"""
from __future__ import annotations

import array
from typing import TypeAlias

import cv2
import numpy as np
from builtin_interfaces.msg import Time
from sensor_msgs.msg import CompressedImage, Image
from std_msgs.msg import Header

__all__ = ['ImageError', 'ENCODINGS', 'image_to_array', 'array_to_image',
           'compressed_to_array', 'decode_compressed', 'array_to_compressed', 'to_bgr8']


class ImageError(ValueError):
    """An image message is malformed, or its encoding is not supported."""


#: encoding -> (numpy base type, channels)
ENCODINGS: dict[str, tuple[str, int]] = {
    'mono8': ('u1', 1), '8UC1': ('u1', 1),
    'rgb8': ('u1', 3), 'bgr8': ('u1', 3), '8UC3': ('u1', 3),
    'rgba8': ('u1', 4), 'bgra8': ('u1', 4),
    'mono16': ('u2', 1), '16UC1': ('u2', 1),
    '32FC1': ('f4', 1),
}


def image_to_array(msg: Image) -> np.ndarray:
    """Decode a raw image to ``(h, w)`` or ``(h, w, c)`` (native byte order, owning its data)."""
    if msg.encoding not in ENCODINGS:
        raise ImageError(f'unsupported image encoding {msg.encoding!r}; supported: {sorted(ENCODINGS)}')
    code, channels = ENCODINGS[msg.encoding]
    dtype = np.dtype(('>' if msg.is_bigendian else '<') + code)
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    row_bytes = width * channels * dtype.itemsize
    if height == 0 or width == 0:
        raise ImageError(f'empty image ({width}x{height})')
    if step < row_bytes:
        raise ImageError(f'step {step} is smaller than a row of {width} x {channels} x {dtype.itemsize} bytes')
    data = np.frombuffer(memoryview(msg.data).cast('B'), dtype=np.uint8)
    if data.size < step * height:
        raise ImageError(f'image data holds {data.size} bytes, expected {step * height} '
                         f'({height} rows of {step})')
    rows = data[:step * height].reshape(height, step)[:, :row_bytes]
    pixels = np.ascontiguousarray(rows).view(dtype).astype(dtype.newbyteorder('='), copy=True)
    return pixels.reshape(height, width) if channels == 1 else pixels.reshape(height, width, channels)


def array_to_image(pixels: np.ndarray, encoding: str, frame_id: str = '', stamp: Time | None = None) -> Image:
    """Encode ``(h, w)`` / ``(h, w, c)`` pixels as a raw image (little-endian, unpadded rows)."""
    if encoding not in ENCODINGS:
        raise ImageError(f'unsupported image encoding {encoding!r}; supported: {sorted(ENCODINGS)}')
    code, channels = ENCODINGS[encoding]
    pixels = np.asarray(pixels)
    expected_ndim = 2 if channels == 1 else 3
    if pixels.ndim == 3 and channels == 1 and pixels.shape[2] == 1:
        pixels = pixels[:, :, 0]
    if pixels.ndim != expected_ndim or (channels > 1 and pixels.shape[2] != channels):
        raise ImageError(f'{encoding} needs shape (h, w{f", {channels}" if channels > 1 else ""}), '
                         f'got {pixels.shape}')
    if pixels.dtype.kind + str(pixels.dtype.itemsize) != code:
        raise ImageError(f'{encoding} needs dtype {np.dtype(code)}, got {pixels.dtype}')
    data = np.ascontiguousarray(pixels, dtype=np.dtype('<' + code))
    msg = Image()
    msg.header = Header(frame_id=frame_id)
    if stamp is not None:
        msg.header.stamp = stamp
    msg.height, msg.width = int(pixels.shape[0]), int(pixels.shape[1])
    msg.encoding = encoding
    msg.is_bigendian = 0
    msg.step = int(msg.width * channels * data.dtype.itemsize)
    msg.data = data.tobytes()
    return msg


def to_bgr8(pixels: np.ndarray, encoding: str) -> np.ndarray:
    """Any supported 8-bit colour or mono image -> ``bgr8`` (for OpenCV)."""
    if encoding in ('bgr8', '8UC3'):
        return pixels
    if encoding == 'rgb8':
        return cv2.cvtColor(pixels, cv2.COLOR_RGB2BGR)
    if encoding == 'rgba8':
        return cv2.cvtColor(pixels, cv2.COLOR_RGBA2BGR)
    if encoding == 'bgra8':
        return cv2.cvtColor(pixels, cv2.COLOR_BGRA2BGR)
    if encoding in ('mono8', '8UC1'):
        return cv2.cvtColor(pixels, cv2.COLOR_GRAY2BGR)
    raise ImageError(f'cannot convert {encoding!r} to bgr8')


def compressed_to_array(msg: CompressedImage) -> tuple[np.ndarray, str]:
    """Decode a compressed image -> ``(pixels, encoding)`` with encoding ``bgr8`` or ``mono8``."""
    return decode_compressed(msg.format, msg.data)


#: What a compressed image's ``data`` may be: the message's bytes, a CDR view's memoryview, an array.
BytesLike: TypeAlias = 'bytes | bytearray | memoryview | array.array[int]'


def decode_compressed(image_format: str, data: BytesLike) -> tuple[np.ndarray, str]:
    """Decode the ``format`` and ``data`` (any bytes-like) of a compressed image -> ``(pixels, encoding)``."""
    fmt = (image_format or '').lower()
    if fmt and not any(k in fmt for k in ('jpeg', 'jpg', 'png')):
        raise ImageError(f'unsupported compressed format {image_format!r} (jpeg or png expected)')
    buffer = np.frombuffer(memoryview(data).cast('B'), dtype=np.uint8)
    if buffer.size == 0:
        raise ImageError('compressed image has no data')
    pixels = cv2.imdecode(buffer, cv2.IMREAD_UNCHANGED)
    if pixels is None:
        raise ImageError(f'cannot decode compressed image ({buffer.size} bytes, format {image_format!r})')
    if pixels.ndim == 2:
        return pixels, 'mono8'
    if pixels.shape[2] == 4:
        pixels = cv2.cvtColor(pixels, cv2.COLOR_BGRA2BGR)
    return pixels, 'bgr8'


def array_to_compressed(pixels: np.ndarray, encoding: str = 'bgr8', image_format: str = 'jpeg',
                        quality: int = 85, frame_id: str = '', stamp: Time | None = None) -> CompressedImage:
    """Compress 8-bit pixels as jpeg or png in the image_transport ``format`` convention."""
    if image_format not in ('jpeg', 'png'):
        raise ImageError(f"image_format must be 'jpeg' or 'png', got {image_format!r}")
    pixels = np.asarray(pixels)
    if encoding in ('mono8', '8UC1'):
        bgr = pixels
    else:
        bgr = to_bgr8(pixels, encoding)
    params = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if image_format == 'jpeg' else []
    ok, buffer = cv2.imencode('.jpg' if image_format == 'jpeg' else '.png', bgr, params)
    if not ok:
        raise ImageError('OpenCV could not encode the image')
    msg = CompressedImage()
    msg.header = Header(frame_id=frame_id)
    if stamp is not None:
        msg.header.stamp = stamp
    out_encoding = 'mono8' if bgr.ndim == 2 else 'bgr8'
    msg.format = f'{encoding}; {image_format} compressed {out_encoding}'
    msg.data = buffer.tobytes()
    return msg
