"""PI-RFF on the 3 DOF Voyager model (controller 50 Hz, plant RK4 100 Hz)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from gnc.control import PiRff, pi_rff_function
from gnc.design import default_gains
from gnc.models import VesselModel, fleet, rk4

DT = 0.02


@pytest.fixture(scope="module")
def setup():
    p = fleet.load("voyager")
    model = VesselModel(p, dof=3)
    M, D = p.matrices_3dof()
    return p, rk4(model, DT / 2), default_gains(p, controller_rate_hz=1 / DT), M, D


def _run(setup, nu_d_fn, T):
    _, step, g, M, D = setup
    ctl = PiRff(pi_rff_function("t", g.velocity, M, D, DT))
    x = np.zeros(6)
    nus = []
    for k in range(round(T / DT)):
        nu_d, nu_d_dot = nu_d_fn(k * DT)
        tau = ctl.step(x[3:], nu_d, nu_d_dot)
        for _ in range(2):
            x = np.array(step(x, tau, np.zeros(2))).ravel()
        nus.append(x[3:].copy())
    return np.array(nus)


def _run_sat(setup, u_d, T, clip, anti_windup):
    """Surge step through a clipping actuator; the achieved load is fed back."""
    _, step, g, M, D = setup
    ctl = PiRff(pi_rff_function("t", g.velocity, M, D, DT, anti_windup=anti_windup))
    x = np.zeros(6)
    ach = np.zeros(3)
    us = []
    for _ in range(round(T / DT)):
        tau = ctl.step(x[3:], [u_d, 0, 0], [0, 0, 0], tau_ach=ach)
        ach = np.clip(tau, -clip, clip)
        for _ in range(2):
            x = np.array(step(x, ach, np.zeros(2))).ravel()
        us.append(x[3])
    return np.array(us)


def _design_loop(g, M, D):
    """Independent linear closed loop (states xi, nu; input nu_d) from the gains."""
    Mi = np.linalg.inv(M)
    A = np.block([[np.zeros((3, 3)), np.eye(3)], [-g.K_i, -(g.K_p + Mi @ D)]])
    B = np.vstack([-np.eye(3), g.K_p + Mi @ D])
    C = np.hstack([np.zeros((3, 3)), np.eye(3)])
    return A, B, C


def _rise_time(t, y, final):
    i10 = np.argmax(y >= 0.1 * final)
    i90 = np.argmax(y >= 0.9 * final)
    return t[i90] - t[i10]


def test_surge_step_rise_time(setup):
    _, _, g, M, D = setup
    T = 30.0
    nus = _run(setup, lambda t: ([0.2, 0.0, 0.0], [0.0, 0.0, 0.0]), T)
    t = DT * np.arange(1, len(nus) + 1)
    tr = _rise_time(t, nus[:, 0], 0.2)
    A, B, C = _design_loop(g.velocity, M, D)
    info = control.step_info(control.ss(A, B[:, [0]], C[[0], :], 0.0))
    assert tr == pytest.approx(info["RiseTime"], rel=0.10)
    assert nus[-1, 0] == pytest.approx(0.2, abs=1e-5)
    assert np.max(np.abs(nus[:, 1:])) < 1e-9


def test_yaw_rate_sinusoid(setup):
    """With the reference acceleration the sinusoid is tracked; without it the error amplitude
    equals the designed sensitivity at that frequency."""
    _, _, g, M, D = setup
    A, B, C = _design_loop(g.velocity, M, D)
    wn = np.sqrt(g.velocity.K_i[2, 2])  # designed yaw natural frequency
    w, amp, T = wn, 0.1, 40.0
    ref = lambda t: ([0, 0, amp * np.sin(w * t)], [0, 0, amp * w * np.cos(w * t)])  # noqa: E731
    nus = _run(setup, ref, T)
    t = DT * np.arange(1, len(nus) + 1)
    late = t > T / 2
    err = nus[late, 2] - amp * np.sin(w * t[late])
    assert np.abs(err).max() < 0.02 * amp
    no_ff = lambda t: ([0, 0, amp * np.sin(w * t)], [0, 0, 0.0])  # noqa: E731
    nus = _run(setup, no_ff, T)
    err = nus[late, 2] - amp * np.sin(w * t[late])
    sens = control.ss(A, B[:, [2]], C[[2], :], 0.0) - 1.0  # e = nu - nu_d
    want = abs(sens(1j * w)) * amp
    assert np.abs(err).max() == pytest.approx(want, rel=0.10)


def test_anti_windup_bounds_overshoot(setup):
    """Surge step through a 1 N clip: the integrator does not wind up."""
    clip = np.array([1.0, 10.0, 10.0])
    over = {}
    for aw in ("none", "back_calculation", "conditional"):
        u = _run_sat(setup, 0.25, 60.0, clip, aw)
        over[aw] = (u.max() - 0.25) / 0.25
        assert u[-1] == pytest.approx(0.25, abs=1e-4)
    assert over["back_calculation"] < 0.05
    assert over["conditional"] < 0.05
    assert over["none"] > over["back_calculation"] + 0.05
