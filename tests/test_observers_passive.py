"""Passive observer: wave filtering (JONSWAP, Tp = 1 s), LF pass-through, bias convergence,
tuning rules, dead reckoning and NaN handling."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.signal import welch

from gnc.errors import ParameterError
from gnc.models import VesselModel, fleet, rk4
from gnc.models.waves import fit_wave_model, jonswap, realise
from gnc.observers import MeasurementWarning, make_passive_observer, passive_gains, passive_observer

P = fleet.load("voyager")
DT = 0.02
HS, TP = 0.04, 1.0  # model scale


def _lf_truth(N: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(N) * DT
    tau = np.stack(
        [
            0.5 * np.sin(2 * np.pi * t / 60),
            0.5 * np.cos(2 * np.pi * t / 45),
            0.05 * np.sin(2 * np.pi * t / 50),
        ],
        axis=1,
    )
    step = rk4(VesselModel(P, dof=3), DT).mapaccum(N)
    X = np.array(step(np.zeros(6), tau.T, np.zeros((2, N)))).T
    return np.vstack([np.zeros(3), X[:-1, :3]]), tau


def test_gains_follow_the_tuning_rules():
    g = passive_gains(P)
    w0, lam, wc = g.omega_0, g.lambda_, np.diag(g.K2)
    assert np.all(wc > w0)
    K3, K4 = np.diag(g.K3), np.diag(g.K4)
    assert np.all(1.0 / g.T < K3 / K4) and np.all(K3 / K4 < w0)
    zeta = g.K1[3:6].diagonal() / (2 * w0) + lam
    np.testing.assert_allclose(g.K1[0:3].diagonal(), -2 * (zeta - lam) * wc / w0)
    with pytest.raises(ParameterError, match="zeta_n > lambda"):
        passive_gains(P, zeta_n=0.05)
    with pytest.raises(ParameterError, match="omega_c > omega_0"):
        passive_gains(P, omega_c_ratio=0.9)


@pytest.fixture(scope="module")
def wave_run():
    N = int(300 / DT)
    eta_lf, tau = _lf_truth(N)
    w = np.linspace(0.1, 30, 3000)
    fit = fit_wave_model(w, jonswap(w, HS, TP))
    g = passive_gains(P, omega_0=fit.omega_0, lambda_=fit.lambda_)
    po = passive_observer(P, dt=DT, gains=g).mapaccum(N)
    rng = np.random.default_rng(11)
    t = np.arange(N) * DT
    seas = [
        realise(lambda w: jonswap(w, HS, TP), omega_min=2.0, omega_max=25.0, n=400, rng=rng)
        for _ in range(3)
    ]
    eta_w = np.stack(
        [
            seas[0].elevation(t),
            seas[1].elevation(t),
            seas[2].elevation(t) * np.radians(2) / (HS / 4),
        ],
        1,
    )
    y = eta_lf + eta_w
    out = po(np.zeros(15), y.T, tau.T, np.ones((1, N)), np.full((1, N), fit.omega_0))
    return eta_lf, eta_w, y, np.array(out[0]).T, fit


def test_wave_frequency_power_20_db_below_measurement(wave_run):
    eta_lf, eta_w, y, xs, fit = wave_run
    eta_hat = xs[:, 6:9]
    k0 = int(50 / DT)
    f, _ = welch(y[k0:, 0], fs=1 / DT, nperseg=2048)
    wf = (f > 0.5 / TP) & (f < 2.5 / TP)
    lf = f < 0.05
    assert fit.omega_0 == pytest.approx(2 * np.pi / TP, rel=0.05)
    for i in range(3):
        _, Py = welch(y[k0:, i], fs=1 / DT, nperseg=2048)
        _, Pe = welch(eta_hat[k0:, i], fs=1 / DT, nperseg=2048)
        _, Pl = welch(eta_lf[k0:, i], fs=1 / DT, nperseg=2048)
        att = 10 * np.log10(Pe[wf].sum() / Py[wf].sum())
        lf_gain = 10 * np.log10(Pe[lf].sum() / Pl[lf].sum())
        print(f"DOF {i}: WF {att:.1f} dB, LF {lf_gain:+.2f} dB")
        assert att <= -20.0
        assert abs(lf_gain) < 0.5
        # the LF estimate error is far smaller than the LF motion
        err = np.std(eta_hat[k0:, i] - eta_lf[k0:, i])
        assert err < 0.03 * np.std(eta_lf[k0:, i])
    # the wave estimate carries the WF motion
    assert np.corrcoef(xs[k0:, 3], eta_w[k0:, 0])[0, 1] > 0.6


def test_bias_converges_to_constant_applied_force():
    """Constant NED force on the vessel held by a PD on the true pose; b_hat -> the force."""
    b = np.array([0.5, -0.3, 0.04])
    model = VesselModel(P, dof=3)
    step = rk4(model, DT)
    po = passive_observer(P, dt=DT)
    Kp, Kd = np.diag([4.0, 6.0, 1.0]), np.diag([8.0, 12.0, 1.0])
    x = np.zeros(6)
    x[2] = 0.3
    xo = np.zeros(15)
    xo[8] = 0.3
    for _ in range(int(400 / DT)):
        c, s = np.cos(x[2]), np.sin(x[2])
        Rt = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
        tau = -Kp @ (Rt @ (x[:3] - [0, 0, 0.3])) - Kd @ x[3:]
        xo = np.array(po(xo, x[:3], tau, 1.0, 2 * np.pi)[0]).ravel()
        x = np.array(step(x, tau + Rt @ b, np.zeros(2))).ravel()
    np.testing.assert_allclose(xo[12:15], b, rtol=0.05)


def test_dead_reckoning_and_nan_measurement():
    obs = make_passive_observer(P, dt=DT)
    for _ in range(50):
        obs.step([0.1, 0.0, 0.0], np.zeros(3))
    s0 = obs.state
    with pytest.warns(MeasurementWarning, match="NaN"):
        out = obs.step([np.nan, 0.0, 0.0], np.zeros(3))
    assert obs.n_invalid == 1
    assert np.all(np.isfinite(obs.state)) and np.all(np.isfinite(out["eta_hat"]))
    # a missing measurement (None) is the same dead-reckoning step as the rejected NaN
    obs2 = make_passive_observer(P, dt=DT, x0=s0)
    np.testing.assert_allclose(obs2.step(None, np.zeros(3))["eta_hat"], out["eta_hat"], rtol=1e-14)


def test_discretisation_is_rk4_of_the_stated_ode():
    """Step-halving order check against a fine integration of the same continuous ODE."""
    rng = np.random.default_rng(3)
    x0 = rng.normal(0, 0.05, 15)
    y, tau = rng.normal(0, 0.1, 3), rng.normal(0, 0.5, 3)

    def run(m: int) -> np.ndarray:
        f = passive_observer(P, dt=DT / m)
        x = x0
        for _ in range(m):
            x = np.array(f(x, y, tau, 1.0, 2 * np.pi)[0]).ravel()
        return x

    ref = run(64)
    e1, e2 = np.linalg.norm(run(1) - ref), np.linalg.norm(run(2) - ref)
    assert e1 / e2 > 10.0  # ~2^4 to 2^5 for RK4 (global / local error)
    assert isinstance(passive_observer(P, dt=DT), ca.Function)
