"""Third-order reference filter: poles, exact discretisation, step, derivatives, limits, yaw."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

from gnc.control import RefFilter, ref_filter_function, ref_filter_matrices
from gnc.design import RefFilterGains

OMEGA = np.array([0.3, 0.5, 0.8])


@pytest.mark.parametrize("delta", [np.array([0.7, 1.3, 2.0]), np.array([1.0, 1.0, 1.0])])
def test_eigenvalues_are_polynomial_roots(delta):
    A, _ = ref_filter_matrices(OMEGA, delta)
    want = np.concatenate(
        [
            np.roots(np.polymul([1.0, w], [1.0, 2 * d * w, w * w]))
            for w, d in zip(OMEGA, delta, strict=True)
        ]
    )
    got = np.linalg.eigvals(A)
    # a triple root (delta = 1) is defective: eigenvalues are then accurate to ~eps^(1/3)
    tol = 1e-9 if np.all(delta != 1.0) else 1e-4
    np.testing.assert_allclose(np.sort_complex(got), np.sort_complex(want), atol=tol)
    # the characteristic polynomial itself is exact
    np.testing.assert_allclose(
        np.poly(A), np.poly(want).real, atol=1e-9 * np.abs(np.poly(want)).max()
    )


def test_exact_discretisation_matches_ode():
    g = RefFilterGains(omega=OMEGA, delta=[0.8, 1.0, 1.5])
    dt = 0.1
    f = ref_filter_function("t", g, dt)
    A, B = ref_filter_matrices(g.omega, g.delta)
    rng = np.random.default_rng(1)
    x0 = rng.normal(size=9) * 0.3
    eta_r = np.array([2.0, -1.0, 0.4])
    sol = solve_ivp(lambda t, x: A @ x + B @ eta_r, (0, dt), x0, rtol=1e-12, atol=1e-14)
    x1 = np.array(f(x0, eta_r)[0]).ravel()
    np.testing.assert_allclose(x1, sol.y[:, -1], atol=1e-10)
    # discrete poles are exp(s dt) of the continuous ones: stable for any dt
    Phi = sla.expm(A * 5.0)
    assert np.max(np.abs(np.linalg.eigvals(Phi))) < 1.0


@pytest.mark.parametrize("delta", [1.0, 1.5])
def test_step_no_overshoot_zero_error(delta):
    g = RefFilterGains(omega=OMEGA, delta=delta)
    rf = RefFilter(ref_filter_function("t", g, 0.02), [0.0, 0.0, 0.0])
    target = np.array([3.0, -2.0, 1.0])
    traj = np.array([rf.step(target)["eta_d"] for _ in range(int(200 / 0.02))])
    np.testing.assert_allclose(traj[-1], target, atol=1e-6)
    frac = traj / target
    assert np.all(frac <= 1.0 + 1e-12), f"overshoot {frac.max() - 1}"
    assert np.all(np.diff(frac, axis=0) >= -1e-12)  # monotone


def test_derivative_outputs_consistent():
    """eta_d_dot and eta_d_ddot equal central differences of eta_d to O(dt^2)."""
    g = RefFilterGains(omega=OMEGA, delta=[0.9, 1.0, 1.4])
    errs = []
    for dt in (0.04, 0.02):
        rf = RefFilter(ref_filter_function("t", g, dt), [0.0, 0.0, 0.0])
        outs = [rf.step([1.0, 2.0, -0.5]) for _ in range(int(10 / dt))]
        pos = np.array([o["eta_d"] for o in outs])
        vel = np.array([o["eta_d_dot"] for o in outs])
        acc = np.array([o["eta_d_ddot"] for o in outs])
        dv = (pos[2:] - pos[:-2]) / (2 * dt) - vel[1:-1]
        da = (vel[2:] - vel[:-2]) / (2 * dt) - acc[1:-1]
        errs.append((np.abs(dv).max(), np.abs(da).max()))
    (v1, a1), (v2, a2) = errs
    assert v1 < 1e-3 and a1 < 1e-3
    assert 3.5 < v1 / v2 < 4.5 and 3.5 < a1 / a2 < 4.5  # second order


def test_limits_respected_and_converges():
    v_max, a_max = np.array([0.15, 0.1, 0.2]), np.array([0.03, 0.02, 0.1])
    g = RefFilterGains(omega=[0.4, 0.4, 0.8], delta=1.0, v_max=v_max, a_max=a_max)
    rf = RefFilter(ref_filter_function("t", g, 0.02), [0.0, 0.0, 0.0])
    target = np.array([5.0, -4.0, 1.5])
    outs = [rf.step(target) for _ in range(int(150 / 0.02))]
    vel = np.array([o["eta_d_dot"] for o in outs])
    acc = np.array([o["eta_d_ddot"] for o in outs])
    pos = np.array([o["eta_d"] for o in outs])
    assert np.all(np.abs(vel) <= v_max + 1e-12)
    assert np.all(np.abs(acc) <= a_max + 1e-12)
    np.testing.assert_allclose(pos[-1], target, atol=1e-3)
    overshoot = np.max(pos / target, axis=0) - 1.0
    assert np.all(overshoot < 0.05), overshoot  # measured: bounded overshoot under limits


def test_yaw_turns_short_way():
    g = RefFilterGains(omega=[0.5, 0.5, 0.5], delta=1.0)
    dt = 0.02
    start = np.radians(170.0)
    rf = RefFilter(ref_filter_function("t", g, dt), [0.0, 0.0, start])
    outs = [rf.step([0.0, 0.0, np.radians(-170.0)]) for _ in range(int(40 / dt))]
    rates = np.array([o["eta_d_dot"][2] for o in outs])
    psi = np.array([o["eta_d"][2] for o in outs])
    assert np.all(rates >= -1e-12)  # turns positive (through 180 deg)
    travelled = np.unwrap(np.r_[start, psi])[-1] - start
    assert travelled == pytest.approx(np.radians(20.0), abs=1e-5)
    assert psi[-1] == pytest.approx(np.radians(-170.0), abs=1e-5)
    assert np.all(np.abs(psi) <= np.pi + 1e-12)
