"""``gnc codegen``: build a vessel's compiled library and export it with header, manifest and a
note on linking it from C or C++ (e.g. a ROS 2 node)."""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import casadi as ca

from gnc.codegen import TARGETS, BuiltLibrary, Bundle, build
from gnc.codegen.notes import linking_note
from gnc.errors import check_positive
from gnc.models import VesselModel, VesselParams, dynamics_jacobian, fleet, rk4, step_jacobian

__all__ = ["export", "register"]


def _bundle_for(params: VesselParams, dof: int, dt: float) -> Bundle:
    """The bundle exported by the command (now: the vessel's model functions).

    Returns a `Bundle` named ``model.prefix`` with the dynamics, the RK4 step, and their
    Jacobians; ``meta`` holds ``dt``, ``dof``, the vessel name and the state names.
    """
    model = VesselModel(params, dof=dof)
    step = rk4(model, dt)
    functions: list[ca.Function] = [
        model.dynamics,
        step,
        step_jacobian(step),
        dynamics_jacobian(model),
    ]
    meta = {"vessel": params.name, "dof": dof, "dt": dt, "state_names": list(model.state_names)}
    return Bundle(model.prefix, functions, params=params, meta=meta)


def export(lib: BuiltLibrary, out: Path) -> list[Path]:
    """Copy a built library, its header, source, driver and manifest into ``out`` and write
    ``README.md`` (linking note); return the written paths."""
    out.mkdir(parents=True, exist_ok=True)
    m = lib.manifest
    names = [m["library"], m["header"], m["source"], f"{m['c_prefix']}_driver.c", "manifest.json"]
    written = []
    for name in names:
        tmp = out / f".{name}.tmp"
        shutil.copy2(lib.directory / name, tmp)
        tmp.replace(out / name)
        written.append(out / name)
    note = out / "README.md"
    note.write_text(linking_note(m), encoding="utf-8")
    written.append(note)
    return written


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``codegen`` sub-command."""
    p = sub.add_parser("codegen", help="build and export a vessel's compiled library")
    p.add_argument("--vessel", default="voyager", help=f"one of {', '.join(fleet.names())}")
    p.add_argument("--target", choices=TARGETS, default="native")
    p.add_argument("--dof", type=int, choices=(3, 6), default=3)
    p.add_argument("--dt", type=float, default=0.01, help="plant RK4 step [s]")
    p.add_argument(
        "--contents",
        choices=("vessel", "model"),
        default="vessel",
        help="vessel: the deployable bundle (plant, observers, controllers, allocators, fused "
        "control tick); model: the model functions of --dof only",
    )
    p.add_argument(
        "--control-dt", type=float, default=0.02, help="controller step [s] (vessel bundle)"
    )
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument(
        "--cache-dir", type=Path, help="build cache (default $GNC_CACHE_DIR or ~/.cache/gnc)"
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    params = fleet.load(args.vessel)
    dt = check_positive("--dt", args.dt)
    if args.contents == "vessel":
        from gnc.bundles import vessel_bundle

        bundle = vessel_bundle(
            params, plant_dt=dt, control_dt=check_positive("--control-dt", args.control_dt)
        )
    else:
        bundle = _bundle_for(params, args.dof, dt)
    lib = build(bundle, target=args.target, cache_dir=args.cache_dir)
    written = export(lib, args.out)
    m = lib.manifest
    print(f"built {m['library']} for {m['target']} ({m['arch']}), hash {lib.hash[:16]}")
    for f in m["functions"]:
        ins = ", ".join(f"{p['name']}{tuple(p['shape'])}" for p in f["inputs"])
        outs = ", ".join(f"{p['name']}{tuple(p['shape'])}" for p in f["outputs"])
        print(f"  {f['name']}({ins}) -> {outs}")
    print(f"wrote {', '.join(p.name for p in written)} to {args.out}")
    return 0
