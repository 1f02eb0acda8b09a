"""The NMPC optimal control problem of one vessel: RK4 multiple shooting on the 3 DOF model.

Decision vector (stage-major, so that the KKT matrices are banded)::

    w = [x_0, u_0, x_1, s_1, u_1, ..., x_{N-1}, s_{N-1}, u_{N-1}, x_N, s_N]

``x_k`` the 3 DOF state ``[north, east, psi, u, v, r]`` (NED pose, body velocity), ``u_k`` the
stage's decisions (variant ``tau``: ``[X, Y, N]``; variant ``thruster``: `gnc.mpc.limits`),
``s_k >= 0`` the slacks of the soft constraints at stage ``k`` (``[north, east]`` walls,
``[speed]``; absent when the constraint is not configured). Problem::

    min  sum_{k<N} |e_k|^2_Q + |u_k|^2_R + |u_k - u_{k-1}|^2_{R_rate} + l1 s_k + l2 |s_k|^2
         + |e_N|^2_{P_N} + l1 s_N + l2 |s_N|^2
    s.t. x_0 = x0,  x_{k+1} = RK4(x_k, tau(u_k), dt)            (the bundle's `gnc.models.rk4`)
         u_min(mask) <= u_k <= u_max(mask),  |u_k - u_{k-1}| <= rate dt  (u_{-1} = u_prev)
         n_min + margin - s <= north_k <= n_max - margin + s   (same for east)
         |nu_k,i| / speed_max_i <= 1 + s_speed

with ``e_k = [R(psi_ref,k)^T (p_k - p_ref,k); psi_k - psi_ref,k; nu_k - nu_ref,k]`` (the pose
error in the reference's body axes, so the weights and the LQR terminal cost of the model
linearised at ``psi = 0`` hold for every heading). ``tau(u)`` is ``u`` (variant ``tau``) or
``B f(u)`` with the extended thrust vector ``f(u)`` (``T [cos alpha, sin alpha]`` per azimuth).
The reference headings are shifted by a whole number of turns so that stage 0 is within
``pi`` of the state (the caller's references may be unwrapped or wrapped).

The cost is a convex quadratic of ``w`` (its Hessian depends only on the parameters); the
only nonlinearity is the dynamics, which is what makes the Gauss-Newton SQP of
`gnc.mpc.solver` exact in the cost and cheap.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.linalg import solve_discrete_are

from gnc.allocation.layout import configuration_matrix, force_slices
from gnc.models import VesselModel, VesselParams, fleet, rk4
from gnc.models.integrators import step_jacobian
from gnc.mpc.config import MpcConfig
from gnc.mpc.limits import tau_box, thruster_decisions
from gnc.symbolic import Rz, ssa

__all__ = ["MpcOcp", "build_ocp", "terminal_weight"]


def _params(vessel: str | VesselParams) -> VesselParams:
    return fleet.load(vessel) if isinstance(vessel, str) else vessel


def terminal_weight(params: VesselParams, config: MpcConfig) -> np.ndarray:
    """``P_N``: the configured one, else the DARE solution at rest (`MpcConfig.P_N`).

    The model linearised at rest is sampled by the OCP's own RK4 step (``F, G`` its exact
    Jacobians), ``Q = diag(Q_eta, Q_nu)``, ``R`` the tau weights (3 entries).
    """
    if config.P_N is not None:
        return np.asarray(config.P_N, dtype=float).reshape(6, 6)
    step = rk4(VesselModel(params, dof=3), config.dt)
    F, G = (np.array(a) for a in step_jacobian(step)(np.zeros(6), np.zeros(3), np.zeros(2)))
    Q = np.diag(np.concatenate([config.Q_eta, config.Q_nu]))
    r = np.asarray(config.R, dtype=float)
    R = np.diag(r if r.size == 3 else np.full(3, r.mean()))
    P = solve_discrete_are(F, G, Q, R)
    return 0.5 * (P + P.T)


@dataclass(frozen=True, eq=False)
class MpcOcp:
    """The symbolic OCP of one vessel and configuration (build with `build_ocp`).

    Attributes
    ----------
    params : VesselParams
    config : MpcConfig
    prefix : str
        ``<vessel>_3dof``.
    m, ns : int
        Decisions and slacks per stage.
    nf, n_az, n_thr : int
        Extended thrust vector length, azimuths, thrusters (the allocator's layout).
    nu_prev : int
        Length of the contract's ``u_prev`` (3, or ``nf + n_az``).
    X, U, S : numpy.ndarray of int
        Indices into ``w`` of ``x_k`` (N+1, 6), ``u_k`` (N, m), ``s_k`` (N, ns; stages 1..N).
    w, p : casadi.SX
        Decision vector (nw) and parameters ``[x0, eta_ref, nu_ref, u_prev_dec, mask]``.
    f, g : casadi.SX
        Cost and constraints; ``bounds`` gives their bounds as functions of ``p``.
    bounds : casadi.Function
        ``(p) -> lbw, ubw, lbg, ubg``.
    parameters : casadi.Function
        ``(x0, eta_ref, nu_ref, u_prev, mask) -> p`` from the contract's inputs (heading
        unwrapping, ``u_prev`` into decision space).
    outputs : casadi.Function
        ``(u0) -> tau, f, alpha``: the contract outputs of the first stage's decisions.
    shift : numpy.ndarray of int
        ``w[shift]`` is the warm start shifted by one stage (last stage repeated).
    """

    params: VesselParams
    config: MpcConfig
    prefix: str
    m: int
    ns: int
    nf: int
    n_az: int
    n_thr: int
    nu_prev: int
    X: np.ndarray
    U: np.ndarray
    S: np.ndarray
    w: ca.SX
    p: ca.SX
    f: ca.SX
    g: ca.SX
    bounds: ca.Function
    parameters: ca.Function
    outputs: ca.Function
    shift: np.ndarray
    P_N: np.ndarray

    @property
    def nw(self) -> int:
        """Length of the decision vector (and of the warm start ``w``)."""
        return int(self.w.numel())

    @property
    def np_(self) -> int:
        """Length of the parameter vector."""
        return int(self.p.numel())

    def nlp(self) -> dict:
        """``{"x", "p", "f", "g"}`` for `casadi.nlpsol` (the ipopt reference uses it)."""
        return {"x": self.w, "p": self.p, "f": self.f, "g": self.g}


def _layout(N: int, m: int, ns: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    X, U, S = np.zeros((N + 1, 6), int), np.zeros((N, m), int), np.zeros((N, ns), int)
    i = 0
    for k in range(N + 1):
        X[k] = np.arange(i, i + 6)
        i += 6
        if k >= 1:
            S[k - 1] = np.arange(i, i + ns)
            i += ns
        if k < N:
            U[k] = np.arange(i, i + m)
            i += m
    return X, U, S, i


def _shift(X: np.ndarray, U: np.ndarray, S: np.ndarray, nw: int) -> np.ndarray:
    perm = np.arange(nw)
    for blocks in (X, U, S):
        n = blocks.shape[0]
        for k in range(n):
            perm[blocks[k]] = blocks[min(k + 1, n - 1)]
    return perm


def build_ocp(vessel: str | VesselParams, config: MpcConfig) -> MpcOcp:
    """The OCP of ``vessel`` with ``config`` (module docstring)."""
    params = _params(vessel)
    N, dt = config.N, config.dt
    model = VesselModel(params, dof=3)
    step = rk4(model, dt)
    B = configuration_matrix(params, 3)
    slices = force_slices(params)
    thrusters = params.thrusters
    n_thr, nf = len(thrusters), B.shape[1]
    az = [i for i, t in enumerate(thrusters) if t.kind == "azimuth"]
    n_az = len(az)

    if config.variant == "tau":
        box = tau_box(params, config.default_rate_limit_N_s)
        m = 3
        nu_prev = 3
        is_angle = np.zeros(3, bool)
        rate = box.rate
    else:
        dec = thruster_decisions(params, config.default_rate_limit_N_s)
        m = dec.m
        nu_prev = nf + n_az
        is_angle = dec.is_angle
        rate = dec.rate
    walls = config.walls is not None
    speed = config.speed_max is not None
    ns = 2 * walls + speed
    X, U, S, nw = _layout(N, m, ns)
    w = ca.SX.sym("w", nw)

    # parameters
    x0 = ca.SX.sym("x0", 6)
    eta_ref = ca.SX.sym("eta_ref", 3 * (N + 1))
    nu_ref = ca.SX.sym("nu_ref", 3 * (N + 1))
    u_dec = ca.SX.sym("u_prev_dec", m)
    mask = ca.SX.sym("mask", n_thr)
    p = ca.vertcat(x0, eta_ref, nu_ref, u_dec, mask)
    Er = ca.reshape(eta_ref, 3, N + 1)
    Nr = ca.reshape(nu_ref, 3, N + 1)

    def f_of_u(u: ca.SX) -> ca.SX:
        if config.variant == "tau":
            return ca.SX.zeros(nf)
        parts, j = [], 0
        for t in thrusters:
            if t.kind == "azimuth":
                T, a = u[j], u[j + 1]
                parts += [T * ca.cos(a), T * ca.sin(a)]
                j += 2
            else:
                parts += [u[j + i] for i in range(t.n_forces)]
                j += t.n_forces
        return ca.vertcat(*parts)

    def tau_of_u(u: ca.SX) -> ca.SX:
        return u if config.variant == "tau" else ca.DM(B) @ f_of_u(u)

    # cost
    Q = np.concatenate([config.Q_eta, config.Q_nu])
    P_N = terminal_weight(params, config)
    R_f = config.weights("R", int(np.sum(~is_angle)))
    R_rate_f = config.weights("R_rate", int(np.sum(~is_angle)))
    R_u = np.zeros(m)
    R_du = np.zeros(m)
    R_u[~is_angle] = R_f
    R_du[~is_angle] = R_rate_f
    R_du[is_angle] = config.R_alpha_rate

    def error(k: int) -> ca.SX:
        xk = w[X[k]]
        d = xk[0:3] - Er[:, k]
        return ca.vertcat(Rz(Er[2, k]).T @ d, xk[3:6] - Nr[:, k])

    f = 0
    for k in range(N):
        e = error(k)
        f += ca.sumsqr(ca.sqrt(ca.DM(Q)) * e)
        u = w[U[k]]
        du = u - (u_dec if k == 0 else w[U[k - 1]])
        f += ca.dot(ca.DM(R_u) * u, u) + ca.dot(ca.DM(R_du) * du, du)
    eN = error(N)
    f += ca.bilin(ca.DM(P_N), eN, eN)
    l1 = np.array([config.wall_l1] * (2 * walls) + [config.speed_l1] * speed)
    l2 = np.array([config.wall_l2] * (2 * walls) + [config.speed_l2] * speed)
    for k in range(N):
        s = w[S[k]]
        if ns:
            f += ca.dot(ca.DM(l1), s) + ca.dot(ca.DM(l2) * s, s)

    # constraints (stage-major) and their bounds
    g, lbg, ubg = [], [], []
    finite_rate = np.isfinite(rate)
    rdt = ca.DM(rate[finite_rate] * dt)
    nu_c = ca.DM.zeros(model.ncurrent)
    for k in range(N):
        g.append(w[X[k + 1]] - step(w[X[k]], tau_of_u(w[U[k]]), nu_c))
        lbg.append(ca.DM.zeros(6))
        ubg.append(ca.DM.zeros(6))
        if k >= 1 and finite_rate.any():
            g.append((w[U[k]] - w[U[k - 1]])[np.flatnonzero(finite_rate).tolist()])
            lbg.append(-rdt)
            ubg.append(rdt)
        xk, s = w[X[k + 1]], w[S[k]]
        if walls:
            nmin, nmax, emin, emax = config.walls
            mg = config.wall_margin
            for axis, lo, hi, si in ((0, nmin, nmax, 0), (1, emin, emax, 1)):
                g += [xk[axis] - s[si], xk[axis] + s[si]]
                lbg += [ca.DM(-np.inf), ca.DM(lo + mg)]
                ubg += [ca.DM(hi - mg), ca.DM(np.inf)]
        if speed:
            vmax = np.asarray(config.speed_max)
            rel = xk[3:6] / ca.DM(vmax)
            g += [rel - s[ns - 1], rel + s[ns - 1]]
            lbg += [ca.DM(np.full(3, -np.inf)), ca.DM(np.full(3, -1.0))]
            ubg += [ca.DM.ones(3), ca.DM(np.full(3, np.inf))]
    g = ca.vertcat(*g)

    # decision bounds as functions of p
    if config.variant == "tau":
        u_lo = ca.mtimes(ca.DM(box.lo_share).T, mask)
        u_hi = ca.mtimes(ca.DM(box.hi_share).T, mask)
    else:
        # forces scale with their thruster's mask; angle ranges do not (their bounds may be inf)
        scale = [1 if dec.is_angle[i] else mask[int(dec.owner[i])] for i in range(m)]
        u_lo = ca.vertcat(*[dec.lb[i] * scale[i] for i in range(m)])
        u_hi = ca.vertcat(*[dec.ub[i] * scale[i] for i in range(m)])
    u_prev_c = ca.fmin(ca.fmax(u_dec, u_lo), u_hi)
    big = np.where(np.isfinite(rate), rate * dt, np.inf)
    u0_lo = ca.fmax(u_lo, u_prev_c - ca.DM(big))
    u0_hi = ca.fmin(u_hi, u_prev_c + ca.DM(big))
    lbw_v = ca.SX.zeros(nw)
    ubw_v = ca.SX.zeros(nw)
    for k in range(N + 1):
        for j, i in enumerate(X[k]):
            lbw_v[int(i)] = x0[j] if k == 0 else -np.inf
            ubw_v[int(i)] = x0[j] if k == 0 else np.inf
    for k in range(N):
        lo, hi = (u0_lo, u0_hi) if k == 0 else (u_lo, u_hi)
        for j, i in enumerate(U[k]):
            lbw_v[int(i)] = lo[j]
            ubw_v[int(i)] = hi[j]
        for i in S[k]:
            lbw_v[int(i)] = 0.0
            ubw_v[int(i)] = np.inf
    bounds = ca.Function(
        f"{params.name}_3dof_mpc_bounds",
        [p],
        [lbw_v, ubw_v, ca.vertcat(*lbg), ca.vertcat(*ubg)],
        ["p"],
        ["lbw", "ubw", "lbg", "ubg"],
    )

    # contract inputs -> p
    i_x0 = ca.SX.sym("x0", 6)
    i_eta = ca.SX.sym("eta_ref", 3 * (N + 1))
    i_nu = ca.SX.sym("nu_ref", 3 * (N + 1))
    i_up = ca.SX.sym("u_prev", nu_prev)
    i_mask = ca.SX.sym("mask", n_thr)
    E = ca.reshape(i_eta, 3, N + 1)
    d0 = E[2, 0] - i_x0[2]
    turns = d0 - ssa(d0)
    E_un = ca.vertcat(E[0:2, :], E[2, :] - turns)
    if config.variant == "tau":
        u_prev_dec = i_up
    else:
        parts, j = [], 0
        alphas = i_up[nf : nf + n_az]
        for t, sl in zip(thrusters, slices, strict=True):
            if t.kind == "azimuth":
                a = alphas[az.index(thrusters.index(t))]
                fx, fy = i_up[sl.start], i_up[sl.start + 1]
                parts += [fx * ca.cos(a) + fy * ca.sin(a), a]
            else:
                parts += [i_up[sl.start + r] for r in range(t.n_forces)]
        u_prev_dec = ca.vertcat(*parts)
    parameters = ca.Function(
        f"{params.name}_3dof_mpc_parameters",
        [i_x0, i_eta, i_nu, i_up, i_mask],
        [ca.vertcat(i_x0, ca.reshape(E_un, -1, 1), i_nu, u_prev_dec, i_mask)],
        ["x0", "eta_ref", "nu_ref", "u_prev", "mask"],
        ["p"],
    )

    u0 = ca.SX.sym("u0", m)
    f0 = f_of_u(u0)
    if config.variant == "tau":
        alpha0 = ca.SX.zeros(n_az)
    else:
        alpha0 = (
            ca.vertcat(*[ssa(u0[i]) if dec.wrap[i] else u0[i] for i in range(m) if dec.is_angle[i]])
            if n_az
            else ca.SX.zeros(0)
        )
    outputs = ca.Function(
        f"{params.name}_3dof_mpc_outputs",
        [u0],
        [tau_of_u(u0), f0, alpha0],
        ["u0"],
        ["tau", "f", "alpha"],
    )
    return MpcOcp(
        params=params,
        config=config,
        prefix=f"{params.name}_3dof",
        m=m,
        ns=ns,
        nf=nf,
        n_az=n_az,
        n_thr=n_thr,
        nu_prev=nu_prev,
        X=X,
        U=U,
        S=S,
        w=w,
        p=p,
        f=f,
        g=g,
        bounds=bounds,
        parameters=parameters,
        outputs=outputs,
        shift=_shift(X, U, S, nw),
        P_N=P_N,
    )
