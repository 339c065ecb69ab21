"""sensor_msgs/Image buffers <-> arrays without cv_bridge."""

import numpy as np
import pytest

from swarm_tracker.core.image import encode_image, image_array, image_to_gray


def test_bgr_round_trip_and_gray_formula():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, (6, 5, 3), dtype=np.uint8)
    enc, h, w, step, data = encode_image(img)
    assert (enc, h, w, step) == ('bgr8', 6, 5, 15)
    np.testing.assert_array_equal(image_array(enc, h, w, step, data), img)
    gray = image_to_gray(enc, h, w, step, data).astype(float)
    b, g, r = (img[..., i].astype(float) for i in range(3))
    np.testing.assert_allclose(gray, 0.299 * r + 0.587 * g + 0.114 * b, atol=1.0)
    rgb = img[..., ::-1].copy()
    np.testing.assert_array_equal(image_to_gray('rgb8', h, w, step, rgb.tobytes()),
                                  image_to_gray(enc, h, w, step, data))


def test_row_padding_is_skipped():
    img = np.arange(12, dtype=np.uint8).reshape(3, 4)
    padded = np.zeros((3, 8), np.uint8)
    padded[:, :4] = img
    np.testing.assert_array_equal(image_to_gray('mono8', 3, 4, 8, padded.tobytes()), img)


def test_yuyv_gray_is_the_luma_and_mono16_is_scaled():
    y = np.array([[10, 20, 30, 40]], np.uint8)
    yuyv = np.zeros((1, 8), np.uint8)
    yuyv[0, 0::2] = y[0]
    yuyv[0, 1::2] = 128
    np.testing.assert_array_equal(image_to_gray('yuv422_yuy2', 1, 4, 8, yuyv.tobytes()), y)
    uyvy = np.zeros((1, 8), np.uint8)
    uyvy[0, 1::2] = y[0]
    uyvy[0, 0::2] = 128
    np.testing.assert_array_equal(image_to_gray('yuv422', 1, 4, 8, uyvy.tobytes()), y)
    m16 = np.array([[0x1234, 0xff00]], np.uint16)
    np.testing.assert_array_equal(image_to_gray('mono16', 1, 2, 4, m16.tobytes()),
                                  [[0x12, 0xff]])
    big = m16.astype('>u2')
    np.testing.assert_array_equal(image_to_gray('mono16', 1, 2, 4, big.tobytes(), 1),
                                  [[0x12, 0xff]])


def test_bad_buffers_are_refused():
    with pytest.raises(ValueError, match="encoding='jpeg'"):
        image_array('jpeg', 1, 1, 1, b'\0')
    with pytest.raises(ValueError, match='needs 12'):
        image_array('mono8', 3, 4, 4, bytes(11))
    with pytest.raises(ValueError, match='step=3'):
        image_array('bgr8', 1, 2, 3, bytes(6))
