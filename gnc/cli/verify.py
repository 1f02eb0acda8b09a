"""``gnc verify four-corner``: the closed-loop 4-corner DP test on any fleet vessel."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``verify`` sub-command."""
    p = sub.add_parser("verify", help="closed-loop verification runs")
    vsub = p.add_subparsers(dest="job", required=True, metavar="JOB")
    fc = vsub.add_parser("four-corner", help="the 4-corner DP test")
    fc.add_argument("--vessel", default="voyager")
    fc.add_argument("--observer", choices=("ekf", "passive", "truth"), default="ekf")
    fc.add_argument(
        "--variant",
        choices=("lab", "distinct-headings"),
        default="lab",
        help="the lab's corner sequence, or a distinct heading at every corner",
    )
    fc.add_argument("--seed", type=int, default=0)
    fc.add_argument(
        "--runs", type=int, default=1, help="seeded variants seed, seed+1, ... (process pool)"
    )
    fc.add_argument("--jobs", type=int, default=2, help="worker processes for --runs")
    fc.add_argument("--backend", choices=("compiled", "casadi"), default="compiled")
    fc.add_argument("--current", help="SPEED,DIRECTION_DEG of a constant current")
    fc.add_argument("--out", type=Path, help="save the run log (first run) here")
    fc.add_argument(
        "--plots", type=Path, help="write trajectory/errors/thrusters PNGs into this folder"
    )
    fc.set_defaults(func=_four_corner)


def _four_corner(args: argparse.Namespace) -> int:
    from gnc.cli.simulate import current_ned, parse_floats
    from gnc.errors import ArgumentError
    from sim.plots import plot_run
    from sim.report import legs_table, metrics_table, summary_table
    from sim.scenario import Disturbance, four_corner, four_corner_distinct_headings
    from sim.verify import run_many, run_one

    if args.runs < 1:
        raise ArgumentError(f"--runs must be at least 1, got {args.runs}")
    make = four_corner if args.variant == "lab" else four_corner_distinct_headings
    dist = Disturbance()
    if args.current:
        speed, direction = parse_floats("--current", args.current, 2)
        dist = Disturbance(current_ned=tuple(current_ned(speed, direction, 3)))
    base = make(args.vessel, observer=args.observer, seed=args.seed, disturbance=dist)
    if args.runs == 1:
        results = [run_one(base, backend=args.backend, progress=True)]
    else:
        if args.backend != "compiled":
            raise ArgumentError("--runs > 1 uses the compiled backend only")
        scenarios = [base.with_(seed=args.seed + k) for k in range(args.runs)]
        results = run_many(scenarios, jobs=args.jobs, progress=True)
    first = results[0]
    print(
        f"{first.log.meta['vessel_display_name']}: {base.name}, observer {args.observer}, "
        f"seed {args.seed}, backend {args.backend}, bundle {first.log.meta['bundle_hash']}"
    )
    print(metrics_table(first.metrics, vessel=args.vessel))
    print()
    print(legs_table(first.metrics))
    if args.runs > 1:
        print()
        print(summary_table([r.metrics for r in results]))
    if args.out:
        first.log.save(args.out, overwrite=True)
        print(f"wrote log {args.out}")
    if args.plots:
        for p in plot_run(first.log, first.log.meta, args.plots):
            print(f"wrote {p}")
    ok = all(r.passed for r in results)
    print(
        "RESULT:",
        "PASS" if ok else "FAIL",
        f"({sum(r.passed for r in results)}/{len(results)} runs)",
    )
    return 0 if ok else 1
