"""The vessel model with its hull matrices as an input vector: the plant of a verification run.

The controllers fold the nominal `VesselParams` into their code as constants. A verification
plant must be able to differ from that nominal model (mass, added mass, damping, centre of
gravity, thruster positions) without recompiling, so its step takes the hull matrices as a
parameter vector ``p_hull`` (DESIGN: "where a sweep or identification needs them as inputs,
the function takes a parameter vector p instead"). The equations are the same function as
`gnc.models.VesselModel`'s (`gnc.models.vessel.state_derivative`, Fossen's terms); only the
matrices are symbols.

``p_hull`` layout (`HULL_LAYOUT`, each 6x6 matrix flattened column-major; SI units as in
`VesselParams`): ``M_RB`` (36), ``M_A`` (36), ``D`` (36), ``D_quad`` (6), ``G_diag`` (6, the
diagonal of the restoring matrix ``G``), ``M_inv`` (36, the inverse of ``M_RB + M_A`` of the
model's DOF set, zero-padded to 6x6 for 3 DOF).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from gnc.errors import ArgumentError, check_choice
from gnc.models.integrators import rk4_stage
from gnc.models.params import DOF3_INDEX, VesselParams
from gnc.models.vessel import Hydrodynamics, embed_6dof, model_symbols, state_derivative

__all__ = [
    "HULL_LAYOUT",
    "hull_parameter_size",
    "hull_parameter_vector",
    "parametric_dynamics",
    "parametric_rk4",
]

#: Entries of ``p_hull``, in order: ``(name, size)``.
HULL_LAYOUT: tuple[tuple[str, int], ...] = (
    ("M_RB", 36),
    ("M_A", 36),
    ("D", 36),
    ("D_quad", 6),
    ("G_diag", 6),
    ("M_inv", 36),
)


def hull_parameter_size() -> int:
    """Length of ``p_hull``."""
    return sum(n for _name, n in HULL_LAYOUT)


def _idx(dof: int) -> list[int]:
    return list(range(6)) if dof == 6 else list(DOF3_INDEX)


def hull_parameter_vector(params: VesselParams, dof: int = 6) -> np.ndarray:
    """``p_hull`` of a vessel (NumPy only; the harness calls it with a mismatched copy).

    Parameters
    ----------
    params : VesselParams
    dof : {3, 6}
        DOF set whose ``M^-1`` is packed.

    Returns
    -------
    numpy.ndarray, shape (`hull_parameter_size`,)
    """
    check_choice("dof", dof, (3, 6))
    idx = _idx(dof)
    M_inv = np.zeros((6, 6))
    M_inv[: len(idx), : len(idx)] = np.linalg.inv(params.M[np.ix_(idx, idx)])
    parts = {
        "M_RB": params.M_RB,
        "M_A": params.M_A,
        "D": params.D,
        "D_quad": params.D_quad,
        "G_diag": np.diag(params.G),
        "M_inv": M_inv,
    }
    return np.concatenate(
        [np.asarray(parts[n], float).reshape(-1, order="F") for n, _ in HULL_LAYOUT]
    )


@dataclass(frozen=True)
class _SymbolicHull:
    """The matrices `state_derivative` reads, as slices of ``p_hull``."""

    M_RB: ca.SX
    M_A: ca.SX
    D: ca.SX
    D_quad: ca.SX
    G: ca.SX
    M_inv: ca.SX


def _unpack(p: ca.SX) -> _SymbolicHull:
    parts, off = {}, 0
    for name, n in HULL_LAYOUT:
        v = p[off : off + n]
        parts[name] = ca.reshape(v, 6, 6) if n == 36 else v
        off += n
    return _SymbolicHull(
        M_RB=parts["M_RB"],
        M_A=parts["M_A"],
        D=parts["D"],
        D_quad=parts["D_quad"],
        G=ca.diag(parts["G_diag"]),
        M_inv=parts["M_inv"],
    )


def parametric_dynamics(name: str, dof: int = 6) -> ca.Function:
    """``<name>_plant_dynamics(x, tau, nu_c, p_hull) -> x_dot`` (3 DOF: ``<name>_3dof_...``).

    Ports as `gnc.models.VesselModel.dynamics` (6 DOF: ``x`` 12, ``tau`` 6, ``nu_c`` 3 NED
    current [m/s]; 3 DOF: 6, 3, 2) plus ``p_hull`` (`HULL_LAYOUT`).
    """
    check_choice("dof", dof, (3, 6))
    x, tau, nu_c = model_symbols(dof)
    p = ca.SX.sym("p_hull", hull_parameter_size())
    hull = _unpack(p)
    eta6, nu6, tau6, vc_n = embed_6dof(x, tau, nu_c)
    n = len(_idx(dof))
    M_inv = hull.M_inv[0:n, 0:n]
    x_dot = state_derivative(
        hull, Hydrodynamics(), eta6, nu6, tau6, vc_n, _idx(dof), lambda rhs: M_inv @ rhs
    )
    prefix = name if dof == 6 else f"{name}_3dof"
    return ca.Function(
        f"{prefix}_plant_dynamics",
        [x, tau, nu_c, p],
        [x_dot],
        ["x", "tau", "nu_c", "p_hull"],
        ["x_dot"],
    )


def parametric_rk4(name: str, dt: float, dof: int = 6) -> ca.Function:
    """``<name>_plant_rk4_step(x, tau, nu_c, p_hull) -> x_next``: RK4 of `parametric_dynamics`.

    The same classical RK4 as `gnc.models.rk4` (zero-order hold of ``tau`` and ``nu_c``).
    """
    if not dt > 0.0:
        raise ArgumentError(f"dt must be positive, got {dt!r}")
    f = parametric_dynamics(name, dof)
    x, tau, nu_c = model_symbols(dof)
    p = ca.SX.sym("p_hull", hull_parameter_size())
    x_next = rk4_stage(f, x, (tau, nu_c, p), dt)
    prefix = name if dof == 6 else f"{name}_3dof"
    return ca.Function(
        f"{prefix}_plant_rk4_step",
        [x, tau, nu_c, p],
        [x_next],
        ["x", "tau", "nu_c", "p_hull"],
        ["x_next"],
    )
