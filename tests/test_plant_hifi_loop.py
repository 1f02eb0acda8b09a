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
    """CasADi Functions of a drillship bundle whose hifi tier takes 40 components."""
    from gnc.bundles import vessel_bundle
    from gnc.codegen import casadi_runtime
    from gnc.hydro.csad import load_csad
    from gnc.models import fleet

    return casadi_runtime(vessel_bundle(fleet.load("drillship"), hydro=load_csad(), n_waves=40))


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
        assert est < (0.3 if i == 1 else 0.1) * true, (i, est, true)  # measured 0.02, 0.16, 0.005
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
