"""``gnc allocate``: allocate one generalised force on a vessel and print the actuator commands.

Example::

    gnc allocate --vessel voyager --tau 1,0,0.1 --method dynamic --out run.csv
"""

from __future__ import annotations

import argparse
import csv
import io
import math

import numpy as np

from gnc.cli._args import (
    add_budget_argument,
    atomic_write_text,
    check_budget,
    out_path,
    positive_float,
    positive_int,
)
from gnc.errors import ArgumentError

__all__ = ["register", "run"]


def _floats(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return values


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``allocate`` sub-command."""
    p = subparsers.add_parser(
        "allocate",
        help="allocate tau = [X, Y, N] to the thrusters of a vessel",
        description="Allocate a generalised force (3 DOF) and print each actuator's command, "
        "the achieved force and its error.",
    )
    p.add_argument("--vessel", required=True, help="fleet vessel name")
    p.add_argument("--tau", required=True, type=_floats, help="X,Y,N in N, N, N m")
    p.add_argument("--method", choices=("pinv", "qp", "dynamic"), default="qp")
    p.add_argument("--failed", default="", help="comma-separated names of failed thrusters")
    p.add_argument(
        "--steps", type=positive_int, default=None, help="dynamic: number of filter steps"
    )
    p.add_argument("--dt", type=positive_float, default=0.02, help="sample time [s] (qp, dynamic)")
    p.add_argument(
        "--out", type=out_path, default=None, help="dynamic: write the time series to this CSV"
    )
    add_budget_argument(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Execute ``gnc allocate``; returns the exit code."""
    from gnc.allocation import (
        DynamicAllocator,
        DynamicConfig,
        PinvAllocator,
        QpAllocator,
        QpConfig,
        commands_from_forces,
        force_labels,
        layout_meta,
    )
    from gnc.models import fleet

    params = fleet.load(args.vessel)
    tau = np.asarray(args.tau, dtype=float)
    if tau.shape != (3,):
        raise ArgumentError(f"--tau must have 3 entries X,Y,N, got {len(tau)}")
    names = [t.name for t in params.thrusters]
    mask = np.ones(len(names))
    for name in filter(None, (s.strip() for s in args.failed.split(","))):
        params.thruster(name)  # raises with the known names
        mask[names.index(name)] = 0.0
    if args.steps is not None and args.steps < 1:
        raise ArgumentError(f"--steps must be >= 1, got {args.steps}")

    rows: list[list[float]] = []
    if args.method == "pinv":
        out = PinvAllocator(params)(tau, mask=mask)
    elif args.method == "qp":
        out = QpAllocator(params, QpConfig(dt=args.dt, rate_limits=False))(tau, mask=mask)
    else:
        alloc = DynamicAllocator(params, DynamicConfig(dt=args.dt))
        n_max = args.steps if args.steps is not None else 200_000
        # each step keeps a Python row of ~(4 + n_forces) floats (~40 bytes per float)
        check_budget(
            args,
            f"allocate: {n_max} steps",
            40.0 * n_max * (4 + sum(t.n_forces for t in params.thrusters)),
        )
        prev = None
        for k in range(n_max):
            out = alloc(tau, mask=mask)
            rows.append([k * args.dt, *out["tau_ach"], *out["f"]])
            if args.steps is None and prev is not None and np.abs(out["f"] - prev).max() < 1e-10:
                break
            prev = out["f"]
        print(f"dynamic allocator: {len(rows)} steps of {args.dt} s")
        if args.out:
            buf = io.StringIO(newline="")
            w = csv.writer(buf)
            w.writerow(["t", "tau_ach_X", "tau_ach_Y", "tau_ach_N", *force_labels(params)])
            w.writerows(rows)
            atomic_write_text(args.out, buf.getvalue(), what="CSV file")
            print(f"time series written to {args.out}")

    cmds = commands_from_forces(out["f"], layout_meta(params))
    print(f"{params.display_name}, method {args.method}")
    for name, c in cmds.items():
        state = " (failed)" if mask[names.index(name)] == 0 else ""
        if "angle" in c:
            print(
                f"  {name:16s} angle {np.rad2deg(c['angle']):8.2f} deg  "
                f"force {c['force']:8.4f} N{state}"
            )
        elif "Fx" in c:
            print(f"  {name:16s} Fx {c['Fx']:8.4f} N  Fy {c['Fy']:8.4f} N{state}")
        else:
            print(f"  {name:16s} force {c['force']:8.4f} N{state}")
    fmt = ", ".join(f"{v:.6g}" for v in out["tau_ach"])
    err = ", ".join(f"{v:.3g}" for v in out["tau_err"])
    print(f"  tau achieved [X, Y, N] = [{fmt}]")
    print(f"  tau error    [X, Y, N] = [{err}]")
    return 0
