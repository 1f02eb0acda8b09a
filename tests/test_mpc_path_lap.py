"""The compiled MPC bundle on the path-following lap (examples/scenarios/path_lap.toml): the
mission's path leg in mode ``mpc_path``, its DP leg in mode ``mpc``, against the PID bundle's
ILOS + PI-RFF lap (C/S Voyager, EKF, ideal plant).

The MPC library is `test_mpc_closed_loop`'s (default `MpcConfig`, the basin as walls: the
same content hash, built once per session); slow.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from test_mpc_closed_loop import _mpc_library

from gnc.rt import runtime
from gnc.rt.modes import Mode
from gnc.sim.loop import run
from gnc.sim.scenario import Scenario

LAP = Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "path_lap.toml"


def path_lap_table() -> dict[str, dict]:
    """The lap with the PID and with the MPC: per controller the run and the path leg's
    cross-track RMSE and maximum [m], time to the last waypoint [s], the mission's thrust
    impulse [N s] and the largest per-tick load change at the path -> DP switch [N]."""
    from gnc.sim.verify import build_vessel_library

    sc = Scenario.from_toml(LAP)
    libs = {
        "pid": build_vessel_library(sc.vessel, plant_dt=sc.plant_dt, control_dt=sc.control_dt),
        "mpc": _mpc_library(sc),
    }
    rows = {}
    for label, lib in libs.items():
        r = run(sc, runtime.load(lib), controller=label)
        m = r.metrics
        leg = m.legs[0]
        rows[label] = {
            "run": r,
            "passed": r.passed,
            "cross_track_rmse_m": leg.cross_track_rmse_m,
            "cross_track_max_m": leg.cross_track_max_m,
            "time_to_last_s": leg.time_to_last_s,
            "thrust_impulse_N_s": m.thrust_impulse_N_s,
            "switch_tau_jump": m.switches[0].tau_jump,
        }
    return rows


@pytest.mark.slow
def test_path_lap_passes_on_the_mpc():
    """The lap passes on the MPC without a fallback, its path leg ran in mode ``mpc_path``
    and its DP leg in ``mpc``, the switch between them bumpless (no larger load step than the
    PID lap's path -> dp switch), and the MPC's true cross-track RMSE is below the PID's
    (ideal plant: the MPC's own model)."""
    rows = path_lap_table()
    for label, row in rows.items():  # the table, in the test's output
        print(label, {k: v for k, v in row.items() if k != "run"})
    pid, mpc = rows["pid"], rows["mpc"]
    assert pid["passed"] and mpc["passed"], rows
    log = mpc["run"].log
    assert log.meta["controller"] == "mpc" and log.meta["mpc_fallbacks"] == 0
    leg, mode = np.asarray(log["leg"]), np.asarray(log["mode"])
    assert set(mode[leg == 0]) == {float(Mode.MPC_PATH)}
    assert set(mode[leg == 1]) == {float(Mode.MPC)}
    pid_log = pid["run"].log
    pid_path = np.asarray(pid_log["leg"]) == 0
    assert set(np.asarray(pid_log["mode"])[pid_path]) == {float(Mode.PATH)}
    sw = mpc["run"].metrics.switches
    assert [(s.mode_from, s.mode_to) for s in sw] == [("mpc_path", "mpc")]
    assert mpc["switch_tau_jump"] <= pid["switch_tau_jump"], rows
    assert mpc["cross_track_rmse_m"] < pid["cross_track_rmse_m"], rows
