"""Physics and numerics of the symbolic model: closed forms, energy, skew symmetry, RK4 order."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gnc.models import (
    VesselModel,
    dynamics_jacobian,
    fleet,
    linearize,
    rk4,
    simulate,
    step_jacobian,
)

VESSELS = ("voyager", "enterprise", "drillship", "saucer")


@pytest.fixture(scope="module")
def voyager6() -> VesselModel:
    return VesselModel(fleet.load("voyager"), dof=6)


@pytest.fixture(scope="module")
def voyager3() -> VesselModel:
    return VesselModel(fleet.load("voyager"), dof=3)


@pytest.mark.parametrize("vessel", VESSELS)
def test_coriolis_matrices_are_skew_symmetric(vessel: str) -> None:
    model = VesselModel(fleet.load(vessel), dof=6)
    rng = np.random.default_rng(0)
    for _ in range(20):
        nu = rng.normal(size=6)
        for C in (np.array(model.C_RB(nu)), np.array(model.C_A(nu))):
            assert np.abs(C + C.T).max() < 1e-14
            assert np.abs(C).max() > 0


def test_three_dof_equals_handbook_closed_form(voyager3: VesselModel) -> None:
    """Fossen (2021) 3 DOF: C_RB = [[0,0,-m v],[0,0,m u],[m v,-m u,0]], C_A with the Munk moment."""
    p = voyager3.params
    M, D = p.matrices_3dof()
    m = p.m
    a_u, a_v = p.M_A[0, 0], p.M_A[1, 1]  # -X_udot, -Y_vdot
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.normal(size=6)
        tau = rng.normal(size=3)
        u, v, _r = x[3:]
        C_RB = np.array([[0, 0, -m * v], [0, 0, m * u], [m * v, -m * u, 0]])
        C_A = np.array([[0, 0, -a_v * v], [0, 0, a_u * u], [a_v * v, -a_u * u, 0]])
        psi = x[2]
        R = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
        nu = x[3:]
        expected = np.concatenate([R @ nu, np.linalg.solve(M, tau - (C_RB + C_A + D) @ nu)])
        got = np.array(voyager3.dynamics(x, tau, np.zeros(2))).ravel()
        assert np.allclose(got, expected, rtol=1e-12, atol=1e-12)


def test_three_dof_is_the_planar_restriction_of_six_dof(voyager3, voyager6) -> None:
    rng = np.random.default_rng(4)
    idx = [0, 1, 5]
    for _ in range(20):
        x3 = rng.normal(size=6)
        tau3 = rng.normal(size=3)
        vc = rng.normal(size=2) * 0.1
        x6 = np.zeros(12)
        x6[idx] = x3[:3]
        x6[[6, 7, 11]] = x3[3:]
        tau6 = np.zeros(6)
        tau6[idx] = tau3
        d6 = np.array(voyager6.dynamics(x6, tau6, np.append(vc, 0.0))).ravel()
        d3 = np.array(voyager3.dynamics(x3, tau3, vc)).ravel()
        assert np.allclose(d3, np.concatenate([d6[idx], d6[[6, 7, 11]]]), atol=1e-12)
        # Diagonal inertia, CG at CO: the planar motion does not leave the plane.
        assert np.allclose(d6[[2, 3, 4, 8, 9, 10]], 0.0, atol=1e-12)


def test_energy_rate_is_minus_damping_power(voyager6: VesselModel) -> None:
    """Skew-symmetric C and potential-derived restoring: dE/dt = -nu^T D nu exactly."""
    import casadi as ca

    E = voyager6.energy(voyager6.x)
    E_dot = ca.Function(
        "E_dot",
        [voyager6.x, voyager6.tau, voyager6.nu_c],
        [ca.jtimes(E, voyager6.x, voyager6.x_dot)],
    )
    rng = np.random.default_rng(5)
    D = voyager6.params.D
    for _ in range(20):
        x = rng.normal(size=12) * 0.3
        got = float(E_dot(x, np.zeros(6), np.zeros(3)))
        nu = x[6:]
        assert got == pytest.approx(-nu @ D @ nu, rel=1e-10, abs=1e-13)


@pytest.mark.parametrize("vessel", VESSELS)
def test_energy_does_not_increase_without_input(vessel: str) -> None:
    model = VesselModel(fleet.load(vessel), dof=6)
    x0 = np.array([0.0, 0.0, 0.01, 0.1, -0.05, 0.3, 0.2, -0.1, 0.02, 0.3, -0.2, 0.5])
    traj = simulate(model, tau=np.zeros(6), duration=20.0, dt=0.01, x0=x0)
    E = np.array(model.energy.map(traj.x.shape[0])(traj.x.T)).ravel()
    assert E[0] > 0
    assert np.all(E[1:] <= E[:-1] * (1 + 1e-10))
    assert E[-1] < 0.5 * E[0]


def test_rk4_global_error_is_fourth_order(voyager6: VesselModel) -> None:
    x0 = np.array([0.0, 0.0, 0.0, 0.1, -0.05, 0.3, 0.3, -0.1, 0.02, 0.4, -0.3, 0.8])
    tau = np.array([1.0, 0.5, 0.1, 0.02, -0.02, 0.2])
    nu_c = np.array([0.05, 0.02, 0.0])
    T_end = 4.0
    ref = solve_ivp(
        lambda _t, x: np.array(voyager6.dynamics(x, tau, nu_c)).ravel(),
        (0.0, T_end),
        x0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
    ).y[:, -1]
    dts = np.array([0.04, 0.02, 0.01])  # heave and pitch periods ~0.6 s
    errors = []
    for dt in dts:
        traj = simulate(voyager6, tau=tau, duration=T_end, dt=float(dt), x0=x0, nu_c=nu_c)
        errors.append(np.abs(traj.x[-1] - ref).max())
    slope = np.polyfit(np.log(dts), np.log(errors), 1)[0]
    assert 3.5 < slope < 4.5, (slope, errors)


def test_drifts_with_the_current(voyager3: VesselModel) -> None:
    """No load: the relative velocity decays and the vessel moves with the NED current."""
    vc = np.array([0.08, -0.05])
    traj = simulate(
        voyager3,
        tau=np.zeros(3),
        duration=120.0,
        dt=0.05,
        x0=np.array([0, 0, 0.7, 0, 0, 0]),
        nu_c=vc,
    )
    x = traj.x[-1]
    psi = x[2]
    R = np.array([[np.cos(psi), -np.sin(psi)], [np.sin(psi), np.cos(psi)]])
    assert np.allclose(R @ x[3:5], vc, atol=1e-6)
    assert abs(x[5]) < 1e-6


def test_dynamics_jacobians_equal_central_differences(voyager6: VesselModel) -> None:
    jac = dynamics_jacobian(voyager6)
    rng = np.random.default_rng(6)
    h = 1e-6
    for _ in range(5):
        x = rng.normal(size=12) * 0.3
        tau = rng.normal(size=6)
        nu_c = rng.normal(size=3) * 0.1
        A, B = (np.array(M) for M in jac(x, tau, nu_c))
        f = lambda x_, t_, c=nu_c: np.array(voyager6.dynamics(x_, t_, c)).ravel()  # noqa: E731
        A_fd = np.column_stack(
            [(f(x + h * e, tau) - f(x - h * e, tau)) / (2 * h) for e in np.eye(12)]
        )
        B_fd = np.column_stack(
            [(f(x, tau + h * e) - f(x, tau - h * e)) / (2 * h) for e in np.eye(6)]
        )
        assert np.allclose(A, A_fd, rtol=1e-6, atol=1e-7)
        assert np.allclose(B, B_fd, rtol=1e-6, atol=1e-7)


def test_step_jacobians_equal_central_differences(voyager3: VesselModel) -> None:
    step = rk4(voyager3, 0.05)
    jac = step_jacobian(step)
    assert jac.name() == "voyager_3dof_rk4_step_jac"
    rng = np.random.default_rng(7)
    h = 1e-6
    x = rng.normal(size=6)
    tau = rng.normal(size=3)
    nu_c = np.array([0.05, 0.0])
    F, G = (np.array(M) for M in jac(x, tau, nu_c))
    s = lambda x_, t_: np.array(step(x_, t_, nu_c)).ravel()  # noqa: E731
    F_fd = np.column_stack([(s(x + h * e, tau) - s(x - h * e, tau)) / (2 * h) for e in np.eye(6)])
    G_fd = np.column_stack([(s(x, tau + h * e) - s(x, tau - h * e)) / (2 * h) for e in np.eye(3)])
    assert np.allclose(F, F_fd, rtol=1e-6, atol=1e-8)
    assert np.allclose(G, G_fd, rtol=1e-6, atol=1e-8)


def test_linearisation_at_rest_is_the_linear_model(voyager3: VesselModel) -> None:
    lin = linearize(voyager3)
    M, D = voyager3.params.matrices_3dof()
    assert np.allclose(lin.A[:3, 3:], np.eye(3))
    assert np.allclose(lin.A[3:, 3:], -np.linalg.solve(M, D))
    assert np.allclose(lin.B[3:], np.linalg.inv(M))
    assert np.allclose(lin.A[:, :3], 0.0)
