"""The basin plant: actuator models against closed forms, the parametric hull against the
nominal model, and the closed loop on the basin plant (servo rates, the lag/slew case)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gnc.errors import ArgumentError, ParameterError
from gnc.models import VesselModel, fleet, rk4
from gnc.models.actuators import ActuatorDynamics, actuator_parameter_vector
from gnc.models.hull_params import hull_parameter_vector
from gnc.models.parametric import parametric_rk4
from gnc.plant import basin_step_function
from gnc.sim.plant import ActuatorOverride, HullMismatch, PlantConfig, plant_params, plant_vector
from gnc.sim.scenario import Scenario

DT = 0.01


def _vessel(**actuator: object):
    """Voyager with the given actuator values on every thruster (others ideal)."""
    p = fleet.load("voyager")
    slew = actuator.pop("slew", None)
    ths = []
    for t in p.thrusters:
        args = dict(actuator)
        if t.kind != "azimuth":
            args.pop("servo_range_rad", None)
        act = ActuatorDynamics(**args)  # type: ignore[arg-type]
        ths.append(
            dataclasses.replace(
                t, actuator=act, slew_rate_rad_s=slew if t.kind == "azimuth" else None
            )
        )
    return dataclasses.replace(p, thrusters=tuple(ths))


def _steps(params, f_cmd: np.ndarray, n: int, *, alpha=None, a0=None):
    """Run the compiled-to-be basin step (CasADi) ``n`` times on a fixed command."""
    step = basin_step_function(params, DT)
    p = plant_vector(params, PlantConfig(kind="basin"), DT)
    x = np.zeros(12)
    a = np.zeros(int(step.numel_in("a"))) if a0 is None else np.asarray(a0, float)
    n_az = int(step.numel_in("alpha_cmd"))
    al = np.zeros(n_az) if alpha is None else np.asarray(alpha, float)
    given = 0.0 if alpha is None else 1.0
    hist_a, hist_f = [], []
    for _ in range(n):
        out = step(
            x=x, a=a, f_cmd=f_cmd, alpha_cmd=al, alpha_given=given, env=np.zeros(8), p_plant=p
        )
        x = np.array(out["x_next"]).ravel()
        a = np.array(out["a_next"]).ravel()
        hist_a.append(a)
        hist_f.append(np.array(out["f_act"]).ravel())
    return np.array(hist_a), np.array(hist_f)


def test_first_order_lag_matches_closed_form():
    tau = 0.3
    params = _vessel(time_constant_up_s=tau, time_constant_down_s=tau)
    f = np.array([0.6, 0.0, 0.0, 0.0, 0.0])
    a, _ = _steps(params, f, 100)
    k = np.arange(1, 101)
    np.testing.assert_allclose(a[:, 1], 0.6 * (1.0 - np.exp(-k * DT / tau)), atol=1e-12)


def test_rate_limited_step_matches_closed_form():
    params = _vessel(spin_rate_up_N_s=0.5)
    f = np.array([0.8, 0.0, 0.0, 0.0, 0.0])
    a, _ = _steps(params, f, 250)
    k = np.arange(1, 251)
    np.testing.assert_allclose(a[:, 1], np.minimum(0.5 * k * DT, 0.8), atol=1e-12)


def test_servo_slew_and_force_from_the_actual_angle():
    params = _vessel(slew=1.0)
    # port azimuth (forces 1, 2) commanded to 1 rad at 0.5 N
    f = np.zeros(5)
    f[1:3] = 0.5 * np.array([math.cos(1.0), math.sin(1.0)])
    a, fa = _steps(params, f, 150)
    k = np.arange(1, 151)
    theta = a[:, 2]
    np.testing.assert_allclose(theta, np.minimum(k * DT * 1.0, 1.0), atol=1e-12)
    # the hull gets the force along the actual servo angle, not the commanded direction
    np.testing.assert_allclose(np.arctan2(fa[:, 2], fa[:, 1]), theta, atol=1e-12)
    np.testing.assert_allclose(np.hypot(fa[:, 1], fa[:, 2]), 0.5, atol=1e-12)


def test_servo_range_reverses_thrust():
    params = _vessel(slew=100.0, servo_range_rad=(-math.pi / 2, math.pi / 2))
    ang = math.radians(135.0)
    f = np.zeros(5)
    f[1:3] = 0.4 * np.array([math.cos(ang), math.sin(ang)])
    a, fa = _steps(params, f, 5)
    assert a[-1, 2] == pytest.approx(math.radians(-45.0), abs=1e-12)
    assert a[-1, 3] == pytest.approx(-0.4, abs=1e-12)
    np.testing.assert_allclose(fa[-1, 1:3], f[1:3], atol=1e-12)


def test_pwm_quantisation_step_and_deadband():
    pulse = (1475.0, 1575.0, 1675.0)
    params = _vessel(pulse_us=pulse)
    count_us = 1e6 / (50.0 * 4096)
    step_N = 1.0 * count_us / 100.0  # max_force_N x one count over the 100 us span
    assert step_N == pytest.approx(0.0488, abs=1e-4)
    rng = np.random.default_rng(3)
    for T in rng.uniform(0.05, 0.95, 20):
        f = np.array([0.0, T, 0.0, 0.0, 0.0])
        a, _ = _steps(params, f, 1)
        got = a[0, 3]
        pulse_q = pulse[1] + got / 1.0 * 100.0
        # on the PCA9685 grid, within half a count of the demanded pulse
        assert abs(pulse_q / count_us - round(pulse_q / count_us)) < 1e-6
        assert abs(got - T) <= 0.5 * step_N + 1e-12
    dead = _vessel(deadband_N=0.05)
    a, _ = _steps(dead, np.array([0.04, 0.0, 0.0, 0.0, 0.0]), 3)
    assert np.all(a[:, 1] == 0.0)


def test_parametric_hull_equals_the_nominal_model():
    p = fleet.load("voyager")
    step = rk4(VesselModel(p, dof=6), DT)
    par = parametric_rk4("voyager", DT, 6)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x = rng.normal(size=12) * 0.2
        tau, nc = rng.normal(size=6), rng.normal(size=3) * 0.05
        want = np.array(step(x, tau, nc)).ravel()
        got = np.array(par(x, tau, nc, hull_parameter_vector(p, 6))).ravel()
        np.testing.assert_allclose(got, want, atol=1e-14)


def test_mass_mismatch_changes_the_plant_by_the_closed_form():
    p = fleet.load("voyager")
    hp = plant_params(p, PlantConfig(kind="basin", hull=HullMismatch(mass_scale=2.0)))
    assert hp.m == pytest.approx(2 * p.m)
    # from rest under a surge force X (the shoebox is diagonal in surge):
    # u(t) = X / D_11 (1 - exp(-D_11 t / M_11)), exact; RK4 at 1 ms is within 1e-12
    par = parametric_rk4("voyager", 1e-3, 6)
    tau = np.array([1.0, 0, 0, 0, 0, 0])
    for params in (p, hp):
        x = np.zeros(12)
        for _ in range(1000):
            x = np.array(par(x, tau, np.zeros(3), hull_parameter_vector(params, 6))).ravel()
        M11, D11 = params.M[0, 0], params.D[0, 0]
        assert x[6] == pytest.approx(1.0 / D11 * (1.0 - math.exp(-D11 * 1.0 / M11)), abs=1e-10)
    assert hp.M[0, 0] > 1.5 * p.M[0, 0]


def test_thruster_depth_excites_roll_and_pitch():
    p = fleet.load("voyager")
    cfg = PlantConfig(kind="basin", hull=HullMismatch(thruster_z_m=0.1))
    B_deep = plant_vector(p, cfg, DT)
    B_flat = plant_vector(p, PlantConfig(kind="basin"), DT)
    assert not np.allclose(B_deep, B_flat)
    hp = plant_params(p, cfg)
    assert all(t.position[2] == 0.1 for t in hp.thrusters)


def test_overrides_and_validation():
    p = fleet.load("voyager")
    cfg = PlantConfig(
        kind="basin", actuators=ActuatorOverride(time_constant_s=0.3, slew_rate_rad_s=1.0)
    )
    hp = plant_params(p, cfg)
    assert all(t.actuator.time_constant_up_s == 0.3 for t in hp.thrusters)
    assert [t.slew_rate_rad_s for t in hp.thrusters] == [None, 1.0, 1.0]
    with pytest.raises(ArgumentError, match="did you mean 'mass_scale'"):
        PlantConfig.from_dict({"kind": "basin", "hull": {"mas_scale": 2.0}})
    with pytest.raises(ArgumentError, match="need plant.kind = 'basin'"):
        PlantConfig(hull=HullMismatch(mass_scale=2.0))
    with pytest.raises(ArgumentError, match="numeric"):
        HullMismatch(mass_scale="heavy")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="did you mean 'deadband_N'"):
        ActuatorDynamics.from_dict({"deadband": 0.1})
    with pytest.raises(ParameterError, match="servo_range_rad"):
        ActuatorDynamics(servo_range_rad=(0.5, 1.0))
    with pytest.raises(ArgumentError, match="6 DOF"):
        Scenario.from_dict(
            {
                "name": "s",
                "vessel": "voyager",
                "goals": [{"eta": [0, 0, 0]}],
                "plant_dof": 3,
                "plant": {"kind": "basin"},
            }
        )
    sc = Scenario.from_dict(
        {
            "name": "s",
            "vessel": "voyager",
            "goals": [{"eta": [0, 0, 0]}],
            "plant": {"kind": "basin", "hull": {"mass_scale": 1.2}},
        }
    )
    assert sc.plant.hull.mass_scale == 1.2
    assert Scenario.from_dict(sc.to_dict()) == sc


def test_fleet_actuator_data_is_complete_and_sourced():
    for name in fleet.names():
        p = fleet.load(name)
        for t in p.thrusters:
            assert t.actuator.provenance, f"{name}.{t.name}: actuator data without provenance"
            assert not t.actuator.is_ideal, f"{name}.{t.name}: no actuator dynamics"
            if t.kind == "azimuth":
                assert t.slew_rate_rad_s is not None, f"{name}.{t.name}: no servo slew rate"
        v = actuator_parameter_vector(p.thrusters, DT)
        assert np.all(np.isfinite(v))
