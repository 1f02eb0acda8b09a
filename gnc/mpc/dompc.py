"""The same OCP in do-mpc (the MPC peer users know): for the tests and the benchmark only.

`dompc_controller` writes `gnc.mpc.ocp.MpcOcp` in do-mpc's terms: a discrete model whose state
is ``[x; u_prev]`` (the RK4 step of the OCP and ``u_prev <- u``, so that the rate limits and
rate weights are stage-local, as in `gnc.mpc.ipm`), the stage cost ``l(x, u, tvp)`` and the
terminal cost ``m(x_N, tvp)`` of the OCP (the terminal rate term vanishes at the optimum and is
left out), the force box as bounds and the rate limits as nonlinear constraints, the
references as time-varying parameters; ipopt (do-mpc's solver). Soft constraints are not
written (do-mpc's slack penalty is linear, the OCP's L1 + L2): configurations with walls or
speed limits are refused. ``do-mpc`` is a test dependency, imported when called.
"""

from __future__ import annotations

import warnings

import casadi as ca
import numpy as np

from gnc.errors import ArgumentError, DependencyError
from gnc.mpc.ocp import MpcOcp

__all__ = ["dompc_controller"]


def dompc_controller(
    ocp: MpcOcp,
    eta_ref: np.ndarray,
    nu_ref: np.ndarray,
    *,
    u_lo: np.ndarray,
    u_hi: np.ndarray,
    tol: float = 1e-12,
    d: np.ndarray | None = None,
    u_ss: np.ndarray | None = None,
) -> object:
    """A set-up ``do_mpc.controller.MPC`` of the OCP (module docstring).

    Parameters
    ----------
    ocp : MpcOcp
        Variant ``tau`` or ``thruster`` without walls and speed limits (``ns == 0``).
    eta_ref, nu_ref : numpy.ndarray, shape (3 (N+1),)
        References per stage (the contract's layout, headings already unwrapped).
    u_lo, u_hi : numpy.ndarray, shape (m,)
        Decision bounds (`MpcOcp.limits` of a mask).
    tol : float
        ipopt tolerance.
    d, u_ss : numpy.ndarray, optional
        The disturbance (3) and the stage targets (``m (N+1)``, stage-major) of the OCP's
        parameter vector (`MpcOcp.split_p`); default zeros.

    Returns
    -------
    do_mpc.controller.MPC
        ``make_step(np.concatenate([x0, u_prev]))`` solves it.
    """
    if ocp.ns:
        raise ArgumentError("dompc_controller: the OCP must have no walls or speed limits")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import do_mpc
    except ImportError:
        raise DependencyError("the do-mpc peer needs do-mpc: pip install do-mpc") from None
    m, N = ocp.m, ocp.N
    model = do_mpc.model.Model("discrete", "SX")
    x = model.set_variable("_x", "x", (6, 1))
    v = model.set_variable("_x", "v", (m, 1))
    u = model.set_variable("_u", "u", (m, 1))
    eta_r = model.set_variable("_tvp", "eta_r", (3, 1))
    nu_r = model.set_variable("_tvp", "nu_r", (3, 1))
    d_r = model.set_variable("_tvp", "d", (3, 1))
    u_r = model.set_variable("_tvp", "u_ss", (m, 1))
    model.set_rhs("x", ocp.step(x, u, d_r))
    model.set_rhs("v", u)
    model.setup()
    mpc = do_mpc.controller.MPC(model)
    mpc.settings.n_horizon = N
    mpc.settings.t_step = ocp.config.dt
    mpc.settings.store_full_solution = False
    mpc.settings.nlpsol_opts = {
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "print_time": 0,
        "ipopt.tol": tol,
        "ipopt.acceptable_tol": tol,
    }
    lterm = ocp.stage_cost(ca.vertcat(x, v, u), eta_r, nu_r, u_r)
    mterm = ocp.terminal_cost(ca.vertcat(x, v, v), eta_r, nu_r, u_r)
    mpc.set_objective(lterm=lterm, mterm=mterm)
    mpc.set_rterm(u=np.zeros(m))
    mpc.bounds["lower", "_u", "u"] = u_lo
    mpc.bounds["upper", "_u", "u"] = u_hi
    iv, iu = 6, 6 + m
    for i in range(m):
        r = ocp.C[:, iu + i] != 0
        rows = np.flatnonzero(r & (ocp.C[:, iv + i] != 0))
        for j in rows:  # the rate rows of this decision: +-(u - v) <= rate dt
            sign = ocp.C[j, iu + i]
            bound = float(ocp.rate_dt[i])
            mpc.set_nl_cons(f"rate_{i}_{int(sign > 0)}", sign * (u[i] - v[i]), ub=bound)
    tvp = mpc.get_tvp_template()
    E = np.asarray(eta_ref, dtype=float).reshape(N + 1, 3)
    V = np.asarray(nu_ref, dtype=float).reshape(N + 1, 3)
    D = np.zeros(3) if d is None else np.asarray(d, dtype=float).reshape(3)
    U = np.zeros((N + 1, m)) if u_ss is None else np.asarray(u_ss, dtype=float).reshape(N + 1, m)
    for k in range(N + 1):
        tvp["_tvp", k, "eta_r"] = E[k]
        tvp["_tvp", k, "nu_r"] = V[k]
        tvp["_tvp", k, "d"] = D
        tvp["_tvp", k, "u_ss"] = U[k]
    mpc.set_tvp_fun(lambda t_now: tvp)
    mpc.setup()
    return mpc
