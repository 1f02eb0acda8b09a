"""DP: reference filter + PID on the 3 DOF Voyager model (controller 50 Hz, plant RK4 100 Hz)."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.control import DpPid, RefFilter, dp_pid_function, ref_filter_function, wrap_angle
from gnc.design import default_gains
from gnc.models import VesselModel, fleet, rk4

DT = 0.02


@pytest.fixture(scope="module")
def setup():
    p = fleet.load("voyager")
    M, D = p.matrices_3dof()
    return rk4(VesselModel(p, dof=3), DT / 2), default_gains(p), M, D


def _run(setup, x0, eta_r, T, *, nu_c=(0.0, 0.0), clip=None, aw="back_calculation", ff=True):
    step, g, M, D = setup
    rf = RefFilter(ref_filter_function("t", g.ref_filter, DT), x0[:3])
    pid = DpPid(dp_pid_function("t", g.dp, DT, M=M, D=D, feedforward=ff, anti_windup=aw))
    x = np.array(x0, dtype=float)
    ach = np.zeros(3)
    xs, refs = [], []
    for _ in range(round(T / DT)):
        r = rf.step(eta_r)
        tau = pid.step(x[:3], x[3:], r["eta_d"], r["eta_d_dot"], r["eta_d_ddot"], tau_ach=ach)
        ach = tau if clip is None else np.clip(tau, -clip, clip)
        for _ in range(2):
            x = np.array(step(x, ach, np.asarray(nu_c))).ravel()
        xs.append(x.copy())
        refs.append(r["eta_d"])
    return np.array(xs), np.array(refs), pid


def test_setpoint_under_constant_current(setup):
    x0 = np.array([1.0, -0.8, 0.4, 0.0, 0.0, 0.0])
    xs, _, pid = _run(setup, x0, np.zeros(3), 150.0, nu_c=(0.06, -0.04))
    err = xs[-1, :3].copy()
    err[2] = wrap_angle(err[2])
    assert np.abs(err[:2]).max() < 1e-3
    assert abs(err[2]) < 1e-3
    assert np.abs(xs[-1, 3:]).max() < 1e-4
    # the integrator holds the current's load: xi is non-zero at the end
    assert np.linalg.norm(pid.xi) > 1e-3
    # without integral action the same loop keeps an offset (an honest contrast)
    step, g, M, D = setup
    from dataclasses import replace

    no_i = replace(g, dp=replace(g.dp, K_i=np.zeros((3, 3))))
    xs_p, _, _ = _run((step, no_i, M, D), x0, np.zeros(3), 150.0, nu_c=(0.06, -0.04))
    assert np.linalg.norm(xs_p[-1, :2]) > 10 * np.linalg.norm(err[:2])


def test_yaw_setpoint_across_pi_turns_short_way(setup):
    x0 = np.array([0.0, 0.0, np.radians(170.0), 0.0, 0.0, 0.0])
    xs, refs, _ = _run(setup, x0, np.array([0.0, 0.0, np.radians(-170.0)]), 60.0)
    psi = np.unwrap(np.r_[x0[2], xs[:, 2]])
    assert psi.min() > np.radians(169.0)  # never turned the long way
    assert psi[-1] == pytest.approx(np.radians(190.0), abs=1e-3)
    assert wrap_angle(xs[-1, 2] - np.radians(-170.0)) == pytest.approx(0.0, abs=1e-3)
    assert np.all(np.abs(refs[:, 2]) <= np.pi + 1e-12)


def test_corner_step_tracking(setup):
    """A 3 m move with a 90 deg turn: reached within 0.25 m / 0.1 rad, small tracking error."""
    x0 = np.zeros(6)
    target = np.array([3.0, 0.0, np.pi / 2])
    xs, refs, _ = _run(setup, x0, target, 60.0)
    e = xs[:, :3] - refs
    e[:, 2] = wrap_angle(e[:, 2])
    assert np.sqrt(np.mean(np.sum(e[:, :2] ** 2, axis=1))) < 0.03
    assert np.degrees(np.sqrt(np.mean(e[:, 2] ** 2))) < 0.5
    final = xs[-1, :3] - target
    assert np.hypot(*final[:2]) < 0.02 and abs(wrap_angle(final[2])) < 0.01


@pytest.mark.parametrize("aw", ["back_calculation", "conditional"])
def test_anti_windup_with_saturation(setup, aw):
    """A 2 m step through a tight clip: with anti-windup the overshoot is bounded and smaller
    than without."""
    g = setup[1]
    from dataclasses import replace

    # an aggressive reference so that the clip saturates for several seconds
    fast = replace(g, ref_filter=replace(g.ref_filter, omega=np.full(3, 1.0)))
    s = (setup[0], fast, setup[2], setup[3])
    clip = np.array([0.4, 0.4, 0.2])
    target = np.array([2.0, 0.0, 0.0])
    over = {}
    for mode in (aw, "none"):
        xs, _, _ = _run(s, np.zeros(6), target, 120.0, clip=clip, aw=mode, ff=False)
        over[mode] = xs[:, 0].max() - 2.0
        if mode == aw:
            assert abs(xs[-1, 0] - 2.0) < 5e-3
    assert over[aw] < 0.1
    assert over["none"] > over[aw] + 0.05
