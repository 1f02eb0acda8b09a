"""The high-fidelity plant (gnc.plant_hifi, gnc.hifi_period).

Oracles: the basin plant (no waves, no fluid memory: the same numbers to 1e-12); the closed
form of a linear surge model with a first-order fluid memory (matrix exponential); an
adaptive high-accuracy integration (scipy solve_ivp) of the same equations under a
time-dependent load (the RK4 must see the load at its stage times and poses).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from gnc.errors import ArgumentError, DimensionError
from gnc.hifi_period import hifi_period_function
from gnc.hydro.seastate import SeaState, realise_sea
from gnc.models import fleet
from gnc.models.hull_params import hull_parameter_size
from gnc.models.parametric import parametric_dynamics
from gnc.models.params import RigidBody
from gnc.plant import basin_step_function
from gnc.plant_hifi import (
    FluidMemoryMatrices,
    hifi_dynamics_function,
    hifi_step_function,
    hifi_wave_load_function,
    wave_coefficient_function,
)
from gnc.sim.hifi_inputs import HifiRecord, database_digest, wave_vector
from gnc.sim.plant import HullMismatch, PlantConfig, plant_vector
from gnc.tick import basin_period_function

DT = 0.01


def _random_inputs(step, rng):
    nf, na = int(step.numel_in("f_cmd")), int(step.numel_in("a"))
    n_az = int(step.numel_in("alpha_cmd"))
    return {
        "x": rng.normal(size=12) * 0.2,
        "a": rng.normal(size=na) * 0.3,
        "f_cmd": rng.normal(size=nf),
        "alpha_cmd": rng.normal(size=n_az),
        "alpha_given": float(rng.integers(0, 2)),
        "env": rng.normal(size=8) * 0.1,
    }


@pytest.mark.parametrize("vessel", ["voyager", "drillship"])
def test_calm_water_without_memory_is_the_basin_plant(vessel):
    p = fleet.load(vessel)
    basin = basin_step_function(p, DT)
    hifi = hifi_step_function(p, DT)
    pp = plant_vector(p, PlantConfig(kind="basin", hull=HullMismatch(mass_scale=1.2)), DT)
    rng = np.random.default_rng(1)
    for _ in range(5):
        ins = _random_inputs(basin, rng)
        want = basin(**ins, p_plant=pp)
        got = hifi(**ins, t=rng.uniform(0, 100), wave_w=[], wave_c=[], p_plant=pp)
        for name in ("x_next", "a_next", "f_act", "alpha_used"):
            np.testing.assert_allclose(
                np.array(got[name]), np.array(want[name]), rtol=0, atol=1e-12, err_msg=name
            )


def _surge_vessel():
    """Drillship with the centre of gravity at the origin and no quadratic damping: surge is
    a decoupled linear DOF."""
    p = fleet.load("drillship")
    rb = p.rigid_body
    return dataclasses.replace(
        p,
        rigid_body=RigidBody(m=rb.m, r_g=np.zeros(3), I_g=np.asarray(rb.I_g)),
        D_quad=np.zeros(6),
    )


def test_fluid_memory_in_surge_equals_the_closed_form():
    p = _surge_vessel()
    # a two-state retardation model in surge: mu = Cr x_r, x_r' = Ar x_r + Br nu
    Ar = np.array([[-1.5, 2.0], [-2.0, -1.5]])
    Br = np.zeros((2, 6))
    Br[0, 0], Br[1, 0] = 30.0, -10.0
    Cr = np.zeros((6, 2))
    Cr[0, 0], Cr[0, 1] = 2.0, 1.0
    f = hifi_dynamics_function(p.name, memory=FluidMemoryMatrices(Ar, Br, Cr))
    step = hifi_step_function(p, DT, memory=FluidMemoryMatrices(Ar, Br, Cr))
    pp = plant_vector(p, PlantConfig(kind="basin"), DT)
    assert int(f.numel_in("x")) == 15 and int(step.numel_in("x")) == 14
    X = 3.0  # constant surge force [N] from env (body load w_X)
    env = np.zeros(8)
    env[3] = X
    nf = int(step.numel_in("f_cmd"))
    x = np.zeros(14)
    a = np.zeros(int(step.numel_in("a")))
    n = 300
    al = np.zeros(int(step.numel_in("alpha_cmd")))
    for k in range(n):
        out = step(
            x=x, a=a, t=k * DT, wave_w=[], wave_c=[], f_cmd=np.zeros(nf), alpha_cmd=al,
            alpha_given=0.0, env=env, p_plant=pp,
        )  # fmt: skip
        x = np.array(out["x_next"]).ravel()
    m = p.M[0, 0]
    d = p.D[0, 0]
    # z = [x_n, u, x_r1, x_r2]: x_n' = u; m u' = X - d u - Cr[0] x_r; x_r' = Ar x_r + Br[:, 0] u
    A = np.zeros((5, 5))
    A[0, 1] = 1.0
    A[1, 1] = -d / m
    A[1, 2:4] = -Cr[0] / m
    A[1, 4] = X / m
    A[2:4, 1] = Br[:, 0]
    A[2:4, 2:4] = Ar
    z = expm(A * n * DT) @ np.array([0.0, 0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(x[[0, 6, 12, 13]], z[:4], rtol=1e-8, atol=1e-10)
    assert np.max(np.abs(x[[1, 2, 3, 4, 5, 7, 8, 9, 10, 11]])) < 1e-12
    # the memory does act: without it the surge speed differs by more than 1 %
    assert abs(z[1] - X / d * (1 - np.exp(-d / m * n * DT))) > 0.01 * abs(z[1])


@pytest.fixture(scope="module")
def csad_sea():
    """CSAD's database (MCSimPython's installed data) and a short-crested sea on it."""
    from gnc.hydro.csad import load_csad
    from gnc.hydro.loads import wave_load_model

    db = load_csad()
    sea = realise_sea(SeaState(Hs=0.04, Tp=1.1, n_components=100, seed=2, spreading=3.0), g=db.g)
    model = wave_load_model(db, sea)
    dd = tuple(int(i) for i in model.drift_dofs)
    record = HifiRecord(
        step="", n_r=0, n_waves=120, heading=tuple(model.heading), drift_dofs=dd,
        interpolation=model.interpolation, A_inf=db.A_inf, C=db.C, M_RB=db.M_RB,
        a_inf_source="database", database=db.source,
        database_sha256=database_digest(db),
    )  # fmt: skip
    return db, model, record


@pytest.mark.parametrize("qtf", ["newman", "geometric"])
def test_wave_load_equals_the_numpy_loads(csad_sea, qtf):
    """The compiled plant's loads against `gnc.hydro.loads.WaveLoadModel` (the NumPy oracle),
    both off-diagonal QTFs (the geometric one: square roots of the interpolated drift)."""
    import dataclasses

    _db, model, rec = csad_sea
    model = dataclasses.replace(model, qtf=qtf)
    fn = hifi_wave_load_function(
        "csad", n_waves=rec.n_waves, heading=rec.heading, drift_dofs=rec.drift_dofs, qtf=qtf
    )
    wave = wave_vector(model, rec)  # 100 components padded to 120
    rng = np.random.default_rng(4)
    for _ in range(6):
        t = rng.uniform(0.0, 600.0)
        eta = np.concatenate(
            [rng.uniform(-3, 3, 2), rng.normal(size=3) * 0.05, [rng.uniform(-7, 7)]]
        )
        got = fn(t, eta, wave)
        want = model.evaluate(t, eta)
        scale = np.max(np.abs(want["tau_wf"]))
        assert scale > 1.0  # a real load [N]
        np.testing.assert_allclose(np.array(got[1]).ravel(), want["tau_wf"], atol=1e-9 * scale)
        np.testing.assert_allclose(
            np.array(got[2]).ravel(), want["tau_mean"] + want["tau_sv"], atol=1e-9 * scale
        )
        np.testing.assert_allclose(np.array(got[0]).ravel(), want["tau_wave"], atol=1e-9 * scale)
    calm = fn(1.0, np.zeros(6), wave_vector(None, rec))
    assert np.all(np.array(calm[0]) == 0.0)


def test_waves_enter_at_the_stage_times_and_poses(csad_sea):
    _db, model, rec = csad_sea
    p = fleet.load("drillship")
    Ar = np.array([[-2.0]])
    Br = np.zeros((1, 6))
    Br[0, 1] = 20.0
    Cr = np.zeros((6, 1))
    Cr[1, 0] = 1.5
    mem = FluidMemoryMatrices(Ar, Br, Cr)
    dd = rec.drift_dofs
    step = hifi_step_function(p, DT, n_waves=rec.n_waves, drift_dofs=dd, memory=mem)
    coef = wave_coefficient_function(
        p.name, n_waves=rec.n_waves, heading=rec.heading, drift_dofs=dd
    )
    pp = plant_vector(p, PlantConfig(kind="basin"), DT)
    nh = hull_parameter_size()
    base = parametric_dynamics(p.name, 6)
    wave = wave_vector(model, rec)
    x0 = np.zeros(13)
    x0[5] = 0.7  # heading: the tables are held at it (the step takes them as an input)
    c = np.array(coef(x0[5], wave)).ravel()

    def rhs(t, z):
        xr = z[12:13]
        eta_held = np.concatenate([z[0:5], [x0[5]]])
        tau = model.evaluate(t, eta_held)["tau_wave"] - Cr @ xr
        xd = np.array(base(z[0:12], tau, np.zeros(3), pp[:nh])).ravel()
        return np.concatenate([xd, Ar @ xr + Br @ z[6:12]])

    t0, T = 40.0, 1.0
    ref = solve_ivp(rhs, (t0, t0 + T), x0, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]
    x = x0.copy()
    nf, n_az = int(step.numel_in("f_cmd")), int(step.numel_in("alpha_cmd"))
    a = np.zeros(int(step.numel_in("a")))
    w = wave[: 5 * rec.n_waves]
    for kk in range(round(T / DT)):
        out = step(
            x=x, a=a, t=t0 + kk * DT, wave_w=w, wave_c=c, f_cmd=np.zeros(nf),
            alpha_cmd=np.zeros(n_az), alpha_given=0.0, env=np.zeros(8), p_plant=pp,
        )  # fmt: skip
        x = np.array(out["x_next"]).ravel()
    scale = np.max(np.abs(ref[[6, 7, 8, 11]]))
    assert scale > 1e-3  # the waves move the vessel
    # RK4 at h = 0.01 s: error ~ (w h)^4 ~ 1e-5; a load held over the step: ~ w h ~ 6e-2
    np.testing.assert_allclose(x, ref, rtol=0, atol=2e-5 * max(scale, np.max(np.abs(ref))))


def test_period_equals_the_basin_period_in_calm_water():
    from gnc.bundles import vessel_bundle

    p = fleet.load("voyager")
    b = vessel_bundle(p)
    by_name = {f.name(): f for f in b.functions}
    tick = by_name["voyager_3dof_tick_passive"]
    basin = basin_period_function(tick, basin_step_function(p, DT), p, 2)
    hifi = hifi_period_function(tick, hifi_step_function(p, DT), p, 2, DT)
    assert hifi.name() == "voyager_3dof_tick_passive_period_hifi"
    rng = np.random.default_rng(3)
    ins = {n: rng.normal(size=int(basin.numel_in(n))) * 0.1 for n in basin.name_in()}
    ins["pose_valid"] = np.ones(1)
    ins["mask"] = np.ones(int(basin.numel_in("mask")))
    ins["p_plant"] = plant_vector(p, PlantConfig(kind="basin"), DT)
    want = basin(**ins)
    got = hifi(**ins, t=12.5, wave=np.zeros(0))
    for name in want:
        np.testing.assert_allclose(np.array(got[name]), np.array(want[name]), atol=1e-12)


def test_bad_inputs_are_one_line_errors():
    p = fleet.load("voyager")
    with pytest.raises(ArgumentError, match="Hurwitz"):
        FluidMemoryMatrices(np.array([[0.5]]), np.zeros((1, 6)), np.zeros((6, 1)))
    with pytest.raises(DimensionError, match="C_coupling"):
        hifi_step_function(p, DT, C_coupling=np.eye(3))
    with pytest.raises(ArgumentError, match="n_waves"):
        wave_coefficient_function("v", n_waves=1, heading=[0.0, 6.3], drift_dofs=())
    with pytest.raises(ArgumentError, match="zero diagonal"):
        hifi_step_function(p, DT, C_coupling=np.eye(6))
    with pytest.raises(ArgumentError, match="Ar, Br, Cr"):
        hifi_step_function(p, DT, memory=object())


def test_hifi_record_round_trips_through_the_manifest(csad_sea):
    """Manifest.hifi is typed and schema-checked: the record survives its JSON form, the
    default QTF is not written (default builds keep their hash), a bad QTF is refused."""
    import dataclasses

    from gnc.errors import ConfigError
    from gnc.rt.manifest import Manifest

    _db, _model, rec = csad_sea
    for r in (rec, dataclasses.replace(rec, qtf="geometric")):
        m = Manifest(hifi=r)
        back = Manifest.from_json(m.to_json())
        assert back.hifi == r and back.hifi.qtf == r.qtf
        np.testing.assert_array_equal(back.hifi.M_RB, rec.M_RB)
    assert "qtf" not in rec.to_json()
    bad = Manifest(hifi=rec).to_json()
    bad["hifi"]["qtf"] = "full"
    with pytest.raises(ConfigError, match="qtf"):
        Manifest.from_json(bad)
