"""Generated integrators, Jacobians and linearisation, derived from a `VesselModel`.

Nothing here re-types the dynamics: every function is built from ``model.dynamics``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from gnc.errors import ArgumentError, check_positive
from gnc.models.vessel import VesselModel, check_input, check_state

__all__ = ["LinearModel", "dynamics_jacobian", "linearize", "rk4", "rk4_stage", "step_jacobian"]


def rk4_stage(f: ca.Function, x: ca.SX, inputs: tuple, h: float) -> ca.SX:
    """One classical RK4 step ``x -> x_next`` of ``x_dot = f(x, *inputs)`` over ``h`` [s],
    the inputs held constant (zero-order hold); the one RK4 of the package."""
    k1 = f(x, *inputs)
    k2 = f(x + 0.5 * h * k1, *inputs)
    k3 = f(x + 0.5 * h * k2, *inputs)
    k4 = f(x + h * k3, *inputs)
    return x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4(model: VesselModel, dt: float, *, substeps: int = 1) -> ca.Function:
    """Classical fixed-step Runge-Kutta 4 step of the model.

    Parameters
    ----------
    model : VesselModel
    dt : float
        Step [s]; positive.
    substeps : int
        Number of RK4 sub-steps of ``dt / substeps`` inside one call.

    Returns
    -------
    casadi.Function
        ``<prefix>_rk4_step(x, tau, nu_c) -> x_next``, ``tau`` and ``nu_c`` held constant
        over the step (zero-order hold).

    Examples
    --------
    >>> from gnc.models import fleet, VesselModel
    >>> step = rk4(VesselModel(fleet.load("voyager"), dof=3), 0.01)
    >>> step.name_in(), step.name_out()
    (['x', 'tau', 'nu_c'], ['x_next'])
    """
    dt = check_positive("dt", dt)
    if not isinstance(substeps, int) or substeps < 1:
        raise ArgumentError(f"substeps must be a positive integer, got {substeps!r}")
    h = dt / substeps
    xk = model.x
    for _ in range(substeps):
        xk = rk4_stage(model.dynamics, xk, (model.tau, model.nu_c), h)
    return ca.Function(
        f"{model.prefix}_rk4_step",
        [model.x, model.tau, model.nu_c],
        [xk],
        ["x", "tau", "nu_c"],
        ["x_next"],
    )


def dynamics_jacobian(model: VesselModel) -> ca.Function:
    """``<prefix>_dynamics_jac(x, tau, nu_c) -> A, B`` with ``A = df/dx``, ``B = df/dtau``."""
    xd = model.x_dot
    return ca.Function(
        f"{model.prefix}_dynamics_jac",
        [model.x, model.tau, model.nu_c],
        [ca.jacobian(xd, model.x), ca.jacobian(xd, model.tau)],
        ["x", "tau", "nu_c"],
        ["A", "B"],
    )


def step_jacobian(step: ca.Function) -> ca.Function:
    """``<step>_jac(x, tau, nu_c) -> F, G``: Jacobians of a discrete step w.r.t. x and tau.

    Works for any Function with inputs ``(x, tau, nu_c)`` and output ``x_next`` (e.g. `rk4`).
    """
    x = ca.SX.sym("x", step.size1_in("x"))
    tau = ca.SX.sym("tau", step.size1_in("tau"))
    nu_c = ca.SX.sym("nu_c", step.size1_in("nu_c"))
    x_next = step(x, tau, nu_c)
    return ca.Function(
        f"{step.name()}_jac",
        [x, tau, nu_c],
        [ca.jacobian(x_next, x), ca.jacobian(x_next, tau)],
        ["x", "tau", "nu_c"],
        ["F", "G"],
    )


@dataclass(frozen=True)
class LinearModel:
    """Continuous-time linearisation ``dx_dot = A dx + B dtau`` about ``(x0, tau0, nu_c0)``."""

    A: np.ndarray
    B: np.ndarray
    x0: np.ndarray
    tau0: np.ndarray
    nu_c0: np.ndarray


def linearize(
    model: VesselModel,
    x0: object | None = None,
    tau0: object | None = None,
    nu_c0: object | None = None,
) -> LinearModel:
    """Linearise the model at an operating point (default: rest, no load, still water).

    Returns
    -------
    LinearModel
        ``A`` shape (nx, nx), ``B`` shape (nx, ntau).
    """
    x0 = np.zeros(model.nx) if x0 is None else check_state(model, x0, name="x0")
    tau0, nu_c0 = check_input(model, np.zeros(model.ntau) if tau0 is None else tau0, nu_c0)
    A, B = dynamics_jacobian(model)(x0, tau0, nu_c0)
    return LinearModel(A=np.array(A), B=np.array(B), x0=x0, tau0=tau0, nu_c0=nu_c0)
