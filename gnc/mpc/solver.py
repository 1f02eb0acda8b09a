"""The MPC solver chain and the contract functions ``<vessel>_3dof_mpc_<variant>``.

Solvers (`MpcConfig.solver`; every one generates self-contained C, no plugin at run time):

``rti`` (default, deployed)
    Real-time iteration: one Gauss-Newton SQP step per control tick from the previous
    solution shifted by one stage (``w_next``). The QP of the step, solved by the stage-wise
    Riccati interior point `gnc.mpc.ipm` (warm-started from the last QP's slacks and
    multipliers), has the OCP's exact cost Hessian (the cost is quadratic, `gnc.mpc.ocp`) and
    the dynamics linearised at the iterate.
``sqp``
    The same Gauss-Newton step repeated until the step's infinity norm is below ``tol`` or
    ``max_iter`` steps; the iterations after convergence are skipped in the compiled code
    (a CasADi switch), so a converged call costs only the steps it takes. Its fixed point is
    a KKT point of the OCP (Gauss-Newton changes only the Hessian): the mode the tests compare
    with ipopt.
``sqpmethod``
    CasADi's ``sqpmethod`` (exact Lagrangian Hessian, line search) with ``qrqp`` on
    `MpcOcp.nlp` (a measured alternative; ``iters`` reads -1).

Why ``rti`` on `gnc.mpc.ipm`, by measurement (``benchmarks/bench_mpc.py``; C/S Voyager, N = 20,
50 Hz, walls and speed limits on, compiled ``-O3``, one core of this 2-core machine shared with
other jobs):

- the first version ran the same Gauss-Newton step on ``qrqp`` (CasADi's code-generatable
  sparse active-set QP): 147 active-set iterations, each a sparse QR of the 623-row KKT matrix,
  117 ms per RTI step compiled, and a 1 MB C file taking 2 min to compile;
- CasADi's ``ipqp`` (self-contained interior point, sparse QR) needed 12 ms for that QP; ``osqp``,
  ``daqp`` and ``hpipm`` generate code that calls their libraries (not self-contained);
- ``sqpmethod`` + ``qrqp`` (exact Hessian, line search; several QPs per solve) took 157 ms per
  solve in-process (and on a state where the Gauss-Newton SQP converges in 8 steps it stopped
  at its 30-iteration cap 0.3 % above the optimum), ipopt 85-120 ms, do-mpc (ipopt) 84 ms per
  warm ``make_step``;
- ``fatrop`` is in this CasADi but its structure detection refuses the OCP (the rate rows couple
  ``u_{k-1}`` and ``u_k``) and its generated code calls the fatrop library;
- the stage-wise Riccati interior point (`gnc.mpc.ipm`) with the slacks eliminated per stage,
  one iteration as five fused SX stage kernels (why, with the instruction counts: `gnc.mpc.ipm`):
  2.48 M instructions per warm RTI step of variant tau (callgrind; 5.84 M in the first version
  of that solver, whose glue between the stage functions took 60 % of them), 0.42 ms CPU
  (tau) / 1.15 ms (thruster) per warm RTI step along a closed loop (the first version 1.20 /
  2.11 ms in the same bench session, at a load of 6-9 on the 2 cores), 6.8 / 7.8
  interior-point iterations, 0.69 ms / 2.1 ms from a cold start; C/S Drillship's thruster
  variant (six azimuths) 2.3 ms (was 6.5 ms); 35-75 s to compile on the loaded machine. With
  variant tau's own weights (`gnc.mpc.config.VARIANT_WEIGHTS`) and the warm start that floors
  the complementarity instead of the multipliers (`gnc.mpc.ipm`): 1.26 M instructions per
  step (1.51 M with the former warm start on the same 200 inputs), 4.4 interior-point
  iterations (5.5), 0.29 ms CPU (0.37 ms) at a load of 5.

So one QP per tick (RTI) on the structure-exploiting solver: a fixed, small cost per tick that
fits the 1 ms / 3 ms budgets, C that runs on the Pi without any library. The converged ``sqp``
mode is for the tests (equal to ipopt's optimum); for the ``thruster`` variant, whose
``T (cos alpha, sin alpha)`` is not convex, its full Gauss-Newton steps can cycle without
converging in some states (no globalisation), one more reason to deploy RTI.

Ports of ``<prefix>_mpc_<variant>`` (the MPC contract; all dense column vectors)::

    inputs  x0 (6), eta_ref (3 (N+1)), nu_ref (3 (N+1)), u_prev (3 | nf + n_az), w (nw),
            mask (n_thr), d (3)
    outputs tau (3), f (nf), alpha (n_az), w_next (nw), status (1), cost (1), iters (1)

``d`` is the slowly varying load of offset-free MPC (`gnc.mpc.ocp`): NED forces [N, N] and
the yaw moment [N m], the observers' bias frame; zeros: none.

``w`` is ``[w_ocp (the OCP's decision vector, `gnc.mpc.ocp`); t; lam]`` with ``t, lam`` the
QP's constraint slacks and multipliers (``nc (N + 1)`` each, `warm_start_size`).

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
from gnc.mpc.ipm import riccati_ipm
from gnc.mpc.ocp import MpcOcp, build_ocp

__all__ = [
    "SOLVER_CHOICE",
    "mpc_function",
    "mpc_functions",
    "reference_solver",
    "warm_start_size",
]

#: The measured reason for the default solver (module docstring).
SOLVER_CHOICE = (
    "rti on gnc.mpc.ipm: one structure-exploiting QP per tick, 0.29 ms (tau, 1.26 M "
    "instructions) / 1.15 ms (thruster) CPU; "
    "qrqp 117 ms per step; sqpmethod+qrqp 157 ms per solve; fatrop refuses the OCP's structure "
    "and is not self-contained C"
)


def _finite(x: ca.MX) -> ca.MX:
    """1 where an entry is finite (``|x| < inf`` is false for inf and NaN), else 0."""
    return ca.fabs(x) < np.inf


def _clean(x: ca.MX) -> tuple[ca.MX, ca.MX]:
    ok = _finite(x)
    return ca.if_else(ok, x, 0), ca.mmin(ok) if x.numel() else ca.MX(1)


def _qp_data(ocp: MpcOcp) -> tuple[ca.Function, ca.Function, ca.Function]:
    """Stage QP data: cost ``(eta_r, nu_r, u_ss) -> H, h`` (stage and terminal, one sparsity)
    and the linearised dynamics ``(x, u, d) -> A, B, b`` over ``q = [x, v, u, s]``
    (`gnc.mpc.ocp`)."""
    m, ns = ocp.m, ocp.ns
    nq = 6 + 2 * m + ns
    q = ca.SX.sym("q", nq)
    eta_r, nu_r, u_ss = ca.SX.sym("eta_r", 3), ca.SX.sym("nu_r", 3), ca.SX.sym("u_ss", m)
    out = []
    for fn in (ocp.stage_cost, ocp.terminal_cost):
        l = fn(q, eta_r, nu_r, u_ss)
        H, g = ca.hessian(l, q)
        out.append((H, ca.substitute(g, q, ca.DM.zeros(nq))))
    sp = out[0][0].sparsity() + out[1][0].sparsity()
    cost = [
        ca.Function(f"{ocp.prefix}_mpc_qp_{tag}", [eta_r, nu_r, u_ss],
                    [ca.project(H, sp), h], ["eta_r", "nu_r", "u_ss"], ["H", "h"])
        for tag, (H, h) in zip(("stage", "terminal"), out, strict=True)
    ]  # fmt: skip
    x, u, dist = ca.SX.sym("x", 6), ca.SX.sym("u", m), ca.SX.sym("d", 3)
    xn = ocp.step(x, u, dist)
    Ax, Bu = ca.jacobian(xn, x), ca.jacobian(xn, u)
    nx = 6 + m
    A = ca.SX(nx, nx)
    A[0:6, 0:6] = Ax
    B = ca.SX(nx, m)  # the slacks (last ns inputs) enter no dynamics
    B[0:6, 0:m] = Bu
    B[6 : 6 + m, 0:m] = ca.SX.eye(m)
    b = ca.vertcat(xn - ca.mtimes(Ax, x) - ca.mtimes(Bu, u), ca.SX.zeros(m))
    lin = ca.Function(
        f"{ocp.prefix}_mpc_lin", [x, u, dist], [A, B, b], ["x", "u", "d"], ["A", "B", "b"]
    )
    return cost[0], cost[1], lin


def warm_start_size(ocp: MpcOcp) -> int:
    """Length ``nw`` of the warm start: the decision vector, then the QP's constraint slacks
    and multipliers per stage (``nc (N + 1)`` each)."""
    return ocp.nw + 2 * ocp.nc * (ocp.N + 1)


def mpc_function(
    vessel: str | VesselParams, config: MpcConfig, *, diagnostics: bool = False
) -> ca.Function:
    """The contract function ``<prefix>_mpc_<config.variant>`` (module docstring).

    Parameters
    ----------
    vessel : str or VesselParams
        Fleet name or parameters.
    config : MpcConfig
    diagnostics : bool
        Add the output ``qp_iters`` (interior-point iterations of the call, all SQP steps).

    Returns
    -------
    casadi.Function
        Pure; code-generates to self-contained C (`gnc.codegen.build`).
    """
    ocp = build_ocp(vessel, config)
    N, N1, m, nzw, nc = config.N, config.N + 1, ocp.m, ocp.nzw, ocp.nc
    nw = warm_start_size(ocp)
    x0 = ca.MX.sym("x0", 6)
    eta_ref = ca.MX.sym("eta_ref", 3 * N1)
    nu_ref = ca.MX.sym("nu_ref", 3 * N1)
    u_prev = ca.MX.sym("u_prev", ocp.nu_prev)
    w_in = ca.MX.sym("w", nw)
    mask = ca.MX.sym("mask", ocp.n_thr)
    dist = ca.MX.sym("d", 3)
    cleaned = [_clean(v) for v in (x0, eta_ref, nu_ref, u_prev, w_in, mask, dist)]
    (x0c, ok0), (erc, ok1), (nrc, ok2), (upc, ok3), (wc, ok4), (mc, ok5), (dc, ok6) = cleaned
    inputs_ok = ok0 * ok1 * ok2 * ok3 * ok4 * ok5 * ok6
    mc = ca.fmin(ca.fmax(mc, 0), 1)
    P = ocp.parameters(x0c, erc, nrc, upc, mc, dc)
    _, Er, Nr, up, d, _dist, Uss = ocp.split_p(P)
    wp = wc[: ocp.nw]
    T0 = ca.reshape(wc[ocp.nw : ocp.nw + nc * N1], nc, N1)
    L0 = ca.reshape(wc[ocp.nw + nc * N1 :], nc, N1)

    # initial guess: cold (w == 0) from x0 and u_prev, else the warm start turned to x0's heading
    cold = ca.vec(ca.repmat(ca.vertcat(x0c, up, ca.MX.zeros(ocp.ns)), 1, N1))
    Wc = ca.reshape(wp, nzw, N1)
    dpsi = Wc[2, 0] - x0c[2]
    turns = dpsi - ca.atan2(ca.sin(dpsi), ca.cos(dpsi))
    Wc = ca.vertcat(Wc[0:2, :], Wc[2, :] - turns, Wc[3:, :])
    w_k = ca.if_else(ca.norm_inf(wp) == 0, cold, ca.vec(Wc))
    # stage 0's state is the measurement
    W = ca.reshape(w_k, nzw, N1)
    w_k = ca.vec(ca.horzcat(ca.vertcat(x0c, W[6:, 0]), W[:, 1:]))

    if config.solver == "sqpmethod":
        w_k, iters, done = _sqpmethod(ocp, w_k, P)
        T, L, qp_iters = ca.MX.zeros(nc, N1), ca.MX.zeros(nc, N1), ca.MX(-1)
    else:
        w_k, T, L, iters, done, qp_iters = _gauss_newton(
            ocp, w_k, T0, L0, x0c, Er, Nr, up, d, dc, Uss
        )

    cost = ocp.cost_function()(w_k, P)
    W = ca.reshape(w_k, nzw, N1)
    tau, f, alpha = ocp.outputs(W[6 : 6 + m, 0], mc)
    ok = inputs_ok * ca.mmin(_finite(ca.vertcat(w_k, cost)))
    alpha_prev = upc[ocp.nf : ocp.nf + ocp.n_az] if config.variant == "thruster" else None
    alpha_fail = alpha_prev if alpha_prev is not None else ca.MX.zeros(ocp.n_az)

    def shift(M: ca.MX) -> ca.MX:
        return ca.vec(ca.horzcat(M[:, 1:], M[:, N]))

    shifted = ca.vertcat(shift(W), shift(T), shift(L))
    outs = [
        ca.if_else(ok, tau, ca.MX.zeros(3)),
        ca.if_else(ok, f, ca.MX.zeros(ocp.nf)),
        ca.if_else(ok, alpha, alpha_fail) if ocp.n_az else ca.MX.zeros(0, 1),
        ca.if_else(ok, shifted, ca.MX.zeros(nw)),
        ca.if_else(ok, ca.if_else(done, 0, 1), 2),
        ca.if_else(ok, cost, ca.MX(np.nan)),
        iters,
    ]
    out_names = ["tau", "f", "alpha", "w_next", "status", "cost", "iters"]
    if diagnostics:
        outs.append(qp_iters)
        out_names.append("qp_iters")
    return ca.Function(
        f"{ocp.prefix}_mpc_{config.variant}",
        [x0, eta_ref, nu_ref, u_prev, w_in, mask, dist],
        outs,
        ["x0", "eta_ref", "nu_ref", "u_prev", "w", "mask", "d"],
        out_names,
    )


def _gauss_newton(
    ocp: MpcOcp,
    w0: ca.MX,
    T0: ca.MX,
    L0: ca.MX,
    x0: ca.MX,
    Er: ca.MX,
    Nr: ca.MX,
    up: ca.MX,
    d: ca.MX,
    dist: ca.MX,
    Uss: ca.MX,
) -> tuple[ca.MX, ca.MX, ca.MX, ca.MX, ca.MX, ca.MX]:
    """Gauss-Newton SQP (``max_iter`` steps at most, skipped once the step is below ``tol``);
    each QP starts from the last one's slacks and multipliers (the first from ``T0, L0``).
    ``d``: the constraint bounds, ``dist``: the disturbance, ``Uss``: the stage targets
    (`gnc.mpc.ocp`)."""
    cfg = ocp.config
    N, N1, m, nzw = cfg.N, cfg.N + 1, ocp.m, ocp.nzw
    stage_qp, terminal_qp, lin = _qp_data(ocp)
    Hs, hs = stage_qp.map(N)(Er[:, :N], Nr[:, :N], Uss[:, :N])
    HN, hN = terminal_qp(Er[:, N], Nr[:, N], Uss[:, N])
    H, h = ca.horzcat(Hs, HN), ca.horzcat(hs, hN)
    D = ca.repmat(d, 1, N1)
    xi0 = ca.vertcat(x0, up)
    qp = riccati_ipm(
        f"{ocp.prefix}_mpc_{cfg.variant}_qp",
        nx=6 + m,
        nu=m + ocp.ns,
        N=N,
        C=ocp.C,
        H_sparsity=stage_qp.sparsity_out("H"),
        A_sparsity=lin.sparsity_out("A"),
        B_sparsity=lin.sparsity_out("B"),
        max_iter=cfg.qp_max_iter,
        tol=cfg.qp_tol,
        n_elim=ocp.ns,
    )
    lin_map = lin.map(N)
    # one step as a function of symbols (the switch below skips it once converged)
    vals = (T0, L0, xi0, H, h, D, dist)
    names = ["t", "lam", "xi0", "H", "h", "D", "dist"]
    syms = [ca.MX.sym(n, v.sparsity()) for n, v in zip(names, vals, strict=True)]
    T_s, L_s, xi0_s, H_s, h_s, D_s, dist_s = syms
    W_ = ca.MX.sym("w", ocp.nw)
    Wm = ca.reshape(W_, nzw, N1)
    A, B, b = lin_map(Wm[0:6, :N], Wm[6 : 6 + m, :N], ca.repmat(dist_s, 1, N))
    sol = qp(xi0_s, H_s, h_s, A, B, b, D_s, ocp.q_stages(W_, xi0_s[6:]), T_s, L_s)
    Z, T_n, L_n, n_qp = sol[0], sol[1], sol[2], sol[3]
    W_new = ca.vec(ca.vertcat(Z[0:6, :], Z[6 + m :, :]))  # q = [x, v, u, s] -> [x, u, s]
    outs = ["w_next", "t_next", "lam_next", "step", "qp_iters"]
    step_fn = ca.Function(
        f"{ocp.prefix}_mpc_{cfg.variant}_gn", [W_, *syms],
        [W_new, T_n, L_n, ca.norm_inf(W_new - W_), n_qp], ["w", *names], outs,
    )  # fmt: skip
    skip_fn = ca.Function(
        f"{ocp.prefix}_mpc_{cfg.variant}_gn_skip", [W_, *syms],
        [W_, T_s, L_s, ca.MX(0), ca.MX(0)], ["w", *names], outs,
    )  # fmt: skip
    iterate = ca.Function.if_else(f"{ocp.prefix}_mpc_{cfg.variant}_gn_iter", step_fn, skip_fn)
    done, iters, n_total, w_k, T, L = ca.MX(0), ca.MX(0), ca.MX(0), w0, T0, L0
    for _ in range(cfg.max_iter):
        w_k, T, L, st, n_qp = iterate(1 - done, w_k, T, L, xi0, H, h, D, dist)
        iters = iters + (1 - done)
        n_total = n_total + n_qp
        done = ca.fmax(done, st < cfg.tol)
    return w_k, T, L, iters, done, n_total


def _sqpmethod(ocp: MpcOcp, w0: ca.MX, P: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX]:
    """CasADi's sqpmethod + qrqp on the OCP; converged from the KKT residuals at its result."""
    cfg = ocp.config
    nlp, bounds = ocp.nlp()
    solver = ca.nlpsol(
        f"{ocp.prefix}_mpc_sqpmethod",
        "sqpmethod",
        nlp,
        {
            "qpsol": "qrqp",
            "qpsol_options": {
                "print_iter": False,
                "print_header": False,
                "print_info": False,
                "error_on_fail": False,
            },
            "max_iter": cfg.max_iter,
            "tol_pr": cfg.tol,
            "tol_du": cfg.tol,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "print_time": False,
            "error_on_fail": False,
            "convexify_strategy": "regularize",
        },
    )
    lbx, ubx, lbg, ubg = bounds(P)
    sol = solver(x0=w0, p=P, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    w = sol["x"]
    grad = ca.Function("mpc_grad_f", [nlp["x"], nlp["p"]], [ca.gradient(nlp["f"], nlp["x"])])(w, P)
    jac = ca.Function("mpc_jac_g", [nlp["x"], nlp["p"]], [ca.jacobian(nlp["g"], nlp["x"])])(w, P)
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


def reference_solver(ocp: MpcOcp, *, tol: float = 1e-12) -> tuple[ca.Function, ca.Function]:
    """ipopt on the OCP (the tests' reference, never deployed): the solver and its bounds."""
    nlp, bounds = ocp.nlp()
    opts = {
        "print_time": False,
        "ipopt": {"print_level": 0, "tol": tol, "acceptable_tol": tol, "max_iter": 500,
                  "sb": "yes"},
    }  # fmt: skip
    return ca.nlpsol(f"{ocp.prefix}_mpc_ipopt", "ipopt", nlp, opts), bounds
