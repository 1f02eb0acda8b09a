"""``gnc design velocity|dp --vessel NAME [--out FILE]``: design gains, write a gains file.

``gnc design mpc --vessel NAME [--config FILE]`` prints the MPC's horizon, weights and
terminal weight, builds (or finds in the cache) the vessel's MPC bundle and prints the
measured solve time of its compiled ``<vessel>_3dof_mpc_<variant>`` (`gnc.cli._design_mpc`).

Without ``--out`` the complete gains file is printed. With ``--out`` an existing file keeps its
other sections (so ``velocity`` and ``dp`` can be written into one file one after the other);
its folder is created. Either way the designed loop's closed-loop poles are printed
(`gnc.design.poles.format_poles`: real poles as real, complex pairs once with zeta and w_n;
as TOML comments after the file when it goes to stdout).
"""

from __future__ import annotations

import argparse
import dataclasses

from gnc.cli._args import out_path, positive_float
from gnc.design import (
    default_gains,
    design_dp_lqr,
    design_dp_pid,
    design_velocity_bandwidth,
    design_velocity_lqr,
    dp_plant_from_linearization,
    dp_robustness,
    dumps_gains,
    load_gains,
    save_gains,
    velocity_robustness,
)
from gnc.design.poles import format_poles
from gnc.models import VesselModel, fleet, linearize

__all__ = ["register"]


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``design`` sub-command."""
    parser = subparsers.add_parser("design", help="design controller gains, write a gains file")
    loops = parser.add_subparsers(dest="loop", required=True, metavar="LOOP")
    vel = loops.add_parser("velocity", help="PI-RFF velocity-loop gains")
    vel.add_argument("--method", choices=("bandwidth", "lqr"), default="bandwidth")
    dp = loops.add_parser("dp", help="DP PID gains")
    dp.add_argument("--method", choices=("pid", "lqr"), default="pid")
    for p in (vel, dp):
        p.add_argument("--vessel", required=True, help="fleet name or vessel TOML path")
        p.add_argument("--out", type=out_path, help="gains file to write (updated in place)")
        p.add_argument("--rate", type=positive_float, default=50.0, help="controller rate [Hz]")
        p.add_argument(
            "--omega-n",
            type=positive_float,
            nargs=3,
            metavar=("SURGE", "SWAY", "YAW"),
            help="natural frequencies [rad/s] (bandwidth / pid methods)",
        )
        p.add_argument("--damping", type=positive_float, default=1.0, help="relative damping ratio")
        p.add_argument("--robustness", action="store_true", help="print the +-30 %% table")
        p.set_defaults(func=_run)
    from gnc.cli._design_mpc import register_mpc

    register_mpc(loops)


def _run(args: argparse.Namespace) -> int:
    params = fleet.load(args.vessel)
    if args.out is not None and args.out.exists():
        base = load_gains(args.out, params=params)
    else:
        base = default_gains(params, controller_rate_hz=args.rate)
    M, D = params.matrices_3dof()
    dt = 1.0 / args.rate
    if args.loop == "velocity":
        if args.method == "lqr":
            g = design_velocity_lqr(M, D, dt=dt)
        elif args.omega_n is not None:
            g = design_velocity_bandwidth(M, D, omega_n=args.omega_n, damping=args.damping, dt=dt)
        else:
            g = default_gains(params, controller_rate_hz=args.rate).velocity
        gains = dataclasses.replace(base, velocity=g, controller_rate_hz=args.rate)
        # continuous-time analysis of the (sampled) gains
        table = velocity_robustness(g, M, D) if args.robustness else None
    else:
        if args.method == "lqr":
            A, B = dp_plant_from_linearization(linearize(VesselModel(params, dof=3)))
            g = design_dp_lqr(A, B)
        elif args.omega_n is not None:
            g = design_dp_pid(M, D, omega_n=args.omega_n, damping=args.damping)
        else:
            g = default_gains(params, controller_rate_hz=args.rate).dp
        gains = dataclasses.replace(base, dp=g, controller_rate_hz=args.rate)
        table = dp_robustness(g, M, D) if args.robustness else None
    loop = "PI-RFF velocity error loop" if args.loop == "velocity" else "DP PID loop"
    dt = getattr(g, "dt", None)
    plane = f"sampled at {dt:g} s" if dt is not None else "continuous time"
    title = f"closed-loop poles of the {loop} ({g.method}, {plane}, nominal M and D):"
    if args.out is None:  # the gains file on stdout, the poles as TOML comments
        print(dumps_gains(gains))
        print(f"# {title}")
        print(format_poles(g.poles, dt=dt, prefix="#"))
    else:
        save_gains(dataclasses.replace(gains, file_sha256=None), args.out)
        print(f"wrote {args.loop} gains of {params.name} to {args.out}")
        print(title)
        print(format_poles(g.poles, dt=dt))
    if table is not None:
        print("scale_M scale_D stable rise_time[s] (surge sway yaw) overshoot[%]")
        for c in table:
            rise = " ".join(f"{v:7.3f}" for v in c.rise_time)
            over = " ".join(f"{v:6.2f}" for v in c.overshoot)
            print(f"{c.scale_M:7.2f} {c.scale_D:7.2f} {c.stable!s:6} {rise}   {over}")
    return 0
