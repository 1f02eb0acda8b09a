"""``gnc verify``: closed-loop verification runs on any fleet vessel.

- ``four-corner``: the 4-corner DP test (the lab's sequence or distinct headings);
- ``velocity``: the PI-RFF velocity-profile test (`sim.scenario.velocity_profile`);
- ``scenario FILE``: any scenario file (`sim.scenario.Scenario.from_toml`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gnc.cli._args import (
    add_budget_argument,
    add_gains_argument,
    check_budget,
    out_path,
    positive_float,
    positive_int,
)
from gnc.cli.view import add_view_arguments
from gnc.rt.modes import ObserverKind

__all__ = ["register"]


def _common(p: argparse.ArgumentParser, *, vessel: bool = True) -> None:
    if vessel:
        p.add_argument("--vessel", default="voyager")
        p.add_argument("--observer", choices=ObserverKind.labels(), default="ekf")
        p.add_argument("--current", help="SPEED,DIRECTION_DEG of a constant current")
        p.add_argument(
            "--fail",
            action="append",
            default=[],
            metavar="NAME@T",
            help="thruster NAME fails at T seconds (repeatable)",
        )
    p.add_argument("--seed", type=_seed, help="seed of the run's random streams")
    p.add_argument(
        "--plant",
        choices=("ideal", "basin", "hifi"),
        help="plant preset (sim.presets): 'basin' adds actuator dynamics, hull mismatch, "
        "lab-like mocap and a residual current; 'hifi' is 'basin' plus wave loads and fluid "
        "memory on a hydrodynamic database (--hs, --tp, ...); default: the scenario's own plant",
    )
    sea = p.add_argument_group("sea state (hifi plant)")
    sea.add_argument("--hs", type=positive_float, help="significant wave height [m]")
    sea.add_argument("--tp", type=positive_float, help="peak period [s]")
    sea.add_argument("--gamma", type=float, default=3.3, help="JONSWAP peak enhancement")
    sea.add_argument(
        "--wave-dir",
        type=float,
        default=0.0,
        help="mean direction the waves travel towards [deg, NED: 0 north, 90 east]",
    )
    sea.add_argument("--spreading", type=positive_float, help="cos-2s exponent s (short-crested)")
    sea.add_argument(
        "--hydro", help="hydrodynamic database: 'csad' or a netCDF file (default: the vessel's)"
    )
    p.add_argument(
        "--runs",
        type=positive_int,
        default=1,
        help="seeded variants seed, seed+1, ... (process pool)",
    )
    p.add_argument("--jobs", type=positive_int, default=2, help="worker processes for --runs")
    p.add_argument("--backend", choices=("compiled", "casadi"), default="compiled")
    mpc = p.add_argument_group("model-predictive control (gnc.mpc, gnc.tick_mpc)")
    mpc.add_argument(
        "--controller",
        choices=("pid", "mpc"),
        default="pid",
        help="DP controller: the DP PID, or the MPC (an MPC bundle, built on demand; the PID "
        "is its fallback)",
    )
    mpc.add_argument(
        "--mpc-config", type=Path, metavar="FILE",
        help="TOML file with an [mpc] table (gnc.mpc); walls default to the scenario basin",
    )
    mpc.add_argument(
        "--mpc-variant",
        choices=("tau", "thruster"),
        help="decision variables: generalised force then the allocator, or per thruster "
        "(default: the config's)",
    )
    add_gains_argument(
        p, what="gains file (gnc design --out FILE) for the vessel bundle instead of its defaults"
    )
    p.add_argument("--out", type=out_path, help="save the run log (first run) here")
    p.add_argument(
        "--plots", type=_folder, help="write trajectory/errors/thrusters PNGs into this folder"
    )
    add_budget_argument(p)
    add_view_arguments(p, pace=True)


def _seed(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if not 0 <= v < 2**63:
        raise argparse.ArgumentTypeError(f"must be in [0, 2**63), got {text!r}")
    return v


def _folder(text: str) -> Path:
    p = Path(text)
    if not text or (p.exists() and not p.is_dir()):
        raise argparse.ArgumentTypeError(f"{text!r} is not a folder")
    return p


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``verify`` sub-command."""
    p = sub.add_parser("verify", help="closed-loop verification runs")
    vsub = p.add_subparsers(dest="job", required=True, metavar="JOB")
    fc = vsub.add_parser("four-corner", help="the 4-corner DP test")
    fc.add_argument(
        "--variant",
        choices=("lab", "distinct-headings"),
        default="lab",
        help="the lab's corner sequence, or a distinct heading at every corner",
    )
    _common(fc)
    fc.set_defaults(func=_four_corner)
    vel = vsub.add_parser("velocity", help="the PI-RFF velocity-profile test")
    vel.add_argument(
        "--ramp", type=positive_float, default=2.0, help="transition time of each segment [s]"
    )
    _common(vel)
    vel.set_defaults(func=_velocity)
    sc = vsub.add_parser("scenario", help="a scenario file (TOML, fields of sim.scenario.Scenario)")
    sc.add_argument("file", type=Path, help="scenario TOML file")
    _common(sc, vessel=False)
    sc.set_defaults(func=_scenario_file)


def _options(args: argparse.Namespace) -> dict:
    from gnc.cli.simulate import current_ned, parse_floats
    from gnc.errors import ArgumentError
    from gnc.sim.scenario import Disturbance

    opts: dict = {"observer": args.observer, "seed": args.seed or 0}
    failures = []
    for item in args.fail:
        name, sep, when = item.partition("@")
        try:
            failures.append((float(when), name))
        except ValueError:
            sep = ""
        if not sep or not name:
            raise ArgumentError(f"--fail takes NAME@SECONDS, got {item!r}")
    opts["thruster_failures"] = tuple(failures)
    if args.current:
        speed, direction = parse_floats("--current", args.current, 2)
        opts["disturbance"] = Disturbance(current_ned=tuple(current_ned(speed, direction, 3)))
    return opts


def _four_corner(args: argparse.Namespace) -> int:
    from gnc.sim.scenario import four_corner, four_corner_distinct_headings

    make = four_corner if args.variant == "lab" else four_corner_distinct_headings
    return _verify(args, make(args.vessel, **_options(args)))


def _velocity(args: argparse.Namespace) -> int:
    from gnc.sim.scenario import velocity_profile

    return _verify(args, velocity_profile(args.vessel, ramp_s=args.ramp, **_options(args)))


def _scenario_file(args: argparse.Namespace) -> int:
    from gnc.sim.scenario import Scenario

    # the strict loader: directories, FIFOs, non-UTF-8, deep nesting, unknown keys, wrong
    # types and values the fields refuse are one line naming the file
    base = Scenario.from_toml(args.file)
    return _verify(args, base if args.seed is None else base.with_(seed=args.seed))


def _sea(args: argparse.Namespace, base):
    """The scenario on the hifi plant with the command line's sea state, if asked for."""
    import dataclasses
    import math

    from gnc.errors import ArgumentError
    from gnc.hydro.seastate import SeaState

    hifi = getattr(args, "plant", None) == "hifi" or base.plant.kind == "hifi"
    given = [f"--{n}" for n in ("hs", "tp", "spreading", "hydro") if getattr(args, n) is not None]
    if not hifi:
        if given:
            raise ArgumentError(f"{', '.join(given)} need --plant hifi")
        return base
    plant = dataclasses.replace(base.plant, kind="hifi", hydro=args.hydro or base.plant.hydro)
    sea = base.sea
    if args.hs is not None or args.tp is not None:
        if args.hs is None or args.tp is None:
            raise ArgumentError("a sea state needs both --hs and --tp")
        sea = SeaState(
            Hs=args.hs,
            Tp=args.tp,
            gamma=args.gamma,
            direction=math.radians(args.wave_dir),
            spreading=args.spreading,
            seed=base.seed,
        )
    return base.with_(plant=plant, sea=sea)


def _check_run_budget(args: argparse.Namespace, scenario, runs: int) -> None:
    """Refuse a run whose log and per-step arrays would not fit in the memory budget.

    Per plant step the loop keeps the disturbance (8), the true pose (3) and the mocap plan
    (~3) as float64; per control tick a log row (~64 values); every run's log stays in memory.
    """
    import math

    n_ticks = scenario.duration_s / scenario.control_dt + 1
    k = scenario.steps_per_control
    n_bytes = 8.0 * (n_ticks * k * 14 + n_ticks * 64) * 2 * runs
    if not math.isfinite(n_bytes):
        n_bytes = math.inf
    check_budget(args, f"{scenario.name}: {n_ticks:.4g} control ticks x {runs} run(s)", n_bytes)


def _mpc_config(args: argparse.Namespace, scenario):
    """The `gnc.mpc.MpcConfig` of ``--controller mpc`` (None for the PID): the file's ``[mpc]``
    table or the defaults, ``--mpc-variant`` applied, the scenario's basin as the walls when
    the table gives none."""
    import dataclasses

    from gnc.errors import ArgumentError

    given = [n for n in ("mpc_config", "mpc_variant") if getattr(args, n) is not None]
    if args.controller != "mpc":
        if given:
            raise ArgumentError(f"--{given[0].replace('_', '-')} needs --controller mpc")
        return None
    from gnc.mpc.config import MpcConfig, load_mpc_config

    cfg = MpcConfig() if args.mpc_config is None else load_mpc_config(args.mpc_config)
    if abs(cfg.dt - scenario.control_dt) > 1e-12:
        raise ArgumentError(
            f"the MPC's dt {cfg.dt:g} s is not the scenario's control period "
            f"{scenario.control_dt:g} s (set dt in the [mpc] table)"
        )
    if args.mpc_variant is not None:
        cfg = dataclasses.replace(cfg, variant=args.mpc_variant)
    return with_basin_walls(cfg, scenario.basin)


def with_basin_walls(cfg, basin):
    """``cfg`` (a `gnc.mpc.MpcConfig`) with the basin outline as its walls if it has none
    (the same library for ``gnc verify --controller mpc`` and ``gnc design mpc``)."""
    import dataclasses

    if cfg.walls is not None:
        return cfg
    b = basin
    return dataclasses.replace(cfg, walls=(b.x_min, b.x_max, b.y_min, b.y_max))


def _verify(args: argparse.Namespace, base) -> int:
    from gnc.errors import ArgumentError
    from gnc.sim.plots import plot_run
    from gnc.sim.report import (
        actuator_table,
        legs_table,
        metrics_table,
        segments_table,
        summary_table,
        velocity_table,
    )
    from gnc.sim.verify import run_many, run_one

    if args.runs < 1:
        raise ArgumentError(f"--runs must be at least 1, got {args.runs}")
    if getattr(args, "plant", None):
        from gnc.sim.presets import apply_preset

        base = apply_preset(base, "basin" if args.plant == "hifi" else args.plant)
    base = _sea(args, base)
    _check_run_budget(args, base, args.runs)
    mpc = _mpc_config(args, base)
    if args.view and args.runs > 1:
        raise ArgumentError("--view shows one run: drop --runs")
    if args.view:  # the live view (gnc view): the run streamed to the browser
        from gnc.cli.view import run_viewed

        results = [run_viewed(args, base, mpc=mpc)]
    elif args.runs == 1:
        results = [
            run_one(base, backend=args.backend, gains=args.gains, progress=True, mpc=mpc)
        ]
    else:
        if args.backend != "compiled":
            raise ArgumentError("--runs > 1 uses the compiled backend only")
        scenarios = [base.with_(seed=base.seed + k) for k in range(args.runs)]
        results = run_many(scenarios, jobs=args.jobs, gains=args.gains, progress=True, mpc=mpc)
    first = results[0]
    gains_note = f", gains {args.gains}" if args.gains else ""
    print(
        f"{first.log.meta['vessel_display_name']}: {base.name}, observer {base.observer}, "
        f"plant {base.plant.kind}, seed {base.seed}, backend {args.backend}, "
        f"bundle {first.log.meta['bundle_hash']}{gains_note}"
    )
    if mpc is not None:
        fallbacks = [int(r.log.meta.get("mpc_fallbacks", 0)) for r in results]
        print(
            f"controller mpc: variant {mpc.variant}, solver {mpc.solver}, N {mpc.N}, "
            f"PID fallbacks {fallbacks[0]} tick(s)"
            + (f" (all runs: {sum(fallbacks)})" if len(results) > 1 else "")
        )
    if base.is_mission:
        from gnc.sim.mission_metrics import mission_table

        print(mission_table(first.metrics))
    elif base.mode == "dp":
        print(metrics_table(first.metrics, vessel=base.vessel))
        print()
        print(legs_table(first.metrics))
    else:
        print(velocity_table(first.metrics))
        print()
        print(segments_table(first.metrics))
    print()
    print(actuator_table(first.log))
    if args.runs > 1:
        from gnc.sim.mission_metrics import mission_summary

        print()
        runs = [r.metrics for r in results]
        print(mission_summary(runs) if base.is_mission else summary_table(runs))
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
