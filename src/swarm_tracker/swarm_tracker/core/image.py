"""Raw image buffers <-> numpy arrays, for sensor_msgs/Image without cv_bridge.

Works on the message's fields (encoding, height, width, step, is_bigendian, data), so it needs
no message type and is tested without ROS. Encodings are those of
``sensor_msgs/image_encodings.hpp`` that cameras and simulators here produce.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

# encoding -> (channels, dtype); 8UC* are treated as mono / BGR / BGRA
_LAYOUT: dict[str, tuple[int, Any]] = {
    'mono8': (1, np.uint8), '8UC1': (1, np.uint8),
    'bgr8': (3, np.uint8), 'rgb8': (3, np.uint8), '8UC3': (3, np.uint8),
    'bgra8': (4, np.uint8), 'rgba8': (4, np.uint8), '8UC4': (4, np.uint8),
    'mono16': (1, np.uint16), '16UC1': (1, np.uint16),
    'yuv422': (2, np.uint8), 'uyvy': (2, np.uint8), 'yuv422_yuy2': (2, np.uint8),
    'yuyv': (2, np.uint8),
}
ENCODINGS = tuple(_LAYOUT)

_TO_GRAY = {
    'bgr8': cv2.COLOR_BGR2GRAY, '8UC3': cv2.COLOR_BGR2GRAY, 'rgb8': cv2.COLOR_RGB2GRAY,
    'bgra8': cv2.COLOR_BGRA2GRAY, '8UC4': cv2.COLOR_BGRA2GRAY, 'rgba8': cv2.COLOR_RGBA2GRAY,
    'yuv422': cv2.COLOR_YUV2GRAY_UYVY, 'uyvy': cv2.COLOR_YUV2GRAY_UYVY,
    'yuv422_yuy2': cv2.COLOR_YUV2GRAY_YUY2, 'yuyv': cv2.COLOR_YUV2GRAY_YUY2,
}


def image_array(encoding: str, height: int, width: int, step: int, data: Any,
                is_bigendian: int = 0) -> np.ndarray:
    """A (height, width[, channels]) view of the raw buffer ``data`` (no copy when possible).

    Raises:
        ValueError: for an unsupported encoding or a buffer too short for height x step.
    """
    if encoding not in _LAYOUT:
        raise ValueError(f'encoding={encoding!r} is not supported: must be one of {ENCODINGS}')
    ch, dtype = _LAYOUT[encoding]
    item = np.dtype(dtype).itemsize
    row = width * ch * item
    if step < row:
        raise ValueError(f'step={step} is too small for width={width} x {ch} x {item} bytes')
    buf = np.frombuffer(data, dtype=np.uint8)
    if buf.size < height * step:
        raise ValueError(f'data has {buf.size} bytes: height={height} x step={step} needs '
                         f'{height * step}')
    rows = buf[:height * step].reshape(height, step)[:, :row]
    dt = np.dtype(dtype).newbyteorder('>' if is_bigendian else '<') if item > 1 else dtype
    img = rows.view(dt) if rows.flags.c_contiguous else np.ascontiguousarray(rows).view(dt)
    return img.reshape(height, width, ch) if ch > 1 else img.reshape(height, width)


def image_to_gray(encoding: str, height: int, width: int, step: int, data: Any,
                  is_bigendian: int = 0) -> np.ndarray:
    """The raw buffer as a uint8 grey image (16-bit mono is scaled by 1/256)."""
    img = image_array(encoding, height, width, step, data, is_bigendian)
    if encoding in _TO_GRAY:
        return cv2.cvtColor(np.ascontiguousarray(img), _TO_GRAY[encoding])
    if img.dtype != np.uint8:
        return (img.astype(np.uint16) >> 8).astype(np.uint8)
    return img


def encode_image(img: np.ndarray) -> tuple[str, int, int, int, bytes]:
    """(encoding, height, width, step, data) for a grey (mono8) or BGR (bgr8) uint8 image."""
    a = np.ascontiguousarray(img)
    if a.dtype != np.uint8:
        raise ValueError(f'image has dtype {a.dtype}: expected uint8')
    if a.ndim == 2:
        enc = 'mono8'
    elif a.ndim == 3 and a.shape[2] == 3:
        enc = 'bgr8'
    elif a.ndim == 3 and a.shape[2] == 1:
        enc, a = 'mono8', a[..., 0]
    else:
        raise ValueError(f'image has shape {a.shape}: expected (h, w) or (h, w, 3)')
    h, w = a.shape[:2]
    return enc, h, w, int(a.strides[0]), a.tobytes()
