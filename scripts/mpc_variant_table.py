"""The table behind `gnc.mpc.config.VARIANT_WEIGHTS`: PID, MPC tau and MPC thruster on the basin.

C/S Voyager, EKF, seed 0, the basin plant (`gnc.sim.presets`): the 4-corner DP test (position
RMSE and yaw RMSE against the reference trajectory, thrust impulse) and the path lap
(``examples/scenarios/path_lap.toml``: time to the last waypoint, true cross-track RMSE, the
mission's thrust impulse). MPC rows use the default `gnc.mpc.MpcConfig` of each variant (the
basin as the walls, as ``gnc verify --controller mpc`` builds it) or, with ``--config FILE``,
an ``[mpc]`` table's weights for both variants (how the defaults were chosen).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python scripts/mpc_variant_table.py [--config FILE]``
(builds or reuses three libraries; a few minutes).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from gnc.cli.verify import with_basin_walls
from gnc.mpc import MpcConfig, load_mpc_config
from gnc.rt import runtime
from gnc.sim.loop import run
from gnc.sim.presets import apply_preset
from gnc.sim.scenario import Scenario, four_corner
from gnc.sim.verify import build_vessel_library

LAP = Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "path_lap.toml"


def rows(configs: dict[str, MpcConfig | None], vessel: str = "voyager") -> list[str]:
    """One line per controller: basin 4-corner and basin path lap figures."""
    corner = apply_preset(four_corner(vessel), "basin")
    lap = apply_preset(Scenario.from_toml(LAP), "basin")
    out = []
    for label, cfg in configs.items():
        figs = []
        for sc in (corner, lap):
            mpc = None if cfg is None else with_basin_walls(cfg, sc.basin)
            lib = build_vessel_library(sc.vessel, plant_dt=sc.plant_dt,
                                       control_dt=sc.control_dt, mpc=mpc)  # fmt: skip
            r = run(sc, runtime.load(lib), controller="pid" if cfg is None else "mpc")
            figs.append(r)
        c, p = figs[0].metrics, figs[1].metrics
        fb = sum(int(r.log.meta.get("mpc_fallbacks", 0) or 0) for r in figs)
        out.append(
            f"| {label} | {c.vs_reference.position_rmse_m:.4f} | {c.vs_reference.yaw_rmse_deg:.3f}"
            f" | {c.thrust_impulse_N_s:.1f} | {'pass' if figs[0].passed else 'FAIL'}"
            f" | {p.legs[0].time_to_last_s:.1f} | {p.legs[0].cross_track_rmse_m:.4f}"
            f" | {p.thrust_impulse_N_s:.1f} | {'pass' if figs[1].passed else 'FAIL'} | {fb} |"
        )
        print(out[-1], flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, help="an [mpc] table for both variants' weights")
    ap.add_argument("--variants", default="tau,thruster")
    ap.add_argument("--no-pid", action="store_true")
    args = ap.parse_args()
    base = MpcConfig() if args.config is None else load_mpc_config(args.config)
    configs: dict[str, MpcConfig | None] = {} if args.no_pid else {"PID + dynamic allocation": None}
    for v in args.variants.split(","):
        configs[f"MPC {v}"] = dataclasses.replace(base, variant=v)
    print("| controller | 4c pos RMSE [m] | 4c yaw RMSE [deg] | 4c impulse [N s] | 4c | lap [s] "
          "| lap cross-track RMSE [m] | lap impulse [N s] | lap | fallbacks |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    rows(configs)


if __name__ == "__main__":
    main()
