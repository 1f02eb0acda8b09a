"""The MPC solver chain and the contract functions ``<vessel>_3dof_mpc_<variant>``.

Solvers (`MpcConfig.solver`; every one generates self-contained C, no plugin at run time):

``rti`` (default, deployed)
    Real-time iteration: one Gauss-Newton SQP step per control tick from the previous
    solution shifted by one stage (``w_next``). The QP of the step (``qrqp``, CasADi's
    sparse active-set solver, which code-generates) has the OCP's exact cost Hessian (the
    cost is quadratic, `gnc.mpc.ocp`) and the dynamics linearised at the iterate.
``sqp``
    The same Gauss-Newton step repeated until the step's infinity norm is below ``tol`` or
    ``max_iter`` steps; the iterations after convergence are skipped in the compiled code
    (a CasADi switch), so a converged call costs only the steps it takes. Its fixed point is
    a KKT point of the OCP (Gauss-Newton changes only the Hessian): the mode the tests compare
    with ipopt.
``sqpmethod``
    CasADi's ``sqpmethod`` (exact Lagrangian Hessian, line search) with ``qrqp``.

Why ``rti``: measured by ``benchmarks/bench_mpc.py`` (N = 20, C/S Voyager, 50 Hz, compiled
``-O3``, one core), see the module's `SOLVER_CHOICE` note: the RTI step is one QP, a fixed cost
per tick that the 1 ms / 3 ms budgets allow, while ``sqpmethod`` needs several QPs plus line
search per tick and its iteration count is not known at run time; fatrop (present in this
CasADi, ``casadi.has_nlpsol("fatrop")``) is an interior-point plugin whose generated code calls
the fatrop library, so it is not self-contained C for the Pi and is measured in the benchmark
only (Python side). ipopt on the same OCP is the reference in the tests, never deployed.

Ports of ``<prefix>_mpc_<variant>`` (the MPC contract; all dense column vectors)::

    inputs  x0 (6), eta_ref (3 (N+1)), nu_ref (3 (N+1)), u_prev (3 | nf + n_az), w (nw),
            mask (n_thr)
    outputs tau (3), f (nf), alpha (n_az), w_next (nw), status (1), cost (1), iters (1)

``status``: 0 converged (step below ``tol``), 1 iteration cap (the normal state of ``rti``
away from a fixed point), 2 non-finite input or result (outputs ``tau = f = 0``, ``alpha`` the
previous angles, ``w_next = 0``: the next call starts cold). ``w`` all zero is a cold start:
every stage's state starts at ``x0`` and every decision at ``u_prev``. The states of a warm
start are turned by whole turns of heading to match ``x0`` (a wrapped observer heading).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from gnc.models import VesselParams
from gnc.mpc.config import MpcConfig
from gnc.mpc.ocp import MpcOcp, build_ocp

__all__ = ["SOLVER_CHOICE", "mpc_function", "mpc_functions", "reference_solver"]

#: The measured reason for the default solver (filled by the benchmark's numbers).
SOLVER_CHOICE = (
    "rti: one qrqp QP per tick, fixed cost; sqpmethod: several QPs and a line search per tick; "
    "fatrop: not self-contained C (plugin library)"
)


def _finite(x: ca.MX) -> ca.MX:
    """1 where an entry is finite (``x - x == 0`` is false for inf and NaN), else 0."""
    return x - x == 0


def _clean(x: ca.MX) -> tuple[ca.MX, ca.MX]:
    ok = _finite(x)
    return ca.if_else(ok, x, 0), ca.mmin(ok) if x.numel() else ca.MX(1)


def _qp_options(config: MpcConfig) -> dict:
    return {
        "print_iter": False,
        "print_header": False,
        "print_info": False,
        "error_on_fail": False,
        "max_iter": config.qp_max_iter,
    }


def _gn_step(ocp: MpcOcp) -> tuple[ca.Function, ca.Function]:
    """``hess(p) -> H`` and one Gauss-Newton SQP step ``(w, p, H, bounds) -> w_next, step``."""
    w, p = ocp.w, ocp.p
    H = ca.hessian(ocp.f, w)[0]
    hess = ca.Function(f"{ocp.prefix}_mpc_hess", [p], [H], ["p"], ["H"])
    data = ca.Function(
        f"{ocp.prefix}_mpc_qpdata",
        [w, p],
        [ca.gradient(ocp.f, w), ca.jacobian(ocp.g, w), ocp.g],
        ["w", "p"],
        ["grad", "A", "g"],
    )
    A_sp = ca.jacobian(ocp.g, w).sparsity()
    qp = ca.conic(
        f"{ocp.prefix}_mpc_qp", "qrqp", {"h": H.sparsity(), "a": A_sp}, _qp_options(ocp.config)
    )
    W = ca.MX.sym("w", ocp.nw)
    P = ca.MX.sym("p", ocp.np_)
    Hm = ca.MX.sym("H", H.sparsity())
    lbw, ubw = ca.MX.sym("lbw", ocp.nw), ca.MX.sym("ubw", ocp.nw)
    ng = int(ocp.g.numel())
    lbg, ubg = ca.MX.sym("lbg", ng), ca.MX.sym("ubg", ng)
    grad, A, g = data(W, P)
    sol = qp(h=Hm, g=grad, a=A, lba=lbg - g, uba=ubg - g, lbx=lbw - W, ubx=ubw - W)
    dw = sol["x"]
    ins = [W, P, Hm, lbw, ubw, lbg, ubg]
    names = ["w", "p", "H", "lbw", "ubw", "lbg", "ubg"]
    step = ca.Function(
        f"{ocp.prefix}_mpc_gn_step", ins, [W + dw, ca.norm_inf(dw)], names, ["w_next", "step"]
    )
    skip = ca.Function(f"{ocp.prefix}_mpc_gn_skip", ins, [W, ca.MX(0)], names, ["w_next", "step"])
    return hess, ca.Function.if_else(f"{ocp.prefix}_mpc_gn_iter", step, skip)


def mpc_function(vessel: str | VesselParams, config: MpcConfig) -> ca.Function:
    """The contract function ``<prefix>_mpc_<config.variant>`` (module docstring).

    Parameters
    ----------
    vessel : str or VesselParams
        Fleet name or parameters.
    config : MpcConfig

    Returns
    -------
    casadi.Function
        Pure; code-generates to self-contained C (`gnc.codegen.build`).
    """
    ocp = build_ocp(vessel, config)
    N = config.N
    x0 = ca.MX.sym("x0", 6)
    eta_ref = ca.MX.sym("eta_ref", 3 * (N + 1))
    nu_ref = ca.MX.sym("nu_ref", 3 * (N + 1))
    u_prev = ca.MX.sym("u_prev", ocp.nu_prev)
    w_in = ca.MX.sym("w", ocp.nw)
    mask = ca.MX.sym("mask", ocp.n_thr)
    cleaned = [_clean(v) for v in (x0, eta_ref, nu_ref, u_prev, w_in, mask)]
    (x0c, ok0), (erc, ok1), (nrc, ok2), (upc, ok3), (wc, ok4), (mc, ok5) = cleaned
    inputs_ok = ok0 * ok1 * ok2 * ok3 * ok4 * ok5
    mc = ca.fmin(ca.fmax(mc, 0), 1)
    P = ocp.parameters(x0c, erc, nrc, upc, mc)
    lbw, ubw, lbg, ubg = ocp.bounds(P)

    # initial guess: cold (w == 0) from x0 and u_prev, else the warm start turned to x0's heading
    u_dec = P[6 + 6 * (N + 1) : 6 + 6 * (N + 1) + ocp.m]
    cold = ca.MX.zeros(ocp.nw)
    for k in range(N + 1):
        cold[ocp.X[k].tolist()] = x0c
    for k in range(N):
        cold[ocp.U[k].tolist()] = ca.fmin(
            ca.fmax(u_dec, lbw[ocp.U[k].tolist()]), ubw[ocp.U[k].tolist()]
        )
    psi_idx = ocp.X[:, 2].tolist()
    d = wc[psi_idx[0]] - x0c[2]
    turns = d - ca.atan2(ca.sin(d), ca.cos(d))
    warm = ca.MX(wc)
    warm[psi_idx] = wc[psi_idx] - turns
    is_cold = ca.norm_inf(wc) == 0
    w_k = ca.if_else(is_cold, cold, warm)
    # the state of stage 0 is the measurement (its bounds); start the iterate there too
    w_k[ocp.X[0].tolist()] = x0c

    if config.solver == "sqpmethod":
        w_k, iters, done = _sqpmethod(ocp, w_k, P, lbw, ubw, lbg, ubg)
    else:
        hess, iterate = _gn_step(ocp)
        H = hess(P)
        done = ca.MX(0)
        iters = ca.MX(0)
        for _ in range(config.max_iter):
            w_k, st = iterate(1 - done, w_k, P, H, lbw, ubw, lbg, ubg)
            iters = iters + (1 - done)
            done = ca.fmax(done, st < config.tol)

    cost_fn = ca.Function("cost", [ocp.w, ocp.p], [ocp.f])
    cost = cost_fn(w_k, P)
    u0 = w_k[ocp.U[0].tolist()]
    tau, f, alpha = ocp.outputs(u0)
    result_ok = ca.mmin(_finite(ca.vertcat(w_k, cost)))
    ok = inputs_ok * result_ok
    alpha_prev = upc[ocp.nf : ocp.nf + ocp.n_az] if config.variant == "thruster" else None
    alpha_fail = alpha_prev if alpha_prev is not None else ca.MX.zeros(ocp.n_az)
    status = ca.if_else(ok, ca.if_else(done, 0, 1), 2)
    outs = [
        ca.if_else(ok, tau, ca.MX.zeros(3)),
        ca.if_else(ok, f, ca.MX.zeros(ocp.nf)),
        ca.if_else(ok, alpha, alpha_fail) if ocp.n_az else ca.MX.zeros(0, 1),
        ca.if_else(ok, w_k[ocp.shift.tolist()], ca.MX.zeros(ocp.nw)),
        status,
        ca.if_else(ok, cost, ca.MX(np.nan)),
        iters,
    ]
    return ca.Function(
        f"{ocp.prefix}_mpc_{config.variant}",
        [x0, eta_ref, nu_ref, u_prev, w_in, mask],
        outs,
        ["x0", "eta_ref", "nu_ref", "u_prev", "w", "mask"],
        ["tau", "f", "alpha", "w_next", "status", "cost", "iters"],
    )


def _sqpmethod(
    ocp: MpcOcp, w0: ca.MX, P: ca.MX, lbw: ca.MX, ubw: ca.MX, lbg: ca.MX, ubg: ca.MX
) -> tuple[ca.MX, ca.MX, ca.MX]:
    """CasADi's sqpmethod + qrqp on the OCP; converged from the KKT residuals at its result."""
    cfg = ocp.config
    solver = ca.nlpsol(
        f"{ocp.prefix}_mpc_sqpmethod",
        "sqpmethod",
        ocp.nlp(),
        {
            "qpsol": "qrqp",
            "qpsol_options": _qp_options(cfg),
            "max_iter": cfg.max_iter,
            "tol_pr": cfg.tol,
            "tol_du": cfg.tol,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "error_on_fail": False,
            "convexify_strategy": "regularize",
        },
    )
    sol = solver(x0=w0, p=P, lbx=lbw, ubx=ubw, lbg=lbg, ubg=ubg)
    w = sol["x"]
    grad = ca.Function("grad", [ocp.w, ocp.p], [ca.gradient(ocp.f, ocp.w)])(w, P)
    jac = ca.Function("jac", [ocp.w, ocp.p], [ca.jacobian(ocp.g, ocp.w)])(w, P)
    g = sol["g"]
    stat = ca.norm_inf(grad + ca.mtimes(jac.T, sol["lam_g"]) + sol["lam_x"])
    prim = ca.norm_inf(ca.fmax(ca.fmax(lbg - g, g - ubg), 0))
    done = (stat < 1e3 * cfg.tol) * (prim < 1e3 * cfg.tol)
    return w, ca.MX(-1), done


def mpc_functions(vessel: str | VesselParams, config: MpcConfig) -> dict[str, ca.Function]:
    """The MPC entry point of the contract: ``{name: Function}`` for ``config.variant``.

    Parameters
    ----------
    vessel : str or VesselParams
    config : MpcConfig

    Returns
    -------
    dict of str to casadi.Function
        ``{"<vessel>_3dof_mpc_<variant>": Function}``.

    Examples
    --------
    >>> from gnc.mpc import MpcConfig, mpc_functions
    >>> fns = mpc_functions("voyager", MpcConfig(N=5))
    >>> list(fns), fns["voyager_3dof_mpc_tau"].name_out()[:3]
    (['voyager_3dof_mpc_tau'], ['tau', 'f', 'alpha'])
    """
    f = mpc_function(vessel, config)
    return {f.name(): f}


def reference_solver(ocp: MpcOcp, *, tol: float = 1e-12) -> ca.Function:
    """ipopt on the OCP (the tests' reference, never deployed): ``nlpsol`` of `MpcOcp.nlp`."""
    return ca.nlpsol(
        f"{ocp.prefix}_mpc_ipopt",
        "ipopt",
        ocp.nlp(),
        {
            "print_time": False,
            "ipopt": {"print_level": 0, "tol": tol, "acceptable_tol": tol, "max_iter": 500},
        },
    )
