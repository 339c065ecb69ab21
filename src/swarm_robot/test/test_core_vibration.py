"""Vibration detector: high-pass recurrence, frequency response, RMS, streaming == batch."""

import cmath
import math

from hypothesis import given, settings
from hypothesis import strategies as hst
import numpy as np
import pytest
from scipy.signal import freqz

from swarm_robot.core.params import SensingParams
from swarm_robot.core.vibration import (
    highpass,
    magnitude,
    observation,
    rms_energy,
    StreamingDetector,
)

S = SensingParams()
FS = 350.0


def recurrence(x, a1=0.2, a2=0.6, a3=-0.6):
    """The paper's filter written out: y_i = a1 y_{i-1} + a2 x_i + a3 x_{i-1}."""
    y, y_prev, x_prev = [], 0.0, x[0]
    for xi in x:
        yi = a1 * y_prev + a2 * xi + a3 * x_prev
        y.append(yi)
        y_prev, x_prev = yi, xi
    return np.array(y)


def gain(f_hz, a1=0.2, a2=0.6, a3=-0.6):
    """|H(e^{j w})| of H(z) = (a2 + a3 z^-1) / (1 - a1 z^-1), w = 2 pi f / fs."""
    z1 = cmath.exp(-2j * math.pi * f_hz / FS)
    return abs((a2 + a3 * z1) / (1 - a1 * z1))


def test_highpass_is_the_recurrence():
    x = np.random.default_rng(0).normal(9.81, 0.5, size=(3, 175))
    y = highpass(x)
    for row in range(3):
        np.testing.assert_allclose(y[row], recurrence(x[row]), rtol=1e-12, atol=1e-12)
    y2 = highpass(x[0], 0.5, 1.0, -0.3)
    np.testing.assert_allclose(y2, recurrence(x[0], 0.5, 1.0, -0.3), rtol=1e-12, atol=1e-12)


def test_gain_formula_agrees_with_freqz():
    f = np.array([5.0, 40.0, 100.0, 170.0])
    _, h = freqz([0.6, -0.6], [1.0, -0.2], worN=2 * np.pi * f / FS)
    np.testing.assert_allclose(np.abs(h), [gain(x) for x in f], rtol=1e-12)


@pytest.mark.parametrize('f_hz', [2.0, 10.0, 20.0, 40.0, 50.0, 70.0, 100.0, 140.0, 170.0])
@pytest.mark.parametrize('phase', [0.0, 1.0, 2.5])
def test_rms_gain_of_a_sinusoid(f_hz, phase):
    """E of gravity + A sin(2 pi F t) over the 0.5 s window is |H| A / sqrt(2) within 1 %."""
    i = np.arange(S.window_n)
    amp = 0.8
    a = 9.81 + amp * np.sin(2 * math.pi * f_hz * i / FS + phase)
    e = rms_energy(a, S)
    assert e == pytest.approx(gain(f_hz) * amp / math.sqrt(2), rel=0.01)


def test_constant_input_gives_zero():
    for g in (0.0, 9.81, -3.0, 1234.5):
        a = np.full((2, S.window_n), g)
        assert (highpass(a) == 0).all()
        assert (rms_energy(a, S) == 0).all()
    # gravity plus a tiny vibration: E tends to 0 with the vibration
    i = np.arange(S.window_n)
    es = [rms_energy(9.81 + eps * np.sin(2 * math.pi * 100 * i / FS), S) for eps in
          (1e-1, 1e-3, 1e-6)]
    assert es[0] > es[1] > es[2] and es[2] < 1e-6


def test_magnitude_and_threshold():
    assert magnitude(3.0, 4.0, 12.0) == 13.0
    np.testing.assert_array_equal(magnitude([1, 0], [0, 0], [0, -2]), [1.0, 2.0])
    obs = observation(np.array([1.54, 1.55, 1.56]), 1.55)
    assert obs.dtype == np.int8 and obs.tolist() == [0, 0, 1]    # E > theta_E, strictly


def test_rms_energy_leading_axes():
    x = np.random.default_rng(1).normal(size=(2, 3, 175))
    e = rms_energy(x, S)
    assert e.shape == (2, 3)
    assert e[1, 2] == pytest.approx(math.sqrt(np.mean(recurrence(x[1, 2]) ** 2)), rel=1e-12)


def batch_windows(x, w):
    """Energies of consecutive whole windows of every row, (n_windows, rows)."""
    k = x.shape[1] // w
    return np.array([rms_energy(x[:, j * w:(j + 1) * w], S) for j in range(k)]).reshape(
        k, x.shape[0])


@settings(max_examples=40, deadline=None)
@given(hst.lists(hst.integers(1, 400), min_size=1, max_size=12))
def test_streaming_equals_batch_bit_for_bit(chunks):
    x = np.random.default_rng(len(chunks)).normal(9.81, 1.0, size=(4, sum(chunks)))
    d = StreamingDetector(4, S)
    got = []
    pos = 0
    for c in chunks:
        res = d.feed(np.arange(4), x[:, pos:pos + c])
        pos += c
        # windows complete in order; all rows are in step here
        got.extend(res.energy.reshape(-1, 4))
        assert (np.diff(res.rows.reshape(-1, 4), axis=1) > 0).all()
    expected = batch_windows(x, S.window_n)
    assert len(got) == expected.shape[0]
    if got:
        np.testing.assert_array_equal(np.array(got), expected)
    assert (d.count == sum(chunks) % S.window_n).all()


def test_streaming_rows_at_different_positions():
    rng = np.random.default_rng(5)
    x = rng.normal(9.81, 1.0, size=(3, 700))
    d = StreamingDetector(3, S)
    d.feed([0], x[:1, :50])                 # row 0 is 50 samples ahead of its window
    d.reset([0])                            # ... and drops them: a window starts afresh
    d.feed([1], x[1:2, :100])
    res = d.feed([0, 1, 2], np.stack([x[0, :200], x[1, 100:300], x[2, :200]]))
    # row 1 completes its first window after 75 more samples, the others after 175
    assert res.rows.tolist() == [1, 0, 2]
    assert res.energy[0] == rms_energy(x[1, :175], S)
    assert res.energy[1] == rms_energy(x[0, :175], S)
    assert res.energy[2] == rms_energy(x[2, :175], S)
    res = d.feed([1], x[1:2, 300:350])      # 175 .. 350 of row 1 complete
    assert res.rows.tolist() == [1] and res.energy[0] == rms_energy(x[1, 175:350], S)
    assert d.n_windows.tolist() == [1, 2, 1]


def test_streaming_chunk_longer_than_several_windows():
    x = np.random.default_rng(2).normal(size=(1, 175 * 3 + 10))
    d = StreamingDetector(1, S)
    res = d.feed([0], x)
    np.testing.assert_array_equal(res.energy, batch_windows(x, 175)[:, 0])
    assert res.rows.tolist() == [0, 0, 0]


def test_window_length_from_params():
    assert S.window_n == 175
    assert SensingParams(window_s=0.2, rate_hz=100.0).window_n == 20
