"""Maneuvering-based dynamic thrust allocation with hard rate limits and an exact discrete CBF.

After Gezer, Skjetne et al. (2024) (skadipy's ``MinimumMagnitude`` reference filter is the
public implementation). The forces ``xi`` track the manifold ``{xi : B xi = tau}``
parametrised by a null-space variable ``zeta`` (here in force coordinates, which stays valid
when a failure mask changes the null space)::

    xi_d  = K tau + P D_m zeta,          K = B_W^+ (masked),  P = I - K B,  D_m = diag(mask)
    e     = xi - xi_d
    ups   = -gamma D_m P^T H_J xi_d                           (gradient of 1/2 xi^T H_J xi)
    zeta+ = zeta + dt (ups + mu D_m P^T W e)
    u_nom = K tau_dot + P D_m ups - U_i e_i / (|e_i| + zeta_reg)   (CLF law per actuator)
    xi+   = argmin 1/2 |v - (xi + dt u_nom)|_W^2 + c/2 |B v - tau|_Q^2      (CLF-CBF QP)
            s.t. |v_k - xi_k| <= U_i dt                   (hard rate limit, every component)
                 h(v) >= (1 - dt/rho) h(xi)               (discrete CBF, every limit)
                 angle(v_i) in [lo_i, hi_i]               (azimuths with a slew limit and/or
                                                           forbidden sectors, see below)
                 v_i = 0 for failed thrusters

Barriers: fixed / vectored ``h = f_max - f`` and ``f - f_min`` (an interval for ``v``);
azimuth ``h = R - |F|``, for which the discrete condition is the disc
``|v| <= (dt/rho) R + (1 - dt/rho) |F|``. Both are exact for the update ``xi+ = v`` (no
Euler/O(dt^2) error), and ``h(xi+) >= 0`` follows from ``h(xi) >= 0`` for ``dt <= rho``.
Azimuths that declare ``slew_rate_rad_s`` and/or ``forbidden_sectors_rad`` keep ``v_i`` in
the same exact per-step convex cone as the QP (`gnc.allocation._cone`, two half-planes
through the origin): the convex piece (<= 180 deg) of the allowed angles that holds the
reference angle, cut by the slew arc ``alpha_i +- min(slew dt, pi / 2)`` around the servo
angle ``alpha_i`` (carried in the state: the allocator's model of the servo, at zero force
too). The reference is ``alpha_i`` with a slew limit, else the current force ``xi_i`` (at zero
force the one holding ``xi_d``'s angle). So ``|angle(v_i) - alpha_i| <= slew dt``,
``angle(v_i)`` is never in a forbidden sector, and a sector is crossed only at zero force.
The servo angle follows the force, at zero force it turns toward ``xi_d``'s angle by at most
``slew dt`` and holds near zero demand (`gnc.allocation._cone.servo_next`); it is the output
``alpha``. A slew-limited servo with ``actuator.servo_range_rad`` (range with thrust
reversal) keeps ``alpha_i`` in its range and ``v_i`` in the half of the double cone around it
that holds the force, switching halves through zero force (`gnc.allocation._cone`,
`ranged_cone`, `ranged_shrink`: the CBF disc then also shrinks by one rate step); its ``f``
points along or against ``alpha_i``. Azimuths without these limits build the force graph they
built before (their ``alpha`` is the force's angle, held at zero force).

Hostile input. The compiled function cannot be poisoned: a non-finite demand entry holds the
last finite one, a demand beyond ``DEMAND_FACTOR`` times what the thrusters can give is
clipped to that bound, a non-finite ``tau_dot`` entry reads 0, a non-finite mask entry reads
failed; a state entry that is non-finite or beyond what a run can reach is reset to the clean
start (the previous forces are clamped into the limits, the servo angle wrapped); and the
final forces are clamped into each thruster's limits (`gnc.allocation._core.clamp_limits`).
The output ``fault = [input, state]`` says whether an input was replaced or clipped and
whether a state entry was reset in this call.

The feasible set is a product of per-actuator sets (interval; disc ∩ rate box, ∩ cone where
declared: `gnc.allocation._cone.project_cone`) with exact closed-form projections, so the QP
``min 1/2 v^T H v - g^T v`` over ``C`` (``H = W + B^T c Q B``, fixed at build time; ``g = W
v_nom + B^T c Q tau``) is solved by a semismooth Newton method on its natural residual
``F(v) = v - Proj_C(v - gamma (H v - g))`` (``gamma = 1 / lambda_max(H)``), zero exactly at the
optimum: the step solves ``(I - J (I - gamma H)) dv = -F`` with ``J`` the projection's
generalised Jacobian, exact on each piece of ``C`` (a corner or an edge of the rate box or of
the cone, the disc, the interior), so it ends in a few steps once the active piece is found,
where a dual method on the tracking multiplier crawls: at a corner the dual is flat to
``(c Q)^-1``. The step's matrix is block diagonal (``J``) times diagonal plus rank ``nt``
(``H``): where it is cheaper (from 6 forces) it is solved by the Woodbury identity with 2x2
block inverses and one ``nt x nt`` solve, refined once (`newton_direction`), else densely. It
starts from the projection of the unconstrained optimum ``H^-1 g`` (exact when no limit
binds). Every candidate is a projection onto
``C`` (the limits and rates hold exactly at every sample whatever the iteration count); the
answer is the last candidate unless its objective is worse than an earlier one beyond
round-off. In the generated code a Newton step only runs while the previous residual is above
`STOP_TOL` (a short-circuit switch), at most ``newton_iterations`` (a fixed worst case); what
the projections share within a step (disc radius, box-disc corners, cone rays) is computed
once per step; the masked pseudo-inverse ``K`` and ``P`` are only computed when a thruster is
not fully healthy (a switch to their build-time values at an all-ones mask, the same numbers).
The tracking term is a
soft CLF for the manifold; its weights ``Q`` set the priority (e.g. yaw over surge) under
saturation, where skadipy's per-actuator barrier correction loses yaw moment. At an
equilibrium ``u_nom = 0``: ``xi = xi_d`` on the manifold at the minimum of
``1/2 xi^T H_J xi`` (the minimum-norm solution for ``H_J = W``).
``H_J = W + k_az sum n_ref n_ref^T`` optionally penalises an azimuth's force normal to its
reference direction (deviation from the reference angle).

Cost (C/S Voyager's 4-corner run, `benchmarks/bench_period_cost.py`): 6,903 SX instructions
executed per call (pre 1,001, geometry 417, start 877, Newton step 1,559 x 2.80, post 236),
~20,300 x86 instructions, ~3.9 us CPU compiled (7.4 us, 30,000 x86 instructions, before the
codegen flags, `gnc.symbolic.wrap_turns` and the unconstrained start).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gnc.allocation._cone import (
    azimuth_cone,
    project_cone,
    ranged_cone,
    ranged_servo_next,
    ranged_shrink,
    ray_interval,
    servo_next,
    servo_range,
    slew_half_width,
)
from gnc.allocation._core import (
    DEMAND_FACTOR,
    Layout,
    allowed_pieces,
    box_disc_geometry,
    clamp_limits,
    clip,
    masked_pinv,
    project_box_disc,
    sane,
    sane_mask,
)
from gnc.allocation.config import DynamicConfig
from gnc.errors import ArgumentError, check_finite, check_shape
from gnc.symbolic import wrap_turns

__all__ = [
    "DynamicAllocator",
    "dynamic_function",
    "dynamic_state_size",
    "newton_direction",
    "state_bounds",
]

#: A Newton step runs only while the previous one left a residual ``|v - Proj_C(...)|_inf``
#: above this (relative to ``1 + |v|_inf``); at most ``DynamicConfig.newton_iterations`` run.
STOP_TOL = 1e-12
#: A Newton candidate replaces the best one so far unless its objective is higher by more
#: than this (relative): the objective's round-off is ~1e-16 relative.
OBJ_TOL = 1e-12


def dynamic_state_size(nf: int, nt: int, n_az: int) -> int:
    """Length ``2 nf + 3 nt + 1 + n_az`` of the state ``[xi (nf); zeta (nf); tau_prev (nt);
    tau_dot (nt); started (1); lambda (nt); alpha (n_az)]``.

    ``xi``: the forces [N]; ``zeta``: the null-space variable [N]; ``tau_prev``: the last
    (effective) demand; ``tau_dot``: its smoothed derivative; ``started``: 1 after the first
    call; ``lambda``: the tracking multiplier of the answer; ``alpha``: the
    servo angle [rad] of each azimuth in layout order (body frame, from x toward y). All zeros
    is the clean start (servo angles 0).
    """
    return 2 * nf + 3 * nt + 1 + n_az


def state_bounds(lay: Layout, cfg: DynamicConfig, prio: np.ndarray) -> dict[str, np.ndarray]:
    """Largest magnitude of each state part (and demand) that a run can reach; beyond it an
    entry is absurd and the compiled function resets it. ``tau`` [N, N m]: ``DEMAND_FACTOR``
    times the reach; ``tau_dot``: a jump of twice that in one step, times 5; ``zeta`` [N]: 100
    times ``|B^+| tau + f_scale``; ``lambda``: 10 times ``c Q (reach + tau)``."""
    tau_b = DEMAND_FACTOR * np.maximum(lay.tau_reach, 1e-12)
    zeta_b = 100.0 * (np.abs(np.linalg.pinv(lay.B)) @ tau_b + lay.f_scale)
    lam_b = 10.0 * cfg.tracking_weight * prio * (lay.tau_reach + tau_b)
    return {"tau": tau_b, "tau_dot": 10.0 * tau_b / cfg.dt, "zeta": zeta_b, "lambda": lam_b}


def _rates(lay: Layout, cfg: DynamicConfig) -> np.ndarray:
    U = []
    for t in lay.thrusters:
        r = t.rate_limit_N_s if t.rate_limit_N_s is not None else cfg.default_rate_limit_N_s
        U.append(float(r))
    U = np.asarray(U)
    bad = U * cfg.dt >= 2.0 * cfg.zeta
    if np.any(bad):
        names = [t.name for t, b in zip(lay.thrusters, bad, strict=True) if b]
        raise ArgumentError(
            f"need rate * dt < 2 zeta for a stable CLF step; violated by {names} "
            f"(rates {U[bad].tolist()} N/s, dt={cfg.dt}, zeta={cfg.zeta})"
        )
    return U


def newton_direction(J: list, r: Any, lay: Layout, gamma: float, q: np.ndarray) -> Any:
    """Solve the semismooth Newton system ``(I - J (I - gamma H)) d = r`` by its structure.

    ``H = W + B^T Q B`` (``W = diag(lay.w_f)``, ``Q = diag(q)``: the tracking weights times
    ``c``) is diagonal plus rank ``nt``, and ``J = blockdiag(J_i)`` (the projection's
    generalised Jacobian: 1x1 for a fixed thruster, 2x2 for an azimuth or vectored one,
    symmetric positive semidefinite with eigenvalues in ``[0, 1]``). With
    ``D = I - J (I - gamma W)`` (block diagonal, ``D_i = I - k_i J_i``, ``k_i = 1 - gamma w_i
    in [0, 1)``: eigenvalues ``>= gamma w_i > 0``) the matrix is ``D + (gamma J B^T)(Q B)``,
    and the Woodbury identity gives

        d = y - gamma G B^T (I + gamma Q B G B^T)^-1 Q B y,   y = D^-1 r,   G = D^-1 J

    with 2x2 block inverses in closed form and one ``nt x nt`` solve (3x3 in 3 DOF) instead
    of a dense ``nf x nf`` one (the same step to round-off).

    Parameters
    ----------
    J : list of casadi.SX
        The blocks ``J_i`` (``(n_i, n_i)``, ``n_i`` the thruster's force count) in layout order.
    r : casadi.SX, shape (nf,)
        Right-hand side (the natural residual).
    lay : Layout
        Thruster layout (``B``, ``w_f``, slices).
    gamma : float
        The residual's step ``1 / lambda_max(H)``.
    q : numpy.ndarray, shape (nt,)
        Diagonal of ``c Q``.

    Returns
    -------
    casadi.SX, shape (nf,)
        The Newton direction ``d``.
    """
    d_inv, gs = [], []
    for i, sl in enumerate(lay.slices):
        Ji = J[i]
        k = 1.0 - gamma * float(lay.w_thr[i])
        if sl.stop - sl.start == 1:
            d_inv.append(1.0 / (1.0 - k * Ji))
        else:
            a, b, c, e = 1.0 - k * Ji[0, 0], -k * Ji[0, 1], -k * Ji[1, 0], 1.0 - k * Ji[1, 1]
            d_inv.append(ca.blockcat([[e, -b], [-c, a]]) * (1.0 / (a * e - b * c)))
        gs.append(d_inv[-1] @ Ji)
    D_inv, Jd = ca.diagcat(*d_inv), ca.diagcat(*J)
    GBt = ca.diagcat(*gs) @ ca.DM(lay.B.T)  # (nf, nt)
    QB = ca.DM(q[:, None] * lay.B)
    cap_inv = ca.inv(ca.DM.eye(lay.nt) + gamma * (QB @ GBt))
    H = np.diag(lay.w_f) + lay.B.T @ (q[:, None] * lay.B)
    M = ca.DM(np.eye(lay.nf) - gamma * H)

    def apply(rhs):
        y = D_inv @ rhs
        return y - gamma * (GBt @ (cap_inv @ (QB @ y)))

    # one step of iterative refinement: the Woodbury form loses ~ cond(D) digits where the
    # low-rank term makes the matrix well conditioned; the refined step is the dense solve's
    d = apply(r)
    return d + apply(r - (d - Jd @ (M @ d)))


def _newton_solver(lay: Layout, gamma: float, q: np.ndarray) -> ca.Function:
    """``(r, J_0, J_1, ...) -> d`` solving the Newton system: the structured solve
    (`newton_direction`) or the dense one, whichever has fewer instructions (dense on 5
    forces: C/S Voyager, Enterprise; structured from 6: Saucer 537 vs 682, Drillship 1,131
    vs 4,394)."""
    J = [ca.SX.sym(f"J{i}", sl.stop - sl.start, sl.stop - sl.start) for i, sl in
         enumerate(lay.slices)]  # fmt: skip
    r = ca.SX.sym("r", lay.nf)
    H = np.diag(lay.w_f) + lay.B.T @ (q[:, None] * lay.B)
    M = ca.DM(np.eye(lay.nf) - gamma * H)
    dense = ca.Function("dyn_dense", [r, *J], [ca.solve(ca.DM.eye(lay.nf) - ca.diagcat(*J) @ M, r)])
    woodbury = ca.Function("dyn_woodbury", [r, *J], [newton_direction(J, r, lay, gamma, q)])
    return min((woodbury, dense), key=lambda f: f.n_instructions())


def _in_range(alpha, ranges: list) -> Any:
    """Servo angles clipped into the ranges of the azimuths that have one."""
    if not ranges:
        return alpha
    parts = ca.vertsplit(alpha)
    return ca.vertcat(
        *[a if r is None else clip(a, r[0], r[1]) for a, r in zip(parts, ranges, strict=True)]
    )


def dynamic_function(params: Any, config: DynamicConfig | None = None) -> ca.Function:
    """Build ``<prefix>_alloc_dynamic``.

    Ports: ``(state[ns], tau_cmd[nt], tau_dot[nt], use_tau_dot[1], mask[n_thr]) ->
    (state_next[ns], f[nf], tau_ach[nt], tau_err[nt], xi_d[nf], alpha[n_az], fault[2])`` with
    ``ns = 2 nf + 3 nt + 1 + n_az`` (`dynamic_state_size`, ``n_az`` azimuths). ``use_tau_dot =
    1`` uses the given ``tau_dot`` [N/s, N m/s]; 0 uses the internal smoothed difference (zero
    on the first sample, no spike). ``alpha`` [rad]: the servo angle of each azimuth after the
    step (layout order; the held angle at zero force), the angle to command. ``fault``:
    ``[input replaced or clipped, state entry reset]`` (1/0). ``tau_err`` is the effective
    demand minus ``tau_ach``. A zero state is the clean start (tau = 0, zeta = 0, alpha = 0).
    """
    cfg = config or DynamicConfig()
    lay = Layout(params, cfg.dof, cfg.thrust_weight)
    nf, nt, h = lay.nf, lay.nt, cfg.dt
    lam_h = cfg.dt / cfg.rho
    U = _rates(lay, cfg)
    prio = lay.tau_weight if cfg.tau_priority is None else np.asarray(cfg.tau_priority, float)
    az_idx = [i for i, t in enumerate(lay.thrusters) if t.kind == "azimuth"]
    refs = np.zeros(len(az_idx)) if cfg.azimuth_ref_rad is None else np.asarray(cfg.azimuth_ref_rad)
    if refs.shape != (len(az_idx),):
        raise ArgumentError(f"azimuth_ref_rad must have {len(az_idx)} entries, got {refs.shape}")
    H_J = np.diag(lay.w_f)
    for k, i in enumerate(az_idx):
        sl = lay.slices[i]
        n_ref = np.array([-np.sin(refs[k]), np.cos(refs[k])])
        H_J[sl, sl] += cfg.azimuth_weight * np.outer(n_ref, n_ref)
    n_az = len(az_idx)
    ns = dynamic_state_size(nf, nt, n_az)
    bounds = state_bounds(lay, cfg, prio)

    state = ca.SX.sym("state", ns)
    tau_in = ca.SX.sym("tau_cmd", nt)
    tau_dot_raw = ca.SX.sym("tau_dot", nt)
    use = ca.SX.sym("use_tau_dot", 1)
    mask = ca.SX.sym("mask", lay.n_thr)
    # every state entry and input made sane (see the module docstring: hostile input)
    o = [0, nf, 2 * nf, 2 * nf + nt, 2 * nf + 2 * nt, 2 * nf + 2 * nt + 1, 2 * nf + 3 * nt + 1]
    xi = clamp_limits(lay, state[: o[1]])
    xi_ok = ca.mmin(ca.fabs(xi - state[: o[1]]) <= 1e-9)
    zeta, zeta_ok = sane(state[o[1] : o[2]], ca.DM(bounds["zeta"]))
    tau_prev, tp_ok = sane(state[o[2] : o[3]], ca.DM(bounds["tau"]))
    tdot_prev, td_ok = sane(state[o[3] : o[4]], ca.DM(bounds["tau_dot"]))
    started, st_ok = sane(state[o[4]], 1.0)
    # the last answer's multiplier: an output kept in the state (its layout), checked, not read
    lam_ok = sane(state[o[5] : o[6]], ca.DM(bounds["lambda"]))[1]
    alpha_raw, al_ok = sane(state[o[6] :], 1e3)
    al_ok = al_ok if n_az else ca.SX(1.0)
    alpha_prev = wrap_turns(alpha_raw)
    ranges = [servo_range(t) for t in lay.thrusters]
    alpha_prev = _in_range(alpha_prev, [ranges[i] for i in az_idx])
    tau_b = ca.DM(bounds["tau"])
    tau = ca.if_else(ca.fabs(tau_in) < ca.inf, clip(tau_in, -tau_b, tau_b), tau_prev)
    tau_dot_in, tdi_ok = sane(tau_dot_raw, ca.DM(bounds["tau_dot"]))
    m_t, mask_ok = sane_mask(mask)
    in_ok = ca.logic_and(ca.logic_and(ca.mmin(ca.fabs(tau_in) <= tau_b), tdi_ok), mask_ok)
    state_ok = xi_ok
    for ok in (zeta_ok, tp_ok, td_ok, st_ok, lam_ok, al_ok):
        state_ok = ca.logic_and(state_ok, ok)
    fault = ca.vertcat(ca.logic_not(in_ok), ca.logic_not(state_ok))

    m_f = lay.expand(m_t)
    B = ca.DM(lay.B)
    W = ca.DM(np.diag(lay.w_f))

    # tau derivative: given, or smoothed difference (zero on the first sample)
    est = ca.if_else(
        started > 0.5,
        (1.0 - cfg.smoothing) * tdot_prev + cfg.smoothing * (tau - tau_prev) / h,
        ca.DM.zeros(nt),
    )
    tau_dot = ca.if_else(use > 0.5, tau_dot_in, est)
    az_pos = {i: k for k, i in enumerate(az_idx)}

    # the masked pseudo-inverse and its null-space projector: a Function of the mask, switched
    # to its own values at an all-healthy mask (`pinv_switch`, the common case: not recomputed)
    K_e = masked_pinv(lay, m_f, 1e-8, 4)
    P_e = ca.DM.eye(nf) - K_e @ B
    K, P = ca.SX.sym("K", K_e.sparsity()), ca.SX.sym("P", P_e.sparsity())
    PT_D = ca.diag(m_f) @ P.T
    xi_d = K @ tau + P @ (m_f * zeta)
    e = xi - xi_d
    ups = -cfg.gamma * PT_D @ (ca.DM(H_J) @ xi_d)
    zeta_next = zeta + h * (ups + cfg.mu * PT_D @ (W @ e))
    ff = K @ tau_dot + P @ (m_f * ups)

    # nominal CLF update, per actuator
    u_nom = []
    for i, sl in enumerate(lay.slices):
        ei = e[sl.start : sl.stop]
        u_nom.append(ff[sl.start : sl.stop] - U[i] * ei / (ca.sqrt(ca.sumsqr(ei)) + cfg.zeta))
    v_nom = xi + h * ca.vertcat(*u_nom)

    # per-step angle cones of the azimuths with a slew limit and/or forbidden sectors (the
    # QP's, `gnc.allocation._cone`), from the current force xi (reference xi_d when it is 0):
    # [active, empty, u_lo (2), u_hi (2)] per such azimuth
    slew = [slew_half_width(t, h) for t in lay.thrusters]
    sectors = [allowed_pieces(t.forbidden_sectors_rad) for t in lay.thrusters]
    coned = [
        i
        for i, (w, sp) in enumerate(zip(slew, sectors, strict=True))
        if w is not None or sp is not None
    ]
    cone_data = [
        ca.vertcat(
            *(
                ranged_cone(
                    xi[lay.slices[i]],
                    xi_d[lay.slices[i]],
                    alpha_prev[az_pos[i]],
                    slew[i],
                    ranges[i],
                    float(U[i] * h),
                )
                if ranges[i] is not None
                else azimuth_cone(
                    xi[lay.slices[i]],
                    xi_d[lay.slices[i]],
                    sectors[i],
                    slew[i],
                    alpha_prev[az_pos[i]] if slew[i] is not None else None,
                )
            )
        )
        for i in coned
    ]
    # servos with a range: whether the force must shrink toward zero (switching thrust sign),
    # after the cones in the same vector
    ranged = [i for i in coned if ranges[i] is not None]
    cone_data += [
        ranged_shrink(
            xi[lay.slices[i]],
            xi_d[lay.slices[i]],
            alpha_prev[az_pos[i]],
            lay.thrusters[i],
            ranges[i],
            float(U[i] * h),
        )
        for i in ranged
    ]
    n_cone = 6 * len(coned) + len(ranged)

    # per-actuator feasible sets of v = xi_next: hard rate box and exact discrete CBF. What
    # does not depend on the projected point (disc radius, box-disc corners, the cone rays'
    # intervals) is computed once per step (`geometry`) and shared by every projection.
    def geometry(xi, cone=None):
        """Point-independent data of each azimuth's set, stacked in layout order."""
        rows = []
        for i, (t, sl) in enumerate(zip(lay.thrusters, lay.slices, strict=True)):
            if t.kind != "azimuth":
                continue
            step = U[i] * h
            F = xi[sl.start : sl.stop]
            R_k = lam_h * t.force_max_N + (1.0 - lam_h) * ca.sqrt(ca.sumsqr(F))
            if i in ranged:  # shrink: |v| <= |F| - one rate step
                sh = cone[6 * len(coned) + ranged.index(i)]
                R_k = ca.if_else(sh, ca.fmin(R_k, ca.fmax(ca.sqrt(ca.sumsqr(F)) - step, 0.0)), R_k)
            rows.append(box_disc_geometry(F, step, R_k))
            if i in coned:
                c = cone[6 * coned.index(i) : 6 * coned.index(i) + 6]
                for u in (c[2:4], c[4:6]):
                    rows += list(ray_interval(u, R_k, F, step))
        return ca.vertcat(*rows) if rows else ca.SX(0, 1)

    def project(p, xi, m_t, geo, cone=None):
        """Projection of p onto C and the (generalised) Jacobian blocks."""
        vs, Js = [], []
        at = 0
        for i, (t, sl) in enumerate(zip(lay.thrusters, lay.slices, strict=True)):
            step = U[i] * h
            F = xi[sl.start : sl.stop]
            pi = p[sl.start : sl.stop]
            if t.kind == "azimuth":
                g = geo[at : at + 26]
                at += 26
                vi, Ji = project_box_disc(pi, F, step, g)
                if i in coned:  # ∩ cone (empty: only v = 0; no cone: active = 0)
                    c = cone[6 * coned.index(i) : 6 * coned.index(i) + 6]
                    u_lo, u_hi = c[2:4], c[4:6]
                    rays = [(geo[at], geo[at + 1]), (geo[at + 2], geo[at + 3])]
                    at += 4
                    zero = (ca.DM.zeros(2), ca.DM.zeros(2, 2))
                    vc, Jc = project_cone(pi, vi, Ji, u_lo, u_hi, rays, zero)
                    vi = ca.if_else(c[1], zero[0], ca.if_else(c[0], vc, vi))
                    Ji = ca.if_else(c[1], zero[1], ca.if_else(c[0], Jc, Ji))
            else:
                f_lo = t.force_min_N if t.kind == "fixed" else -t.force_max_N
                f_hi = t.force_max_N
                lo = ca.fmax(F - step, F - lam_h * (F - f_lo))
                hi = ca.fmin(F + step, F + lam_h * (f_hi - F))
                vi = clip(pi, lo, hi)
                Ji = ca.diag(ca.logic_and(pi > lo, pi < hi))
            vs.append(vi * m_t[i])
            Js.append(Ji * m_t[i])
        return ca.vertcat(*vs), Js

    # semismooth Newton on the primal natural residual (nf unknowns); every candidate is a
    # projection onto C, so feasible. The QP is min 1/2 v^T H v - g^T v over C with
    # H = W + B^T c Q B (a build-time matrix) and g = W v_nom + B^T c Q tau; its residual
    # F(v) = v - Proj_C(v - gamma (H v - g)) is zero exactly at the optimum, and the Newton
    # matrix I - J (I - gamma H) (J: the projection's generalised Jacobian) is exact on each
    # piece of C (a vertex, an edge or a ray of the rate box / cone, the disc, the interior),
    # so the iteration ends in a few steps once the active piece is found. The start is the
    # projection of the unconstrained optimum H^-1 g.
    Qc = cfg.tracking_weight * np.diag(prio)
    H_np = np.diag(lay.w_f) + lay.B.T @ Qc @ lay.B
    gamma_pg = 1.0 / float(np.linalg.eigvalsh(H_np).max())
    H, BtQ = ca.DM(H_np), ca.DM(lay.B.T @ Qc)

    pre = ca.Function(
        "dyn_pre",
        [state, tau_in, tau_dot_raw, use, mask, K, P],
        [
            v_nom,
            m_t,
            zeta_next,
            est,
            xi_d,
            xi,
            tau,
            alpha_prev,
            fault,
            *([ca.vertcat(*cone_data)] if coned else []),
        ],
        {"cse": True},
    )
    # final forces clamped into the limits (whatever the state was) and the new servo angles
    v_s, a_s, g_s = ca.SX.sym("v", nf), ca.SX.sym("alpha", n_az), ca.SX.sym("xi_d", nf)
    f_fin = clamp_limits(lay, v_s)
    a_next = [
        ranged_servo_next(
            a_s[k], f_fin[lay.slices[i]], g_s[lay.slices[i]], lay.thrusters[i], slew[i], ranges[i]
        )
        if ranges[i] is not None
        else servo_next(
            a_s[k], f_fin[lay.slices[i]], g_s[lay.slices[i]], lay.thrusters[i], sectors[i], slew[i]
        )
        for k, i in enumerate(az_idx)
    ]
    post = ca.Function("dyn_post", [v_s, a_s, g_s], [f_fin, ca.vertcat(*a_next)], {"cse": True})
    vn_s = ca.SX.sym("v_nom", nf)
    xi_s, m_s, tau_s = ca.SX.sym("xi", nf), ca.SX.sym("m", lay.n_thr), ca.SX.sym("tau", nt)
    n_geo = sum(26 + (4 if i in coned else 0) for i in az_idx)
    ctx = [vn_s, xi_s, m_s, tau_s, ca.SX.sym("geo", n_geo)]
    if coned:  # only then: the graph of a layout without cones is unchanged
        ctx.append(ca.SX.sym("cone", n_cone))
    geo_f = ca.Function("dyn_geometry", [xi_s, *ctx[5:]], [geometry(xi_s, *ctx[5:])], {"cse": True})
    g_lin = W @ vn_s + BtQ @ tau_s

    def objective(v):
        return 0.5 * ca.dot(v, H @ v) - ca.dot(g_lin, v)

    # start: the projection of the unconstrained optimum, v0 = Proj_C(H^-1 g) (exact when no
    # limit binds; on Voyager's 4-corner run 2.80 Newton steps a call instead of 3.18 from the
    # dual point of the last multiplier, Proj_C(v_nom - W^-1 B^T lambda); uncapped, 83 %
    # instead of 76 % of the calls end within four steps: benchmarks/bench_period_cost.py)
    H_inv = np.linalg.inv(H_np)
    v_unc = ca.DM(H_inv @ np.diag(lay.w_f)) @ vn_s + ca.DM(H_inv @ lay.B.T @ Qc) @ tau_s
    v0, _ = project(v_unc, xi_s, m_s, *ctx[4:])
    start = ca.Function("dyn_start", ctx, [v0, objective(v0)], {"cse": True})
    # one Newton step from v: the projected point vp (a feasible candidate), its objective,
    # the residual |v - vp|_inf and the next v (vp if the Newton system gave no finite step)
    v_it = ca.SX.sym("v", nf)
    vp, J_p = project(v_it - gamma_pg * (H @ v_it - g_lin), xi_s, m_s, *ctx[4:])
    v_nx = v_it - _newton_solver(lay, gamma_pg, np.diag(Qc))(v_it - vp, *J_p)
    v_nx = ca.if_else(ca.mmax(ca.fabs(v_nx)) < ca.inf, v_nx, vp)
    res = ca.mmax(ca.fabs(v_it - vp))
    newton = ca.Function("dyn_newton", [v_it, *ctx], [v_nx, vp, objective(vp), res], {"cse": True})
    # the MX driver: a step runs only while the previous residual was above the tolerance
    # (short-circuit switch); the best candidate (lowest objective) is kept
    vi, bv, bo = ca.MX.sym("v", nf), ca.MX.sym("best_v", nf), ca.MX.sym("best_obj", 1)
    ctx_i = [ca.MX.sym(f"c{k}", c.sparsity()) for k, c in enumerate(ctx)]
    v_n, vp_n, ob_n, res_n = newton(vi, *ctx_i)
    # a later candidate is kept unless its objective is worse beyond round-off (near the
    # optimum the objective is flat to second order and cannot rank the candidates)
    better = ob_n <= bo + OBJ_TOL * (1.0 + ca.fabs(bo))
    iterate = ca.Function(
        "dyn_iter",
        [vi, bv, bo, *ctx_i],
        [v_n, ca.if_else(better, vp_n, bv), ca.if_else(better, ob_n, bo), res_n],
    )
    keep = ca.Function("dyn_keep", [vi, bv, bo, *ctx_i], [vi, bv, bo, ca.MX(0.0)])
    step_fn = ca.Function.if_else("dyn_step", iterate, keep)

    args = [ca.MX.sym(n, sz) for n, sz in (("state", ns), ("tau_cmd", nt), ("tau_dot", nt))]
    args += [ca.MX.sym("use_tau_dot", 1), ca.MX.sym("mask", lay.n_thr)]
    pinv = ca.Function("dyn_pinv", [mask], [K_e, P_e], {"cse": True})
    healthy = ca.Function("dyn_pinv_healthy", [mask], pinv(np.ones(lay.n_thr)))
    pinv_switch = ca.Function.if_else("dyn_pinv_switch", healthy, pinv)
    K_m, P_m = pinv_switch(ca.mmin(args[4] == 1.0), args[4])
    vn_m, m_m, zeta_m, est_m, xi_d_m, xi_m, tau_m, alpha_m, fault_m, *cone_m = pre(
        *args, K_m, P_m
    )
    ctx_m = [vn_m, xi_m, m_m, tau_m, geo_f(xi_m, *cone_m), *cone_m]
    v_m, obj_m = start(*ctx_m)
    best_m, moving = v_m, ca.MX(1.0)
    for _ in range(cfg.newton_iterations):
        v_m, best_m, obj_m, res_m = step_fn(moving, v_m, best_m, obj_m, *ctx_m)
        moving = res_m > STOP_TOL * (1.0 + ca.mmax(ca.fabs(v_m)))
    xi_next, alpha_next = post(best_m, alpha_m, xi_d_m)
    tau_ach = B @ xi_next
    # the tracking multiplier of the answer (its dual optimality: lambda = c Q (B v - tau))
    lm = ca.DM(Qc) @ (B @ best_m - tau_m)
    state_next = ca.vertcat(xi_next, zeta_m, tau_m, est_m, 1.0, lm, alpha_next)
    return ca.Function(
        f"{lay.prefix}_alloc_dynamic",
        args,
        [state_next, xi_next, tau_ach, tau_m - tau_ach, xi_d_m, alpha_next, fault_m],
        ["state", "tau_cmd", "tau_dot", "use_tau_dot", "mask"],
        ["state_next", "f", "tau_ach", "tau_err", "xi_d", "alpha", "fault"],
    )


class DynamicAllocator:
    """Python wrapper of `dynamic_function`; holds the filter state.

    Parameters
    ----------
    params : VesselParams
        Vessel layout.
    config : DynamicConfig, optional
        Gains and sample time.

    Examples
    --------
    >>> from gnc.models import fleet
    >>> alloc = DynamicAllocator(fleet.load("voyager"))
    >>> out = alloc([0.0, 0.0, 0.0])
    >>> float(abs(out["f"]).max())
    0.0
    """

    def __init__(self, params: Any, config: DynamicConfig | None = None) -> None:
        self.config = config or DynamicConfig()
        self.function = dynamic_function(params, self.config)
        self.ns = self.function.size1_in(0)
        self.nt = self.function.size1_in(1)
        self.n_thr = self.function.size1_in(4)
        self.nf = self.function.size1_out(1)
        self.n_az = self.function.size1_out(5)
        self.state = np.zeros(self.ns)

    def reset(self) -> None:
        """Clean start: tau = 0, zeta = 0, forces 0, servo angles 0."""
        self.state = np.zeros(self.ns)

    @property
    def f(self) -> np.ndarray:
        """Current forces [N]."""
        return self.state[: self.nf].copy()

    @property
    def alpha(self) -> np.ndarray:
        """Current servo angles [rad] of the azimuths (layout order)."""
        return self.state[self.ns - self.n_az :].copy()

    def __call__(self, tau_cmd, tau_dot=None, mask=None) -> dict[str, np.ndarray]:
        """One filter step; returns ``f``, ``tau_ach``, ``tau_err``, ``xi_d``, ``alpha``,
        ``fault``."""
        tau = check_finite("tau_cmd", check_shape("tau_cmd", tau_cmd, (self.nt,)))
        use = 0.0 if tau_dot is None else 1.0
        td = np.zeros(self.nt) if tau_dot is None else check_shape("tau_dot", tau_dot, (self.nt,))
        m = np.ones(self.n_thr) if mask is None else check_shape("mask", mask, (self.n_thr,))
        out = self.function(state=self.state, tau_cmd=tau, tau_dot=td, use_tau_dot=use, mask=m)
        res = {k: np.asarray(v, dtype=float).ravel() for k, v in out.items()}
        self.state = res.pop("state_next")
        return res
