"""The hifi plant in the closed loop: the bundle's 'hifi' periods, the harness, the CLI.

Default run (no compilation): a bundle with 40 wave components through its CasADi Functions:
calm water on the hifi plant follows the basin plant, a sea moves the vessel at the wave
frequencies. Slow (one compiled drillship library with 500 components): the CLI's
``gnc verify four-corner --plant hifi --hs 0.03 --tp 1.0`` completes and the passive observer
filters the first-order wave motion out of its estimate (spectra of the estimate and of the
true pose around the observer's wave frequency).
"""

from __future__ import annotations

import dataclasses
import math

import MCSimPython  # noqa: F401  (test extra: missing means a failed set-up, not a skip)
import numpy as np
import pytest

from gnc.errors import ArgumentError
from gnc.hydro.seastate import SeaState
from gnc.sim.plant import PlantConfig
from gnc.sim.presets import apply_preset
from gnc.sim.scenario import Scenario, four_corner


def _hifi(base: Scenario, sea: SeaState | None) -> Scenario:
    basin = apply_preset(base, "basin")
    return basin.with_(plant=dataclasses.replace(basin.plant, kind="hifi"), sea=sea)


@pytest.fixture(scope="module")
def small_runtime():
    """CasADi Functions of a drillship bundle whose hifi tier takes 40 components, with the
    plant's fluid memory (`gnc.plant_hifi.hifi_bundle_inputs`: CSAD, A_inf estimated)."""
    from gnc.bundles import vessel_bundle
    from gnc.codegen import casadi_runtime
    from gnc.models import fleet
    from gnc.plant_hifi import hifi_bundle_inputs

    inputs = hifi_bundle_inputs("drillship")
    return casadi_runtime(vessel_bundle(fleet.load("drillship"), n_waves=40, **inputs))


def test_the_plant_is_the_database_hull_with_the_fitted_a_inf(small_runtime):
    """The record and p_plant carry the fit's A_inf (not the lab file's MA) and the database's
    127.5 kg rigid body (not the fleet's 92.7 kg drillship)."""
    from gnc.hydro.csad import load_csad
    from gnc.hydro.fluid_memory import fit_fluid_memory
    from gnc.models import fleet
    from gnc.models.hull_params import HULL_LAYOUT
    from gnc.sim.hifi_inputs import hifi_plant_vector

    rec = small_runtime.manifest.hifi
    db = load_csad()
    fm = fit_fluid_memory(db, a_inf="estimate", couplings="free")  # A_inf as the bounded fit's
    assert rec.a_inf_source == "estimated" and rec.n_r >= 50
    np.testing.assert_allclose(np.diag(rec.A_inf), np.diag(fm.A_inf), rtol=0.02)
    assert abs(rec.A_inf[2, 2] - db.A_inf[2, 2]) > 0.03 * db.A_inf[2, 2]  # not the file's MA
    np.testing.assert_array_equal(rec.M_RB, db.M_RB)
    base = four_corner("drillship")
    p = hifi_plant_vector(fleet.load("drillship"), _hifi(base, None).plant, base.plant_dt, rec)
    named = dataclasses.replace(_hifi(base, None).plant, hydro="csad")  # a file's plant.hydro
    np.testing.assert_array_equal(
        hifi_plant_vector(fleet.load("drillship"), named, base.plant_dt, rec), p
    )
    sizes = dict(HULL_LAYOUT)
    off = {n: sum(sizes[m] for m, _ in HULL_LAYOUT[:k]) for k, (n, _) in enumerate(HULL_LAYOUT)}
    M_RB = p[off["M_RB"] : off["M_RB"] + 36].reshape(6, 6, order="F")
    M_inv = p[off["M_inv"] : off["M_inv"] + 36].reshape(6, 6, order="F")
    assert M_RB[0, 0] == pytest.approx(127.51, abs=0.01) and fleet.load("drillship").m < 93.0
    # the viscous damping stays the basin plant's (the lab's Bv is not used: gnc.plant_hifi)
    from gnc.sim.plant import plant_vector

    basin = plant_vector(fleet.load("drillship"), apply_preset(base, "basin").plant, base.plant_dt)
    d = slice(off["D"], off["D"] + 36)
    np.testing.assert_array_equal(p[d], basin[d])
    assert not np.allclose(p[d].reshape(6, 6, order="F"), db.D_visc)
    np.testing.assert_allclose(M_inv @ (db.M_RB + rec.A_inf), np.eye(6), atol=1e-9)


def test_calm_water_hifi_run_follows_the_basin_run(small_runtime):
    from gnc.sim.loop import run

    base = four_corner("drillship", observer="passive", max_duration_s=4.0)
    basin = run(apply_preset(base, "basin"), small_runtime).log
    hifi = run(_hifi(base, None), small_runtime).log
    # the hull differs only by the database's added mass and restoring: close, not equal
    dx = np.max(np.abs(hifi["x"][:, 0:2] - basin["x"][:, 0:2]))
    assert np.all(np.isfinite(hifi["x"])) and dx < 0.05


def test_a_sea_moves_the_vessel_at_the_wave_frequencies(small_runtime):
    from gnc.sim.loop import run

    base = four_corner("drillship", observer="passive", max_duration_s=6.0)
    sea = SeaState(Hs=0.03, Tp=1.0, n_components=40, seed=1, direction=math.pi / 2)
    calm = run(_hifi(base, None), small_runtime).log
    wavy = run(_hifi(base, sea), small_runtime).log
    assert wavy.meta["scenario"]["sea"]["Hs"] == 0.03
    d = wavy["x"][:, 1] - calm["x"][:, 1]  # sway: beam sea travelling east
    t = wavy["t"]
    keep = t > 2.0
    spec = np.abs(np.fft.rfft((d[keep] - d[keep].mean()) * np.hanning(keep.sum()))) ** 2
    w = 2 * np.pi * np.fft.rfftfreq(keep.sum(), t[1] - t[0])
    band = (w > 0.5 * 2 * np.pi) & (w < 2.0 * 2 * np.pi)
    assert np.max(np.abs(d)) > 1e-4  # the sea moves it (0.1 mm)
    assert spec[band].sum() > 0.5 * spec[w > 0].sum()  # mostly at the wave frequencies


def test_scenario_and_cli_checks():
    base = four_corner("drillship")
    with pytest.raises(ArgumentError, match="hifi"):
        base.with_(sea=SeaState(Hs=0.03, Tp=1.0))
    with pytest.raises(ArgumentError, match="6 DOF"):
        base.with_(plant=PlantConfig(kind="hifi"), plant_dof=3)
    with pytest.raises(ArgumentError, match="hydro"):
        PlantConfig(kind="basin", hydro="csad")
    s = _hifi(base, SeaState(Hs=0.02, Tp=0.9, spreading=3.0))
    assert Scenario.from_dict(s.to_dict()) == s
    from gnc.sim.hifi_inputs import load_hydro

    with pytest.raises(ArgumentError, match="no hydrodynamic database for 'voyager'"):
        load_hydro("voyager")


def test_sea_example_scenario():
    """examples/scenarios/dp_in_sea.toml: the hifi plant on CSAD and a short-crested sea."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "dp_in_sea.toml"
    s = Scenario.from_toml(path)
    assert s.plant.kind == "hifi" and s.plant.hydro == "csad" and s.vessel == "drillship"
    assert (s.sea.Hs, s.sea.Tp, s.sea.gamma, s.sea.spreading) == (0.03, 1.0, 3.3, 4.0)
    assert s.sea.direction == pytest.approx(math.pi / 4)


def _band_power(t: np.ndarray, y: np.ndarray, w_lo: float, w_hi: float) -> float:
    from scipy.signal import welch

    f, P = welch(y, fs=1.0 / (t[1] - t[0]), nperseg=1024)
    w = 2.0 * np.pi * f
    return float(P[(w > w_lo) & (w < w_hi)].sum())


@pytest.mark.slow
def test_cli_four_corner_hifi_and_the_passive_wave_filter(tmp_path, capsys):
    from gnc.cli import main
    from gnc.observers.noise import load_config
    from gnc.rt.runlog import RunLog

    out = tmp_path / "hifi.npz"
    argv = ["verify", "four-corner", "--vessel", "drillship", "--plant", "hifi", "--hs", "0.03"]
    code = main([*argv, "--tp", "1.0", "--observer", "passive", "--out", str(out)])
    text = capsys.readouterr().out
    # the run completes; its legs are judged on the true pose, which carries the wave motion
    assert code in (0, 1) and "plant hifi" in text and "RESULT:" in text
    log = RunLog.load(out)
    assert log.meta["scenario"]["sea"]["Tp"] == 1.0
    w0 = float(np.min(load_config("drillship")["passive"]["omega_0"]))
    t, x, x_hat = log["t"], log["x"], log["x_hat"]
    for i in range(3):  # x, y, psi: the first-order motion is in the true pose, not in the estimate
        true = _band_power(t, x[:, i], 0.7 * w0, 1.4 * w0)
        est = _band_power(t, x_hat[:, i], 0.7 * w0, 1.4 * w0)
        assert est < (0.3 if i == 1 else 0.1) * true, (i, est, true)  # measured 0.039, 0.21, 0.010
        # while the low-frequency motion (below 0.2 w0: the manoeuvres, the slow drift) is kept
        true_lf = _band_power(t, x[:, i], 0.0, 0.2 * w0)
        est_lf = _band_power(t, x_hat[:, i], 0.0, 0.2 * w0)
        assert 0.8 < est_lf / true_lf < 1.25, (i, est_lf, true_lf)  # measured 1.006, 1.004, 0.946
    # the EKF (no wave model) on the same sea passes the wave motion on: the check can fail
    code = main([*argv, "--tp", "1.0", "--observer", "ekf", "--out", str(out)])
    capsys.readouterr()
    log = RunLog.load(out)
    t, x, x_hat = log["t"], log["x"], log["x_hat"]
    ratios = [
        _band_power(t, x_hat[:, i], 0.7 * w0, 1.4 * w0)
        / _band_power(t, x[:, i], 0.7 * w0, 1.4 * w0)
        for i in (0, 2)
    ]
    assert min(ratios) > 0.2, ratios  # measured 0.79, 0.30
