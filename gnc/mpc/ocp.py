"""The NMPC optimal control problem of one vessel: RK4 multiple shooting on the 3 DOF model.

Decision vector, stage-major with the same blocks at every stage ``k = 0..N``::

    w = [z_0; ...; z_N],   z_k = [x_k (6), u_k (m), s_k (ns)]

``x_k`` the 3 DOF state ``[north, east, psi, u, v, r]`` (NED pose, body velocity), ``u_k`` the
stage's decisions (variant ``tau``: ``[X, Y, N]``; variant ``thruster``: `gnc.mpc.limits`),
``s_k >= 0`` the slacks of the soft constraints (``[north, east]`` walls, ``[speed]``; each
present only when configured). ``u_N`` is the input held after the horizon: it enters only the
rate terms (so at the optimum ``u_N = u_{N-1}`` at zero cost). With ``u_{-1} = u_prev`` (the
previous command, clipped into the limits) the problem is::

    min  sum_{k<N} |e_k|^2_Q + |u_k|^2_R + |u_k - u_{k-1}|^2_{R_rate} + l1^T s_k + |s_k|^2_{l2}
         + |e_N|^2_{P_N} + |u_N - u_{N-1}|^2_{R_rate} + l1^T s_N + |s_N|^2_{l2}
    s.t. x_0 = x0,  x_{k+1} = RK4(x_k, tau(u_k) + R(psi_k)^T d, dt)   (`gnc.models.rk4`)
         C [x_k; u_{k-1}; u_k; s_k] <= c                        (every stage, `MpcOcp.C`)

with ``|u_k|^2_R`` written about the stage's steady-state target, ``|u_k - u_ss,k|^2_R``
(offset-free MPC, below).

The rows of ``C`` (the same at every stage; ``c`` depends on the thruster mask only): the force
limits ``u_min(mask) <= u_k <= u_max(mask)`` (widened by `FORCE_EPS` so that a failed thruster
keeps an interior), the rate limits ``|u_k - u_{k-1}| <= rate dt``, the walls
``n_min + margin - s <= north_k <= n_max - margin + s`` (and east), the speeds
``|nu_k,i| / speed_max_i <= 1 + s_speed`` and ``s_k >= 0``.

``e_k = [R(psi_ref,k)^T (p_k - p_ref,k); psi_k - psi_ref,k; nu_k - nu_ref,k]``: the pose error in
the reference's body axes, so the weights and the LQR terminal cost of the model linearised at
``psi = 0`` hold at every heading. ``tau(u)`` is ``u`` (variant ``tau``) or ``B f(u)`` with the
extended thrust vector ``f(u)`` (``T [cos alpha, sin alpha]`` per azimuth). The reference
headings are shifted by whole turns so that stage 0 lies within ``pi`` of the state.

Offset-free MPC (the disturbance model and target of Maeder, Borrelli and Morari 2009,
Pannocchia and Rawlings 2003): ``d = [d_N, d_E, d_psi]`` [N, N, N m] is a slowly varying load,
NED forces and the yaw moment (the frame of the observers' bias ``b``,
`gnc.observers.passive`, `gnc.observers.ekf`), held over the horizon and entering the model
as ``R(psi)^T d``. The target of stage ``k`` is the load that holds the reference velocity
against the model's own forces and the disturbance,
``tau_ss,k = n(nu_ref,k) - R(psi_ref,k)^T d`` (``n(nu) = C(nu) nu + D(nu) nu``, the model's
load at ``nu`` with zero acceleration and no current), and ``u_ss,k`` its decisions: ``tau_ss``
itself (variant ``tau``) or the ``R``-weighted least-norm extended thrust vector
``f_ss = W^-1 B_m^T (B_m W^-1 B_m^T)^-1 tau_ss`` of the healthy thrusters (``B_m = B
diag(mask)``), azimuth magnitudes ``|f_ss pair|`` (signed as ``f_ss``'s x component for a
reversing azimuth on a limited servo range; angles carry no ``R``). With a reference
the model can hold at zero error, ``e = 0, u = u_ss`` makes every tracking and force term
zero, so the receding-horizon law has no steady offset whatever ``d`` is; with ``u_ss = 0``
(the plain ``|u|^2_R``) the ``R`` term's pull towards zero force leaves an offset against a
constant load (and a speed deficit against drag on a path).

The cost is a convex quadratic of ``w`` (its Hessian depends only on the references); the only
nonlinearity is the dynamics, which makes the Gauss-Newton SQP of `gnc.mpc.solver` exact in the
cost. `MpcOcp.nlp` is the same problem for a general NLP solver (the tests' ipopt reference).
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

__all__ = ["FORCE_EPS", "MpcOcp", "build_ocp", "holding_load", "terminal_weight"]

#: Force bounds are widened by this much [N] (a failed thruster's ``[0, 0]`` keeps an interior
#: for the interior-point QP); the outputs of a failed thruster are then multiplied by its mask.
FORCE_EPS = 1e-6


def _params(vessel: str | VesselParams) -> VesselParams:
    return fleet.load(vessel) if isinstance(vessel, str) else vessel


def terminal_weight(params: VesselParams, config: MpcConfig) -> np.ndarray:
    """``P_N``: the configured one, else the DARE solution at rest (`MpcConfig.P_N`).

    The model linearised at rest is sampled by the OCP's own RK4 step (``F, G`` its exact
    Jacobians), ``Q = diag(Q_eta, Q_nu)``, ``R`` the tau weights (3 entries, or the mean of the
    configured ones).
    """
    if config.P_N is not None:
        return np.asarray(config.P_N, dtype=float).reshape(6, 6)
    step = rk4(VesselModel(params, dof=3), config.dt)
    F, G = (np.array(a) for a in step_jacobian(step)(np.zeros(6), np.zeros(3), np.zeros(2)))
    Q = np.diag(np.concatenate([config.weight("Q_eta"), config.weight("Q_nu")]))
    r = np.asarray(config.weight("R"), dtype=float)
    R = np.diag(r if r.size == 3 else np.full(3, r.mean()))
    P = solve_discrete_are(F, G, Q, R)
    return 0.5 * (P + P.T)


@dataclass(frozen=True, eq=False)
class MpcOcp:
    """The OCP of one vessel and configuration (build with `build_ocp`; module docstring).

    Attributes
    ----------
    params, config :
        The vessel and the options.
    prefix : str
        ``<vessel>_3dof``.
    m, ns, nzw : int
        Decisions, slacks and entries per stage of ``w`` (``6 + m + ns``).
    nf, n_az, n_thr, nu_prev : int
        The allocator's layout: extended thrust vector, azimuths, thrusters; the contract's
        ``u_prev`` length (3, or ``nf + n_az``).
    is_angle : numpy.ndarray of bool, shape (m,)
        Decisions that are azimuth angles.
    C : numpy.ndarray, shape (nc, 6 + 2 m + ns)
        Stage constraint rows over ``q_k = [x_k; u_{k-1}; u_k; s_k]``.
    step : casadi.Function
        The RK4 step ``(x, u, d) -> x_next`` of the OCP (tau from the decisions, plus the
        disturbance ``R(psi)^T d``).
    stage_cost, terminal_cost : casadi.Function
        ``(q, eta_r, nu_r, u_ss) -> l`` of one stage (``k < N``) and of the last (which has no
        force term: ``u_ss`` unused).
    parameters : casadi.Function
        ``(x0, eta_ref, nu_ref, u_prev, mask, d) -> p``: the contract inputs to the parameter
        vector ``p = [x0; eta_ref (unwrapped); nu_ref; u_prev (decision space, clipped);
        c (constraint bounds); d; u_ss (m x N+1, the targets)]``.
    outputs : casadi.Function
        ``(u0, mask) -> tau, f, alpha``: the contract outputs of the first stage's decisions.
    limits : casadi.Function
        ``(mask) -> u_lo, u_hi``: the decision bounds (widened by `FORCE_EPS`).
    rate_dt : numpy.ndarray, shape (m,)
        Largest change of each decision per stage (``inf``: none).
    P_N : numpy.ndarray, shape (6, 6)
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
    is_angle: np.ndarray
    C: np.ndarray
    step: ca.Function
    stage_cost: ca.Function
    terminal_cost: ca.Function
    parameters: ca.Function
    outputs: ca.Function
    limits: ca.Function
    rate_dt: np.ndarray
    P_N: np.ndarray

    @property
    def N(self) -> int:
        """Horizon [stages]."""
        return self.config.N

    @property
    def nzw(self) -> int:
        """Entries of ``w`` per stage."""
        return 6 + self.m + self.ns

    @property
    def nw(self) -> int:
        """Length of the decision vector (and of the warm start ``w``)."""
        return (self.N + 1) * self.nzw

    @property
    def nc(self) -> int:
        """Constraint rows per stage."""
        return int(self.C.shape[0])

    @property
    def n_p(self) -> int:
        """Length of the parameter vector ``p``."""
        return 6 + 6 * (self.N + 1) + self.m + self.nc + 3 + self.m * (self.N + 1)

    def split_p(self, p: ca.MX | ca.SX) -> tuple:
        """``x0, eta_ref (3 x N+1), nu_ref (3 x N+1), u_prev (m), c (nc), d (3),
        u_ss (m x N+1)`` of ``p``."""
        N1 = self.N + 1
        i = 6 + 6 * N1
        j = i + self.m + self.nc
        return (
            p[0:6],
            ca.reshape(p[6 : 6 + 3 * N1], 3, N1),
            ca.reshape(p[6 + 3 * N1 : i], 3, N1),
            p[i : i + self.m],
            p[i + self.m : j],
            p[j : j + 3],
            ca.reshape(p[j + 3 :], self.m, N1),
        )

    def q_stages(self, w: ca.MX | ca.SX, u_prev: ca.MX | ca.SX) -> ca.MX | ca.SX:
        """``[q_0, ..., q_N]`` (``6 + 2 m + ns`` x ``N + 1``) of ``w``."""
        W = ca.reshape(w, self.nzw, self.N + 1)
        X, U, S = W[0:6, :], W[6 : 6 + self.m, :], W[6 + self.m :, :]
        V = ca.horzcat(u_prev, U[:, : self.N])
        return ca.vertcat(X, V, U, S)

    def nlp(self) -> tuple[dict, ca.Function]:
        """The OCP for `casadi.nlpsol` and its bounds.

        Returns
        -------
        nlp : dict
            ``{"x": w, "p": p, "f": cost, "g": [dynamics (6 N); C q_k - c (nc (N+1))]}``.
        bounds : casadi.Function
            ``(p) -> lbx, ubx, lbg, ubg`` (``x_0`` fixed to ``x0``; dynamics ``= 0``; rows
            ``<= 0``).
        """
        N, N1 = self.N, self.N + 1
        w = ca.SX.sym("w", self.nw)
        p = ca.SX.sym("p", self.n_p)
        x0, Er, Nr, up, c, dist, Uss = self.split_p(p)
        Q = self.q_stages(w, up)
        W = ca.reshape(w, self.nzw, N1)
        f = sum(self.stage_cost(Q[:, k], Er[:, k], Nr[:, k], Uss[:, k]) for k in range(N))
        f += self.terminal_cost(Q[:, N], Er[:, N], Nr[:, N], Uss[:, N])
        step = self.step
        dyn = [W[0:6, k + 1] - step(W[0:6, k], W[6 : 6 + self.m, k], dist) for k in range(N)]
        rows = ca.mtimes(ca.DM(self.C), Q) - ca.repmat(c, 1, N1)
        g = ca.vertcat(*dyn, ca.vec(rows))
        lbx = ca.vertcat(x0, ca.SX(np.full(self.nw - 6, -np.inf)))
        ubx = ca.vertcat(x0, ca.SX(np.full(self.nw - 6, np.inf)))
        ng_rows = self.nc * N1
        lbg = np.concatenate([np.zeros(6 * N), np.full(ng_rows, -np.inf)])
        ubg = np.zeros(6 * N + ng_rows)
        bounds = ca.Function(
            f"{self.prefix}_mpc_nlp_bounds", [p], [lbx, ubx, ca.DM(lbg), ca.DM(ubg)],
            ["p"], ["lbx", "ubx", "lbg", "ubg"],
        )  # fmt: skip
        return {"x": w, "p": p, "f": f, "g": g}, bounds

    def cost_function(self) -> ca.Function:
        """``(w, p) -> cost`` of the OCP."""
        nlp, _ = self.nlp()
        return ca.Function(f"{self.prefix}_mpc_cost", [nlp["x"], nlp["p"]], [nlp["f"]])


def _rows(
    m: int, ns: int, lo: np.ndarray, hi: np.ndarray, rate: np.ndarray, config: MpcConfig
) -> tuple[np.ndarray, list]:
    """The stage rows ``C`` over ``q = [x, v, u, s]`` and, per row, how to get its bound.

    Each bound spec is ``("hi", i)`` / ``("lo", i)`` (force limit ``i``, mask-dependent) or a
    number.
    """
    nq = 6 + 2 * m + ns
    iv, iu, is_ = 6, 6 + m, 6 + 2 * m
    rows, spec = [], []

    def row(entries: dict[int, float], bound: object) -> None:
        r = np.zeros(nq)
        for j, v in entries.items():
            r[j] = v
        rows.append(r)
        spec.append(bound)

    for i in range(m):
        if np.isfinite(hi[i]):
            row({iu + i: 1.0}, ("hi", i))
        if np.isfinite(lo[i]):
            row({iu + i: -1.0}, ("lo", i))
    for i in range(m):
        if np.isfinite(rate[i]):
            rdt = float(rate[i] * config.dt)
            row({iu + i: 1.0, iv + i: -1.0}, rdt)
            row({iu + i: -1.0, iv + i: 1.0}, rdt)
    j = 0
    if config.walls is not None:
        nmin, nmax, emin, emax = config.walls
        mg = config.wall_margin
        for axis, lo_w, hi_w in ((0, nmin, nmax), (1, emin, emax)):
            row({axis: 1.0, is_ + j: -1.0}, hi_w - mg)
            row({axis: -1.0, is_ + j: -1.0}, -(lo_w + mg))
            j += 1
    if config.speed_max is not None:
        for i, vmax in enumerate(config.speed_max):
            row({3 + i: 1.0 / vmax, is_ + j: -1.0}, 1.0)
            row({3 + i: -1.0 / vmax, is_ + j: -1.0}, 1.0)
        j += 1
    for i in range(ns):
        row({is_ + i: -1.0}, 0.0)
    return np.array(rows), spec


def holding_load(model: VesselModel) -> tuple[ca.Function, np.ndarray]:
    """``n(nu)``: the body load [N, N, N m] that holds the body velocity ``nu`` against the
    model's Coriolis and damping forces (zero acceleration, no current), and the inertia ``M``.

    The model's 3 DOF dynamics are ``M nu_dot = tau - n(nu)`` (affine in ``tau``), so
    ``M = (d nu_dot / d tau)^-1`` and ``n(nu) = -M nu_dot(nu, tau = 0)``.
    """
    acc = ca.Function("acc", [model.x, model.tau, model.nu_c], [model.x_dot[3:6]])
    nu = ca.SX.sym("nu", 3)
    tau = ca.SX.sym("tau", 3)
    x = ca.vertcat(ca.SX.zeros(3), nu)
    nc = ca.DM.zeros(model.nu_c.numel())
    Minv = ca.Function("Minv", [nu, tau], [ca.jacobian(acc(x, tau, nc), tau)])
    M = np.linalg.inv(np.array(Minv(np.zeros(3), np.zeros(3))))
    n = -ca.mtimes(ca.DM(M), acc(x, ca.SX.zeros(3), nc))
    return ca.Function("holding_load", [nu], [n], ["nu"], ["tau"]), M


def _target(
    model: VesselModel,
    params: VesselParams,
    config: MpcConfig,
    B: np.ndarray,
    R_u: np.ndarray,
    lo: np.ndarray,
    n_thr: int,
) -> ca.Function:
    """``(nu_r, psi_r, d, mask) -> u_ss``: a stage's steady-state target in decision space
    (module docstring). An azimuth whose thrust can reverse (``lo`` of its magnitude below 0:
    a limited servo range about the x axis) takes the sign of its least-norm force's x
    component (``alpha`` in ``(-pi/2, pi/2]``), else a magnitude ``>= 0``."""
    hold, _ = holding_load(model)
    nu_r, psi_r, d = ca.SX.sym("nu_r", 3), ca.SX.sym("psi_r"), ca.SX.sym("d", 3)
    mask = ca.SX.sym("mask", n_thr)
    ins = [nu_r, psi_r, d, mask]
    tau_ss = hold(nu_r) - ca.mtimes(Rz(psi_r).T, d)
    if config.variant == "tau":
        return ca.Function("target", ins, [tau_ss])
    # the R-weighted least-norm extended thrust vector of the healthy thrusters
    w_ext, m_ext, j = [], [], 0
    for i, t in enumerate(params.thrusters):
        if t.kind == "azimuth":
            w_ext += [R_u[j]] * 2
            j += 2
        else:
            w_ext += list(R_u[j : j + t.n_forces])
            j += t.n_forces
        m_ext += [mask[i]] * t.n_forces
    Winv_m = ca.vertcat(*m_ext) / ca.DM(w_ext)  # diag(mask) W^-1
    BW = ca.DM(B) * ca.repmat(Winv_m.T, 3, 1)  # B diag(mask) W^-1
    G = ca.mtimes(BW, ca.DM(B).T) + 1e-9 * ca.DM.eye(3)
    f_ss = ca.mtimes(BW.T, ca.solve(G, tau_ss))
    parts, i, j = [], 0, 0
    for t in params.thrusters:
        if t.kind == "azimuth":
            norm = ca.sqrt(f_ss[i] ** 2 + f_ss[i + 1] ** 2)
            signed = ca.if_else(f_ss[i] >= 0, norm, -norm) if lo[j] < 0 else norm
            parts += [signed, ca.SX(0)]
            j += 2
        else:
            parts += [f_ss[i + r] for r in range(t.n_forces)]
            j += t.n_forces
        i += t.n_forces
    return ca.Function("target", ins, [ca.vertcat(*parts)])


def build_ocp(vessel: str | VesselParams, config: MpcConfig) -> MpcOcp:
    """The OCP of ``vessel`` with ``config`` (module docstring)."""
    params = _params(vessel)
    N = config.N
    model = VesselModel(params, dof=3)
    rk = rk4(model, config.dt)
    B = configuration_matrix(params, 3)
    slices = force_slices(params)
    thrusters = params.thrusters
    n_thr, nf = len(thrusters), B.shape[1]
    az = [i for i, t in enumerate(thrusters) if t.kind == "azimuth"]
    n_az = len(az)

    if config.variant == "tau":
        box = tau_box(params, config.default_rate_limit_N_s, inner=config.tau_box == "inner")
        m, nu_prev = 3, 3
        is_angle = np.zeros(3, bool)
        rate, owner, wrap = box.rate, None, np.zeros(3, bool)
        lo_n, hi_n = box.lo, box.hi
    else:
        dec = thruster_decisions(params, config.default_rate_limit_N_s)
        m, nu_prev = dec.m, nf + n_az
        is_angle, rate, owner, wrap = dec.is_angle, dec.rate, dec.owner, dec.wrap
        lo_n, hi_n = dec.lb, dec.ub
    ns = 2 * (config.walls is not None) + (config.speed_max is not None)
    C, spec = _rows(m, ns, lo_n, hi_n, rate, config)

    def f_of_u(u: ca.SX) -> ca.SX:
        if config.variant == "tau":
            return ca.SX.zeros(nf)
        parts, j = [], 0
        for t in thrusters:
            if t.kind == "azimuth":
                parts += [u[j] * ca.cos(u[j + 1]), u[j] * ca.sin(u[j + 1])]
                j += 2
            else:
                parts += [u[j + i] for i in range(t.n_forces)]
                j += t.n_forces
        return ca.vertcat(*parts)

    def tau_of_u(u: ca.SX) -> ca.SX:
        return u if config.variant == "tau" else ca.mtimes(ca.DM(B), f_of_u(u))

    x_s, u_s, d_s = ca.SX.sym("x", 6), ca.SX.sym("u", m), ca.SX.sym("d", 3)
    tau_d = tau_of_u(u_s) + ca.mtimes(Rz(x_s[2]).T, d_s)
    step = ca.Function(
        f"{params.name}_3dof_mpc_step", [x_s, u_s, d_s], [rk(x_s, tau_d, ca.DM.zeros(2))],
        ["x", "u", "d"], ["x_next"],
    )  # fmt: skip

    # stage costs over q = [x, v, u, s]
    Qw = ca.DM(np.concatenate([config.weight("Q_eta"), config.weight("Q_nu")]))
    P_N = terminal_weight(params, config)
    n_force = int(np.sum(~is_angle))
    R_u, R_du = np.zeros(m), np.zeros(m)
    R_u[~is_angle] = config.weights("R", n_force)
    R_du[~is_angle] = config.weights("R_rate", n_force)
    R_du[is_angle] = config.weight("R_alpha_rate")
    l1 = np.array(
        [config.wall_l1] * (ns - (config.speed_max is not None))
        + [config.speed_l1] * (config.speed_max is not None)
    )
    l2 = np.array(
        [config.wall_l2] * (ns - (config.speed_max is not None))
        + [config.speed_l2] * (config.speed_max is not None)
    )
    q = ca.SX.sym("q", 6 + 2 * m + ns)
    eta_r, nu_r, u_ss = ca.SX.sym("eta_r", 3), ca.SX.sym("nu_r", 3), ca.SX.sym("u_ss", m)
    x, v, u, s = q[0:6], q[6 : 6 + m], q[6 + m : 6 + 2 * m], q[6 + 2 * m :]
    e = ca.vertcat(ca.mtimes(Rz(eta_r[2]).T, x[0:3] - eta_r), x[3:6] - nu_r)
    du = u - v
    common = ca.dot(ca.DM(R_du) * du, du)
    if ns:
        common += ca.dot(ca.DM(l1), s) + ca.dot(ca.DM(l2) * s, s)
    du_ss = u - u_ss
    stage = ca.dot(Qw * e, e) + ca.dot(ca.DM(R_u) * du_ss, du_ss) + common
    terminal = ca.bilin(ca.DM(P_N), e, e) + common
    names = (["q", "eta_r", "nu_r", "u_ss"], ["l"])
    stage_cost = ca.Function(
        f"{params.name}_3dof_mpc_stage_cost", [q, eta_r, nu_r, u_ss], [stage], *names
    )
    terminal_cost = ca.Function(
        f"{params.name}_3dof_mpc_terminal_cost", [q, eta_r, nu_r, u_ss], [terminal], *names
    )

    # contract inputs -> p
    i_x0 = ca.SX.sym("x0", 6)
    i_eta = ca.SX.sym("eta_ref", 3 * (N + 1))
    i_nu = ca.SX.sym("nu_ref", 3 * (N + 1))
    i_up = ca.SX.sym("u_prev", nu_prev)
    i_mask = ca.SX.sym("mask", n_thr)
    i_d = ca.SX.sym("d", 3)
    E = ca.reshape(i_eta, 3, N + 1)
    d0 = E[2, 0] - i_x0[2]
    E_un = ca.vertcat(E[0:2, :], E[2, :] - (d0 - ssa(d0)))
    if config.variant == "tau":
        u_lo = ca.mtimes(ca.DM(box.lo_share).T, i_mask) - FORCE_EPS
        u_hi = ca.mtimes(ca.DM(box.hi_share).T, i_mask) + FORCE_EPS
        u_prev_dec = i_up
    else:
        scale = [1 if is_angle[i] else i_mask[int(owner[i])] for i in range(m)]
        eps = np.where(is_angle, 0.0, FORCE_EPS)
        u_lo = ca.vertcat(*[lo_n[i] * scale[i] - eps[i] for i in range(m)])
        u_hi = ca.vertcat(*[hi_n[i] * scale[i] + eps[i] for i in range(m)])
        parts = []
        alphas = i_up[nf : nf + n_az]
        for ti, (t, sl) in enumerate(zip(thrusters, slices, strict=True)):
            if t.kind == "azimuth":
                a = alphas[az.index(ti)]
                fx, fy = i_up[sl.start], i_up[sl.start + 1]
                parts += [fx * ca.cos(a) + fy * ca.sin(a), a]
            else:
                parts += [i_up[sl.start + r] for r in range(t.n_forces)]
        u_prev_dec = ca.vertcat(*parts)
    # clipped strictly inside the limits (an interior for the rate rows of stage 0)
    inner = 0.5 * FORCE_EPS
    u_prev_c = ca.fmin(ca.fmax(u_prev_dec, u_lo + inner), u_hi - inner)
    c = ca.vertcat(
        *[
            u_hi[b[1]] if isinstance(b, tuple) and b[0] == "hi"
            else -u_lo[b[1]] if isinstance(b, tuple) else ca.SX(b)
            for b in spec
        ]
    )  # fmt: skip
    target = _target(model, params, config, B, R_u, lo_n, n_thr)
    V = ca.reshape(i_nu, 3, N + 1)
    U_ss = ca.horzcat(*[target(V[:, k], E_un[2, k], i_d, i_mask) for k in range(N + 1)])
    parameters = ca.Function(
        f"{params.name}_3dof_mpc_parameters",
        [i_x0, i_eta, i_nu, i_up, i_mask, i_d],
        [ca.vertcat(i_x0, ca.vec(E_un), i_nu, u_prev_c, c, i_d, ca.vec(U_ss))],
        ["x0", "eta_ref", "nu_ref", "u_prev", "mask", "d"],
        ["p"],
    )

    u0, m0 = ca.SX.sym("u0", m), ca.SX.sym("mask", n_thr)
    if config.variant == "tau":
        f0, alpha0, tau0 = ca.SX.zeros(nf), ca.SX.zeros(n_az, 1), u0
    else:
        fm = ca.vertcat(*[m0[i] * ca.SX.ones(t.n_forces) for i, t in enumerate(thrusters)])
        f0 = f_of_u(u0) * fm
        tau0 = ca.mtimes(ca.DM(B), f0)
        angles = [ssa(u0[i]) if wrap[i] else u0[i] for i in range(m) if is_angle[i]]
        alpha0 = ca.vertcat(*angles) if angles else ca.SX.zeros(0, 1)
    outputs = ca.Function(
        f"{params.name}_3dof_mpc_outputs", [u0, m0], [tau0, f0, alpha0], ["u0", "mask"],
        ["tau", "f", "alpha"],
    )  # fmt: skip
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
        is_angle=is_angle,
        C=C,
        step=step,
        stage_cost=stage_cost,
        terminal_cost=terminal_cost,
        parameters=parameters,
        outputs=outputs,
        limits=ca.Function(
            f"{params.name}_3dof_mpc_limits", [i_mask], [u_lo, u_hi], ["mask"], ["u_lo", "u_hi"]
        ),
        rate_dt=np.where(np.isfinite(rate), rate * config.dt, np.inf),
        P_N=P_N,
    )
