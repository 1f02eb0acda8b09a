"""The vessel model with its hull matrices as an input vector: the plant of a verification run.

The controllers fold the nominal `VesselParams` into their code as constants. A verification
plant must be able to differ from that nominal model (mass, added mass, damping, centre of
gravity, thruster positions) without recompiling, so its step takes the hull matrices as a
parameter vector ``p_hull`` (DESIGN: "where a sweep or identification needs them as inputs,
the function takes a parameter vector p instead"). The equations are the same function as
`gnc.models.VesselModel`'s (`gnc.models.vessel.state_derivative`, Fossen's terms); only the
matrices are symbols.

``p_hull`` is packed by `gnc.models.hull_params.hull_parameter_vector` (NumPy only, the one
home of its layout `HULL_LAYOUT`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from gnc.errors import ArgumentError
from gnc.models.hull_params import HULL_LAYOUT, hull_parameter_size
from gnc.models.integrators import rk4_stage
from gnc.models.params import dof_index
from gnc.models.vessel import Hydrodynamics, embed_6dof, model_symbols, state_derivative

__all__ = ["parametric_dynamics", "parametric_rk4"]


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
    idx = dof_index(dof)
    x, tau, nu_c = model_symbols(dof)
    p = ca.SX.sym("p_hull", hull_parameter_size())
    hull = _unpack(p)
    eta6, nu6, tau6, vc_n = embed_6dof(x, tau, nu_c)
    n = len(idx)
    M_inv = hull.M_inv[0:n, 0:n]
    x_dot = state_derivative(
        hull, Hydrodynamics(), eta6, nu6, tau6, vc_n, idx, lambda rhs: M_inv @ rhs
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
