"""Simulated sensors: rates, noise statistics, dropouts, latency, bias, reproducibility."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.errors import ArgumentError
from gnc.sim.sensors import Imu, Mocap, specific_force

DT = 0.005


def _run_mocap(m: Mocap, T: float = 20.0):
    out = []
    for k in range(round(T / DT) + 1):
        t = k * DT
        eta = np.array([0.1 * t, 0.0, 0.5])
        out += [(t, s) for s in m(t, eta)]
    return out


def test_mocap_rate_noise_and_reproducible():
    sig = np.array([0.002, 0.003, 0.0035])
    a = _run_mocap(Mocap(sig, rng=np.random.default_rng(3), rate_hz=50.0))
    b = _run_mocap(Mocap(sig, rng=np.random.default_rng(3), rate_hz=50.0))
    assert len(a) == 20 * 50 + 1
    for (_, sa), (_, sb) in zip(a, b, strict=True):
        np.testing.assert_array_equal(sa.z, sb.z)
    err = np.array([s.z - [0.1 * s.t_sample, 0.0, 0.5] for _, s in a])
    np.testing.assert_allclose(err.std(axis=0), sig, rtol=0.1)
    np.testing.assert_allclose(np.diff([s.t_sample for _, s in a]), 0.02, atol=1e-12)


def test_mocap_latency_and_dropouts():
    m = Mocap([0.0, 0.0, 0.0], rng=np.random.default_rng(1), rate_hz=50.0, latency_s=0.03)
    got = _run_mocap(m, 2.0)
    for t_call, s in got:
        assert s.t == pytest.approx(s.t_sample + 0.03)
        assert t_call >= s.t - 1e-12 and t_call - s.t < DT + 1e-12
        np.testing.assert_allclose(s.z[0], 0.1 * s.t_sample, atol=1e-12)  # sampled when true
    md = Mocap(
        [0.001] * 3,
        rng=np.random.default_rng(2),
        rate_hz=50.0,
        dropout_rate=0.02,
        dropout_mean_s=0.5,
    )
    got = _run_mocap(md, 200.0)
    frac = md.n_dropped / (200 * 50 + 1)
    # stationary dropout fraction p L / (1 + p L) with L = 25 samples
    assert frac == pytest.approx(0.02 * 25 / (1 + 0.02 * 25), rel=0.25)
    gaps = np.diff([s.t_sample for _, s in got])
    assert gaps.max() > 0.5  # bursts, not isolated losses
    assert len(got) + md.n_dropped == 200 * 50 + 1


def test_imu_noise_and_bias():
    rate = 100.0
    imu = Imu(
        rng=np.random.default_rng(4),
        rate_hz=rate,
        gyro_density=1e-3,
        accel_density=1e-2,
        gyro_bias0=[0.01, 0.0, -0.02],
        accel_bias0=[0.1, 0.0, 0.0],
    )
    w, f = [], []
    for k in range(int(100.0 / DT)):
        for s in imu(k * DT, np.zeros(3), np.array([0.0, 0.0, -9.81])):
            w.append(s.omega)
            f.append(s.f)
    w, f = np.array(w), np.array(f)
    assert len(w) == 100 * 100
    np.testing.assert_allclose(w.mean(0), [0.01, 0.0, -0.02], atol=3e-4)
    np.testing.assert_allclose(f.mean(0), [0.1, 0.0, -9.81], atol=3e-3)
    np.testing.assert_allclose(w.std(0), 1e-3 * np.sqrt(rate), rtol=0.05)
    np.testing.assert_allclose(f.std(0), 1e-2 * np.sqrt(rate), rtol=0.05)


def test_specific_force_closed_forms():
    # at rest, level: the accelerometer reads -g along body z (z down)
    np.testing.assert_allclose(
        specific_force(np.zeros(6), np.zeros(6), np.zeros(6), g=9.81), [0, 0, -9.81]
    )
    # rolled 90 deg: gravity along body y
    eta = np.array([0, 0, 0, np.pi / 2, 0, 0])
    np.testing.assert_allclose(
        specific_force(eta, np.zeros(6), np.zeros(6), g=9.81), [0, -9.81, 0], atol=1e-12
    )
    # steady turn: centripetal acceleration r u along +y
    nu3 = np.array([0.5, 0.0, 0.2])
    np.testing.assert_allclose(specific_force(np.zeros(3), nu3, np.zeros(3)), [0.0, 0.1])


def test_bad_arguments():
    with pytest.raises(ArgumentError, match="Generator"):
        Mocap([0.1, 0.1, 0.1], rng=np.random.RandomState(0))  # type: ignore[arg-type]
    with pytest.raises(ArgumentError):
        Mocap([0.1, 0.1], rng=np.random.default_rng())
    with pytest.raises(ArgumentError):
        Mocap([0.1] * 3, rng=np.random.default_rng(), dropout_rate=1.0)
