"""``gnc vessels [NAME]``: the fleet (particulars, thruster layouts), or one vessel's matrices.

Works on a vessel install (NumPy only); the velocity-dependent ``C_RB(nu)`` and ``C_A(nu_r)``
come from the symbolic model and are printed when CasADi (the ``design`` extra) is present.
"""

from __future__ import annotations

import argparse

import numpy as np

from gnc.models import fleet
from gnc.models.params import VesselParams

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``vessels`` sub-command."""
    p = sub.add_parser("vessels", help="list the fleet, or show one vessel's matrices")
    p.add_argument("name", nargs="?", help="vessel name (or a TOML file) to show in detail")
    p.set_defaults(func=_run)


def _thruster_rows(p: VesselParams) -> list[str]:
    rows = []
    for t in p.thrusters:
        pos = ", ".join(f"{c:+.4f}" for c in t.position)
        if t.kind == "fixed":
            lim = f"[{t.force_min_N:+.2f}, {t.force_max_N:+.2f}] N along {t.direction.tolist()}"
        elif t.kind == "azimuth":
            lim = f"|F| <= {t.force_max_N:.2f} N"
        else:
            lim = f"|Fx|, |Fy| <= {t.force_max_N:.2f} N"
        note = f"  ({t.assumption})" if t.assumption else ""
        rows.append(f"    {t.name:<16} {t.kind:<9} ({pos}) m  {lim}{note}")
    return rows


def _fmt_matrix(name: str, A: np.ndarray) -> str:
    with np.printoptions(precision=4, suppress=True, linewidth=120):
        body = np.array2string(A, prefix="  ")
    return f"{name} =\n  {body}"


def _run(args: argparse.Namespace) -> int:
    if args.name is None:
        print(
            f"{'vessel':<12} {'name':<30} {'m [kg]':>8} {'L [m]':>7} {'B [m]':>7} {'T [m]':>7}"
            "  thrusters"
        )
        for n in fleet.names():
            p = fleet.load(n)
            print(
                f"{n:<12} {p.display_name:<30} {p.m:8.2f} {p.L:7.3f} {p.B:7.3f} {p.T:7.3f}"
                f"  {len(p.thrusters)}"
            )
            print("\n".join(_thruster_rows(p)))
        return 0
    p = fleet.load(args.name)
    print(f"{p.display_name} ({p.name}): m = {p.m} kg, L = {p.L} m, B = {p.B} m, T = {p.T} m")
    print(f"source: {p.source}")
    r = p.restoring
    print(f"restoring: Z_z = {r.Z_z:.2f} N/m, GM_T = {r.GM_T:.4f} m, GM_L = {r.GM_L:.4f} m")
    print("thrusters:")
    print("\n".join(_thruster_rows(p)))
    for name, A in (("M_RB", p.M_RB), ("M_A", p.M_A), ("M", p.M), ("D", p.D), ("G", p.G)):
        print(_fmt_matrix(name, A))
    try:
        from gnc.models import VesselModel
    except ImportError as exc:
        from gnc.cli import design_module_missing

        missing = design_module_missing(exc)
        if missing is None:
            raise
        print(
            f"C_RB(nu) and C_A(nu_r) (Fossen's skew-symmetric forms) need {missing}: "
            "pip install 'basin-gnc[design]'"
        )
        return 0
    model = VesselModel(p, dof=6)
    print(
        "C_RB(nu) and C_A(nu_r) are Fossen's skew-symmetric forms; at nu = [0.1, 0, 0, 0, 0, 0.1]:"
    )
    nu = np.array([0.1, 0, 0, 0, 0, 0.1])
    print(_fmt_matrix("C_RB", np.array(model.C_RB(nu))))
    print(_fmt_matrix("C_A", np.array(model.C_A(nu))))
    return 0
