"""Print the 4-corner test on every fleet vessel, observer and plant, and Voyager's velocity
profile: the table a change of the allocators' or controllers' defaults is judged by.

Per run: pass/fail, position and yaw RMSE against the reference [m, deg], thrust impulse
[N s]; for the velocity profile (C/S Voyager, seed 1), the yaw-rate and speed RMSE. Runs the
bundle each vessel's defaults build (`gnc.bundles.vessel_bundle`), ideal and ``basin``
plants, seed 0.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python scripts/fleet_four_corner_table.py [VESSEL ...]``
(default: the whole fleet). To compare with an older commit, run the same script with
``PYTHONPATH`` pointing at a ``git worktree`` of it.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from gnc.bundles import vessel_bundle
from gnc.codegen import build
from gnc.models import fleet
from gnc.rt import runtime
from gnc.sim.loop import run
from gnc.sim.presets import apply_preset
from gnc.sim.scenario import four_corner, velocity_profile


def main(vessels: list[str]) -> None:
    for v in vessels:
        rt = runtime.load(build(vessel_bundle(fleet.load(v))).path)
        if v == "voyager":
            for obs in ("ekf", "truth"):
                m = run(velocity_profile(v, observer=obs, seed=1), rt).metrics
                print(
                    f"{v:10s} {obs:8s} velocity profile: yaw-rate RMSE "
                    f"{m.yaw_rate_rmse_deg_s:.3f} deg/s, speed RMSE {m.speed_rmse_m_s:.4f} m/s",
                    flush=True,
                )
        for obs in ("ekf", "passive", "truth"):
            for plant in ("ideal", "basin"):
                sc = four_corner(v, observer=obs)
                res = run(apply_preset(sc, "basin") if plant == "basin" else sc, rt)
                ref = res.metrics.vs_reference
                print(
                    f"{v:10s} {obs:8s} {plant:6s} 4-corner {'PASS' if res.passed else 'FAIL'}: "
                    f"{ref.position_rmse_m:.4f} m, {ref.yaw_rmse_deg:.3f} deg, "
                    f"{res.metrics.thrust_impulse_N_s:.1f} N s",
                    flush=True,
                )


if __name__ == "__main__":
    main(sys.argv[1:] or fleet.names())
