"""Tests of swarm_sim.core.sensors (ideal, gamma, accelerometer; raw stream)."""


import numpy as np
import pytest
from scipy import stats

from swarm_analysis.core.data import real_calibration_dir
from swarm_robot.core.params import SensingParams
from swarm_robot.core.rng import Streams
from swarm_robot.core.vibration import magnitude, rms_energy
from swarm_sim.core import sensors
from swarm_sim.core.sensors import (
    AccelModelParams,
    AccelStream,
    GammaSensorParams,
    make_sensor,
    SENSOR_MODELS,
    tile_of,
)

DATA = real_calibration_dir()

# the real arena's world.txt, written out by hand as [row, col] (row 0 at the largest y)
WORLD = np.array([[0, 1, 0, 1, 0],
                  [1, 0, 0, 1, 0],
                  [1, 0, 1, 0, 1],
                  [0, 1, 1, 0, 1],
                  [1, 0, 0, 1, 0]], dtype=bool)


def hp_gain(f_hz, rate_hz=350.0, a1=0.2, a2=0.6, a3=-0.6):
    """|H(e^jw)| of the contract's high-pass, closed form."""
    z = np.exp(1j * 2 * np.pi * f_hz / rate_hz)
    return abs((a2 + a3 / z) / (1 - a1 / z))


def clean(**kw):
    """Accelerometer constants without randomness unless asked for."""
    base = dict(vib_amp_mps2=3.0, vib_sigma_log=0.0, bg_amp_mps2=0.0, bg_sigma_log=0.0,
                pos_sigma_m=0.0, noise_mps2=0.0, horizontal_ratio=0.0, lsb_mps2=0.0)
    base.update(kw)
    return AccelModelParams(**base)


def test_registry_names_and_unknown():
    assert set(SENSOR_MODELS) == {'ideal', 'gamma', 'accelerometer'}
    assert make_sensor('ideal').name == 'ideal'
    with pytest.raises(ValueError, match="'camera' is unknown.*accelerometer"):
        make_sensor('camera')


def test_tile_of_world_convention():
    col, row = tile_of([0.05, 0.95, 0.2, 0.999, 1.0, 0.39], [0.05, 0.95, 0.8, 0.0, 1.0, 0.41])
    assert col.tolist() == [0, 4, 1, 4, 4, 1]
    assert row.tolist() == [4, 0, 0, 4, 0, 2]


def test_ideal_matches_hand_lookup_and_layouts():
    xy = np.array([[0.3, 0.9], [0.1, 0.9], [0.1, 0.1], [0.9, 0.5], [0.5, 0.5]])
    # tiles: (1,0) vib, (0,0) still, (0,4) vib, (4,2) vib, (2,2) vib
    expected = [1, 0, 1, 1, 1]
    s = Streams.from_seed(1, 5)
    m = make_sensor('ideal')
    obs, e = m.observe(xy, np.zeros(5), WORLD, None, s, np.arange(5))
    assert obs.dtype == np.int8 and obs.tolist() == expected
    assert np.all(np.isnan(e))
    obs2, _ = m.observe(xy, np.zeros(5), WORLD.ravel(), None, s, np.ones(5, dtype=bool))
    assert obs2.tolist() == expected
    # two trials: trial 1 is the negative; rows 0..4 alternate trials
    pats = np.stack([WORLD, ~WORLD])
    trial_of_row = np.array([0, 1, 0, 1, 0])
    obs3, _ = m.observe(xy, np.zeros(5), pats, trial_of_row, s, np.arange(5))
    assert obs3.tolist() == [1, 1, 1, 0, 1]
    # trial_of_row over all stream rows, selecting rows 3 and 1
    s8 = Streams.from_seed(1, 8)
    tor = np.array([0, 0, 0, 1, 1, 1, 0, 0])
    obs4, _ = m.observe(xy[[3, 0]], np.zeros(2), pats, tor, s8, np.array([3, 1]))
    # row 3: trial 1 (negative) at (4, 2) -> still; row 1: trial 0 at (1, 0) -> vibrating
    assert obs4.tolist() == [0, 1]


def test_ideal_draws_nothing():
    s, ref = Streams.from_seed(5, 3), Streams.from_seed(5, 3)
    make_sensor('ideal').observe(np.full((3, 2), 0.5), np.zeros(3), WORLD, None, s,
                                 np.arange(3))
    assert np.array_equal(s.uniform(), ref.uniform())


def test_bad_inputs_raise():
    m = make_sensor('ideal')
    s = Streams.from_seed(0, 2)
    with pytest.raises(ValueError, match='patterns of shape'):
        m.observe(np.zeros((2, 2)), np.zeros(2), np.zeros((4, 4), bool), None, s, [0, 1])
    with pytest.raises(ValueError, match='trial_of_row is None'):
        m.observe(np.zeros((2, 2)), np.zeros(2), np.stack([WORLD, WORLD]), None, s, [0, 1])
    with pytest.raises(ValueError, match='one entry per row'):
        m.observe(np.zeros((3, 2)), np.zeros(3), WORLD, None, s, [0, 1])


def test_gamma_matches_scipy_distribution():
    k = 4000
    p = GammaSensorParams()
    s = Streams.from_seed(11, k)
    m = make_sensor('gamma')
    xy = np.tile([[0.1, 0.9]], (k, 1))  # still tile (0, 0)
    obs, e = m.observe(xy, np.zeros(k), WORLD, None, s, np.arange(k))
    ref = stats.gamma(p.shape_still, loc=p.loc_still, scale=p.scale_still)
    assert stats.kstest(e, ref.cdf).pvalue > 1e-3
    # false-positive rate vs the closed form, 4 binomial sigmas
    q = ref.sf(1.33)
    assert abs(obs.mean() - q) < 4 * np.sqrt(q * (1 - q) / k)
    xy = np.tile([[0.3, 0.9]], (k, 1))  # vibrating tile (1, 0)
    obs, e = m.observe(xy, np.zeros(k), WORLD, None, s, np.arange(k))
    ref = stats.gamma(p.shape_vib, loc=p.loc_vib, scale=p.scale_vib)
    assert stats.kstest(e, ref.cdf).pvalue > 1e-3
    q = ref.sf(1.33)
    assert abs(obs.mean() - q) < 4 * np.sqrt(q * (1 - q) / k)


def test_accel_sinusoid_energy_closed_form():
    """No noise, fixed amplitude: E = A |H(f_alias)| / sqrt(2) within the window's ripple."""
    p = clean()
    sensing = SensingParams()
    m = make_sensor('accelerometer', params=p, sensing=sensing)
    k = 50
    s = Streams.from_seed(3, k)
    obs, e = m.observe(np.tile([[0.3, 0.9]], (k, 1)), np.zeros(k), WORLD, None, s,
                       np.arange(k))
    expected = 3.0 * hp_gain(200.0) / np.sqrt(2)  # 200 Hz aliases to 150 Hz: same |H|
    np.testing.assert_allclose(e, expected, rtol=0.03)
    assert np.all(obs == 1)
    # a still tile with background only
    p = clean(vib_amp_mps2=0.0, bg_amp_mps2=1.0, motor_hz=60.0)
    m = make_sensor('accelerometer', params=p)
    _, e = m.observe(np.tile([[0.1, 0.9]], (k, 1)), np.zeros(k), WORLD, None, s, np.arange(k))
    np.testing.assert_allclose(e, hp_gain(60.0) / np.sqrt(2), rtol=0.03)


def test_accel_noise_floor_closed_form():
    """White noise sigma on each axis: E^2 ~ sigma^2 * sum h_k^2 = 0.6 sigma^2 (impulse resp.)."""
    sigma = 0.5
    p = clean(vib_amp_mps2=0.0, noise_mps2=sigma)
    k = 400
    s = Streams.from_seed(4, k)
    _, e = make_sensor('accelerometer', params=p).observe(
        np.tile([[0.1, 0.9]], (k, 1)), np.zeros(k), WORLD, None, s, np.arange(k))
    h2 = 0.6 ** 2 + (0.2 * 0.6 - 0.6) ** 2 / (1 - 0.2 ** 2)
    # magnitude adds (nx^2 + ny^2) / (2 g) on top of nz: a < 1 % effect here
    assert abs(np.mean(e ** 2) / (sigma ** 2 * h2) - 1) < 0.03


def test_accel_contacts_make_edges_ambiguous_and_use_heading():
    p = clean()
    m = make_sensor('accelerometer', params=p)
    s = Streams.from_seed(6, 3)
    full = 3.0 * hp_gain(200.0) / np.sqrt(2)
    # robot centred on the edge x = 0.2 between still (0, 0) and vibrating (1, 0)
    xy = np.array([[0.2, 0.9], [0.214, 0.9], [0.214, 0.9]])
    heading = np.array([0.0, 0.0, np.pi / 2])
    _, e = m.observe(xy, heading, WORLD, None, s, np.arange(3))
    # contacts at x +- 0.0165 (heading 0) or +- 0.0125 (heading pi/2)
    np.testing.assert_allclose(e / full, [0.5, 0.5, 1.0], rtol=0.03)


def test_accel_rows_independent_of_batch():
    p = sensors.load_accel_params()
    m = make_sensor('accelerometer', params=p)
    xy = np.array([[0.3, 0.9], [0.2, 0.5], [0.7, 0.1], [0.55, 0.62]])
    hd = np.array([0.1, 1.0, -2.0, 3.0])
    _, e_all = m.observe(xy, hd, WORLD, None, Streams.from_seed(9, 4), np.arange(4))
    for i in range(4):
        _, e_i = m.observe(xy[[i]], hd[[i]], WORLD, None, Streams.from_seed(9, 4), [i])
        assert e_i[0] == e_all[i]
    _, e_again = m.observe(xy, hd, WORLD, None, Streams.from_seed(9, 4), np.arange(4))
    assert np.array_equal(e_all, e_again)


def test_observe_energy_is_core_filter_of_raw_window():
    p = sensors.load_accel_params()
    sensing = SensingParams()
    xy = np.array([[0.3, 0.9], [0.21, 0.5]])
    hd = np.array([0.3, 2.0])
    ax, ay, az = sensors.synth_window(xy, hd, WORLD, None, Streams.from_seed(2, 2), [0, 1],
                                      p, sensing)
    assert ax.shape == (2, 175)
    obs, e = make_sensor('accelerometer', params=p, sensing=sensing).observe(
        xy, hd, WORLD, None, Streams.from_seed(2, 2), [0, 1])
    # the IMU's float32 samples, through the robot's own detector
    f4 = np.float32
    np.testing.assert_array_equal(
        e, rms_energy(magnitude(ax.astype(f4), ay.astype(f4), az.astype(f4)), sensing))
    np.testing.assert_allclose(e, rms_energy(magnitude(ax, ay, az), sensing), rtol=1e-5)
    np.testing.assert_array_equal(obs, (e > sensing.theta_e).astype(np.int8))
    # the robot's threshold, not the model's
    obs_hi, e_hi = make_sensor('accelerometer', params=p, sensing=sensing).observe(
        xy, hd, WORLD, None, Streams.from_seed(2, 2), [0, 1], theta_e=1e3)
    np.testing.assert_array_equal(e_hi, e)
    assert obs_hi.tolist() == [0, 0]


def test_fitted_model_separates_and_is_ambiguous_at_edges():
    m = make_sensor('accelerometer')  # the fitted constants
    k = 600
    s = Streams.from_seed(8, 3 * k)
    xy = np.concatenate([np.tile([[0.3, 0.9]], (k, 1)),   # deep in vibrating (1, 0)
                         np.tile([[0.1, 0.9]], (k, 1)),   # deep in still (0, 0)
                         np.tile([[0.2, 0.9]], (k, 1))])  # on their common edge
    hd = s.uniform_range(-np.pi, np.pi)
    obs, _ = m.observe(xy, hd, WORLD, None, s, np.arange(3 * k))
    deep_vib, deep_still, edge = obs[:k].mean(), obs[k:2 * k].mean(), obs[2 * k:].mean()
    assert deep_vib > 0.75 and deep_still < 0.1
    assert 0.2 < edge < 0.7


def test_fitted_model_close_to_real_energies():
    """KS of simulated vs real energies per tile type, at the real sample positions."""
    import pandas as pd
    e_r, xy_r = [], []
    for name in ('CAL_1', 'CAL_2'):
        df = pd.read_csv(DATA / f'{name}.csv', na_values=['None'])
        df = df[df['Energy'].notna()]
        e_r.append(df['Energy'].to_numpy())
        xy_r.append(df[['X Meter', 'Y Meter']].to_numpy())
    e_r, xy_r = np.concatenate(e_r), np.concatenate(xy_r)
    col = np.clip(np.floor(xy_r[:, 0] / 0.2), 0, 4).astype(int)
    row = 4 - np.clip(np.floor(xy_r[:, 1] / 0.2), 0, 4).astype(int)
    vib = WORLD[row, col]
    reps = 3
    k = len(e_r) * reps
    s = Streams.from_seed(21, k)
    _, e_s = make_sensor('accelerometer').observe(np.tile(xy_r, (reps, 1)),
                                                  s.uniform_range(-np.pi, np.pi), WORLD, None,
                                                  s, np.arange(k))
    vib_s = np.tile(vib, reps)
    ks_vib = stats.ks_2samp(e_s[vib_s], e_r[vib]).statistic
    ks_still = stats.ks_2samp(e_s[~vib_s], e_r[~vib]).statistic
    # docs/sensor-model.md reports ~0.07 and ~0.02; the gamma model gives 0.13 and 0.06
    assert ks_vib < 0.10
    assert ks_still < 0.05


def test_accel_stream_chunks_are_continuous():
    p = sensors.load_accel_params()
    xy = np.array([[0.3, 0.9], [0.1, 0.1]])
    hd = np.zeros(2)
    a = AccelStream(2, p)
    whole = a.samples(xy, hd, WORLD, None, Streams.from_seed(1, 2), [0, 1], 0.0, 20)
    b = AccelStream(2, p)
    s = Streams.from_seed(1, 2)
    first = b.samples(xy, hd, WORLD, None, s, [0, 1], 0.0, 10)
    second = b.samples(xy, hd, WORLD, None, s, [0, 1], 10 / 350.0, 10)
    for w, f, g in zip(whole, first, second):
        np.testing.assert_allclose(w, np.concatenate([f, g], axis=1), rtol=0, atol=1e-12)
    # gravity on z, in m/s^2
    assert abs(whole[2].mean() - 9.80665) < 0.5


def test_accel_stream_redraws_gains_at_each_rest():
    p = clean(vib_sigma_log=0.5)
    a = AccelStream(1, p)
    s = Streams.from_seed(3, 1)
    xy, hd = np.array([[0.3, 0.9]]), np.zeros(1)
    sensing = SensingParams()

    def energy(moving, t0):
        ax, ay, az = a.samples(xy, hd, WORLD, None, s, [0], t0, 175, moving=moving)
        return rms_energy(magnitude(ax, ay, az), sensing)[0]

    e1 = energy(False, 0.0)
    e2 = energy(False, 0.5)  # still at rest: same gain
    energy(True, 1.0)
    e3 = energy(False, 1.5)  # a new rest: new gain
    assert abs(e2 / e1 - 1) < 0.03
    assert abs(e3 / e1 - 1) > 0.03


def test_params_validation_and_yaml(tmp_path):
    with pytest.raises(ValueError, match=r'pos_sigma_m=-0.1 is out of range: must be in'):
        AccelModelParams(pos_sigma_m=-0.1)
    with pytest.raises(ValueError, match='theta_e=-1'):
        GammaSensorParams(theta_e=-1)
    with pytest.raises(ValueError, match=r"unknown accelerometer model key\(s\) \['foo'\]"):
        AccelModelParams.from_dict({'foo': 1})
    f = tmp_path / 'm.yaml'
    f.write_text('params:\n  vib_amp_mps2: 2.5\n  noise_mps2: 0.1\n')
    p = sensors.load_accel_params(f)
    assert p.vib_amp_mps2 == 2.5 and p.noise_mps2 == 0.1
    assert p.motor_hz == AccelModelParams().motor_hz
    shipped = sensors.load_accel_params()
    assert shipped != AccelModelParams() or not sensors.ACCEL_MODEL_YAML.exists()
