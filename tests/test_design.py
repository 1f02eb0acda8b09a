"""gnc.design: LQR / pole placement / bandwidth designs against independent oracles."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

from gnc.design import (
    default_gains,
    design_dp_lqr,
    design_dp_pid,
    design_velocity_bandwidth,
    design_velocity_lqr,
    design_velocity_place,
    dp_plant,
    dp_plant_from_linearization,
    dp_robustness,
    load_capacity,
    mass_damping_from_linearization,
    velocity_error_system,
    velocity_error_system_discrete,
    velocity_robustness,
)
from gnc.design._common import check_hurwitz, check_schur
from gnc.errors import ArgumentError, ParameterError
from gnc.models import VesselModel, fleet, linearize


@pytest.fixture(scope="module")
def voyager():
    return fleet.load("voyager")


@pytest.fixture(scope="module")
def MD(voyager):
    return voyager.matrices_3dof()


def _coupled_MD():
    """A non-diagonal (but SPD) model to exercise the general code paths."""
    M = np.array([[16.0, 0.0, 0.0], [0.0, 27.0, 1.5], [0.0, 1.5, 1.4]])
    D = np.array([[3.4, 0.0, 0.0], [0.0, 3.4, 0.2], [0.0, 0.3, 0.31]])
    return M, D


@pytest.mark.parametrize("coupled", [False, True])
def test_velocity_lqr_equals_care(MD, coupled):
    M, D = _coupled_MD() if coupled else MD
    Q = np.diag([4.0, 4.0, 25.0, 400.0, 400.0, 100.0])
    R = np.diag([25.0, 25.0, 4.0])
    g = design_velocity_lqr(M, D, Q=Q, R=R)
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, 3:] = -np.linalg.inv(M) @ D
    B = np.vstack([np.zeros((3, 3)), np.eye(3)])
    P = sla.solve_continuous_are(A, B, Q, R)
    K = np.linalg.solve(R, B.T @ P)
    np.testing.assert_allclose(g.K, K, atol=1e-9, rtol=0)
    np.testing.assert_allclose(
        np.sort_complex(g.poles), np.sort_complex(np.linalg.eigvals(A - B @ K))
    )


def test_velocity_lqr_bryson_and_discrete_equals_dare(MD):
    M, D = MD
    dt = 0.02
    g = design_velocity_lqr(M, D, max_integral=0.5, max_error=0.05, max_accel=0.2, dt=dt)
    Ad, Bd = velocity_error_system_discrete(M, D, dt)
    Q = np.diag(np.r_[np.full(3, 1 / 0.25), np.full(3, 1 / 0.0025)])
    R = np.diag(np.full(3, 1 / 0.04))
    P = sla.solve_discrete_are(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    np.testing.assert_allclose(g.K, K, atol=1e-9, rtol=0)
    assert g.dt == dt and np.all(np.abs(g.poles) < 1.0)


def test_discrete_error_system_matches_ode(MD):
    """The sampled model equals integrating the continuous plant with a held mu."""
    M, D = MD
    dt = 0.05
    Ad, Bd = velocity_error_system_discrete(M, D, dt)
    rng = np.random.default_rng(0)
    z0, mu = rng.normal(size=6), rng.normal(size=3)
    MiD = np.linalg.solve(M, D)
    sol = solve_ivp(lambda t, e: -MiD @ e + mu, (0, dt), z0[3:], rtol=1e-12, atol=1e-14)
    z1 = Ad @ z0 + Bd @ mu
    np.testing.assert_allclose(z1[3:], sol.y[:, -1], atol=1e-10)
    np.testing.assert_allclose(z1[:3], z0[:3] + dt * z0[3:], atol=1e-14)


@pytest.mark.parametrize("coupled", [False, True])
def test_place_poles(MD, coupled):
    M, D = _coupled_MD() if coupled else MD
    want = np.array([-0.5, -0.8, -1.1, -1.4, -0.6 + 0.3j, -0.6 - 0.3j])
    g = design_velocity_place(M, D, poles=want)
    A, B = velocity_error_system(M, D)
    got = np.linalg.eigvals(A - B @ g.K)
    np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(want), atol=1e-8)
    gd = design_velocity_place(M, D, poles=want, dt=0.02)
    Ad, Bd = velocity_error_system_discrete(M, D, 0.02)
    gotd = np.linalg.eigvals(Ad - Bd @ gd.K)
    np.testing.assert_allclose(
        np.sort_complex(gotd), np.sort_complex(np.exp(want * 0.02)), atol=1e-8
    )
    np.testing.assert_allclose(
        np.sort_complex(gd.continuous_poles), np.sort_complex(want), atol=1e-6
    )


@pytest.mark.parametrize("dt", [None, 0.02])
def test_bandwidth_design_poles(MD, dt):
    M, D = MD
    wn, zeta = np.array([0.6, 0.5, 2.0]), np.array([0.7, 1.3, 0.9])
    g = design_velocity_bandwidth(M, D, omega_n=wn, damping=zeta, dt=dt)
    s = np.concatenate([np.roots([1.0, 2 * z * w, w * w]) for w, z in zip(wn, zeta, strict=True)])
    want = s if dt is None else np.exp(s * dt)
    if dt is None:
        A, B = velocity_error_system(M, D)
    else:
        A, B = velocity_error_system_discrete(M, D, dt)
    got = np.linalg.eigvals(A - B @ g.K)
    np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(want), atol=1e-8)


def test_bandwidth_conversion():
    """-3 dB point of w_n^2 / (s^2 + 2 zeta w_n s + w_n^2) at the requested bandwidth."""
    import control

    from gnc.design import omega_n_from_bandwidth

    for zeta in (0.7, 1.0, 1.5):
        wn = omega_n_from_bandwidth(0.8, zeta)[0]
        sys = control.tf([wn**2], [1, 2 * zeta * wn, wn**2])
        mag = abs(sys(0.8j))
        assert mag == pytest.approx(1 / np.sqrt(2), rel=1e-9)


def test_step_decays_at_designed_rate(MD):
    """Fit the decay rate of a simulated error-system response to the slowest designed pole."""
    M, D = MD
    want = np.array([-0.4, -0.7, -1.0, -1.3, -1.6, -1.9])
    g = design_velocity_place(M, D, poles=want)
    A, B = velocity_error_system(M, D)
    Acl = A - B @ g.K
    z0 = np.array([0.0, 0.0, 0.0, 1.0, 1.0, 1.0])
    t = np.linspace(20.0, 40.0, 50)
    sol = solve_ivp(lambda _, z: Acl @ z, (0, 40), z0, t_eval=t, rtol=1e-11, atol=1e-14)
    rate = np.polyfit(t, np.log(np.linalg.norm(sol.y, axis=0)), 1)[0]
    assert rate == pytest.approx(-0.4, rel=1e-3)


def test_refuses_unstable(MD):
    M, D = MD
    with pytest.raises(ParameterError, match=r"not Hurwitz.*0\.1"):
        design_velocity_place(M, D, poles=[-1, -1.1, -1.2, -1.3, -1.4, 0.1])
    with pytest.raises(ParameterError, match="not Hurwitz"):
        check_hurwitz(np.array([-1.0, 0.0 + 1j]))
    with pytest.raises(ParameterError, match="unit circle"):
        check_schur(np.array([0.5, 1.01]))
    with pytest.raises(ArgumentError, match="exactly one"):
        design_velocity_bandwidth(M, D, bandwidth=1.0, omega_n=1.0)


def test_dp_pid_poles(MD):
    M, D = _coupled_MD()
    wn, zeta, ratio = np.array([0.6, 0.5, 1.2]), np.array([0.8, 0.9, 0.7]), 0.25
    g = design_dp_pid(M, D, omega_n=wn, damping=zeta, integral_ratio=ratio)
    want = np.concatenate(
        [
            np.roots(np.polymul([1.0, ratio * w], [1.0, 2 * z * w, w * w]))
            for w, z in zip(wn, zeta, strict=True)
        ]
    )
    A, B = dp_plant(M, D)
    got = np.linalg.eigvals(A - B @ g.K)
    np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(want), atol=1e-8)


def test_dp_lqr_on_linearisation_equals_care(voyager, MD):
    lin = linearize(VesselModel(voyager, dof=3))
    A, B = dp_plant_from_linearization(lin)
    A2, B2 = dp_plant(*MD)
    np.testing.assert_allclose(A, A2, atol=1e-12)
    np.testing.assert_allclose(B, B2, atol=1e-12)
    g = design_dp_lqr(A, B)
    q = np.r_[np.array([0.5, 0.5, 0.2]), np.array([0.1, 0.1, 0.05]), np.full(3, 0.1)]
    Q, R = np.diag(1 / q**2), np.diag(1 / np.array([1.0, 1.0, 0.5]) ** 2)
    P = sla.solve_continuous_are(A, B, Q, R)
    np.testing.assert_allclose(g.K, np.linalg.solve(R, B.T @ P), atol=1e-9, rtol=0)
    gd = design_dp_lqr(A, B, dt=0.02)
    assert np.all(np.abs(gd.poles) < 1.0)


def test_mass_damping_from_linearization(voyager, MD):
    M, D = mass_damping_from_linearization(linearize(VesselModel(voyager, dof=3)))
    np.testing.assert_allclose(M, MD[0], atol=1e-10)
    np.testing.assert_allclose(D, MD[1], atol=1e-10)


def test_robustness(MD):
    M, D = MD
    g = design_velocity_bandwidth(M, D, omega_n=[0.6, 0.5, 2.0], damping=1.2)
    cases = velocity_robustness(g, M, D)
    assert len(cases) == 9 and all(c.stable for c in cases)
    nominal = next(c for c in cases if c.scale_M == 1.0 and c.scale_D == 1.0)
    np.testing.assert_allclose(np.sort_complex(nominal.poles), np.sort_complex(g.poles), atol=1e-8)
    heavy = next(c for c in cases if c.scale_M == 1.3 and c.scale_D == 1.0)
    # a heavier plant than the model is slower
    assert np.all(heavy.rise_time > nominal.rise_time)
    gd = design_dp_pid(M, D, omega_n=[0.8, 0.8, 1.5], damping=1.0)
    dcases = dp_robustness(gd, M, D)
    assert all(c.stable for c in dcases)
    assert all(np.all(np.isfinite(c.overshoot)) for c in dcases)


def test_capacity_voyager(voyager):
    """Surge capacity of two 1 N azimuths is 2 N; yaw limited by the lever arms."""
    cap = load_capacity(voyager)
    assert cap[0] == pytest.approx(2.0, abs=1e-5)
    assert 1.0 < cap[1] < 3.0
    # N from the tunnel alone (1 N at x = 0.3875) is a lower bound of the yaw capacity
    assert cap[2] > 0.3875


@pytest.mark.parametrize("name", fleet.names())
def test_default_gains_every_vessel(name):
    p = fleet.load(name)
    g = default_gains(p, controller_rate_hz=50.0)
    assert g.vessel == name
    assert np.all(np.abs(g.velocity.poles) < 1.0)
    assert np.all(g.dp.poles.real < 0.0)
    assert np.all(g.ref_filter.omega < 1.0)
