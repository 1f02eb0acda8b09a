"""The LOS yaw-rate reference is rate limited at the thrusters' yaw acceleration (issue 12).

At a waypoint switch the path angle, and so ``psi_d``, jumps; without the limit ``r_d`` steps
to ``r_max`` within one tick. Oracle: the closed form of a rate-limited step,
``r_d,k = min(k r_dot_max dt, r_max)``.
"""

from __future__ import annotations

import numpy as np
import pytest

from gnc.control import bundle_functions, los_function
from gnc.design import default_gains, load_capacity
from gnc.models import fleet

P = fleet.load("voyager")
DT = 0.02


def _r_d_after_switch(f, n: int) -> np.ndarray:
    """r_d over ``n`` ticks on a segment turning 90 deg off the heading (vessel at rest)."""
    size = f.size1_in("y_int")
    y = np.zeros(size)
    r = []
    for _ in range(n):
        out = f(y_int=y, eta=[0.0, 0.0, 0.0], wp_from=[0.0, 0.0], wp_to=[0.0, 10.0], U_d=0.2)
        y = np.array(out["y_int_next"]).ravel()
        r.append(float(np.array(out["nu_d"])[2, 0]))
    return np.array(r)


def test_r_d_ramps_at_the_rate_limit_to_the_saturation():
    g = default_gains(P, controller_rate_hz=1.0 / DT).los
    rate = 0.2  # rad/s^2
    r = _r_d_after_switch(los_function("t", g, DT, r_dot_max=rate), 200)
    k = np.arange(1, r.size + 1)
    np.testing.assert_allclose(r, np.minimum(k * rate * DT, g.r_max), rtol=1e-12, atol=1e-15)
    # without the limit: the step the limit removes
    step = _r_d_after_switch(los_function("t", g, DT), 1)
    assert step[0] == pytest.approx(g.r_max)


def test_the_bundles_limit_is_half_the_yaw_capacity_over_the_yaw_inertia():
    f = {fn.name(): fn for fn in bundle_functions(P, dt=DT)}["voyager_3dof_los"]
    M, _D = P.matrices_3dof()
    rate = 0.5 * load_capacity(P)[2] / M[2, 2]
    r = _r_d_after_switch(f, 5)
    np.testing.assert_allclose(np.diff(r, prepend=0.0), rate * DT, rtol=1e-12)


def test_path_lap_r_d_never_jumps(voyager_library):
    """The basin path lap (four waypoint switches): no tick changes r_d by more than the
    limit (it stepped by up to r_max = 0.3 rad/s before)."""
    from gnc.rt import runtime
    from gnc.sim.loop import run
    from gnc.sim.presets import apply_preset
    from gnc.sim.scenario import Scenario

    sc = apply_preset(Scenario.from_toml("examples/scenarios/path_lap.toml"), "basin")
    res = run(sc, runtime.load(voyager_library))
    log = res.log
    path = np.asarray(log["mode"]) == 3
    r_d = np.asarray(log["nu_d"])[:, 2]
    both = path[1:] & path[:-1]
    M, _D = P.matrices_3dof()
    rate = 0.5 * load_capacity(P)[2] / M[2, 2]
    assert both.sum() > 1000
    assert np.max(np.abs(np.diff(r_d)[both])) <= rate * DT * (1 + 1e-9)
    assert res.passed
