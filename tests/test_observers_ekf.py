"""EKF: Jacobians vs finite differences, Joseph update vs a NumPy reference, consistency
(NEES over seeded Monte-Carlo runs), velocity RMSE vs a constant-velocity filter, covariance
soak with dropouts, gating and NaN handling."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.stats import chi2

from gnc.models import VesselModel, fleet, rk4
from gnc.observers import MeasurementWarning, ekf_functions, load_ekf_noise, make_ekf
from gnc.observers.baseline import cv_filter
from gnc.observers.consistency import monte_carlo_3dof
from gnc.sim.sensors import specific_force

P = fleet.load("voyager")
DT = 0.02


@pytest.fixture(scope="module")
def f3():
    return ekf_functions(VesselModel(P, dof=3), dt=DT)


@pytest.fixture(scope="module")
def f3b():
    return ekf_functions(VesselModel(P, dof=3), dt=DT, bias=True)


@pytest.fixture(scope="module")
def f6b():
    return ekf_functions(VesselModel(P, dof=6), dt=DT, bias=True)


def _fd(fun, x, eps=1e-6):
    f0 = np.asarray(fun(x), dtype=float).ravel()
    J = np.zeros((f0.size, x.size))
    for i in range(x.size):
        d = np.zeros(x.size)
        d[i] = eps
        J[:, i] = (np.asarray(fun(x + d)).ravel() - np.asarray(fun(x - d)).ravel()) / (2 * eps)
    return J


@pytest.mark.parametrize("which", ["f3", "f3b", "f6b"])
def test_transition_jacobian_equals_finite_differences(which, request):
    fs = request.getfixturevalue(which)
    rng = np.random.default_rng(1)
    dof = fs.nx // 2
    x = rng.normal(0, 0.3, fs.n)
    tau = rng.normal(0, 1.0, dof)
    nu_c = rng.normal(0, 0.05, 3 if dof == 6 else 2)
    Z = np.zeros((fs.n, fs.n))

    def xnext(xx):
        return fs.predict(xx, Z, tau, nu_c, Z)[0]

    F = np.array(fs.transition_jacobian(x, tau, nu_c))
    np.testing.assert_allclose(F, _fd(xnext, x), rtol=1e-6, atol=1e-8)
    # the predicted covariance is F P F^T + Q
    A = rng.normal(size=(fs.n, fs.n))
    P0, Q = A @ A.T, np.diag(rng.uniform(0.1, 1, fs.n))
    np.testing.assert_allclose(
        np.array(fs.predict(x, P0, tau, nu_c, Q)[1]), F @ P0 @ F.T + Q, rtol=1e-10, atol=1e-10
    )


@pytest.mark.parametrize("kind", ["pose", "imu", "velocity"])
@pytest.mark.parametrize("which", ["f3b", "f6b"])
def test_measurement_jacobian_and_joseph_update(kind, which, request):
    fs = request.getfixturevalue(which)
    rng = np.random.default_rng(2)
    dof = fs.nx // 2
    x = rng.normal(0, 0.2, fs.n)
    tau = rng.normal(0, 1.0, dof)
    nu_c = np.zeros(3 if dof == 6 else 2)
    h = fs.measurements[kind]
    H = np.array(h(x, tau, nu_c)[1])
    np.testing.assert_allclose(H, _fd(lambda xx: h(xx, tau, nu_c)[0], x), rtol=1e-6, atol=1e-8)
    # Joseph-form update against a NumPy reference built from the finite-difference H
    m = H.shape[0]
    A = rng.normal(size=(fs.n, fs.n))
    Pm = 0.01 * (A @ A.T + np.eye(fs.n))
    R = np.diag(rng.uniform(1e-3, 1e-2, m))
    hx = np.array(h(x, tau, nu_c)[0]).ravel()
    z = hx + rng.normal(0, 0.05, m)
    S = H @ Pm @ H.T + R
    K = Pm @ H.T @ np.linalg.inv(S)
    y = z - hx
    IKH = np.eye(fs.n) - K @ H
    upd = getattr(fs, f"update_{kind}")
    args = dict(x=x, P=Pm, z=z, R=R, gate=np.inf)
    if kind == "imu":
        args.update(tau=tau, nu_c=nu_c)
    out = upd.call(args)
    np.testing.assert_allclose(np.array(out["x_next"]).ravel(), x + K @ y, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        np.array(out["P_next"]), IKH @ Pm @ IKH.T + K @ R @ K.T, rtol=1e-9, atol=1e-14
    )
    assert float(out["nis"]) == pytest.approx(y @ np.linalg.solve(S, y), rel=1e-9)


def test_imu_model_matches_specific_force_of_the_dynamics():
    for dof in (3, 6):
        model = VesselModel(P, dof=dof)
        fs = ekf_functions(model, dt=DT)
        rng = np.random.default_rng(3)
        x = rng.normal(0, 0.2, model.nx)
        tau = rng.normal(0, 1, dof)
        nu_c = np.zeros(model.ncurrent)
        xd = np.array(model.dynamics(x, tau, nu_c)).ravel()
        eta, nu, nud = x[:dof], x[dof:], xd[dof:]
        f = specific_force(eta, nu, nud, g=P.g)
        rate = nu[2:3] if dof == 3 else nu[3:6]
        h = np.array(fs.measurements["imu"](x, tau, nu_c)[0]).ravel()
        np.testing.assert_allclose(h, np.concatenate([rate, f]), rtol=1e-10, atol=1e-12)


def test_yaw_innovation_is_wrapped(f3):
    x = np.array([0, 0, np.pi - 0.01, 0, 0, 0])
    z = np.array([0, 0, -np.pi + 0.01])
    Pm = np.eye(6) * 1e-2
    out = f3.update_pose(x, Pm, z, np.eye(3) * 1e-4, 20.0)
    assert float(out[3]) == 1.0
    assert float(out[2]) == pytest.approx(0.02**2 / (1e-2 + 1e-4), rel=1e-6)
    assert np.array(out[0])[2, 0] > np.pi - 0.01  # moved through +pi, not back round


@pytest.fixture(scope="module")
def mc():
    return monte_carlo_3dof(P, runs=50, steps=500, dt=DT, seed=7)


def test_average_nees_inside_chi_square_bounds(mc):
    runs, n = mc.nees.shape[0], 6
    lo, hi = chi2.ppf([0.025, 0.975], runs * n) / runs
    anees = mc.nees.mean(axis=0)
    inside = np.mean((anees > lo) & (anees < hi))
    print(f"ANEES mean {anees.mean():.3f}, bounds [{lo:.3f}, {hi:.3f}], inside {inside:.1%}")
    assert lo < anees.mean() < hi
    assert inside >= 0.90  # 95 % expected per step


def test_velocity_rmse_beats_constant_velocity_filter(mc):
    k0 = 100
    err = mc.x_hat[:, k0:, 3:] - mc.x_true[:, k0:, 3:]
    rmse_model = np.sqrt(np.mean(err**2, axis=(0, 1)))
    best = np.full(3, np.inf)
    for q in (0.003, 0.01, 0.03, 0.1, 0.3):  # tuned in the baseline's favour, per DOF
        _, nu = cv_filter(
            mc.z,
            dt=mc.dt,
            q_a=np.full(3, q),
            R=mc.R_pose,
            x0=np.zeros((mc.z.shape[0], 6)),
            P0=mc.P0,
        )
        best = np.minimum(
            best, np.sqrt(np.mean((nu[:, k0:] - mc.x_true[:, k0:, 3:]) ** 2, axis=(0, 1)))
        )
    print("velocity RMSE model", rmse_model, "best CV", best, "factor", best / rmse_model)
    assert np.all(rmse_model < best)


def _soak_step(fs, Q, R, gate):
    x = ca.SX.sym("x", 6)
    Pm = ca.SX.sym("P", 6, 6)
    u = ca.SX.sym("u", 3 + 3 + 1)  # tau, z, valid
    xp, Pp = fs.predict(x, Pm, u[0:3], ca.DM.zeros(2), ca.DM(Q))
    xu, Pu, _, _ = fs.update_pose(xp, Pp, u[3:6], ca.DM(R), gate)
    ok = u[6] > 0.5
    return ca.Function("soak", [x, Pm, u], [ca.if_else(ok, xu, xp), ca.if_else(ok, Pu, Pp)])


@pytest.mark.slow
def test_covariance_symmetric_pd_over_1e5_steps_with_dropouts(f3):
    N = 100_000
    noise = load_ekf_noise(P, dof=3, dt=DT)
    step = _soak_step(f3, noise.Q, noise.R_pose, 21.1)
    acc = step.mapaccum("soak_acc", N, [0, 1], [0, 1])
    rng = np.random.default_rng(4)
    t = np.arange(N) * DT
    tau = np.stack([0.3 * np.sin(t / 3), 0.2 * np.cos(t / 5), 0.03 * np.sin(t / 7)])
    valid = np.ones(N)
    for a in (10_000, 40_000, 70_000):  # three 100 s dropouts
        valid[a : a + 5_000] = 0.0
    z = rng.normal(0, 0.002, (3, N))
    _, Ps = acc(np.zeros(6), np.eye(6) * 1e-2, np.vstack([tau, z, valid]))
    Ps = np.array(Ps).reshape(6, N, 6).transpose(1, 0, 2)
    assert np.all(np.isfinite(Ps))
    np.testing.assert_array_equal(Ps, Ps.transpose(0, 2, 1))
    eig = np.linalg.eigvalsh(Ps)
    assert eig.min() > 0.0
    assert eig[-1, 0] == pytest.approx(eig[9_999, 0], rel=0.05)  # settles back after dropouts


def test_one_metre_jump_is_gated_and_nan_is_rejected():
    ekf = make_ekf(P, dt=DT)
    rng = np.random.default_rng(5)
    sig = np.sqrt(np.diag(ekf.P))
    tau = np.array([0.2, 0.0, 0.0])
    x_true = np.zeros(6)
    step = rk4(VesselModel(P, dof=3), DT)
    for _ in range(300):
        x_true = np.array(step(x_true, tau, np.zeros(2))).ravel()
        ekf.predict(tau)
        assert ekf.update_pose(x_true[:3] + rng.normal(0, [0.002, 0.002, 0.0035]))
    ekf.predict(tau)
    before = ekf.x_hat
    z = x_true[:3] + np.array([1.0, 0.0, 0.0])
    assert not ekf.update_pose(z)
    assert ekf.n_gated == 1 and ekf.nis > ekf.gate["pose"]
    assert np.all(np.abs(ekf.x_hat[:3] - before[:3]) <= 0.002)
    with pytest.warns(MeasurementWarning, match="NaN"):
        assert not ekf.update_pose([np.nan, 0.0, 0.0])
    assert ekf.n_invalid == 1
    np.testing.assert_array_equal(ekf.x_hat, before)
    assert np.all(np.isfinite(ekf.P))
    _ = sig


def test_nan_never_propagates_through_the_update_function(f3):
    out = f3.update_pose(np.zeros(6), np.eye(6), [np.nan, 0, 0], np.eye(3), 1e9)
    assert float(out[3]) == 0.0
    assert np.all(np.isfinite(np.array(out[0]))) and np.all(np.isfinite(np.array(out[1])))


def test_bias_state_converges_to_constant_applied_force():
    """A constant NED force (body load R(psi)^T b) acts on the moving vessel: b_hat -> b."""
    b_true = np.array([0.4, -0.3, 0.02])
    ekf = make_ekf(P, dt=DT, bias=True, x0=np.zeros(9))
    rng = np.random.default_rng(6)
    model = VesselModel(P, dof=3)
    step = rk4(model, DT)
    x = np.zeros(6)
    psi0 = 0.5
    x[2] = psi0
    ekf.reset(np.r_[0, 0, psi0, np.zeros(6)], ekf.P)
    tau_cmd = np.array([0.1, 0.05, 0.0])
    for _ in range(int(120 / DT)):
        c, s = np.cos(x[2]), np.sin(x[2])
        Rt = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
        x = np.array(step(x, tau_cmd + Rt @ b_true, np.zeros(2))).ravel()
        ekf.predict(tau_cmd)
        ekf.update_pose(x[:3] + rng.normal(0, [0.002, 0.002, 0.0035]))
    np.testing.assert_allclose(ekf.x_hat[6:9], b_true, rtol=0.05, atol=0.05 * np.abs(b_true).max())


def test_predict_substeps_and_bad_dt():
    ekf = make_ekf(P, dt=DT)
    ekf2 = make_ekf(P, dt=DT)
    tau = np.array([0.5, 0.1, 0.02])
    ekf.predict(tau, dt=3 * DT)
    for _ in range(3):
        ekf2.predict(tau)
    np.testing.assert_allclose(ekf.x_hat, ekf2.x_hat, rtol=1e-14)
    from gnc.errors import ArgumentError

    with pytest.raises(ArgumentError, match="multiple"):
        ekf.predict(tau, dt=0.03)
