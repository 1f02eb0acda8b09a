"""``gnc codegen``: build a vessel's compiled library and export it with header, manifest and a
note on linking it from C or C++ (e.g. a ROS 2 node)."""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from pathlib import Path

import casadi as ca

from gnc.cli._args import add_gains_argument, positive_float
from gnc.codegen import TARGETS, BuiltLibrary, Bundle, build
from gnc.codegen.notes import linking_note
from gnc.errors import ArgumentError
from gnc.models import VesselModel, VesselParams, dynamics_jacobian, fleet, rk4, step_jacobian
from gnc.rt.runtime import MANIFEST_NAME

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


def _dir_arg(text: str) -> Path:
    if not text:
        raise argparse.ArgumentTypeError("must not be empty")
    p = Path(text)
    if p.exists() and not p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a directory")
    return p


def export(lib: BuiltLibrary, out: Path) -> list[Path]:
    """Copy a built library, its header, source, driver and manifest into ``out`` and write
    ``README.md`` (linking note); return the written paths.

    Every file is written under a unique temporary name in ``out`` and renamed into place,
    the manifest last, so parallel exports into one folder never leave a half-written file
    (exports of different bundles into one folder leave the last manifest, and a library
    that does not match it is refused by `gnc.rt.runtime.load`).

    Raises
    ------
    ArgumentError
        ``out`` is not a directory or cannot be written.
    """
    m = lib.manifest
    names = [m["library"], m["header"], m["source"], f"{m['c_prefix']}_driver.c"]
    staged: list[tuple[str, str]] = []  # (final name, temporary path); the manifest last
    written = []
    try:
        out.mkdir(parents=True, exist_ok=True)

        def stage(name: str) -> str:
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=out)
            os.close(fd)
            staged.append((name, tmp))
            return tmp

        for name in names:
            tmp = stage(name)
            shutil.copyfile(lib.directory / name, tmp)
            shutil.copymode(lib.directory / name, tmp)
        tmp = stage("README.md")
        Path(tmp).write_text(linking_note(m), encoding="utf-8")
        os.chmod(tmp, 0o644)
        tmp = stage(MANIFEST_NAME)
        shutil.copyfile(lib.directory / MANIFEST_NAME, tmp)
        os.chmod(tmp, 0o644)
        while staged:
            name, tmp = staged[0]
            os.replace(tmp, out / name)
            staged.pop(0)
            written.append(out / name)
    except OSError as exc:
        raise ArgumentError(f"cannot export to {out}: {exc.strerror or exc}") from None
    finally:
        for _, tmp in staged:
            Path(tmp).unlink(missing_ok=True)
    return written


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``codegen`` sub-command."""
    p = sub.add_parser("codegen", help="build and export a vessel's compiled library")
    p.add_argument("--vessel", default="voyager", help=f"one of {', '.join(fleet.names())}")
    p.add_argument("--target", choices=TARGETS, default="native")
    p.add_argument("--dof", type=int, choices=(3, 6), default=3)
    p.add_argument("--dt", type=positive_float, default=0.01, help="plant RK4 step [s]")
    p.add_argument(
        "--contents",
        choices=("vessel", "model"),
        default="vessel",
        help="vessel: the deployable bundle (plant, observers, controllers, allocators, fused "
        "control tick); model: the model functions of --dof only",
    )
    p.add_argument(
        "--control-dt",
        type=positive_float,
        default=0.02,
        help="controller step [s] (vessel bundle)",
    )
    p.add_argument("--out", required=True, type=_dir_arg, help="output directory")
    add_gains_argument(
        p,
        what="gains file (gnc design --out FILE) replacing the designed default gains of the "
        "vessel bundle; its SHA-256 goes into the manifest",
    )
    p.add_argument(
        "--cache-dir", type=Path, help="build cache (default $GNC_CACHE_DIR or ~/.cache/gnc)"
    )
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    params = fleet.load(args.vessel)
    gains = None
    if args.gains is not None:
        if args.contents != "vessel":
            raise ArgumentError("--gains needs --contents vessel (the model holds no gains)")
        from gnc.design.gains import load_gains

        gains = load_gains(args.gains, params=params, controller_rate_hz=1.0 / args.control_dt)
    try:  # fail before a build of several seconds, not after
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ArgumentError(f"cannot create --out {args.out}: {exc.strerror or exc}") from None
    dt = args.dt
    if args.contents == "vessel":
        from gnc.bundles import vessel_bundle

        bundle = vessel_bundle(params, plant_dt=dt, control_dt=args.control_dt, gains=gains)
    else:
        bundle = _bundle_for(params, args.dof, dt)
    lib = build(bundle, target=args.target, cache_dir=args.cache_dir)
    written = export(lib, args.out)
    m = lib.manifest
    print(f"built {m['library']} for {m['target']} ({m['arch']}), hash {lib.hash[:16]}")
    if gains is not None:
        print(f"gains from {args.gains} (sha256 {gains.file_sha256})")
    for f in m["functions"]:
        ins = ", ".join(f"{p['name']}{tuple(p['shape'])}" for p in f["inputs"])
        outs = ", ".join(f"{p['name']}{tuple(p['shape'])}" for p in f["outputs"])
        print(f"  {f['name']}({ins}) -> {outs}")
    print(f"wrote {', '.join(p.name for p in written)} to {args.out}")
    return 0
