"""The closed loop on the basin plant: actuator limits held at every sample, the lag/slew
case a new user tried, and a plant that really differs from the controllers' model."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.models import fleet
from gnc.rt import runtime
from gnc.rt.angles import wrap_angle
from gnc.sim.loop import run
from gnc.sim.plant import ActuatorOverride, PlantConfig
from gnc.sim.presets import apply_preset, basin_hull
from gnc.sim.scenario import four_corner


@pytest.fixture(scope="module")
def rt(voyager_library):
    return runtime.load(voyager_library)


def _servo_rate_ok(log, slew: float, control_dt: float) -> float:
    """Largest servo angle change per tick over what the slew allows (<= 0 when held)."""
    d = np.abs(np.diff(log["alpha_act"], axis=0))
    return float(d.max() - slew * control_dt)


def test_basin_preset_holds_every_actuator_limit(rt):
    sc = apply_preset(four_corner("voyager", seed=1), "basin")
    res = run(sc, rt)
    log = res.log
    p = fleet.load("voyager")
    slew = p.thruster("port").slew_rate_rad_s
    assert _servo_rate_ok(log, slew, sc.control_dt) <= 1e-12
    # servo range +-90 deg (thrust reversal beyond it)
    assert np.all(np.abs(log["alpha_act"]) <= np.pi / 2 + 1e-12)
    # commanded azimuth directions never jump more than slew x dt per tick
    d_cmd = np.abs(wrap_angle(np.diff(log["alpha_cmd"], axis=0)))
    assert d_cmd.max() <= slew * sc.control_dt + 1e-9
    f_act = log["f_act"]
    assert np.all(np.abs(f_act[:, 0]) <= 1.0 + 1e-12)
    assert np.all(np.hypot(f_act[:, 1], f_act[:, 2]) <= 1.0 + 1e-12)
    # the hull got other forces than commanded (lags, quantisation, deadband)
    assert np.abs(f_act - log["f"]).max() > 0.01
    assert res.passed, res.metrics


def test_slow_actuators_case_passes_the_four_corner_test(rt):
    """Thrust lag 0.3 s and servo slew 1 rad/s: 0.40 m RMSE and 1.45 m maximum error when a
    user wrapped the stack before the allocators knew the servos (issue 12)."""
    slow = PlantConfig(
        kind="basin",
        hull=basin_hull("voyager"),
        actuators=ActuatorOverride(time_constant_s=0.3, slew_rate_rad_s=1.0),
    )
    sc = apply_preset(four_corner("voyager"), "basin").with_(plant=slow)
    res = run(sc, rt)
    assert _servo_rate_ok(res.log, 1.0, sc.control_dt) <= 1e-12
    assert res.passed
    assert res.metrics.vs_reference.position_rmse_m < 0.1


def test_hull_mismatch_changes_the_motion(rt):
    base = four_corner("voyager", timeout_s=20.0)
    nominal = run(base.with_(plant=PlantConfig(kind="basin")), rt).log
    mism = run(base.with_(plant=PlantConfig(kind="basin", hull=basin_hull("voyager"))), rt).log
    n = min(len(nominal["t"]), len(mism["t"]))
    assert np.abs(nominal["x"][:n] - mism["x"][:n]).max() > 1e-3


def test_stack_commands_the_allocators_servo_angles(rt):
    """The hardware commands of the stack take the allocator's servo angles: never a jump of
    more than slew x dt per tick, always inside the servo range."""
    from gnc.rt.stack import ControlStack

    stack = ControlStack(rt, observer="truth", mode="dp")
    stack.reset(np.zeros(3), np.zeros(3))
    slew = fleet.load("voyager").thruster("port").slew_rate_rad_s
    x = np.zeros(6)
    prev = None
    worst = 0.0
    for k in range(300):
        eta_r = np.array([0.3, -0.2, 0.5]) if k < 150 else np.array([-0.2, 0.3, -0.4])
        out = stack.tick(pose=None, x_true=x, eta_r=eta_r)
        if prev is not None:
            d = np.abs(wrap_angle(out.alpha - prev))
            worst = max(worst, float(d.max()))
        prev = out.alpha.copy()
        assert np.all(np.abs(out.alpha) <= np.pi / 2 + 1e-12)
    assert worst <= slew * 0.02 + 1e-9
