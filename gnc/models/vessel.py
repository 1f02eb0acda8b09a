"""The symbolic vessel model: 6 DOF equations of motion and their 3 DOF reduction, built once.

Equations (Fossen 2021, ch. 6 and 10; Gezer et al. testbed paper)::

    eta_dot = J(eta) nu
    M nu_dot + C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r = tau + g(eta) + M_A nu_c_dot
    nu_r = nu - nu_c,   nu_c = [R(Theta)^T v_c^n; 0],   nu_c_dot = [-S(omega) R^T v_c^n; 0]

``v_c^n`` is an irrotational, constant ocean current given in NED (input ``nu_c``). The last
term is the exact added-mass inertia of the current seen from a rotating body frame
(``M_A nu_r_dot = M_A nu_dot - M_A nu_c_dot``); it vanishes for zero current or yaw rate.

``C_RB`` and ``C_A`` take Fossen's skew-symmetric (Kirchhoff) form for any symmetric mass
matrix ``M = [[M11, M12], [M21, M22]]`` (Fossen 2021, Theorem 3.2)::

    C(nu) = [[0, -S(M11 nu1 + M12 nu2)], [-S(M11 nu1 + M12 nu2), -S(M21 nu1 + M22 nu2)]]

which for a diagonal M is the testbed paper's ``[[0, -m S(nu_lin)], [-m S(nu_lin), -S(I nu_rot)]]``.
Restoring is derived from the hydrostatic potential
``V(eta) = (Z_z z^2 + m g GM_T phi^2 + m g GM_L theta^2) / 2`` as ``g(eta) = -J(eta)^T dV/deta``,
which equals Fossen's small-angle ``-G eta`` to first order and conserves energy exactly.

The 3 DOF (surge, sway, yaw) model evaluates the same 6 DOF force expressions with
``z = phi = theta = w = p = q = 0`` and keeps the rows and columns of surge, sway and yaw, so it
keeps the Coriolis and Munk terms restricted to ``u, v, r``.

Euler angles are ZYX (roll phi, pitch theta, yaw psi); ``J(eta)`` is singular at
``theta = +-90 deg``. The generated functions return NaN when ``|cos theta| <`` `EULER_COS_MIN`
(no silent garbage) and `check_state` raises `SingularityError` at the Python boundary.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from gnc.errors import SingularityError, check_choice, check_finite, check_shape
from gnc.models.params import DOF3_INDEX, VesselParams

__all__ = [
    "EULER_COS_MIN",
    "Hydrodynamics",
    "J_euler_zyx",
    "R_zyx",
    "S",
    "VesselModel",
    "check_input",
    "check_state",
    "coriolis_kirchhoff",
    "embed_6dof",
    "fossen_C_A",
    "fossen_C_RB",
    "fossen_D",
    "model_symbols",
    "potential_restoring",
    "state_derivative",
]

#: Smallest admissible ``|cos theta|`` (about 0.06 deg from the Euler singularity).
EULER_COS_MIN = 1e-3

Dof = Literal[3, 6]


def S(a: ca.SX) -> ca.SX:
    """Skew-symmetric matrix ``S(a)`` with ``S(a) b = a x b`` (symbolic, 3x3)."""
    return ca.vertcat(
        ca.horzcat(0, -a[2], a[1]),
        ca.horzcat(a[2], 0, -a[0]),
        ca.horzcat(-a[1], a[0], 0),
    )


def R_zyx(phi: ca.SX, theta: ca.SX, psi: ca.SX) -> ca.SX:
    """Rotation matrix body -> NED for ZYX Euler angles (Fossen 2021, eq. 2.18)."""
    cphi, sphi = ca.cos(phi), ca.sin(phi)
    cth, sth = ca.cos(theta), ca.sin(theta)
    cpsi, spsi = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(
        ca.horzcat(cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth),
        ca.horzcat(spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi),
        ca.horzcat(-sth, cth * sphi, cth * cphi),
    )


def T_zyx(phi: ca.SX, theta: ca.SX) -> ca.SX:
    """Euler-angle rate matrix ``T(Theta)`` (Fossen 2021, eq. 2.41); singular at cos theta = 0."""
    cphi, sphi = ca.cos(phi), ca.sin(phi)
    cth, tth = ca.cos(theta), ca.tan(theta)
    return ca.vertcat(
        ca.horzcat(1, sphi * tth, cphi * tth),
        ca.horzcat(0, cphi, -sphi),
        ca.horzcat(0, sphi / cth, cphi / cth),
    )


def J_euler_zyx(eta: ca.SX) -> ca.SX:
    """Kinematic transformation ``J(eta) = diag(R(Theta), T(Theta))``, 6x6 symbolic."""
    R = R_zyx(eta[3], eta[4], eta[5])
    T = T_zyx(eta[3], eta[4])
    return ca.diagcat(R, T)


def as_casadi(a: object) -> ca.SX | ca.DM:
    """A symbolic matrix as it is, a numeric one as a ``casadi.DM`` constant."""
    return a if isinstance(a, (ca.SX, ca.MX)) else ca.DM(a)


def _diagonal(G: object) -> ca.SX | ca.DM:
    return ca.diag(G) if isinstance(G, (ca.SX, ca.MX)) else ca.DM(np.diag(G))


def coriolis_kirchhoff(M: np.ndarray, nu: ca.SX) -> ca.SX:
    """Skew-symmetric Coriolis-centripetal matrix of a symmetric mass matrix (Fossen Thm 3.2)."""
    M = as_casadi(M)
    a = M[0:3, 0:3] @ nu[0:3] + M[0:3, 3:6] @ nu[3:6]
    b = M[3:6, 0:3] @ nu[0:3] + M[3:6, 3:6] @ nu[3:6]
    Z = ca.SX.zeros(3, 3)
    return ca.vertcat(ca.horzcat(Z, -S(a)), ca.horzcat(-S(a), -S(b)))


def fossen_C_RB(p: VesselParams, nu: ca.SX) -> ca.SX:
    """Default ``C_RB(nu)``: Kirchhoff form of ``M_RB``."""
    return coriolis_kirchhoff(p.M_RB, nu)


def fossen_C_A(p: VesselParams, nu_r: ca.SX) -> ca.SX:
    """Default ``C_A(nu_r)``: Kirchhoff form of ``M_A`` (holds the Munk moment)."""
    return coriolis_kirchhoff(p.M_A, nu_r)


def fossen_D(p: VesselParams, nu_r: ca.SX) -> ca.SX:
    """Default damping ``D(nu_r) = D + diag(D_quad |nu_r|)``."""
    return as_casadi(p.D) + ca.diag(as_casadi(p.D_quad) * ca.fabs(nu_r))


def potential_restoring(p: VesselParams, eta: ca.SX) -> ca.SX:
    """Default restoring ``g(eta) = -J(eta)^T grad V(eta)`` of the hydrostatic potential."""
    grad_V = _diagonal(p.G) * eta
    return -J_euler_zyx(eta).T @ grad_V


@dataclass(frozen=True)
class Hydrodynamics:
    """The force terms of the model as replaceable functions (a user's custom term goes here).

    Each callable takes the vessel parameters and a symbolic 6-vector and returns a symbolic
    matrix (``C_RB``, ``C_A``, ``D``: 6x6) or vector (``g``: 6).
    """

    C_RB: Callable[[VesselParams, ca.SX], ca.SX] = fossen_C_RB
    C_A: Callable[[VesselParams, ca.SX], ca.SX] = fossen_C_A
    D: Callable[[VesselParams, ca.SX], ca.SX] = fossen_D
    g: Callable[[VesselParams, ca.SX], ca.SX] = potential_restoring


def model_symbols(dof: int) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Symbols ``x`` (2 dof), ``tau`` (dof) and ``nu_c`` (3 or 2: NED current) of a model."""
    return (
        ca.SX.sym("x", 2 * dof),
        ca.SX.sym("tau", dof),
        ca.SX.sym("nu_c", 3 if dof == 6 else 2),
    )


def embed_6dof(x: ca.SX, tau: ca.SX, nu_c: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
    """``(eta6, nu6, tau6, v_c^n)`` of a 6 DOF (x: 12) or 3 DOF (x: 6) model's symbols; the 3
    DOF set has ``z = phi = theta = w = p = q = 0`` and no heave, roll or pitch load."""
    if x.numel() == 12:
        return x[0:6], x[6:12], tau, nu_c
    zero = ca.SX(0)
    eta6 = ca.vertcat(x[0], x[1], zero, zero, zero, x[2])
    nu6 = ca.vertcat(x[3], x[4], zero, zero, zero, x[5])
    tau6 = ca.vertcat(tau[0], tau[1], zero, zero, zero, tau[2])
    return eta6, nu6, tau6, ca.vertcat(nu_c[0], nu_c[1], zero)


def state_derivative(
    p: object,
    hydro: Hydrodynamics,
    eta6: ca.SX,
    nu6: ca.SX,
    tau6: ca.SX,
    vc_n: ca.SX,
    idx: list[int],
    solve_M: Callable[[ca.SX], ca.SX],
) -> ca.SX:
    """``x_dot = [eta_dot; nu_dot]`` of the DOF set ``idx``: the equations of the module docstring.

    ``p`` is a `VesselParams` (numbers, folded as constants) or any object with the same
    ``M_RB``, ``M_A``, ``D``, ``D_quad`` and ``G`` attributes as symbolic matrices (the
    parametric plant, `gnc.models.parametric`); ``solve_M(rhs)`` returns ``M^-1 rhs`` for the
    DOF set. The Euler singularity gives NaN rather than a huge wrong number.
    """
    J6 = J_euler_zyx(eta6)
    R = J6[0:3, 0:3]
    vc_b = R.T @ vc_n
    nu_c_b = ca.vertcat(vc_b, ca.SX.zeros(3))
    nu_r = nu6 - nu_c_b
    nu_c_dot = ca.vertcat(-S(nu6[3:6]) @ vc_b, ca.SX.zeros(3))
    C_RB = hydro.C_RB(p, nu6)
    C_A = hydro.C_A(p, nu_r)
    D = hydro.D(p, nu_r)
    g = hydro.g(p, eta6)
    rhs6 = tau6 + g - C_RB @ nu6 - C_A @ nu_r - D @ nu_r + as_casadi(p.M_A) @ nu_c_dot
    nu_dot = solve_M(rhs6[idx])
    eta_dot = (J6 @ nu6)[idx]
    cth = ca.cos(eta6[4])
    return ca.if_else(
        ca.fabs(cth) < EULER_COS_MIN, ca.DM.nan(2 * len(idx)), ca.vertcat(eta_dot, nu_dot)
    )


@dataclass(frozen=True)
class VesselModel:
    """Symbolic equations of motion of one vessel, built once at construction.

    Parameters
    ----------
    params : VesselParams
        Numeric parameters (folded into the expressions as constants).
    dof : {3, 6}
        6: ``x = [x, y, z, phi, theta, psi, u, v, w, p, q, r]``, ``tau = [X, Y, Z, K, M, N]``,
        current ``nu_c = [V_N, V_E, V_D]``; 3: ``x = [x, y, psi, u, v, r]``,
        ``tau = [X, Y, N]``, current ``nu_c = [V_N, V_E]`` (NED, m/s).
    hydro : Hydrodynamics
        Force terms; the defaults are Fossen's.

    Attributes
    ----------
    prefix : str
        Prefix of every generated Function: ``<vessel>`` (6 DOF) or ``<vessel>_3dof``.
    x, tau, nu_c : casadi.SX
        Symbols of state, load and current.
    x_dot : casadi.SX
        The state derivative expression.
    dynamics : casadi.Function
        ``<prefix>_dynamics(x, tau, nu_c) -> x_dot``.
    energy : casadi.Function
        ``<prefix>_energy(x) -> E``: kinetic ``nu^T M nu / 2`` plus hydrostatic potential [J].
    M : numpy.ndarray
        Inertia matrix of this DOF set.

    Examples
    --------
    >>> from gnc.models import fleet
    >>> model = VesselModel(fleet.load("voyager"), dof=3)
    >>> model.dynamics.name(), model.nx, model.ntau
    ('voyager_3dof_dynamics', 6, 3)
    """

    params: VesselParams
    dof: Dof = 6
    hydro: Hydrodynamics = field(default_factory=Hydrodynamics)

    def __post_init__(self) -> None:
        check_choice("dof", self.dof, (3, 6))
        p = self.params
        n = self.dof
        x, tau, nu_c = model_symbols(n)
        eta6, nu6, tau6, vc_n = embed_6dof(x, tau, nu_c)
        idx = list(range(6)) if n == 6 else list(DOF3_INDEX)
        M = p.M[np.ix_(idx, idx)]
        x_dot = state_derivative(
            p, self.hydro, eta6, nu6, tau6, vc_n, idx, lambda rhs: ca.solve(ca.DM(M), rhs)
        )
        V = 0.5 * ca.dot(ca.DM(np.diag(p.G)) * eta6, eta6)
        E = 0.5 * ca.dot(nu6[idx], ca.DM(M) @ nu6[idx]) + V
        prefix = p.name if n == 6 else f"{p.name}_3dof"
        sets = object.__setattr__
        sets(self, "prefix", prefix)
        sets(self, "x", x)
        sets(self, "tau", tau)
        sets(self, "nu_c", nu_c)
        sets(self, "x_dot", x_dot)
        sets(self, "M", M)
        sets(
            self,
            "dynamics",
            ca.Function(
                f"{prefix}_dynamics", [x, tau, nu_c], [x_dot], ["x", "tau", "nu_c"], ["x_dot"]
            ),
        )
        sets(self, "energy", ca.Function(f"{prefix}_energy", [x], [E], ["x"], ["E"]))
        nu_sym = ca.SX.sym("nu", 6)
        eta_sym = ca.SX.sym("eta", 6)
        sets(
            self,
            "C_RB",
            ca.Function(f"{prefix}_C_RB", [nu_sym], [self.hydro.C_RB(p, nu_sym)], ["nu"], ["C_RB"]),
        )
        sets(
            self,
            "C_A",
            ca.Function(f"{prefix}_C_A", [nu_sym], [self.hydro.C_A(p, nu_sym)], ["nu_r"], ["C_A"]),
        )
        sets(
            self,
            "D_of",
            ca.Function(f"{prefix}_D", [nu_sym], [self.hydro.D(p, nu_sym)], ["nu_r"], ["D"]),
        )
        sets(
            self, "J", ca.Function(f"{prefix}_J", [eta_sym], [J_euler_zyx(eta_sym)], ["eta"], ["J"])
        )
        sets(
            self,
            "g",
            ca.Function(f"{prefix}_g", [eta_sym], [self.hydro.g(p, eta_sym)], ["eta"], ["g"]),
        )

    # Declared for type checkers; set in __post_init__.
    prefix: str = field(init=False, repr=False)
    x: ca.SX = field(init=False, repr=False)
    tau: ca.SX = field(init=False, repr=False)
    nu_c: ca.SX = field(init=False, repr=False)
    x_dot: ca.SX = field(init=False, repr=False)
    M: np.ndarray = field(init=False, repr=False)
    dynamics: ca.Function = field(init=False, repr=False)
    energy: ca.Function = field(init=False, repr=False)
    C_RB: ca.Function = field(init=False, repr=False)
    C_A: ca.Function = field(init=False, repr=False)
    D_of: ca.Function = field(init=False, repr=False)
    J: ca.Function = field(init=False, repr=False)
    g: ca.Function = field(init=False, repr=False)

    @property
    def nx(self) -> int:
        """State dimension (12 or 6)."""
        return 2 * self.dof

    @property
    def ntau(self) -> int:
        """Load dimension (6 or 3)."""
        return self.dof

    @property
    def ncurrent(self) -> int:
        """Current input dimension (3 or 2: NED components)."""
        return 3 if self.dof == 6 else 2

    @property
    def D(self) -> np.ndarray:
        """Linear damping matrix of this DOF set."""
        idx = list(range(6)) if self.dof == 6 else list(DOF3_INDEX)
        return self.params.D[np.ix_(idx, idx)].copy()

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the state entries, in order (``eta`` then ``nu``)."""
        if self.dof == 6:
            return ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
        return ("x", "y", "psi", "u", "v", "r")

    @property
    def tau_names(self) -> tuple[str, ...]:
        """Names of the load entries."""
        return ("X", "Y", "Z", "K", "M", "N") if self.dof == 6 else ("X", "Y", "N")


def check_state(model: VesselModel, x: object, *, name: str = "x") -> np.ndarray:
    """Validate a state at the Python boundary: shape, finiteness and the Euler singularity.

    Raises
    ------
    DimensionError
        Wrong shape.
    ArgumentError
        NaN or inf entries.
    SingularityError
        ``|cos theta| <`` `EULER_COS_MIN` (6 DOF only).
    """
    arr = check_finite(name, check_shape(name, x, (model.nx,)))
    if model.dof == 6 and abs(np.cos(arr[4])) < EULER_COS_MIN:
        raise SingularityError(
            f"{name}: pitch theta = {np.degrees(arr[4]):.4f} deg is at the ZYX Euler-angle "
            f"singularity (|cos theta| < {EULER_COS_MIN}); J(eta) is undefined there"
        )
    return arr


def check_input(
    model: VesselModel, tau: object, nu_c: object | None
) -> tuple[np.ndarray, np.ndarray]:
    """Validate a load and a current for `model`; ``None`` current means still water."""
    tau_arr = check_finite("tau", check_shape("tau", tau, (model.ntau,)))
    if nu_c is None:
        return tau_arr, np.zeros(model.ncurrent)
    return tau_arr, check_finite("nu_c", check_shape("nu_c", nu_c, (model.ncurrent,)))
