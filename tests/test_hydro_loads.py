"""Wave loads: Newman O(N) against the O(N^2) double sum, closed forms (one component, the
envelope of the elevation), invariances, interpolation limits, CasADi/C against NumPy."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gnc.errors import ArgumentError
from gnc.hydro.database import HydroDatabase
from gnc.hydro.loads import (
    drift_double_sum,
    wave_load,
    wave_load_function,
    wave_load_model,
    wave_load_sx,
)
from gnc.hydro.seastate import WaveComponents, elevation

G = 9.81


def synthetic_db(nw: int = 20, nh: int = 24, seed: int = 0) -> HydroDatabase:
    """Smooth synthetic data on a full heading circle, drift of both signs."""
    rng = np.random.default_rng(seed)
    omega = np.linspace(1.0, 12.0, nw)
    heading = np.arange(nh) * 2 * np.pi / nh
    W, H = np.meshgrid(omega, heading, indexing="ij")
    X = np.zeros((nw, nh, 6), complex)
    D = np.zeros((nw, nh, 6))
    for i in range(6):
        c = rng.normal(size=3)
        X[..., i] = (c[0] + c[1] * np.cos(H + i) + 1j * c[2] * np.sin(2 * H)) * np.exp(
            -0.1 * W + 0.3j * W
        ) * 100.0
        D[..., i] = 50.0 * (np.cos(H + i) + 0.3 * c[0]) * W / (1.0 + 0.1 * W**2)
    A = np.tile(np.eye(6), (nw, 1, 1))
    return HydroDatabase(
        vessel="synth", source="synthetic", omega=omega, heading=heading, A=A, B=A,
        A_inf=np.eye(6), C=np.eye(6), force_rao=X, motion_rao=X / 100.0, drift=D,
    )


def components(n: int, seed: int = 1, *, spread: bool = True, wmin=1.5, wmax=11.0):
    rng = np.random.default_rng(seed)
    w = np.sort(rng.uniform(wmin, wmax, n))
    chi = rng.uniform(-np.pi, np.pi, n) if spread else np.full(n, 0.3)
    return WaveComponents(
        amplitude=rng.uniform(0.001, 0.02, n), omega=w, phase=rng.uniform(0, 2 * np.pi, n),
        direction=chi, k=w**2 / G,
    )


@pytest.mark.parametrize("qtf", ["newman", "geometric"])
def test_newman_o_n_equals_double_sum(qtf):
    db = synthetic_db()
    waves = components(60)
    m = wave_load_model(db, waves, qtf=qtf)
    eta = np.array([0.8, -1.3, 0.0, 0.0, 0.0, 0.7])
    _, _, D = m._tables_at(eta[5])  # drift of each component at its relative heading
    assert (D < 0).any() and (D > 0).any()
    along = eta[0] * np.cos(waves.direction) + eta[1] * np.sin(waves.direction)
    theta0 = waves.phase - waves.k * along
    for t in (0.0, 7.3, 123.4):
        out = m.evaluate(t, eta)
        for i in range(6):
            ref = drift_double_sum(waves.amplitude, waves.omega, theta0, D[:, i], t, qtf=qtf)
            scale = np.sum(waves.amplitude**2 * np.abs(D[:, i]))
            assert abs(out["tau_mean"][i] + out["tau_sv"][i] - ref) <= 1e-10 * scale
            assert out["tau_mean"][i] == pytest.approx(waves.amplitude**2 @ D[:, i], rel=1e-12)


def test_single_component_closed_form():
    """One component, relative heading on the grid, frequency on the grid: the load is
    a Re(X e^{i theta}) with the database's X, theta = w t - k x' + phi; no slow drift."""
    db = synthetic_db()
    j_w, j_h, psi = 7, 5, 0.4
    w = db.omega[j_w]
    chi = psi + db.heading[j_h]
    waves = WaveComponents(amplitude=[0.02], omega=[w], phase=[0.3], direction=[chi], k=[w**2 / G])
    eta = np.array([1.5, -0.5, 0.0, 0.0, 0.0, psi])
    for interpolation in ("polar", "complex"):
        m = wave_load_model(db, waves, interpolation=interpolation)
        for t in (0.0, 0.37, 2.0):
            theta = w * t - w**2 / G * (1.5 * np.cos(chi) - 0.5 * np.sin(chi)) + 0.3
            out = m.evaluate(t, eta)
            ref = 0.02 * np.real(db.force_rao[j_w, j_h] * np.exp(1j * theta))
            np.testing.assert_allclose(out["tau_wf"], ref, rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(out["tau_mean"], 0.02**2 * db.drift[j_w, j_h], rtol=1e-12)
            np.testing.assert_allclose(out["tau_sv"], 0.0, atol=1e-15)


def test_slow_drift_follows_the_envelope_of_the_elevation():
    """With a constant drift coefficient D the Newman load is D times the squared envelope of
    the elevation at the vessel, the envelope taken by scipy's Hilbert transform of the
    elevation series (gnc.hydro.seastate.elevation) of a periodic record."""
    from scipy.signal import hilbert

    nw, nh = 10, 12
    base = synthetic_db(nw=nw, nh=nh)
    D0 = 37.0
    db = dataclasses.replace(base, drift=np.full((nw, nh, 6), D0))
    T = 200.0
    rng = np.random.default_rng(4)
    m_k = np.sort(rng.choice(np.arange(80, 300), 40, replace=False))
    w = 2 * np.pi * m_k / T  # periodic over T: the FFT Hilbert transform is exact
    waves = WaveComponents(amplitude=rng.uniform(0.001, 0.01, 40), omega=w,
                           phase=rng.uniform(0, 2 * np.pi, 40), direction=np.full(40, 1.0),
                           k=w**2 / G)
    x, y = 2.0, -3.0
    ts = np.arange(4096) * T / 4096
    zeta = elevation(waves, ts, x, y)
    env2 = np.abs(hilbert(zeta)) ** 2
    m = wave_load_model(db, waves)
    eta = np.array([x, y, 0.0, 0.0, 0.0, 0.2])
    second = np.array([(lambda o: o["tau_mean"][0] + o["tau_sv"][0])(m.evaluate(t, eta))
                       for t in ts[::64]])
    np.testing.assert_allclose(second, D0 * env2[::64], rtol=1e-9, atol=1e-12)
    # and the time average of the slowly varying part over the period is zero
    sv = np.array([m.evaluate(t, eta)["tau_sv"][0] for t in ts[::8]])
    assert abs(sv.mean()) < 1e-9 * np.abs(sv).max()


def test_invariances():
    """Turning sea and vessel together leaves the body load unchanged; moving the vessel one
    wavelength along a long-crested sea too, half a wavelength flips the first-order load."""
    db = synthetic_db()
    w0 = 4.0
    lam = 2 * np.pi * G / w0**2
    waves = WaveComponents(amplitude=[0.01], omega=[w0], phase=[0.1], direction=[0.5],
                           k=[w0**2 / G])
    turned = dataclasses.replace(waves, direction=waves.direction + 0.9)
    eta = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.2])
    for t in (0.0, 1.1):
        a = wave_load(db, waves, t, eta)
        yaw = np.array([0, 0, 0, 0, 0, 1.0])
        np.testing.assert_allclose(wave_load(db, turned, t, eta + 0.9 * yaw), a,
                                   rtol=1e-12, atol=1e-12)
        along = np.array([np.cos(0.5), np.sin(0.5), 0, 0, 0, 0])
        np.testing.assert_allclose(wave_load(db, waves, t, eta + lam * along), a, rtol=1e-9)
        half = wave_load(db, waves, t, eta + 0.5 * lam * along, mean_drift=False,
                         slow_drift=False)
        np.testing.assert_allclose(half, -wave_load(db, waves, t, eta, mean_drift=False,
                                                    slow_drift=False), rtol=1e-9, atol=1e-12)
        # the heading wraps: psi and psi + 2 pi give the same load
        np.testing.assert_allclose(wave_load(db, waves, t, eta + 2 * np.pi * yaw),
                                   a, rtol=1e-12, atol=1e-12)


def test_frequency_limits():
    """Above the grid the first-order load is zero and the drift constant; below the grid the
    drift falls linearly to zero at w = 0."""
    db = synthetic_db()
    w = np.array([0.5, 20.0])
    waves = WaveComponents(amplitude=[0.01, 0.01], omega=w, phase=[0.0, 0.0],
                           direction=[0.0, 0.0], k=w**2 / G)
    m = wave_load_model(db, waves)
    np.testing.assert_array_equal(m.rao_a[1], 0.0)
    np.testing.assert_allclose(m.drift[1, :-1], db.drift[-1], rtol=1e-15)
    np.testing.assert_allclose(m.drift[0, :-1], 0.5 * db.drift[0], rtol=1e-12)


def test_polar_and_complex_agree_on_a_fine_grid():
    db = synthetic_db(nw=200, nh=72)
    waves = components(30, wmin=1.2, wmax=11.5)
    eta = np.array([0.5, 0.5, 0.0, 0.0, 0.0, -1.0])
    a = wave_load(db, waves, 3.0, eta, interpolation="polar")
    b = wave_load(db, waves, 3.0, eta, interpolation="complex")
    np.testing.assert_allclose(a, b, rtol=5e-3, atol=5e-3 * np.abs(a).max())


@pytest.mark.parametrize("n", [0, 1, 7])
def test_casadi_equals_numpy(n):
    import casadi as ca

    db = synthetic_db()
    waves = components(n, seed=n) if n else WaveComponents.zero()
    f = wave_load_function(db, waves)
    assert f.name() == "synth_wave_load"
    assert f.name_in() == ["t", "eta"]
    m = wave_load_model(db, waves)
    rng = np.random.default_rng(9)
    for _ in range(5):
        t = rng.uniform(0, 100)
        eta = rng.normal(size=6) * [3, 3, 0.1, 0.1, 0.1, 4]
        ref = m.evaluate(t, eta)
        out = f(t=t, eta=eta)
        for key, val in ref.items():
            np.testing.assert_allclose(np.asarray(out[key]).ravel(), val, rtol=1e-12,
                                       atol=1e-12 * max(1.0, np.abs(ref["tau_wave"]).max()))
    t, eta = ca.SX.sym("t"), ca.SX.sym("eta", 6)
    only_first = ca.Function("g", [t, eta], [wave_load_sx(db, waves, t, eta, mean_drift=False,
                                                          slow_drift=False)])
    np.testing.assert_allclose(np.asarray(only_first(1.0, np.zeros(6))).ravel(),
                               m.evaluate(1.0, np.zeros(6))["tau_wf"], rtol=1e-12, atol=1e-12)


def test_compiled_equals_numpy(tmp_path):
    from gnc.codegen import Bundle, build
    from gnc.rt import runtime

    db = synthetic_db()
    waves = components(100, seed=5)
    import casadi as ca

    f = wave_load_function(db, waves)
    # an SX function using the SX twin, as a plant does: one call node, compiled alike
    t_s, eta_s = ca.SX.sym("t"), ca.SX.sym("eta", 6)
    g = ca.Function("synth_twice", [t_s, eta_s], [2 * wave_load_sx(db, waves, t_s, eta_s)],
                    ["t", "eta"], ["y"])
    assert g.n_nodes() < 100  # not N inlined copies
    rt = runtime.load(build(Bundle("synth_waves", (f, g)), cache_dir=tmp_path).path)
    m = wave_load_model(db, waves)
    rng = np.random.default_rng(2)
    for _ in range(20):
        t = rng.uniform(0, 600)
        eta = rng.normal(size=6) * [5, 5, 0.1, 0.1, 0.1, 4]
        ref = m.evaluate(t, eta)
        out = rt["synth_wave_load"](t=np.array([t]), eta=eta)
        np.testing.assert_allclose(rt["synth_twice"](t=np.array([t]), eta=eta)["y"],
                                   2 * out["tau_wave"], rtol=1e-14, atol=1e-14)
        for key, val in ref.items():
            np.testing.assert_allclose(out[key], val, rtol=1e-11,
                                       atol=1e-11 * np.abs(ref["tau_wave"]).max())


def test_errors():
    db = synthetic_db()
    half = HydroDatabase(
        vessel="half", source="x", omega=db.omega, heading=np.linspace(0, np.pi, 7),
        A=db.A, B=db.B, A_inf=db.A_inf, C=db.C,
        force_rao=db.force_rao[:, :7], motion_rao=db.motion_rao[:, :7], drift=db.drift[:, :7],
    )
    with pytest.raises(ArgumentError, match="full circle"):
        wave_load_model(half, components(3))
    with pytest.raises(ArgumentError, match="waves must have amplitude"):
        wave_load_model(db, object())  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="interpolation must be one of"):
        wave_load_model(db, components(3), interpolation="cubic")  # type: ignore[arg-type]
    with pytest.raises(ArgumentError, match="qtf must be one of"):
        drift_double_sum([1.0], [1.0], [0.0], [1.0], 0.0, qtf="full")  # type: ignore[arg-type]
