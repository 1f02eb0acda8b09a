"""Peer cross-check against the public shoeboxpy package (an independent implementation).

shoeboxpy's 6 DOF C_RB has ``-m S(omega)`` in its upper-right block (Fossen: ``-m S(nu_lin)``),
so it drops the force ``m omega x v``; for these checks only, our model is given that block
through its `Hydrodynamics` hook. shoeboxpy also writes restoring directly in body axes
(``-G eta``); ours derives it from the hydrostatic potential, so where roll and pitch are
excited the shoeboxpy form is given through the same hook.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from shoeboxpy.model6dof import Shoebox

from gnc.models import Hydrodynamics, VesselModel, fleet, shoebox, simulate
from gnc.models.vessel import S, coriolis_kirchhoff

SHOEBOXPY_ADDED_MASS = (0.1, 0.2, 1.0, 0.1, 0.1, 0.1)


def shoeboxpy_C_RB(p, nu):
    """shoeboxpy's C_RB: the Kirchhoff form with ``-m S(omega)`` in the upper-right block."""
    C = coriolis_kirchhoff(p.M_RB, nu)
    C[0:3, 3:6] = -p.m * S(nu[3:6])
    return C


def shoeboxpy_g(p, eta):
    """shoeboxpy's restoring: ``-G eta`` in body axes."""
    return -ca.DM(p.G) @ eta


def _params(L, B, T, GM_phi=0.0, GM_theta=0.0):
    return shoebox(
        "peer", L, B, T, added_mass_fractions=SHOEBOXPY_ADDED_MASS, GM_T=GM_phi, GM_L=GM_theta
    )


def test_matches_reference_file_with_shoeboxpy_coriolis(shared_data) -> None:
    data = np.loadtxt(shared_data / "shoebox" / "voyager_tau_step.csv", delimiter=",", skiprows=1)
    model = VesselModel(
        _params(0.99, 0.312, 0.098), dof=6, hydro=Hydrodynamics(C_RB=shoeboxpy_C_RB)
    )
    traj = simulate(model, tau=[1.0, 0.5, 0, 0, 0, 0.2], duration=20.0, dt=0.01)
    assert np.allclose(traj.t[::10], data[:, 0], atol=1e-12)
    assert np.abs(traj.x[::10] - data[:, 1:]).max() < 1e-9


def test_correct_coriolis_differs_by_exactly_the_missing_term(shared_data) -> None:
    """The correct model departs from shoeboxpy; the departure is the ``m omega x v`` force."""
    p = _params(0.99, 0.312, 0.098)
    correct = VesselModel(p, dof=6)
    peer = VesselModel(p, dof=6, hydro=Hydrodynamics(C_RB=shoeboxpy_C_RB))
    data = np.loadtxt(shared_data / "shoebox" / "voyager_tau_step.csv", delimiter=",", skiprows=1)
    traj = simulate(correct, tau=[1.0, 0.5, 0, 0, 0, 0.2], duration=20.0, dt=0.01)
    assert np.abs(traj.x[::10] - data[:, 1:]).max() > 1e-2  # a visible difference over 20 s
    rng = np.random.default_rng(1)
    Minv = np.linalg.inv(p.M)
    for _ in range(50):
        x = rng.normal(size=12) * 0.5
        tau = rng.normal(size=6)
        diff = np.array(
            correct.dynamics(x, tau, np.zeros(3)) - peer.dynamics(x, tau, np.zeros(3))
        ).ravel()
        v, w = x[6:9], x[9:12]
        missing = Minv @ np.concatenate([-p.m * np.cross(w, v), np.zeros(3)])
        assert np.allclose(diff[6:], missing, rtol=0, atol=1e-12)
        assert np.allclose(diff[:6], 0.0, atol=0)


@pytest.mark.parametrize("vessel", ["enterprise", "drillship", "saucer"])
def test_other_fleet_dimensions_and_inputs_against_shoeboxpy(vessel: str) -> None:
    """shoeboxpy called directly: other boxes, 6 DOF loads, roll/pitch restoring, initial spin."""
    ref = fleet.load(vessel)
    L, B, T = ref.L, ref.B, ref.T
    GM_phi, GM_theta = 0.05, 0.3
    tau = np.array([0.8, -0.4, 0.3, 0.02, -0.03, 0.1])
    eta0 = np.array([0.0, 0.0, 0.01, 0.05, -0.03, 0.3])
    nu0 = np.array([0.1, 0.02, 0.0, 0.1, 0.05, -0.2])
    dt, n = 0.01, 1000
    peer = Shoebox(
        L=L, B=B, T=T, GM_phi=GM_phi, GM_theta=GM_theta, eta0=eta0.copy(), nu0=nu0.copy()
    )
    xs = [np.concatenate([peer.eta, peer.nu])]
    for _ in range(n):
        peer.step(tau=tau, dt=dt)
        xs.append(np.concatenate([peer.eta, peer.nu]))
    model = VesselModel(
        _params(L, B, T, GM_phi, GM_theta),
        dof=6,
        hydro=Hydrodynamics(C_RB=shoeboxpy_C_RB, g=shoeboxpy_g),
    )
    traj = simulate(model, tau=tau, duration=n * dt, dt=dt, x0=np.concatenate([eta0, nu0]))
    assert np.abs(traj.x - np.array(xs)).max() < 1e-9
