"""LOS guidance under a cross current, waypoint switching, and the bumpless multiplexer."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gnc.control import Los, Mux, PiRff, los_function, mux_function, pi_rff_function
from gnc.design import default_gains
from gnc.models import VesselModel, fleet, rk4

DT = 0.05  # 20 Hz guidance + velocity loop (gains designed for that rate)


@pytest.fixture(scope="module")
def setup():
    p = fleet.load("voyager")
    M, D = p.matrices_3dof()
    g = default_gains(p, controller_rate_hz=1 / DT)
    return rk4(VesselModel(p, dof=3), DT / 2), g, M, D


def _follow(setup, sigma, T):
    """Underactuated path following: surge and yaw by PI-RFF, no sway force; cross current."""
    step, g, M, D = setup
    los = Los(
        los_function("t", replace(g.los, sigma=sigma), DT), [[0, 0], [500, 0]], acceptance_radius=1
    )
    ctl = PiRff(pi_rff_function("t", g.velocity, M, D, DT))
    x = np.array([0.0, 3.0, 0.0, 0.0, 0.0, 0.0])
    nu_c = np.array([0.0, 0.05])  # 0.05 m/s towards east, across the northbound path
    e_y = []
    for _ in range(round(T / DT)):
        out = los.step(x[:3], 0.3)
        tau = ctl.step(x[3:], out["nu_d"], np.zeros(3))
        tau[1] = 0.0  # no sway actuation: the current must be met by crabbing
        for _ in range(2):
            x = np.array(step(x, tau, nu_c)).ravel()
        e_y.append(out["e_y"][0])
    return np.array(e_y), x


def test_integral_los_converges_under_cross_current(setup):
    e_ilos, x = _follow(setup, sigma=setup[1].los.sigma, T=300.0)
    assert abs(e_ilos[-1]) < 0.01
    assert np.abs(e_ilos[-200:]).max() < 0.02
    # it crabs into the current: heading negative (towards the west, against the current)
    assert x[2] < -0.05
    e_los, _ = _follow(setup, sigma=0.0, T=300.0)
    # plain LOS keeps a steady offset under the same current
    assert abs(e_los[-1]) > 0.2
    assert np.ptp(e_los[-200:]) < 1e-3


def test_cross_track_sign_and_switching(setup):
    _, g, _, _ = setup
    f = los_function("t", g.los, DT)
    out = f(y_int=0.0, eta=[5.0, 2.0, 0.0], wp_from=[0.0, 0.0], wp_to=[10.0, 0.0], U_d=0.3)
    assert float(out["e_y"]) == pytest.approx(2.0)
    assert float(out["s"]) == pytest.approx(5.0)
    # to starboard of a northbound path: steer back to port (negative heading)
    assert float(out["psi_d"]) == pytest.approx(-np.arctan(2.0 / g.los.lookahead))
    los = Los(f, [[0, 0], [10, 0], [10, 10]], acceptance_radius=1.0)
    assert los.step([5.0, 0.0, 0.0], 0.3)["segment"][0] == 0
    out = los.step([9.5, 0.0, 0.0], 0.3)
    assert out["segment"][0] == 1
    assert float(out["e_y"][0]) == pytest.approx(0.5)  # south (starboard) of the eastbound leg


def test_mux_bumpless(setup):
    dt, T_blend = 0.02, 2.0
    mux = Mux(mux_function("t", dt, blend_time=T_blend), mode="dp")
    dp, vel, man = np.array([1.0, -0.5, 0.2]), np.array([0.3, 0.0, -0.1]), np.array([-1, 1, 0.0])
    for _ in range(5):
        tau = mux.step("dp", dp, vel, man)
    np.testing.assert_allclose(tau, dp)
    tau_switch = mux.step("manual", dp, vel, man)
    np.testing.assert_allclose(tau_switch, dp, atol=1e-15)  # no bump at the switch
    n = 100
    for _ in range(n):
        tau = mux.step("manual", dp, vel, man)
    want = man + (dp - man) * np.exp(-n * dt / T_blend)
    np.testing.assert_allclose(tau, want, atol=1e-12)
    for _ in range(2000):
        tau = mux.step("manual", dp, vel, man)
    np.testing.assert_allclose(tau, man, atol=1e-9)
    tau = mux.step("velocity", dp, vel, man)
    np.testing.assert_allclose(tau, man, atol=1e-9)
