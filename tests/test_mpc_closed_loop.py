"""The compiled MPC bundle in the closed loop: the 4-corner test on every vessel in mode
``mpc``, variant ``thruster`` against PID + dynamic allocation on the basin plant, and the
same library in the hardware loop against the virtual vessel (HIL, separate processes).

Each MPC bundle is a separate library (built on demand, cached by content hash); these tests
build them, so they are slow.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from gnc.models import fleet
from gnc.mpc import MpcConfig
from gnc.rt import runtime
from gnc.sim.loop import run
from gnc.sim.presets import apply_preset
from gnc.sim.scenario import four_corner
from gnc.sim.verify import build_vessel_library


def _mpc_library(scenario, variant: str = "tau") -> Path:
    """The MPC bundle of the scenario's vessel: default `MpcConfig`, its basin as the walls
    (as ``gnc verify --controller mpc`` builds it)."""
    b = scenario.basin
    cfg = MpcConfig(
        dt=scenario.control_dt, variant=variant, walls=(b.x_min, b.x_max, b.y_min, b.y_max)
    )
    return build_vessel_library(
        scenario.vessel, plant_dt=scenario.plant_dt, control_dt=scenario.control_dt, mpc=cfg
    )


@pytest.fixture(scope="module")
def voyager_mpc_library() -> Path:
    return _mpc_library(four_corner("voyager"))


@pytest.mark.slow
@pytest.mark.parametrize("vessel", fleet.names())
def test_four_corner_passes_with_mpc(vessel, voyager_mpc_library):
    """The 4-corner DP test passes in mode 'mpc' (EKF, noisy motion capture), without a
    single fallback to the PID, and the log says which controller ran."""
    sc = four_corner(vessel)
    lib = voyager_mpc_library if vessel == "voyager" else _mpc_library(sc)
    res = run(sc, runtime.load(lib))
    assert res.passed, res.metrics.legs
    assert res.log.meta["controller"] == "mpc"
    assert res.log.meta["mpc_fallbacks"] == 0


def comparison_table(vessel: str = "voyager") -> tuple[dict, dict]:
    """PID + dynamic allocation and MPC variant 'thruster' on the basin plant (the 4-corner
    test, seed 0): ``{label: RunResult}`` and the metrics rows."""
    sc = apply_preset(four_corner(vessel), "basin")
    pid = run(sc, runtime.load(build_vessel_library(vessel, plant_dt=0.01, control_dt=0.02)))
    mpc = run(sc, runtime.load(_mpc_library(sc, "thruster")))
    rows = {}
    for label, r in (("PID + dynamic allocation", pid), ("MPC (b) thruster", mpc)):
        m = r.metrics
        rows[label] = {
            "passed": r.passed,
            "pos_rmse_ref_m": m.vs_reference.position_rmse_m,
            "pos_rmse_goal_m": m.vs_goal.position_rmse_m,
            "yaw_rmse_ref_deg": m.vs_reference.yaw_rmse_deg,
            "thrust_impulse_N_s": m.thrust_impulse_N_s,
            "duration_s": m.duration_s,
        }
    return {"pid": pid, "mpc": mpc}, rows


@pytest.mark.slow
def test_thruster_mpc_against_pid_on_the_basin_plant():
    """Variant (b), the allocation inside the OCP with the actuator rates of the fleet file,
    passes the basin 4-corner test and beats PID + dynamic allocation on the position RMSE
    (against the reference trajectory, the published metric) or on the thrust impulse (the
    issue's check)."""
    runs, rows = comparison_table("voyager")
    for label, row in rows.items():
        print(label, {k: round(v, 4) if isinstance(v, float) else v for k, v in row.items()})
    pid, mpc = rows["PID + dynamic allocation"], rows["MPC (b) thruster"]
    assert pid["passed"] and mpc["passed"]
    assert runs["mpc"].log.meta["mpc_fallbacks"] == 0
    assert (
        mpc["pos_rmse_ref_m"] < pid["pos_rmse_ref_m"]
        or mpc["thrust_impulse_N_s"] < pid["thrust_impulse_N_s"]
    )


@pytest.mark.slow
def test_four_corner_hil_with_mpc(tmp_path, voyager_mpc_library):
    """``gnc hardware run --mode mpc`` on the MPC bundle against the virtual vessel (UDP,
    lock-step, separate processes) passes the 4-corner test with the metrics of the pure
    simulation on the same compiled library (`tests/test_hardware_hil.check_four_corner_hil`)."""
    from test_hardware_hil import check_four_corner_hil

    from gnc.hardware.loop import LoopConfig

    merged = check_four_corner_hil(tmp_path, str(voyager_mpc_library), mode="mpc")
    assert merged["armed"].all()
    assert (merged["mode_id"] == LoopConfig().modes.index("mpc")).all()
    assert merged["mpc_fallbacks"].max() == 0


def test_mpc_config_of_the_tests_is_the_cli_default():
    """The tests' MPC bundle is the one ``gnc verify --controller mpc`` builds (the same
    cache entry): default config, the scenario's basin as the walls."""
    import argparse

    from gnc.cli.verify import _mpc_config

    sc = four_corner("voyager")
    args = argparse.Namespace(controller="mpc", mpc_config=None, mpc_variant="thruster")
    b = sc.basin
    want = dataclasses.replace(
        MpcConfig(variant="thruster"), walls=(b.x_min, b.x_max, b.y_min, b.y_max)
    )
    assert _mpc_config(args, sc) == want


def test_mpc_options_need_the_mpc_controller(capsys):
    """``--mpc-config`` / ``--mpc-variant`` without ``--controller mpc``: a one-line error,
    before any build."""
    from gnc.cli import main

    rc = main(["verify", "four-corner", "--mpc-variant", "thruster"])
    err = capsys.readouterr().err
    assert rc != 0 and "--mpc-variant needs --controller mpc" in err
    assert len(err.strip().splitlines()) == 1


def test_hardware_mode_mpc_needs_an_mpc_bundle(capsys):
    """``gnc hardware run --mode mpc`` without an MPC bundle: a one-line error at start."""
    from gnc.cli import main

    rc = main(["hardware", "run", "--vessel", "voyager", "--stack", "fake", "--mode", "mpc",
               "--duration", "0.1"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and "--mode mpc needs an MPC bundle" in err
