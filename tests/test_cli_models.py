"""The `gnc vessels` and `gnc simulate` commands."""

from __future__ import annotations

import numpy as np

from gnc.cli import main
from gnc.models import VesselModel, fleet, simulate


def test_vessels_table(capsys) -> None:
    assert main(["vessels"]) == 0
    out = capsys.readouterr().out
    for name in ("C/S Voyager", "C/S Enterprise I", "C/S Inocean Cat I Drillship", "C/S Saucer"):
        assert name in out
    assert "tunnel" in out and "vectored" in out


def test_vessel_matrices(capsys) -> None:
    assert main(["vessels", "voyager"]) == 0
    out = capsys.readouterr().out
    assert "M_RB =" in out and "C_A =" in out and "13.7" in out


def test_simulate_writes_csv_and_plot(tmp_path) -> None:
    out, png = tmp_path / "run.csv", tmp_path / "run.png"
    rc = main(
        [
            "simulate",
            "--vessel",
            "voyager",
            "--dof",
            "3",
            "--tau",
            "1,0.2,0.1",
            "--duration",
            "5",
            "--dt",
            "0.01",
            "--current",
            "0.1,90",
            "--out",
            str(out),
            "--plot",
            str(png),
        ]
    )
    assert rc == 0
    header = out.read_text().splitlines()[0]
    assert header == "t,x,y,psi,u,v,r"
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    ref = simulate(
        VesselModel(fleet.load("voyager"), dof=3),
        tau=[1, 0.2, 0.1],
        duration=5,
        dt=0.01,
        nu_c=[0.0, 0.1],
    )
    assert np.allclose(data[:, 1:], ref.x, atol=1e-12)
    assert png.stat().st_size > 10_000


def test_simulate_rejects_bad_tau(tmp_path, capsys) -> None:
    rc = main(["simulate", "--tau", "1,2", "--duration", "1", "--out", str(tmp_path / "x.csv")])
    assert rc == 2
    assert "--tau needs 6 values, got 2" in capsys.readouterr().err
