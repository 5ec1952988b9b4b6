"""Cassie's IMU model: ideal passthrough, seeded noise with the stated statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gains_core.errors import InvalidConfiguration
from robots.cassie.imu import _I_ROW, IDEAL, VN100, Imu, ImuModel

DT = 0.0005


def _readings(imu: Imu, gyro: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """Readings (N, 6) for true inputs (N, 3) and (N, 3)."""
    out = np.empty((len(gyro), 6))
    for k in range(len(gyro)):
        g, a = imu.measure(gyro[k], accel[k])
        out[k, :3], out[k, 3:] = g, a
    return out


def _inputs(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    gyro = rng.normal(0.0, 1.0, (n, 3))
    accel = rng.normal(0.0, 3.0, (n, 3)) + [0.0, 0.0, 9.81]
    return gyro, accel


def test_ideal_returns_the_inputs():
    gyro, accel = _inputs(500)
    imu = Imu(IDEAL, DT, np.random.default_rng(0))
    assert all(np.array_equal(b, np.zeros(3)) for b in imu.bias)  # before any sample
    out = _readings(imu, gyro, accel)
    assert np.array_equal(out[:, :3], gyro) and np.array_equal(out[:, 3:], accel)
    assert all(np.array_equal(b, np.zeros(3)) for b in imu.bias)


def test_same_seed_same_readings_other_seed_other_readings():
    gyro, accel = _inputs(3000)
    a = _readings(Imu(VN100, DT, np.random.default_rng(3)), gyro, accel)
    b = _readings(Imu(VN100, DT, np.random.default_rng(3)), gyro, accel)
    c = _readings(Imu(VN100, DT, np.random.default_rng(4)), gyro, accel)
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)
    # a reset draws a new bias from the same generator: a new episode, new readings
    imu = Imu(VN100, DT, np.random.default_rng(3))
    first = _readings(imu, gyro, accel)
    imu.reset()
    assert not np.allclose(_readings(imu, gyro, accel), first)


def test_white_noise_has_the_density_of_the_model():
    # per tick: sigma = N sqrt(1 / dt); integrated over 1 s windows: N sqrt(1 s)
    m = ImuModel(gyro_noise_density=1e-3, accel_noise_density=2e-2)
    n = 200_000  # 100 s
    zero = np.zeros((n, 3))
    out = _readings(Imu(m, DT, np.random.default_rng(1)), zero, zero)
    per_tick = np.array([1e-3, 2e-2]).repeat(3) / math.sqrt(DT)
    assert np.allclose(out.std(axis=0) / per_tick, 1.0, atol=0.02)
    assert np.all(np.abs(out.mean(axis=0)) < 4 * per_tick / math.sqrt(n))
    windows = out.reshape(100, 2000, 6).sum(axis=1) * DT  # angle / velocity over 1 s
    ratio = windows.std(axis=0) / np.array([1e-3, 2e-2]).repeat(3)
    assert np.all((ratio > 0.75) & (ratio < 1.25))


def test_held_samples_keep_the_density():
    # at 800 Hz the noise per sample is larger, its integral over time the same
    m = ImuModel(gyro_noise_density=1e-3, rate=800.0)
    n = 200_000
    zero = np.zeros((n, 3))
    out = _readings(Imu(m, DT, np.random.default_rng(2)), zero, zero)[:, :3]
    new = np.flatnonzero(np.any(np.diff(out, axis=0) != 0, axis=1)) + 1
    assert abs(len(new) + 1 - 800 * n * DT) <= 1  # one new sample every 1.25 ms
    samples = out[np.concatenate([[0], new])]
    assert abs(samples.std() / (1e-3 * math.sqrt(800.0)) - 1.0) < 0.02
    windows = out.reshape(100, 2000, 3).sum(axis=1) * DT
    assert 0.75 < windows.std() / 1e-3 < 1.25


def test_sample_and_hold_at_the_output_rate():
    m = ImuModel(rate=800.0)
    t = np.arange(50) * DT
    ramp = np.stack([t, 2 * t, 3 * t], axis=1)
    out = _readings(Imu(m, DT, np.random.default_rng(0)), ramp, ramp)
    # sample n is taken at the first tick at or after n / 800 s and held until the next
    k_sample = np.ceil(np.arange(20) / 800.0 / DT - 1e-9).astype(int)
    held = np.searchsorted(k_sample, np.arange(50), side="right") - 1
    assert np.allclose(out[:, :3], ramp[k_sample[held]])
    assert np.allclose(out[:, 3:], ramp[k_sample[held]])


def test_bias_initial_spread_and_random_walk():
    m = ImuModel(gyro_bias_initial=0.01, accel_bias_initial=0.1)
    rng = np.random.default_rng(5)
    imu = Imu(m, DT, rng)
    biases = []
    for _ in range(2000):
        imu.reset()
        imu.measure(np.zeros(3), np.zeros(3))
        g, a = imu.bias
        biases.append(np.concatenate([g, a]))
    spread = np.std(biases, axis=0) / np.array([0.01, 0.1]).repeat(3)
    assert np.all((spread > 0.9) & (spread < 1.1))
    # without white noise or walk, the readings are the truth plus a constant bias
    gyro, accel = _inputs(100)
    imu.reset()
    out = _readings(imu, gyro, accel)
    g, a = imu.bias
    assert np.allclose(out[:, :3] - gyro, g) and np.allclose(out[:, 3:] - accel, a)
    # random walk: increments of std K sqrt(dt)
    walk = ImuModel(gyro_bias_walk=1e-3, accel_bias_walk=1e-2)
    imu = Imu(walk, DT, np.random.default_rng(6))
    path = []
    for _ in range(20_000):
        imu.measure(np.zeros(3), np.zeros(3))
        path.append(np.concatenate(imu.bias))
    steps = np.diff(np.array(path), axis=0).std(axis=0)
    assert np.allclose(steps / (np.array([1e-3, 1e-2]).repeat(3) * math.sqrt(DT)), 1, atol=0.03)


def test_saturation_at_the_range():
    m = ImuModel(gyro_range=1.0, accel_range=20.0)
    g, a = Imu(m, DT, np.random.default_rng(0)).measure(
        np.array([2.0, -3.0, 0.5]), np.array([0.0, -50.0, 30.0])
    )
    assert np.array_equal(g, [1.0, -1.0, 0.5]) and np.array_equal(a, [0.0, -20.0, 20.0])


def test_vn100_per_sample_noise_from_the_datasheet():
    # 0.0035 deg/s/sqrt(Hz) and 0.14 mg/sqrt(Hz) at 800 Hz
    assert VN100.rate == 800.0
    sigma_gyro = VN100.gyro_noise_density * math.sqrt(VN100.rate)
    sigma_accel = VN100.accel_noise_density * math.sqrt(VN100.rate)
    assert sigma_gyro == pytest.approx(math.radians(0.0035) * math.sqrt(800.0))
    assert sigma_accel == pytest.approx(0.14e-3 * 9.80665 * math.sqrt(800.0))
    assert VN100.gyro_bias_initial == pytest.approx(math.radians(10.0) / 3600.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"gyro_noise_density": -1.0},
        {"accel_bias_initial": float("nan")},
        {"rate": 0.0},
        {"gyro_range": -2.0},
        {"accel_noise_density": "0.1"},
    ],
)
def test_bad_model_is_refused(kwargs):
    with pytest.raises(InvalidConfiguration):
        ImuModel(**kwargs)


def test_bad_imu_arguments_are_refused():
    rng = np.random.default_rng(0)
    with pytest.raises(InvalidConfiguration, match="rate=None"):
        Imu(ImuModel(rate=4000.0), DT, rng)
    with pytest.raises(InvalidConfiguration, match="Generator"):
        Imu(VN100, DT, np.random.RandomState(0))
    with pytest.raises(InvalidConfiguration):
        Imu(VN100, 0.0, rng)
    with pytest.raises(InvalidConfiguration):
        Imu("vn100", DT, rng)


def test_a_reading_is_the_exact_value_plus_its_offset_clipped_and_keeps_nan():
    """A reading is the exact value plus the drawn offset (white noise and bias), then the
    range; a NaN (a diverging plant) stays NaN instead of being clipped into the range."""
    model = ImuModel(gyro_noise_density=1e-3, accel_noise_density=1e-2, rate=None,
                     gyro_range=2.0, accel_range=20.0)  # fmt: skip
    imu = Imu(model, 0.0005, np.random.default_rng(5))
    rng = np.random.default_rng(6)
    for _ in range(50):
        g, a = rng.normal(0.0, 3.0, 3), rng.normal(0.0, 30.0, 3)
        gm, am = imu.measure(g, a)
        off = imu._offsets[imu._ints[_I_ROW] - 1]  # the row this reading used
        expect = np.minimum(np.maximum(np.r_[g, a] + off, imu._lo), imu._hi)
        assert np.array_equal(np.r_[gm, am], expect)
    gm, _ = imu.measure(np.array([np.nan, 0.0, 0.0]), np.zeros(3))
    assert math.isnan(gm[0]) and abs(gm[1]) <= 2.0
