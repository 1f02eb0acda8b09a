"""Constrained QP allocation, solved exactly by a code-generated dual semismooth Newton method.

Problem (forces ``f`` [N], generalised-force slack ``s`` [N, N m])::

    min  1/2 f^T W f + sum_j w_j (q1 |s_j| + 1/2 q2 s_j^2)
    s.t. B f - s = tau_cmd,   f in C = C_1 x ... x C_n (one convex set per thruster)
         fixed:    f_min <= f <= f_max
         vectored: |Fx|, |Fy| <= F_max
         azimuth:  c_k Fx + s_k Fy <= F_max cos(pi/n),  angle_k = (2k + 1) pi / n
                   (the inscribed regular n-gon with vertices at 2 pi k / n, n >= 16)
         rate:     |f - f_prev| <= rate dt          (healthy, rate-limited thrusters)
         cone:     angle(F) in [lo, hi], hi - lo <= pi   (azimuths with a slew limit and/or
                   forbidden sectors: two half-planes through the origin, built per step)
         failed:   f = 0

Azimuth cone: the per-step convex angle sector of `gnc.allocation._cone` (forbidden sectors
split into convex pieces of at most 180 deg, the piece of the previous angle kept, cut by the
slew arc ``[alpha_prev - w, alpha_prev + w]``, ``w = min(slew dt, pi / 2)``, around the servo
angle ``alpha_prev`` carried in the state, at zero force too; an azimuth crosses a forbidden
sector only at zero force). ``F = 0`` if the slew arc misses the piece or the rate box misses
the cone (only for a servo or previous force inside a forbidden sector, e.g. from a reset:
the sector then wins over the rate limit). The new servo angle (output ``alpha``) follows the
force, at zero force turns toward the unconstrained force's angle by at most ``slew dt`` and
holds near zero demand (`gnc.allocation._cone.servo_next`). A servo with a range and thrust
reversal (``actuator.servo_range_rad``) stays in it; its cone is the half of the double cone
that holds the force, switched through zero force (with a rate limit, a half-plane
``F^T v <= |F| (|F| - r)`` then drives the force toward zero, `ranged_shrink`).

Hostile input (as `gnc.allocation.dynamic`): a non-finite demand entry holds the last
effective one (``B f_prev - s_prev`` from the state), a demand beyond ``DEMAND_FACTOR`` times
the reach is clipped, a non-finite mask entry reads failed; a state entry that is non-finite
or beyond what a run can reach is reset (previous forces clamped into the limits, servo angles
wrapped); the final forces are clamped into the limits; output ``fault = [input, state]``.

The L1 part of the slack penalty is exact (zero slack whenever the demand is feasible and
``q1`` exceeds the multipliers); the quadratic part makes the optimum unique otherwise, and
``w_j`` sets the priority (yaw before surge). ``f_prev`` (from the state) is first projected
exactly into the limits (an output of this QP is unchanged, so the rates hold from it) so the
problem is always feasible.

Solver. The problem is strictly convex and separable once the ``nt`` equality constraints are
dualised. For a multiplier ``lambda`` the Lagrangian minimisers are closed forms:
``f(lambda) = Proj_C(-W^-1 B^T lambda)`` (per thruster: clip; the exact projection onto the
regular polygon through its angular sector; for an azimuth with a rate box and/or a cone, the
exact projection onto the convex polygon polygon ∩ box ∩ cone, `gnc.allocation._halfplanes`)
and ``s_j(lambda) = sign(lambda_j) max(|lambda_j| - w_j q1, 0) / (w_j q2)``. The concave dual
``g(lambda)`` is C^1 and piecewise quadratic: each piece fixes, per thruster, interior /
clipped / edge / vertex and, per DOF, the sign of the slack. Each iteration takes the Newton
direction ``d`` of the current piece (Hessian ``B J W^-1 B^T + D_s``, floored in flat
directions) and an exact line search along it that walks through up to `_WALK` kinks (each
kink's step length a closed form: every kink of every projection is tracked), so the dual
increases monotonically. A ``p`` exactly on a kink belongs to the piece the walk enters
(clip bounds, polygon edge lines and `project_halfplanes` alike): the walk's nudge past a
kink is relative to the largest entry of ``d``, often a flat direction's ~1e7 (floored
curvature), and is lost in rounding on the other entries; a zero step there stopped the
ascent (moment-arm weights: objective 1656 against 1559). Three details make it reach the
optimum, not only approach it:

- next to a kink (where the walk leaves the iterate) the Newton model takes the Jacobian of
  the richer neighbouring piece (an edge's rather than a vertex's): on a ridge of the dual
  between a flat and a curved piece the one-sided flat model would zigzag across it;
- a gradient (the residual ``B f - s - tau``) below `_GRAD_TOL` is the optimum (no step);
- the last step (after ``max_iter``, if still moving) drops the flat part of ``d``: a tiny but
  real slope in a flat direction (a demand infeasible by ~1e-11 N) would otherwise stretch
  the line search beyond the Newton step of the curved part.

The start is the better of the previous multiplier (warm start, kept in the state) and the
unconstrained one ``-(B W^-1 B^T)^-1 tau``. Every iterate ``f(lambda)`` is a projection onto
``C``: the limits, rates and cones hold exactly whatever the iteration count, and the result
never is NaN.

Generated code: the start, one iteration and the final projection are SX Functions (common
subexpressions eliminated); the polygon ∩ box ∩ cone projection is an SX Function of its own
that is never inlined (its code appears once however often the solver calls it); an MX driver
chains ``max_iter`` iterations and the last step through a short-circuit switch, so an
iteration runs only while the previous one still moved the multiplier (a warm-started call on
an unchanged demand costs one iteration). No solver library, no status to fail.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gnc.allocation._cone import (
    azimuth_cone,
    cone_lines,
    ranged_cone,
    ranged_servo_next,
    ranged_shrink,
    servo_next,
    servo_range,
    slew_half_width,
)
from gnc.allocation._core import (
    DEMAND_FACTOR,
    Layout,
    allowed_pieces,
    clamp_limits,
    clip,
    project_limits,
    sane,
    sane_mask,
)
from gnc.allocation._halfplanes import Line, box_lines, polygon_lines, project_halfplanes, ratio
from gnc.allocation.config import QpConfig
from gnc.allocation.layout import force_slices
from gnc.allocation.outputs import ZERO_FORCE_N
from gnc.errors import check_finite, check_shape
from gnc.symbolic import ssa

__all__ = ["QpAllocator", "polygon_normals", "qp_function", "qp_problem_data", "qp_state_size"]

#: Relative curvature floor of the Newton model (flat dual directions: saturated, no slack).
_CURV_FLOOR = 1e-9
#: Largest multiplier step (|alpha d|_inf) accepted in one iteration.
_MAX_STEP = 1e15
#: Kinks crossed by the exact line search of one Newton iteration.
_WALK = 3
#: Relative multiplier step below which the solver stops (the dual optimum is reached).
_CONVERGED = 1e-13
#: Relative size of the dual gradient (the equality residual) at which the solver stops.
_GRAD_TOL = 1e-11


def qp_state_size(nf: int, nt: int, n_az: int) -> int:
    """Length ``nf + 2 nt + n_az`` of the state ``[f (nf); s (nt); lambda (nt); alpha (n_az)]``:
    the last forces [N], slack and multiplier, and the servo angle [rad] of each azimuth
    (layout order); all zeros is the clean start."""
    return nf + 2 * nt + n_az


def polygon_normals(n: int) -> tuple[np.ndarray, float]:
    """Unit outward normals (n, 2) of the inscribed n-gon and its apothem per unit radius."""
    ang = (2.0 * np.arange(n) + 1.0) * np.pi / n
    return np.column_stack([np.cos(ang), np.sin(ang)]), float(np.cos(np.pi / n))


def qp_problem_data(params: Any, config: QpConfig) -> dict:
    """Numeric problem data shared by the CasADi build and the cvxpy oracle.

    Returns a dict with ``B``, ``w_f``, ``q1``, ``q2`` (per DOF) and ``lay`` (the `Layout`).
    """
    lay = Layout(params, config.dof, config.thrust_weight)
    # default: the moment-arm weights of the dynamic allocator (load_error_weights)
    prio = lay.tau_weight if config.tau_priority is None else np.asarray(config.tau_priority)
    return {
        "lay": lay,
        "B": lay.B,
        "w_f": lay.w_f,
        "q1": config.slack_l1 * prio,
        "q2": config.slack_quadratic * prio,
    }


def _sector(p, n: int):
    """Outward normal ``(c, s)`` of the polygon edge whose angular sector contains ``p``."""
    width = 2.0 * np.pi / n
    k = ca.floor(ca.atan2(p[1], p[0]) / width)
    phi = (2.0 * k + 1.0) * (np.pi / n)
    return ca.cos(phi), ca.sin(phi)


def project_polygon(p, n: int, R: float):
    """Exact projection of ``p`` (2) onto the regular n-gon of circumradius ``R`` (vertices at
    ``2 pi k / n``) and its generalised Jacobian (2, 2).

    The Voronoi region of an edge lies in the edge's angular sector, so the projection is the
    clip of ``p`` onto the edge of its own sector (a vertex when the clip is active)."""
    apo, half = R * np.cos(np.pi / n), R * np.sin(np.pi / n)
    c, s = _sector(p, n)
    a = c * p[0] + s * p[1]
    b = -s * p[0] + c * p[1]
    bc = clip(b, -half, half)
    q = ca.vertcat(apo * c - bc * s, apo * s + bc * c)
    t = ca.vertcat(-s, c)
    inside = a <= apo
    on_edge = ca.fabs(b) < half
    J = ca.if_else(inside, ca.DM.eye(2), ca.if_else(on_edge, t @ t.T, ca.DM.zeros(2, 2)))
    return ca.if_else(inside, p, q), J


def _polygon_piece(p, dp, n: int, R: float, normals: np.ndarray):
    """Projection of ``p`` onto the n-gon, its Jacobian and the step ``alpha`` along ``dp`` at
    which ``p + alpha dp`` leaves its piece (interior, an edge's strip, a vertex's cone)."""
    apo, half = R * np.cos(np.pi / n), R * np.sin(np.pi / n)
    c, s = _sector(p, n)
    nrm, t = ca.vertcat(c, s), ca.vertcat(-s, c)
    a, b = ca.dot(nrm, p), ca.dot(t, p)
    da, db = ca.dot(nrm, dp), ca.dot(t, dp)
    # interior: first edge line crossed
    N = ca.DM(normals)
    a_int = ca.mmin(ratio(N @ p - apo, N @ dp))
    # edge strip: back inside, or past an end of the edge
    a_edge = ca.fmin(ratio(apo - a, -da), ca.fmin(ratio(b - half, db), ratio(-half - b, -db)))
    # vertex cone at the end b = sg * half: leaves across one of its two normal rays
    sg = ca.if_else(b >= 0, 1.0, -1.0)
    v = apo * nrm + sg * half * t
    phi2 = ca.atan2(s, c) + sg * (2.0 * np.pi / n)
    t2 = ca.vertcat(-ca.sin(phi2), ca.cos(phi2))
    d1, d2 = -sg * t, sg * t2
    u = p - v
    a_vert = ca.fmin(ratio(ca.dot(u, d1), ca.dot(dp, d1)), ratio(ca.dot(u, d2), ca.dot(dp, d2)))
    # on the edge line: the piece entered along dp (as `_interval_piece`)
    inside = ca.logic_or(a < apo, ca.logic_and(a == apo, da <= 0))
    on_edge = ca.fabs(b) < half
    q_edge = apo * nrm + b * t
    q = ca.if_else(inside, p, ca.if_else(on_edge, q_edge, v))
    J = ca.if_else(inside, ca.DM.eye(2), ca.if_else(on_edge, t @ t.T, ca.DM.zeros(2, 2)))
    alpha = ca.if_else(inside, a_int, ca.if_else(on_edge, a_edge, a_vert))
    return q, J, alpha


def _interval_piece(p, dp, lo, hi):
    """Clip of a scalar onto ``[lo, hi]``, its derivative and the step to the next kink.

    A ``p`` exactly on a bound belongs to the piece that ``p + alpha dp`` enters (as in
    `gnc.allocation._halfplanes`): a walk whose step past the kink is lost in rounding (the
    nudge is relative to the largest entry of ``dp``, often a flat direction's) then sees the
    next kink ahead instead of a zero step at this one."""
    above = ca.logic_or(p > lo, ca.logic_and(p == lo, dp > 0))
    below = ca.logic_or(p < hi, ca.logic_and(p == hi, dp < 0))
    inside = ca.logic_and(above, below)
    a_in = ca.fmin(ratio(p - hi, dp), ratio(lo - p, -dp))
    a_out = ca.if_else(p >= hi, ratio(hi - p, -dp), ratio(p - lo, dp))
    return clip(p, lo, hi), inside, ca.if_else(inside, a_in, a_out)


def _azimuth_projection(
    R: float, r: float | None, coned: bool, shrink: bool, n: int, name: str
) -> ca.Function:
    """SX Function ``(p, dp, F[, cone]) -> (v, J, alpha, J_newton)``: the exact projection of
    ``p`` onto the n-gon of circumradius ``R`` [N] ∩ rate box (half-width ``r`` [N], centre
    ``F``, if ``r``) ∩ cone (``cone = [active, empty, u_lo, u_hi]``, `azimuth_cone`, if
    ``coned``), its
    Jacobian, the step along ``dp`` to its next kink and the Newton model's Jacobian
    (`project_halfplanes`); ``v = 0`` if the set is empty or ``empty``. Never inlined, so its
    code appears once however often the solver evaluates it."""
    p, dp, F = ca.SX.sym("p", 2), ca.SX.sym("dp", 2), ca.SX.sym("F", 2)
    ins = [p, dp, F]
    lines = polygon_lines(n, R)
    if r is not None:
        lines += box_lines(F, r)
    zero_out = ca.SX(0.0)
    if coned:
        cone = ca.SX.sym("cone", 7 if shrink else 6)
        ins.append(cone)
        lines += cone_lines(cone[2:4], cone[4:6], cone[0])
        if shrink:  # servo range: the component along F at most |F| - r (toward zero)
            nF = ca.sqrt(ca.sumsqr(F))
            u = F / ca.fmax(nF, 1e-300)
            lines.append(Line(u[0], u[1], ca.fmax(nF - r, 0.0), cone[6] > 0.5))
        zero_out = cone[1]
    v, J, a, nonempty, Jr = project_halfplanes(p, dp, lines, 1e-12 * (1.0 + R))
    zero_out = ca.logic_or(zero_out, ca.logic_not(nonempty))
    outs = [
        ca.if_else(zero_out, ca.DM.zeros(2), v),
        ca.if_else(zero_out, ca.DM.zeros(2, 2), J),
        ca.if_else(zero_out, ca.inf, a),
        ca.if_else(zero_out, ca.DM.zeros(2, 2), Jr),
    ]
    opts = {"cse": True, "never_inline": True}
    return ca.Function(name, ins, outs, opts)


def _in_range(alpha, ranges: list) -> Any:
    """Servo angles clipped into the ranges of the azimuths that have one."""
    if not ranges:
        return alpha
    parts = ca.vertsplit(alpha)
    return ca.vertcat(
        *[a if r is None else clip(a, r[0], r[1]) for a, r in zip(parts, ranges, strict=True)]
    )


def qp_function(params: Any, config: QpConfig | None = None) -> ca.Function:
    """Build ``<prefix>_alloc_qp``.

    Ports: ``(state[nz], tau_cmd[nt], mask[n_thr]) -> (state_next[nz], f[nf], tau_ach[nt],
    tau_err[nt], slack[nt], alpha[n_az], fault[2])`` with ``state = [f (nf); s (nt); lambda
    (nt); alpha (n_az)]`` (``nz = nf + 2 nt + n_az``, `qp_state_size`), the last solution:
    ``f`` are the previous forces of the rate limits, ``lambda`` the multiplier of ``B f - s =
    tau`` (the warm start), ``alpha`` the servo angles [rad] (output ``alpha``: after this
    step, the angle to command). ``fault``: ``[input replaced or clipped, state entry reset]``
    (1/0). Zeros are a valid initial state (the clean start).
    """
    cfg = config or QpConfig()
    data = qp_problem_data(params, cfg)
    lay: Layout = data["lay"]
    nf, nt, n_poly = lay.nf, lay.nt, cfg.n_polygon
    n_az = len(lay.az)
    nz = qp_state_size(nf, nt, n_az)
    normals, _ = polygon_normals(n_poly)
    q1, q2, w_f = data["q1"], data["q2"], data["w_f"]
    B = ca.DM(data["B"])
    Winv = ca.DM(1.0 / w_f)
    BWB = data["B"] @ np.diag(1.0 / w_f) @ data["B"].T
    floor = _CURV_FLOOR * float(np.trace(BWB)) * ca.DM.eye(nt)
    nBWB = float(np.abs(BWB).sum(axis=1).max())

    state = ca.SX.sym("state", nz)
    tau_in = ca.SX.sym("tau_cmd", nt)
    mask = ca.SX.sym("mask", lay.n_thr)
    # every state entry and input made sane (module docstring: hostile input)
    tau_b = DEMAND_FACTOR * np.maximum(lay.tau_reach, 1e-12)
    f_st = clamp_limits(lay, state[:nf])
    f_ok = ca.mmin(ca.fabs(f_st - state[:nf]) <= 1e-9)
    s_st, s_ok = sane(state[nf : nf + nt], ca.DM(lay.tau_reach + tau_b))
    lam_prev, lam_ok = sane(
        state[nf + nt : nf + 2 * nt], ca.DM(10.0 * (q1 + q2 * (lay.tau_reach + tau_b)))
    )
    alpha_raw, al_ok = sane(state[nf + 2 * nt :], 1e3) if n_az else (state[nz:], ca.SX(1.0))
    alpha_prev = ca.if_else(ca.fabs(alpha_raw) <= np.pi, alpha_raw, ssa(alpha_raw))
    ranges = [servo_range(t) for t in lay.thrusters]
    alpha_prev = _in_range(alpha_prev, [ranges[i] for i in lay.az])
    tau_hold = clip(B @ f_st - s_st, -tau_b, tau_b)
    tau = ca.if_else(ca.fabs(tau_in) < ca.inf, clip(tau_in, -tau_b, tau_b), tau_hold)
    m_raw, mask_ok = sane_mask(mask)
    in_ok = ca.logic_and(ca.mmin(ca.fabs(tau_in) <= tau_b), mask_ok)
    state_ok = ca.logic_and(ca.logic_and(f_ok, s_ok), ca.logic_and(lam_ok, al_ok))
    fault = ca.vertcat(ca.logic_not(in_ok), ca.logic_not(state_ok))
    m_t = m_raw > 0.5
    m_f = lay.expand(m_t)
    # previous forces of the rate limits and cones, projected exactly into the limits (an
    # output of this QP is already inside: unchanged, so the rates hold from it)
    f_prev = project_limits(lay, f_st, m_f)
    for t, sl in zip(lay.thrusters, lay.slices, strict=True):
        if t.kind == "azimuth":
            f_prev[sl] = project_polygon(f_st[sl], n_poly, t.force_max_N)[0] * m_f[sl]
    rated = [cfg.rate_limits and t.rate_limit_N_s is not None for t in lay.thrusters]
    # slew limit (half-width of the per-step angle arc, capped at pi / 2: a half-plane) and
    # the convex pieces of the allowed angles, per azimuth; None where not modelled
    slew = [slew_half_width(t, cfg.dt) for t in lay.thrusters]
    sectors = [allowed_pieces(t.forbidden_sectors_rad) for t in lay.thrusters]
    coned = [w is not None or sp is not None for w, sp in zip(slew, sectors, strict=True)]
    cones: dict[int, tuple] = {}  # filled below, once the unconstrained multiplier exists
    # one never-inlined projection Function per distinct (R, rate step, cone) azimuth
    proj, made = {}, {}
    for i, t in enumerate(lay.thrusters):
        if t.kind == "azimuth" and (rated[i] or coned[i]):
            shrink = rated[i] and ranges[i] is not None
            key = (t.force_max_N, t.rate_limit_N_s * cfg.dt if rated[i] else None, coned[i], shrink)
            if key not in made:
                made[key] = _azimuth_projection(*key, n_poly, f"qp_project_{len(made)}")
            proj[i] = made[key]

    def pieces(lmb, dl):
        """f(lambda), its Jacobian J (block diagonal), the step along dl to the next kink and
        the Jacobian of the Newton model (J, or a richer neighbouring piece's next to a kink)."""
        p, dp = -Winv * (B.T @ lmb), -Winv * (B.T @ dl)
        fs, Js, Jrs, alpha = [], [], [], ca.SX(ca.inf)
        for i, (t, sl) in enumerate(zip(lay.thrusters, lay.slices, strict=True)):
            pi, di, F = p[sl], dp[sl], f_prev[sl]
            r = t.rate_limit_N_s * cfg.dt if rated[i] else None
            if i in proj:
                cone_args = [ca.vertcat(*cones[i])] if coned[i] else []
                vi, Ji, ai, Jr = proj[i](pi, di, F, *cone_args)
            elif t.kind == "azimuth":
                vi, Ji, ai = _polygon_piece(pi, di, n_poly, t.force_max_N, normals)
                Jr = Ji
            else:
                lo = t.force_min_N if t.kind == "fixed" else -t.force_max_N
                hi = t.force_max_N
                vs, js, ai = [], [], ca.SX(ca.inf)
                for k in range(t.n_forces):
                    lk, hk = (ca.fmax(lo, F[k] - r), ca.fmin(hi, F[k] + r)) if r else (lo, hi)
                    v, j, a = _interval_piece(pi[k], di[k], lk, hk)
                    vs, js, ai = [*vs, v], [*js, j], ca.fmin(ai, a)
                vi, Ji = ca.vertcat(*vs), ca.diag(ca.vertcat(*js))
                Jr = Ji
            fs.append(ca.if_else(m_t[i], vi, 0.0))
            Js.append(ca.if_else(m_t[i], Ji, 0.0))
            Jrs.append(ca.if_else(m_t[i], Jr, 0.0))
            alpha = ca.fmin(alpha, ca.if_else(m_t[i], ai, ca.inf))
        # slack: s_j = sign(l) max(|l| - q1, 0) / q2, kinks at |l_j| = q1_j
        for j in range(nt):
            lj, dj = lmb[j], dl[j]
            a_pos = ca.if_else(lj > 0, ratio(q1[j] - lj, -dj), ratio(lj + q1[j], dj))
            a_dead = ca.fmin(ratio(lj - q1[j], dj), ratio(-q1[j] - lj, -dj))
            alpha = ca.fmin(alpha, ca.if_else(ca.fabs(lj) > q1[j], a_pos, a_dead))
        return ca.vertcat(*fs), ca.diagcat(*Js), alpha, ca.diagcat(*Jrs)

    def dual(lmb, f):
        excess = ca.fmax(ca.fabs(lmb) - ca.DM(q1), 0.0)
        s = ca.sign(lmb) * excess / ca.DM(q2)
        val = (
            0.5 * ca.dot(f, ca.DM(w_f) * f)
            + ca.dot(ca.DM(q1), ca.fabs(s))
            + 0.5 * ca.dot(ca.DM(q2) * s, s)
            + ca.dot(lmb, B @ f - s - tau)
        )
        return val, B @ f - s - tau, ca.diag((excess > 0) / ca.DM(q2))

    # start: the better of the warm start and the unconstrained multiplier
    Bm = B @ ca.diag(m_f)
    lam_unc = -ca.solve(Bm @ ca.diag(Winv) @ Bm.T + floor, tau)
    p_unc = -Winv * (B.T @ lam_unc)
    az_pos = {i: k for k, i in enumerate(lay.az)}
    t_rate = [
        t.rate_limit_N_s * cfg.dt if r else None for t, r in zip(lay.thrusters, rated, strict=True)
    ]
    for i, sl in enumerate(lay.slices):
        if coned[i]:
            a_i = alpha_prev[az_pos[i]] if slew[i] is not None else None
            if ranges[i] is not None:
                goal = p_unc[sl] * m_f[sl]
                cones[i] = ranged_cone(f_prev[sl], goal, a_i, slew[i], ranges[i], t_rate[i])
                if t_rate[i] is not None:
                    th = lay.thrusters[i]
                    sh = ranged_shrink(f_prev[sl], goal, a_i, th, ranges[i], t_rate[i])
                    cones[i] = (*cones[i], sh)
            else:
                cones[i] = azimuth_cone(f_prev[sl], p_unc[sl], sectors[i], slew[i], a_i)
    zero = ca.DM.zeros(nt)
    v_warm = dual(lam_prev, pieces(lam_prev, zero)[0])[0]
    v_unc = dual(lam_unc, pieces(lam_unc, zero)[0])[0]
    lmb0 = ca.if_else(v_warm > v_unc, lam_prev, lam_unc)
    args = [state, tau_in, mask]
    start = ca.Function("qp_start", args, [lmb0], {"cse": True})

    lmb = ca.SX.sym("lambda", nt)
    f, _, _, J = pieces(lmb, zero)
    _, grad, D = dual(lmb, f)
    C = B @ J @ ca.diag(Winv) @ B.T + D
    d = ca.solve(C + floor, grad)
    # its part in the flat directions of C (~ eps (C + eps)^-2 grad) and the curved rest
    d_curved = d - floor[0, 0] * ca.solve(C + floor, d)
    # a gradient (the residual B f - s - tau [N, N m]) below _GRAD_TOL (plus the rounding of
    # f(lambda)) is the optimum: stop there; a step on flat pieces (saturated forces, no
    # slack) would gain nothing in f and, through its line search, only perturb f
    g_tol = _GRAD_TOL * (1.0 + ca.mmax(ca.fabs(tau))) + 1e-14 * nBWB * ca.mmax(ca.fabs(lmb))
    flat = ca.mmax(ca.fabs(grad)) <= g_tol

    def line_search(d):
        """Exact line search along d through up to _WALK kinks of the piecewise quadratic
        dual: the next multiplier and whether it stayed (converged)."""
        d_inf = ca.mmax(ca.fabs(d))
        acc, done = ca.SX(0.0), d_inf <= 0
        for _ in range(_WALK):
            lt = lmb + acc * d
            ft, Jt, a_kink, _ = pieces(lt, d)
            _, gt, Dt = dual(lt, ft)
            slope = ca.dot(d, gt)
            dCd = ca.dot(d, (B @ Jt @ ca.diag(Winv) @ B.T + Dt) @ d)
            a_star = ca.if_else(dCd > 1e-300, slope / ca.if_else(dCd > 1e-300, dCd, 1.0), ca.inf)
            stop = ca.logic_or(slope <= 0, a_star <= a_kink)
            a_step = ca.if_else(slope <= 0, 0.0, ca.if_else(stop, a_star, a_kink * (1.0 + 1e-9)))
            a_step = a_step + ca.if_else(stop, 0.0, 1e-10 / (d_inf + 1e-300))
            acc = ca.if_else(done, acc, acc + a_step)
            done = ca.logic_or(done, stop)
        # d = 0 (converged), or no kink and no curvature (impossible for this bounded dual)
        alpha = ca.if_else(ca.logic_and(acc == acc, acc * d_inf < _MAX_STEP), acc, 0.0)
        lmb_next = ca.if_else(flat, lmb, lmb + alpha * d)
        step = ca.mmax(ca.fabs(lmb_next - lmb))
        conv = ca.logic_or(flat, step <= _CONVERGED * (1.0 + ca.mmax(ca.fabs(lmb))))
        return lmb_next, conv

    # curved = 1 (the last step) drops the flat part: a tiny but real slope in a flat
    # direction (a demand infeasible by ~1e-11 N) stretches the line search of d beyond the
    # curved part's Newton step; the last step ends on that Newton point
    curved = ca.SX.sym("curved", 1)
    d_step = ca.if_else(curved > 0.5, d_curved, d)
    iterate = ca.Function("qp_iter", [lmb, curved, *args], [*line_search(d_step)], {"cse": True})
    # final forces clamped into the limits (whatever the state) and the new servo angles
    f_fin = clamp_limits(lay, f)
    a_next = []
    for k, i in enumerate(lay.az):
        sl = lay.slices[i]
        goal = p_unc[sl] * m_f[sl]
        if ranges[i] is not None:
            a_next.append(
                ranged_servo_next(
                    alpha_prev[k], f_fin[sl], goal, lay.thrusters[i], slew[i], ranges[i]
                )
            )
        else:
            a_next.append(
                servo_next(alpha_prev[k], f_fin[sl], goal, lay.thrusters[i], sectors[i], slew[i])
            )
    f_out = ca.Function(
        "qp_forces", [lmb, *args], [f_fin, ca.vertcat(*a_next), tau, fault], {"cse": True}
    )

    # MX driver: each iteration is evaluated only until the step vanishes (short-circuit)
    state_m = ca.MX.sym("state", nz)
    tau_m = ca.MX.sym("tau_cmd", nt)
    mask_m = ca.MX.sym("mask", lay.n_thr)
    margs = [state_m, tau_m, mask_m]
    keep = ca.Function("qp_keep", [lmb, curved, *args], [lmb, ca.SX(1.0)])
    step_fn = ca.Function.if_else("qp_step", keep, iterate)
    lm = start(*margs)
    conv_m = ca.MX(0.0)
    for k in range(cfg.max_iter + 1):
        lm, conv_m = step_fn(conv_m, lm, float(k == cfg.max_iter), *margs)
    fm, alpha_m, tau_eff, fault_m = f_out(lm, *margs)
    tau_ach = B @ fm
    err = tau_eff - tau_ach
    return ca.Function(
        f"{lay.prefix}_alloc_qp",
        margs,
        [ca.vertcat(fm, -err, lm, alpha_m), fm, tau_ach, err, -err, alpha_m, fault_m],
        ["state", "tau_cmd", "mask"],
        ["state_next", "f", "tau_ach", "tau_err", "slack", "alpha", "fault"],
    )


class QpAllocator:
    """Python wrapper of `qp_function`; holds the warm-start state.

    Parameters
    ----------
    params : VesselParams
        Vessel layout.
    config : QpConfig, optional
        Options.
    """

    def __init__(self, params: Any, config: QpConfig | None = None) -> None:
        self.config = config or QpConfig()
        self.function = qp_function(params, self.config)
        self.ns = self.function.size1_in(0)
        self.nt = self.function.size1_in(1)
        self.n_thr = self.function.size1_in(2)
        self.nf = self.function.size1_out(1)
        self.n_az = self.function.size1_out(5)
        self._az = [
            (sl.start, servo_range(t))
            for t, sl in zip(params.thrusters, force_slices(params), strict=True)
            if t.kind == "azimuth"
        ]
        self.state = np.zeros(self.ns)

    @property
    def f(self) -> np.ndarray:
        """Last allocated force vector [N]."""
        return self.state[: self.nf].copy()

    @property
    def alpha(self) -> np.ndarray:
        """Current servo angles [rad] of the azimuths (layout order)."""
        return self.state[self.ns - self.n_az :].copy()

    def reset(self, f: np.ndarray | None = None) -> None:
        """Clear the warm start; optionally set the previous forces [N] of the rate limits
        (the servo angles then point along them, or against them where a servo range needs
        reversed thrust; 0 where an azimuth's force is zero)."""
        self.state = np.zeros(self.ns)
        if f is not None:
            f = check_shape("f", f, (self.nf,))
            self.state[: self.nf] = f
            for k, (i, rng) in enumerate(self._az):
                if np.hypot(f[i], f[i + 1]) >= ZERO_FORCE_N:
                    a = float(np.arctan2(f[i + 1], f[i]))
                    if rng is not None and not rng[0] <= a <= rng[1]:  # reversed thrust
                        a = float(np.angle(np.exp(1j * (a + np.pi))))
                    self.state[self.ns - self.n_az + k] = a

    def __call__(self, tau_cmd, mask=None) -> dict[str, np.ndarray]:
        """Allocate ``tau_cmd``; returns ``f``, ``tau_ach``, ``tau_err``, ``slack``, ``alpha``,
        ``fault``."""
        tau = check_finite("tau_cmd", check_shape("tau_cmd", tau_cmd, (self.nt,)))
        m = np.ones(self.n_thr) if mask is None else check_shape("mask", mask, (self.n_thr,))
        out = self.function(state=self.state, tau_cmd=tau, mask=m)
        res = {k: np.asarray(v, dtype=float).ravel() for k, v in out.items()}
        self.state = res.pop("state_next")
        return res
