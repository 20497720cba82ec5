"""Encoder faults of `PositionSensor`: rates, sizes, order, and the noise left unchanged."""

import math

import numpy as np
import pytest

from teleobs.plant import PositionSensor

Q = np.array([0.3, -1.2])


def _samples(sensor, n=20000, seed=0):
    rng, frng = np.random.default_rng(seed), np.random.default_rng(seed + 1)
    return np.array([sensor.measure(Q, rng, frng) for _ in range(n)])


def test_dropout_rate_and_whole_sample_missing():
    y = _samples(PositionSensor(1e-6, dropout=0.2))
    missing = np.isnan(y)
    assert np.array_equal(missing[:, 0], missing[:, 1])  # a sample is missing as a whole
    assert abs(missing[:, 0].mean() - 0.2) < 0.01


def test_outliers_are_exactly_scale_sigma_off_in_either_direction():
    sigma = 1e-3
    y = _samples(PositionSensor(sigma**2, outlier_probability=0.05, outlier_scale=100.0))
    off = np.abs(y - Q)
    glitch = off > 10 * sigma
    assert abs(glitch.mean() - 0.05) < 0.005
    np.testing.assert_allclose(off[glitch], 100 * sigma, rtol=1e-12)
    signs = np.sign((y - Q)[glitch])
    assert abs((signs > 0).mean() - 0.5) < 0.05


def test_resolution_rounds_to_the_nearest_step():
    res = 9.6e-5
    y = _samples(PositionSensor(1e-8, resolution=res), n=1000)
    steps = y / res
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.abs(y - Q).max() <= 0.5 * res + 6 * 1e-4


def test_noise_free_quantisation_is_exact():
    y = PositionSensor(resolution=0.1).measure(np.array([0.26, -0.26]), np.random.default_rng())
    np.testing.assert_allclose(y, [0.3, -0.3])


def test_faults_do_not_change_the_noise_sequence():
    clean = _samples(PositionSensor(1e-6), n=500)
    faulty = _samples(PositionSensor(1e-6, dropout=0.3), n=500)
    kept = ~np.isnan(faulty[:, 0])
    np.testing.assert_array_equal(faulty[kept], clean[kept])


def test_a_fault_free_sensor_draws_no_fault_numbers():
    frng = np.random.default_rng(7)
    PositionSensor(1e-6).measure(Q, np.random.default_rng(0), frng)
    assert frng.random() == np.random.default_rng(7).random()


def test_faults_need_their_generator():
    with pytest.raises(ValueError, match="fault generator"):
        PositionSensor(1e-6, dropout=0.1).measure(Q, np.random.default_rng(0))


def test_same_seeds_same_samples():
    a = _samples(PositionSensor(1e-6, 0.2, 0.01, 100.0, 9.6e-5), n=300)
    b = _samples(PositionSensor(1e-6, 0.2, 0.01, 100.0, 9.6e-5), n=300)
    np.testing.assert_array_equal(a, b)
    assert math.isnan(a[np.isnan(a[:, 0])][0, 1])
