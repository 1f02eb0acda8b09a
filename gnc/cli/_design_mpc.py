"""``gnc design mpc --vessel NAME [--config FILE] [--variant V]``: the MPC's design, timed.

Prints the horizon, the stage and terminal weights (`gnc.mpc.MpcConfig`; the terminal weight
``P_N`` from the DARE at rest unless configured, `gnc.mpc.terminal_weight`), builds (or finds
in the cache) the vessel's MPC bundle (`gnc.bundles.vessel_bundle` with ``mpc``, the same
library ``gnc verify --controller mpc`` runs) and measures its compiled
``<vessel>_3dof_mpc_<variant>``: a cold start (zero warm start) and the warm solves of a
closed loop on the bundle's 3 DOF model (`measure_solve_time`).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SolveTimes", "measure_solve_time", "register_mpc"]


def register_mpc(loops: argparse._SubParsersAction) -> None:
    """Add ``gnc design mpc``."""
    p = loops.add_parser("mpc", help="the MPC: weights, horizon, measured solve time")
    p.add_argument("--vessel", required=True, help="fleet name")
    p.add_argument("--config", type=Path, metavar="FILE", help="TOML file with an [mpc] table")
    p.add_argument("--variant", choices=("tau", "thruster"), help="default: the config's")
    p.add_argument(
        "--ticks", type=int, default=250, help="closed-loop ticks of the warm-solve timing"
    )
    p.set_defaults(func=_run)


@dataclass(frozen=True)
class SolveTimes:
    """Wall-clock times [s] of the compiled MPC, one call each (this machine, one thread).

    Attributes
    ----------
    cold : float
        First call, zero warm start.
    warm : numpy.ndarray
        Every following call of the closed loop (shifted warm start).
    status : numpy.ndarray
        The ``status`` of every call (cold first).
    final_error : float
        Distance [m] from the target after the run (the loop converged if small).
    """

    cold: float
    warm: np.ndarray
    status: np.ndarray
    final_error: float


def measure_solve_time(rt: Any, *, ticks: int = 250) -> SolveTimes:
    """Time the MPC of an MPC bundle's runtime in a closed loop on its own 3 DOF model.

    From rest at the origin towards the pose ``[0.5, 0.3, 0.5]`` (the reference held over
    the horizon, zero velocity), the 3 DOF plant ``<vessel>_3dof_rk4_step`` of the bundle
    integrating the first stage's load (variant ``thruster``: ``B f``) between calls.

    Parameters
    ----------
    rt : runtime
        `gnc.rt.runtime.load` of an MPC bundle.
    ticks : int
        MPC calls (>= 2).

    Returns
    -------
    SolveTimes
    """
    from gnc.errors import ArgumentError

    man = rt.manifest
    if man.mpc is None:
        raise ArgumentError("the runtime is not an MPC bundle (vessel_bundle(mpc=...))")
    if ticks < 2:
        raise ArgumentError(f"ticks must be >= 2, got {ticks}")
    rec = man.mpc
    mpc = rt[rec.function]
    plant = rt[f"{man.vessel}_3dof_rk4_step"]
    steps = round(float(man.control_dt) / float(man.plant_dt))
    N = rec.horizon
    target = np.array([0.5, 0.3, 0.5])
    eta_ref = np.tile(target, N + 1)
    nu_ref = np.zeros(3 * (N + 1))
    B = np.asarray(man.layout.B)
    n_u = int(mpc.inputs["u_prev"].size)
    u_prev, w = np.zeros(n_u), np.zeros(rec.n_w)
    mask = np.ones(len(man.layout.thrusters))
    d = np.zeros(3)  # no load disturbance: calm basin
    x = np.zeros(6)
    times, status = [], []
    for _ in range(ticks):
        t0 = time.perf_counter()
        r = mpc.call(x, eta_ref, nu_ref, u_prev, w, mask, d)
        times.append(time.perf_counter() - t0)
        status.append(float(np.asarray(r["status"]).reshape(-1)[0]))
        w = np.array(r["w_next"], dtype=float).reshape(-1)
        f = np.asarray(r["f"], dtype=float).reshape(-1)
        tau = B @ f if rec.variant == "thruster" else np.asarray(r["tau"], float).reshape(-1)
        alpha = np.asarray(r["alpha"], dtype=float).reshape(-1)
        u_prev = np.concatenate([f, alpha]) if rec.variant == "thruster" else tau.copy()
        for _k in range(steps):
            x = np.asarray(plant.call(x, tau, np.zeros(2))["x_next"], dtype=float).reshape(-1)
    return SolveTimes(
        cold=times[0],
        warm=np.asarray(times[1:]),
        status=np.asarray(status),
        final_error=float(np.hypot(*(x[:2] - target[:2]))),
    )


def _run(args: argparse.Namespace) -> int:
    import dataclasses

    from gnc.cli.verify import with_basin_walls
    from gnc.models import fleet
    from gnc.mpc.config import MpcConfig, load_mpc_config
    from gnc.mpc.ocp import terminal_weight
    from gnc.rt import runtime
    from gnc.sim.verify import build_vessel_library

    params = fleet.load(args.vessel)
    cfg = MpcConfig() if args.config is None else load_mpc_config(args.config)
    if args.variant is not None:
        cfg = dataclasses.replace(cfg, variant=args.variant)
    from gnc.sim.scenario import Basin

    cfg = with_basin_walls(cfg, Basin())  # as gnc verify --controller mpc: the same library
    P = terminal_weight(params, cfg)
    print(f"MPC of {params.display_name}: variant {cfg.variant}, solver {cfg.solver}, "
          f"max_iter {cfg.max_iter}, qp_max_iter {cfg.qp_max_iter}")  # fmt: skip
    print(f"horizon N = {cfg.N} stages x dt = {cfg.dt:g} s = {cfg.N * cfg.dt:g} s")
    w = {n: cfg.weight(n) for n in ("Q_eta", "Q_nu", "R", "R_rate", "R_alpha_rate")}
    print("  ".join(f"{n} {list(v) if isinstance(v, tuple) else v}" for n, v in w.items()))
    source = "configured" if cfg.P_N is not None else "DARE at rest"
    print(f"terminal weight P_N ({source}): diag {np.array2string(np.diag(P), precision=4)}, "
          f"eigenvalues {np.array2string(np.linalg.eigvalsh(P), precision=4)}")  # fmt: skip
    walls = "none" if cfg.walls is None else f"{list(cfg.walls)} m, margin {cfg.wall_margin:g} m"
    speed = "none" if cfg.speed_max is None else f"{list(cfg.speed_max)}"
    print(f"walls {walls}; speed limits {speed} (soft)")
    t0 = time.perf_counter()
    lib = build_vessel_library(args.vessel, plant_dt=0.01, control_dt=cfg.dt, mpc=cfg)
    print(f"MPC bundle {lib.parent.name} ({time.perf_counter() - t0:.1f} s incl. build or cache)")
    times = measure_solve_time(runtime.load(lib), ticks=args.ticks)
    warm = times.warm * 1e3
    counts = {int(s): int(np.sum(times.status == s)) for s in np.unique(times.status)}
    print(f"compiled solve time (this machine): cold {times.cold * 1e3:.3f} ms; warm "
          f"median {np.median(warm):.3f} ms, p99 {np.percentile(warm, 99):.3f} ms, "
          f"max {warm.max():.3f} ms over {warm.size} ticks")  # fmt: skip
    print(f"status counts {counts}; distance to the target after the run "
          f"{times.final_error:.4f} m")  # fmt: skip
    return 0
