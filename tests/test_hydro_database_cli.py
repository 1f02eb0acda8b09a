"""``gnc hydro``: show (summary, plots), export (netCDF round trip), drift-table (the basin's
sea states: MCSimPython parity on the same components, the spectral integral)."""

from __future__ import annotations

import MCSimPython  # noqa: F401  (test extra: missing means a failed set-up, not a skip)
import numpy as np
import pytest
import xarray  # noqa: F401  (test extra: missing means a failed set-up, not a skip)

from gnc.cli import main
from gnc.cli.hydro import HS_GRID_M, TP_GRID_S, drift_table


def test_show_and_plots(tmp_path, capsys):
    assert main(["hydro", "show", "--vessel", "csad", "--plots", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "omega  47 values" in out and "heading 36 values" in out
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == ["csad_added_mass.png", "csad_damping.png", "csad_drift.png",
                     "csad_force_rao.png", "csad_motion_rao.png"]
    assert all(p.stat().st_size > 10_000 for p in tmp_path.glob("*.png"))


def test_export_then_show_the_file(tmp_path, capsys):
    from gnc.hydro.csad import load_csad
    from gnc.hydro.database import HydroDatabase

    nc = tmp_path / "csad.nc"
    assert main(["hydro", "export", "--vessel", "csad", "--out", str(nc)]) == 0
    assert HydroDatabase.load(nc) == load_csad()
    assert nc.stat().st_size < 500_000
    capsys.readouterr()
    assert main(["hydro", "show", str(nc)]) == 0
    assert "vessel csad" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["hydro", "show", "--vessel", "voyager"], "no hydrodynamic database for vessel"),
        (["hydro", "show"], "give either --vessel NAME or a database FILE"),
        (["hydro", "show", "missing.nc"], "does not exist"),
        (["hydro", "show", "--vessel", "csad", "--headings", "a,b", "--plots", "x"],
         "--headings must be comma-separated degrees"),
    ],
)
def test_errors_are_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


def _check_rows(rows, tol_spectral):
    for r in rows:
        scale = np.maximum(np.abs(r["mcsim"]), 1e-12)
        assert np.all(np.abs(r["ours"] - r["mcsim"]) / scale < 1e-9), r
        # the realisation's mean drift approaches the spectrum's
        big = np.abs(r["spectral"]) > 1e-3 * np.abs(r["spectral"]).max()
        rel = np.abs(r["ours"] - r["spectral"])[big] / np.abs(r["spectral"])[big]
        assert np.all(rel < tol_spectral), (r, rel)


def _db():
    from gnc.hydro.csad import load_csad

    return load_csad(symmetrise_yaw_drift=False)


def test_drift_table_subgrid():
    """One sea state per peak period: MCSimPython parity to 1e-9, realisation vs spectrum."""
    rows = drift_table(_db(), 135.0, n_components=80, seed=1,
                       hs_m=(0.03,), tp_s=TP_GRID_S)
    assert len(rows) == 4
    assert rows[0]["heading_deg"] == pytest.approx(135.0, abs=0.6)
    _check_rows(rows, 0.05)
    # drift grows with Hs^2
    two = drift_table(_db(), 135.0, n_components=80, seed=1, hs_m=(0.015, 0.03), tp_s=(1.01,))
    np.testing.assert_allclose(two[1]["ours"], 4 * two[0]["ours"], rtol=1e-12)


@pytest.mark.slow
def test_drift_table_all_44_sea_states(tmp_path, capsys):
    rows = drift_table(_db(), 135.0, n_components=60, seed=0)
    assert len(rows) == len(HS_GRID_M) * len(TP_GRID_S) == 44
    _check_rows(rows, 0.05)
    assert main(["hydro", "drift-table", "--vessel", "csad", "--components", "20",
                 "--csv", str(tmp_path / "t.csv"), "--plots", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "largest relative difference ours vs MCSimPython" in out
    assert len((tmp_path / "t.csv").read_text().splitlines()) == 45
    assert (tmp_path / "csad_drift_parity.png").is_file()
