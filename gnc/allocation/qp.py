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

Azimuth cone (angles from body x toward starboard, ``atan2(Fy, Fx)``). Forbidden sectors
``(start, end)`` are counter-clockwise arcs; the allowed angles are split into convex pieces
of at most 180 deg (`gnc.allocation._core.allowed_pieces`: each free arc into
``ceil(width / pi)`` equal pieces) and the step keeps the piece containing the previous angle
(the nearest piece if that angle is forbidden). The slew limit cuts it to
``[alpha_prev - w, alpha_prev + w]``, ``w = min(slew dt, pi / 2)`` (a wider arc is not convex;
the half-plane is its conservative convex part). A zero previous force (|F| <= 1e-9 N) gives
no slew constraint, and the piece is then the one containing the unconstrained
(pseudo-inverse) force's angle, else angle 0; so an azimuth moves to another piece only by
passing through zero force. If the slew arc misses the piece (previous force forbidden) the
azimuth gives ``F = 0`` for that step.

The L1 part of the slack penalty is exact (zero slack whenever the demand is feasible and
``q1`` exceeds the multipliers); the quadratic part makes the optimum unique otherwise, and
``w_j`` sets the priority (yaw before surge). ``f_prev`` (from the state) is first projected
into the limits so the problem is always feasible.

Solver. The problem is strictly convex and separable once the ``nt`` equality constraints are
dualised. For a multiplier ``lambda`` the Lagrangian minimisers are closed forms:
``f(lambda) = Proj_C(-W^-1 B^T lambda)`` (per thruster: clip, or the exact projection onto
the regular polygon through its angular sector, or onto polygon ∩ rate box, each optionally
∩ cone: `project_cone`, exact) and
``s_j(lambda) = sign(lambda_j) max(|lambda_j| - w_j q1, 0) / (w_j q2)``. The concave dual
``g(lambda)`` is piecewise quadratic: each piece fixes, per thruster, interior / clipped /
polygon edge / polygon vertex and, per DOF, the sign of the slack. Each iteration takes the
Newton direction of the current piece (Hessian ``B J W^-1 B^T + D_s``) and an exact line search
along it that walks through up to `_WALK` kinks (each kink's step length is a closed form); it
ends on the optimum's piece after finitely many steps, where the step is exact. The start is
the better of the previous multiplier (warm start, kept in the state) and the unconstrained
one ``-(B W^-1 B^T)^-1 tau``. Cone kinks are tracked exactly (`_cone_kinks`) on top of the
polygon's; with a cone or a rate-limited azimuth (polygon ∩ rate box, whose kinks are not
tracked) a backtracking over step halvings also guards the line search (rate + cone: the
limits hold, the optimum may be missed by more than 1e-6 on infeasible demands). Thrusters
without these limits build exactly the graph they built before them. Every iterate
``f(lambda)`` is a projection onto ``C``: the limits and rates hold exactly whatever the
iteration count, and the result never is NaN.

Generated code: the start, one iteration and the final projection are SX Functions (common
subexpressions eliminated); an MX driver chains ``max_iter`` iterations through a
short-circuit switch, so an iteration runs only while the previous one still moved the
multiplier (a warm-started call on an unchanged demand costs one iteration). No solver
library, no status to fail.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gnc.allocation._core import Layout, allowed_pieces, clip, project_limits
from gnc.allocation.config import QpConfig
from gnc.allocation.outputs import ZERO_FORCE_N
from gnc.errors import check_finite, check_shape

__all__ = ["QpAllocator", "polygon_normals", "qp_function", "qp_problem_data"]

#: Relative curvature floor of the Newton model (flat dual directions: saturated, no slack).
_CURV_FLOOR = 1e-9
#: Largest multiplier step (|alpha d|_inf) accepted in one iteration.
_MAX_STEP = 1e15
#: Kinks crossed by the exact line search of one Newton iteration.
_WALK = 3
#: Relative multiplier step below which the solver stops (the dual optimum is reached).
_CONVERGED = 1e-13


def polygon_normals(n: int) -> tuple[np.ndarray, float]:
    """Unit outward normals (n, 2) of the inscribed n-gon and its apothem per unit radius."""
    ang = (2.0 * np.arange(n) + 1.0) * np.pi / n
    return np.column_stack([np.cos(ang), np.sin(ang)]), float(np.cos(np.pi / n))


def qp_problem_data(params: Any, config: QpConfig) -> dict:
    """Numeric problem data shared by the CasADi build and the cvxpy oracle.

    Returns a dict with ``B``, ``w_f``, ``q1``, ``q2`` (per DOF) and ``lay`` (the `Layout`).
    """
    lay = Layout(params, config.dof, config.thrust_weight)
    prio = np.ones(lay.nt) if config.tau_priority is None else np.asarray(config.tau_priority)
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


def _in_polygon(q, n: int, apo: float, tol: float) -> ca.SX:
    c, s = _sector(q, n)
    return c * q[0] + s * q[1] <= apo + tol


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


def project_polygon_box(p, n: int, R: float, F, r):
    """Exact projection of ``p`` onto polygon ∩ box ``{|v - F|_inf <= r}`` (``F`` inside both)
    and its generalised Jacobian.

    Either one single-set projection lies in the other set, or constraints of both sets are
    active at the solution, i.e. it is an intersection of a polygon edge line with a box
    line (never parallel for the polygon's edge angles ``(2k + 1) pi / n``)."""
    tol = 1e-12 * (1.0 + R)
    apo = R * np.cos(np.pi / n)
    lo, hi = F - r, F + r
    p_box = clip(p, lo, hi)
    J_box = ca.diag(ca.logic_and(p > lo, p < hi))
    p_pol, J_pol = project_polygon(p, n, R)
    box_ok = ca.logic_and(ca.fabs(p_pol[0] - F[0]) <= r + tol, ca.fabs(p_pol[1] - F[1]) <= r + tol)
    normals, _ = polygon_normals(n)
    best, best_d = p_box, ca.inf
    for c, s in normals:
        for axis in (0, 1):
            for side in (-1.0, 1.0):
                x = F[axis] + side * r
                y = (apo - (c if axis == 0 else s) * x) / (s if axis == 0 else c)
                q = ca.vertcat(x, y) if axis == 0 else ca.vertcat(y, x)
                ok = ca.logic_and(ca.fabs(y - F[1 - axis]) <= r + tol, _in_polygon(q, n, apo, tol))
                dist = ca.sumsqr(q - p)
                take = ca.logic_and(ok, dist < best_d)
                best = ca.if_else(take, q, best)
                best_d = ca.if_else(take, dist, best_d)
    zero = ca.DM.zeros(2, 2)
    pol_box = _in_polygon(p_box, n, apo, tol)
    v = ca.if_else(pol_box, p_box, ca.if_else(box_ok, p_pol, best))
    J = ca.if_else(pol_box, J_box, ca.if_else(box_ok, J_pol, zero))
    return v, J


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _azimuth_cone(F, p_ref, pieces, half_width):
    """Per-step cone ``[lo, hi]`` (width <= pi) of an azimuth with a slew limit and/or
    forbidden sectors, from its previous force ``F`` (2).

    Returns ``(active, empty, u_lo, u_hi)``: ``active`` false means no cone this step (slew
    only and a zero previous force), ``empty`` that only ``f = 0`` is allowed (the slew arc
    misses the chosen piece: the previous force pointed into a forbidden sector). The
    reference angle is that of ``F``, or of ``p_ref`` (the unconstrained force) when ``F`` is
    zero, or 0; the piece is the allowed piece containing it (else the nearest one)."""
    has = ca.norm_2(F) > ZERO_FORCE_N
    ref = ca.if_else(has, F, ca.if_else(ca.norm_2(p_ref) > ZERO_FORCE_N, p_ref, ca.DM([1.0, 0.0])))
    a = ca.atan2(ref[1], ref[0])
    false = ca.SX(0.0)
    if pieces is None:  # slew limit only
        lo, hi, active, empty = a - half_width, a + half_width, has, false
    else:
        best = None
        for start, width in pieces:
            d = a - start - 2.0 * np.pi * ca.floor((a - start) / (2.0 * np.pi))
            dist = ca.if_else(d <= width, 0.0, ca.fmin(d - width, 2.0 * np.pi - d))
            cand = (dist, d, ca.SX(start), ca.SX(width))
            if best is None:
                best = cand
            else:
                take = dist < best[0]
                best = tuple(ca.if_else(take, x, y) for x, y in zip(cand, best, strict=True))
        _, d, start, width = best
        lo_r, hi_r, empty = ca.SX(0.0), width, false
        if half_width is not None:
            w = half_width
            l1, h1 = ca.fmax(0.0, d - w), ca.fmin(width, d + w)
            l2, h2 = ca.fmax(0.0, d - 2.0 * np.pi - w), ca.fmin(width, d - 2.0 * np.pi + w)
            ok1 = l1 <= h1
            lo_r = ca.if_else(has, ca.if_else(ok1, l1, l2), 0.0)
            hi_r = ca.if_else(has, ca.if_else(ok1, h1, h2), width)
            empty = ca.logic_and(has, ca.logic_not(ca.logic_or(ok1, l2 <= h2)))
        lo, hi, active = start + lo_r, start + hi_r, ca.SX(1.0)
    u_lo = ca.vertcat(ca.cos(lo), ca.sin(lo))
    u_hi = ca.vertcat(ca.cos(hi), ca.sin(hi))
    return active, empty, u_lo, u_hi


def _ray_interval(u, n: int, R: float, F=None, r=None):
    """Parameter interval ``[t0, t1]`` of the ray ``t u`` (``t >= 0``) inside the n-gon of
    circumradius ``R`` (and inside the box ``|v - F|_inf <= r`` when given)."""
    c, s = _sector(u, n)
    t0, t1 = ca.SX(0.0), R * np.cos(np.pi / n) / (c * u[0] + s * u[1])
    if F is not None:
        for k in range(2):
            uk = u[k]
            safe = ca.if_else(uk == 0, 1.0, uk)
            ta, tb = (F[k] - r) / safe, (F[k] + r) / safe
            inside = ca.fabs(F[k]) <= r
            t0 = ca.if_else(uk == 0, ca.if_else(inside, t0, ca.inf), ca.fmax(t0, ca.fmin(ta, tb)))
            t1 = ca.if_else(uk == 0, ca.if_else(inside, t1, -ca.inf), ca.fmin(t1, ca.fmax(ta, tb)))
    return t0, t1


def project_cone(p, v_base, J_base, u_lo, u_hi, intervals, fallback=None):
    """Exact projection of ``p`` onto ``K = S ∩ C`` and its generalised Jacobian, where ``S``
    is convex with projection ``(v_base, J_base)`` of ``p`` and ``C`` the cone from ``u_lo``
    counter-clockwise to ``u_hi`` (width <= pi). If ``v_base`` lies in ``C`` it is the answer;
    otherwise the nearest point of ``K`` lies on a boundary ray of ``C`` (were it interior to
    ``C``, it would locally, hence globally, be ``Proj_S(p)``), i.e. it is the nearer of the
    clips of ``p`` onto the two segments ``S ∩ ray`` (``intervals``: their ``[t0, t1]``).
    ``fallback`` (``(v, J)``) is returned when ``K`` is empty."""

    def in_cone(q):
        return ca.logic_and(_cross(u_lo, q) >= 0.0, _cross(q, u_hi) >= 0.0)

    best, best_J, best_d = v_base, J_base, ca.inf
    for u, (t0, t1) in zip((u_lo, u_hi), intervals, strict=True):
        tp = ca.dot(p, u)
        q = clip(tp, t0, t1) * u
        Jq = ca.if_else(ca.logic_and(tp > t0, tp < t1), u @ u.T, ca.DM.zeros(2, 2))
        dist = ca.sumsqr(q - p)
        take = ca.logic_and(t0 <= t1, dist < best_d)
        best = ca.if_else(take, q, best)
        best_J = ca.if_else(take, Jq, best_J)
        best_d = ca.if_else(take, dist, best_d)
    if fallback is not None:
        none = best_d == ca.inf
        best = ca.if_else(none, fallback[0], best)
        best_J = ca.if_else(none, fallback[1], best_J)
    ok = in_cone(v_base)
    return ca.if_else(ok, v_base, best), ca.if_else(ok, J_base, best_J)


def _ratio(num, den):
    """Step ``alpha >= 0`` at which ``num + alpha den`` (``num <= 0``) reaches 0 (inf if never)."""
    return ca.if_else(den > 0, ca.fmax(-num, 0.0) / ca.if_else(den > 0, den, 1.0), ca.inf)


def _crossing(h0, h1):
    """Step ``alpha > 0`` at which ``h0 + alpha h1`` changes sign (inf if never or ``h0 = 0``)."""
    return ca.if_else(h0 < 0, _ratio(h0, h1), ca.if_else(h0 > 0, _ratio(-h0, -h1), ca.inf))


def _cone_kinks(p, dp, v, J, u_lo, u_hi, rays):
    """Step along ``dp`` to the first kink of `project_cone` that is not one of the base
    projection's own: ``v`` (base projection, Jacobian ``J``) crossing a cone ray, or the clip
    of ``p`` onto a ray segment ``[t0, t1]`` (``rays``) changing (spurious kinks only shorten
    the walk). The switch between the two segments needs no kink of its own: the projection is
    continuous, so it happens only through their common point, the origin (a clip kink)."""
    dv = J @ dp
    a = ca.fmin(
        _crossing(_cross(u_lo, v), _cross(u_lo, dv)), _crossing(_cross(v, u_hi), _cross(dv, u_hi))
    )
    for u, (t0, t1) in zip((u_lo, u_hi), rays, strict=True):
        tp, dtp = ca.dot(p, u), ca.dot(dp, u)
        a = ca.fmin(a, ca.fmin(_crossing(tp - t0, dtp), _crossing(tp - t1, dtp)))
    return a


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
    a_int = ca.mmin(_ratio(N @ p - apo, N @ dp))
    # edge strip: back inside, or past an end of the edge
    a_edge = ca.fmin(_ratio(apo - a, -da), ca.fmin(_ratio(b - half, db), _ratio(-half - b, -db)))
    # vertex cone at the end b = sg * half: leaves across one of its two normal rays
    sg = ca.if_else(b >= 0, 1.0, -1.0)
    v = apo * nrm + sg * half * t
    phi2 = ca.atan2(s, c) + sg * (2.0 * np.pi / n)
    t2 = ca.vertcat(-ca.sin(phi2), ca.cos(phi2))
    d1, d2 = -sg * t, sg * t2
    u = p - v
    a_vert = ca.fmin(_ratio(ca.dot(u, d1), ca.dot(dp, d1)), _ratio(ca.dot(u, d2), ca.dot(dp, d2)))
    inside = a <= apo
    on_edge = ca.fabs(b) < half
    q_edge = apo * nrm + b * t
    q = ca.if_else(inside, p, ca.if_else(on_edge, q_edge, v))
    J = ca.if_else(inside, ca.DM.eye(2), ca.if_else(on_edge, t @ t.T, ca.DM.zeros(2, 2)))
    alpha = ca.if_else(inside, a_int, ca.if_else(on_edge, a_edge, a_vert))
    return q, J, alpha


def _interval_piece(p, dp, lo, hi):
    """Clip of a scalar onto ``[lo, hi]``, its derivative and the step to the next kink."""
    inside = ca.logic_and(p > lo, p < hi)
    a_in = ca.fmin(_ratio(p - hi, dp), _ratio(lo - p, -dp))
    a_out = ca.if_else(p >= hi, _ratio(hi - p, -dp), _ratio(p - lo, dp))
    return clip(p, lo, hi), inside, ca.if_else(inside, a_in, a_out)


def qp_function(params: Any, config: QpConfig | None = None) -> ca.Function:
    """Build ``<prefix>_alloc_qp``.

    Ports: ``(state[nz], tau_cmd[nt], mask[n_thr]) -> (state_next[nz], f[nf], tau_ach[nt],
    tau_err[nt], slack[nt])`` with ``state = [f (nf); s (nt); lambda (nt)]`` (``nz = nf + 2
    nt``), the last solution: ``f`` are the previous forces of the rate limits, ``lambda`` the
    multiplier of ``B f - s = tau`` (the warm start). Zeros are a valid initial state.
    """
    cfg = config or QpConfig()
    data = qp_problem_data(params, cfg)
    lay: Layout = data["lay"]
    nf, nt, n_poly = lay.nf, lay.nt, cfg.n_polygon
    nz = nf + 2 * nt
    normals, apothem = polygon_normals(n_poly)
    q1, q2, w_f = data["q1"], data["q2"], data["w_f"]
    B = ca.DM(data["B"])
    Winv = ca.DM(1.0 / w_f)
    BWB = data["B"] @ np.diag(1.0 / w_f) @ data["B"].T
    floor = _CURV_FLOOR * float(np.trace(BWB)) * ca.DM.eye(nt)

    state = ca.SX.sym("state", nz)
    tau = ca.SX.sym("tau_cmd", nt)
    mask = ca.SX.sym("mask", lay.n_thr)
    m_t = clip(mask, 0.0, 1.0) > 0.5
    m_f = lay.expand(m_t)
    f_prev = project_limits(lay, state[:nf], m_f, shrink=apothem)
    lam_prev = state[nf + nt :]
    rated = [cfg.rate_limits and t.rate_limit_N_s is not None for t in lay.thrusters]
    # slew limit (half-width of the per-step angle arc, capped at pi / 2: a half-plane) and
    # the convex pieces of the allowed angles, per azimuth; None where not modelled
    slew = [
        min(t.slew_rate_rad_s * cfg.dt, np.pi / 2.0) if t.slew_rate_rad_s is not None else None
        for t in lay.thrusters
    ]
    sectors = [allowed_pieces(t.forbidden_sectors_rad) for t in lay.thrusters]
    coned = [w is not None or sp is not None for w, sp in zip(slew, sectors, strict=True)]
    rated_az = any(r and t.kind == "azimuth" for r, t in zip(rated, lay.thrusters, strict=True))
    backtrack = rated_az or any(coned)
    cones: dict[int, tuple] = {}  # filled below, once the unconstrained multiplier exists

    def pieces(lmb, dl):
        """f(lambda), its Jacobian J (block diagonal), the step along dl to the next kink."""
        p, dp = -Winv * (B.T @ lmb), -Winv * (B.T @ dl)
        fs, Js, alpha = [], [], ca.SX(ca.inf)
        for i, (t, sl) in enumerate(zip(lay.thrusters, lay.slices, strict=True)):
            pi, di, F = p[sl], dp[sl], f_prev[sl]
            r = t.rate_limit_N_s * cfg.dt if rated[i] else None
            if t.kind == "azimuth" and rated[i]:
                # a rate box inside the polygon is the whole set (exact kinks); otherwise the
                # exact projection onto polygon ∩ box, whose kinks the backtracking handles
                apo = t.force_max_N * apothem
                corners = [ca.vertcat(F[0] + a * r, F[1] + b * r) for a in (-1, 1) for b in (-1, 1)]
                box_in = ca.logic_and(
                    ca.logic_and(*[_in_polygon(q, n_poly, apo, 0.0) for q in corners[:2]]),
                    ca.logic_and(*[_in_polygon(q, n_poly, apo, 0.0) for q in corners[2:]]),
                )
                vb, jb, ab = zip(
                    *[_interval_piece(pi[k], di[k], F[k] - r, F[k] + r) for k in range(2)],
                    strict=True,
                )
                vp, Jp = project_polygon_box(pi, n_poly, t.force_max_N, F, r)
                vi = ca.if_else(box_in, ca.vertcat(*vb), vp)
                Ji = ca.if_else(box_in, ca.diag(ca.vertcat(*jb)), Jp)
                ai = ca.if_else(box_in, ca.fmin(ab[0], ab[1]), ca.inf)
                if coned[i]:
                    active, empty, u_lo, u_hi = cones[i]
                    R = t.force_max_N
                    v0, J0 = project_polygon(pi, n_poly, R)
                    open_rays = [_ray_interval(u, n_poly, R) for u in (u_lo, u_hi)]
                    vf, Jf = project_cone(pi, v0, J0, u_lo, u_hi, open_rays)
                    rays = [_ray_interval(u, n_poly, R, F, r) for u in (u_lo, u_hi)]
                    vc, Jc = project_cone(pi, vi, Ji, u_lo, u_hi, rays, (vf, Jf))
                    a_c = ca.fmin(ai, _cone_kinks(pi, di, vi, Ji, u_lo, u_hi, rays))
                    vi = ca.if_else(empty, ca.DM.zeros(2), ca.if_else(active, vc, vi))
                    Ji = ca.if_else(ca.logic_or(empty, active), ca.if_else(empty, 0.0, Jc), Ji)
                    ai = ca.if_else(empty, ca.inf, ca.if_else(active, a_c, ai))
            elif t.kind == "azimuth":
                vi, Ji, ai = _polygon_piece(pi, di, n_poly, t.force_max_N, normals)
                if coned[i]:
                    active, empty, u_lo, u_hi = cones[i]
                    rays = [_ray_interval(u, n_poly, t.force_max_N) for u in (u_lo, u_hi)]
                    vc, Jc = project_cone(pi, vi, Ji, u_lo, u_hi, rays)
                    a_c = _cone_kinks(pi, di, vi, Ji, u_lo, u_hi, rays)
                    vi = ca.if_else(empty, ca.DM.zeros(2), ca.if_else(active, vc, vi))
                    Ji = ca.if_else(ca.logic_or(empty, active), ca.if_else(empty, 0.0, Jc), Ji)
                    ai = ca.if_else(empty, ca.inf, ca.if_else(active, ca.fmin(ai, a_c), ai))
            else:
                lo = t.force_min_N if t.kind == "fixed" else -t.force_max_N
                hi = t.force_max_N
                vs, js, ai = [], [], ca.SX(ca.inf)
                for k in range(t.n_forces):
                    lk, hk = (ca.fmax(lo, F[k] - r), ca.fmin(hi, F[k] + r)) if r else (lo, hi)
                    v, j, a = _interval_piece(pi[k], di[k], lk, hk)
                    vs, js, ai = [*vs, v], [*js, j], ca.fmin(ai, a)
                vi, Ji = ca.vertcat(*vs), ca.diag(ca.vertcat(*js))
            fs.append(ca.if_else(m_t[i], vi, 0.0))
            Js.append(ca.if_else(m_t[i], Ji, 0.0))
            alpha = ca.fmin(alpha, ca.if_else(m_t[i], ai, ca.inf))
        # slack: s_j = sign(l) max(|l| - q1, 0) / q2, kinks at |l_j| = q1_j
        for j in range(nt):
            lj, dj = lmb[j], dl[j]
            a_pos = ca.if_else(lj > 0, _ratio(q1[j] - lj, -dj), _ratio(lj + q1[j], dj))
            a_dead = ca.fmin(_ratio(lj - q1[j], dj), _ratio(-q1[j] - lj, -dj))
            alpha = ca.fmin(alpha, ca.if_else(ca.fabs(lj) > q1[j], a_pos, a_dead))
        return ca.vertcat(*fs), ca.diagcat(*Js), alpha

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
    for i, sl in enumerate(lay.slices):
        if coned[i]:
            cones[i] = _azimuth_cone(f_prev[sl], p_unc[sl], sectors[i], slew[i])
    zero = ca.DM.zeros(nt)
    v_warm = dual(lam_prev, pieces(lam_prev, zero)[0])[0]
    v_unc = dual(lam_unc, pieces(lam_unc, zero)[0])[0]
    lmb0 = ca.if_else(v_warm > v_unc, lam_prev, lam_unc)
    args = [state, tau, mask]
    start = ca.Function("qp_start", args, [lmb0], {"cse": True})

    lmb = ca.SX.sym("lambda", nt)
    f, J, _ = pieces(lmb, zero)
    val, grad, D = dual(lmb, f)
    C = B @ J @ ca.diag(Winv) @ B.T + D
    d = ca.solve(C + floor, grad)
    d_inf = ca.mmax(ca.fabs(d))
    # exact line search along d through up to _WALK kinks of the piecewise quadratic dual
    acc, done = ca.SX(0.0), d_inf <= 0
    for _ in range(_WALK):
        lt = lmb + acc * d
        ft, Jt, a_kink = pieces(lt, d)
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
    if backtrack:  # polygon ∩ rate box: its kinks are not tracked, keep the best of halvings
        best_l, best_v = lmb, val
        for k in range(10):
            lt = lmb + (0.5**k) * alpha * d
            vt = dual(lt, pieces(lt, zero)[0])[0]
            take = ca.logic_and(vt > best_v, best_v == val)
            best_l = ca.if_else(take, lt, best_l)
            best_v = ca.if_else(take, vt, best_v)
        lmb_next = best_l
    else:
        lmb_next = lmb + alpha * d
    step = ca.mmax(ca.fabs(lmb_next - lmb))
    conv = step <= _CONVERGED * (1.0 + ca.mmax(ca.fabs(lmb)))
    iterate = ca.Function("qp_iter", [lmb, *args], [lmb_next, conv], {"cse": True})
    f_out = ca.Function("qp_forces", [lmb, *args], [f], {"cse": True})

    # MX driver: each iteration is evaluated only until the step vanishes (short-circuit)
    state_m = ca.MX.sym("state", nz)
    tau_m = ca.MX.sym("tau_cmd", nt)
    mask_m = ca.MX.sym("mask", lay.n_thr)
    margs = [state_m, tau_m, mask_m]
    keep = ca.Function("qp_keep", [lmb, *args], [lmb, ca.SX(1.0)])
    step_fn = ca.Function.if_else("qp_step", keep, iterate)
    lm = start(*margs)
    conv_m = ca.MX(0.0)
    for _ in range(cfg.max_iter):
        lm, conv_m = step_fn(conv_m, lm, *margs)
    fm = f_out(lm, *margs)
    tau_ach = B @ fm
    err = tau_m - tau_ach
    return ca.Function(
        f"{lay.prefix}_alloc_qp",
        margs,
        [ca.vertcat(fm, -err, lm), fm, tau_ach, err, -err],
        ["state", "tau_cmd", "mask"],
        ["state_next", "f", "tau_ach", "tau_err", "slack"],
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
        self.state = np.zeros(self.ns)

    @property
    def f(self) -> np.ndarray:
        """Last allocated force vector [N]."""
        return self.state[: self.nf].copy()

    def reset(self, f: np.ndarray | None = None) -> None:
        """Clear the warm start; optionally set the previous forces [N] of the rate limits."""
        self.state = np.zeros(self.ns)
        if f is not None:
            self.state[: self.nf] = check_shape("f", f, (self.nf,))

    def __call__(self, tau_cmd, mask=None) -> dict[str, np.ndarray]:
        """Allocate ``tau_cmd``; returns ``f``, ``tau_ach``, ``tau_err``, ``slack``."""
        tau = check_finite("tau_cmd", check_shape("tau_cmd", tau_cmd, (self.nt,)))
        m = np.ones(self.n_thr) if mask is None else check_shape("mask", mask, (self.n_thr,))
        out = self.function(state=self.state, tau_cmd=tau, mask=m)
        res = {k: np.asarray(v, dtype=float).ravel() for k, v in out.items()}
        self.state = res.pop("state_next")
        return res
