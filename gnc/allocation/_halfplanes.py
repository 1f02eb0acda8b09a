"""Exact projection onto a convex polygon given by half-planes (CasADi SX), with its generalised
Jacobian and the step along a direction to its next kink.

The polygon is ``K = {v in R^2 : a_j^T v <= b_j}`` over the lines `Line` ``(a_j, b_j, on_j)``
(unit outward normals ``a_j``; entries are floats or SX scalars; ``on_j`` false drops the
line). Each line ``k`` meets ``K`` in the segment ``v = b_k a_k + s t_k``, ``t_k = (-a_k1,
a_k0)``, ``s in [lo_k, hi_k]`` (ratio tests against the other lines; empty if ``lo_k > hi_k``).
For ``p`` outside ``K`` the projection is the nearest point of the boundary of ``K``, the
union of these segments, hence the nearest of the clips of ``p`` onto them; for ``p`` inside
it is ``p``. The generalised Jacobian is ``I`` (interior), ``t t^T`` (relative interior of an
edge) or ``0`` (vertex).

Kinks of ``v(p + alpha dp)`` (where ``v`` changes its linear piece), from the piece of ``p``:

- interior: the first line crossed (``K`` is left through its boundary, on a line);
- edge ``k``: ``p`` back across line ``k``, or ``s`` past ``lo_k`` / ``hi_k``;
- vertex ``q``: ``p - q`` leaves the normal cone ``cone{a_j : j active at q}``, whose
  boundary rays lie on the lines through ``q`` along the active ``a_j`` (every active line is
  tested: the inner ones only add spurious kinks, which shorten a line-search walk but never
  make it miss a kink).

A ``p`` exactly on the boundary between two pieces belongs to the one that ``p + alpha dp``
enters (lexicographic tests), so its next kink lies ahead even when the walk's step past the
last kink is lost in rounding.

The kink steps are exact closed forms, so a line search along ``dp`` can walk from piece to
piece of the piecewise quadratic dual it serves (`gnc.allocation.qp`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import casadi as ca
import numpy as np

from gnc.allocation._core import clip

__all__ = ["Line", "box_lines", "crossing", "polygon_lines", "project_halfplanes", "ratio"]

#: |a_j^T t_k| below which two lines are treated as parallel.
_PARALLEL = 1e-12


class Line(NamedTuple):
    """Half-plane ``a0 v0 + a1 v1 <= b`` (unit normal ``(a0, a1)``), used when ``on``."""

    a0: Any
    a1: Any
    b: Any
    on: Any = True


def ratio(num, den):
    """Step ``alpha >= 0`` at which ``num + alpha den`` (``num <= 0``) reaches 0 (inf if never)."""
    return ca.if_else(den > 0, ca.fmax(-num, 0.0) / ca.if_else(den > 0, den, 1.0), ca.inf)


def crossing(h0, h1):
    """Step ``alpha > 0`` at which ``h0 + alpha h1`` changes sign (inf if never or ``h0 = 0``)."""
    return ca.if_else(h0 < 0, ratio(h0, h1), ca.if_else(h0 > 0, ratio(-h0, -h1), ca.inf))


def polygon_lines(n: int, R: float) -> list[Line]:
    """The ``n`` edge lines of the regular n-gon of circumradius ``R`` [N] with vertices at
    angles ``2 pi k / n`` (outward normals at ``(2 k + 1) pi / n``)."""
    ang = (2.0 * np.arange(n) + 1.0) * np.pi / n
    apo = float(R * np.cos(np.pi / n))
    return [Line(float(np.cos(a)), float(np.sin(a)), apo) for a in ang]


def box_lines(F, r) -> list[Line]:
    """The four lines of the box ``|v - F|_inf <= r`` (``F`` (2), ``r`` [N])."""
    return [
        Line(1.0, 0.0, F[0] + r),
        Line(-1.0, 0.0, r - F[0]),
        Line(0.0, 1.0, F[1] + r),
        Line(0.0, -1.0, r - F[1]),
    ]


def _num(x) -> bool:
    return isinstance(x, (int, float))


def _and(x, y):
    if x is True:
        return y
    if y is True:
        return x
    return ca.logic_and(x, y)


def _fmin(x, y):
    return min(x, y) if _num(x) and _num(y) else ca.fmin(x, y)


def _fmax(x, y):
    return max(x, y) if _num(x) and _num(y) else ca.fmax(x, y)


def _ahead(x, dx):
    """``x > 0`` along the path ``x + alpha dx``, ``alpha -> 0+``: ties on a boundary go to
    the piece the path enters, whose kinks then lie ahead."""
    return ca.logic_or(x > 0, ca.logic_and(x == 0, dx > 0))


def _when(on, x, default):
    return x if on is True else ca.if_else(on, x, default)


def _segment(k: int, lines: list[Line], tol: float):
    """``(lo, hi, ok)``: ``v = b_k a_k + s t_k`` lies in ``K`` iff ``ok`` and ``lo <= s <= hi``."""
    ak0, ak1, bk, _ = lines[k]
    t0, t1 = -ak1, ak0
    lo, hi, ok = -np.inf, np.inf, True
    for j, (a0, a1, b, on) in enumerate(lines):
        if j == k:
            continue
        c = a0 * t0 + a1 * t1
        e = b - bk * (a0 * ak0 + a1 * ak1)
        if _num(c):
            if abs(c) <= _PARALLEL:  # parallel: the whole line is in or out
                cond = e >= -tol
                if not (_num(e) and cond):
                    ok = _and(ok, cond if on is True else ca.logic_or(ca.logic_not(on), cond))
            elif c > 0:
                hi = _fmin(hi, _when(on, e / c, np.inf))
            else:
                lo = _fmax(lo, _when(on, e / c, -np.inf))
        else:
            par = ca.fabs(c) <= _PARALLEL
            bound = e / ca.if_else(par, 1.0, c)
            hi = ca.fmin(hi, ca.if_else(_and(on, c > _PARALLEL), bound, np.inf))
            lo = ca.fmax(lo, ca.if_else(_and(on, c < -_PARALLEL), bound, -np.inf))
            ok = _and(ok, ca.logic_or(ca.logic_not(_and(on, par)), e >= -tol))
    return lo, hi, ok


def project_halfplanes(p, dp, lines: list[Line], tol: float, near_rel: float = 1e-7):
    """Exact projection onto the convex polygon ``K`` of ``lines``, with its kinks.

    Parameters
    ----------
    p, dp : casadi.SX, shape (2,)
        Point [N] and direction [N] of the path ``p + alpha dp``.
    lines : list of Line
        The half-planes of ``K`` (body-frame force plane).
    tol : float
        Activity tolerance [N] of a vertex's lines and of parallel lines.
    near_rel : float
        Relative distance to a piece's boundary within which ``J_newton`` takes the richer
        neighbouring piece's Jacobian.

    Returns
    -------
    v : casadi.SX, shape (2,)
        ``Proj_K(p)`` [N] (meaningless if ``nonempty`` is false).
    J : casadi.SX, shape (2, 2)
        Its generalised Jacobian on the piece that ``p + alpha dp`` enters.
    alpha : casadi.SX
        Step ``>= 0`` along ``dp`` to the next kink (inf if none).
    nonempty : casadi.SX
        Whether ``K`` is non-empty.
    J_newton : casadi.SX, shape (2, 2)
        ``J``, or the Jacobian of the richer neighbouring piece (an edge's ``I``, a vertex's
        edge ``t t^T``) when ``p`` lies within ``near_rel (1 + |p - v|)`` of its boundary:
        the Newton model of `gnc.allocation.qp` next to a kink.
    """
    inside, a_in = True, ca.SX(ca.inf)
    for a0, a1, b, on in lines:
        g, dg = a0 * p[0] + a1 * p[1] - b, a0 * dp[0] + a1 * dp[1]
        g_in = ca.logic_not(_ahead(g, dg))
        inside = _and(inside, g_in if on is True else ca.logic_or(ca.logic_not(on), g_in))
        a_in = ca.fmin(a_in, _when(on, ratio(g, dg), np.inf))
    # edge: p in the strip beyond an edge (the strips are disjoint; a local, well-conditioned
    # test, unlike comparing distances of a far p); vertex: the nearest segment clip
    edge = vert = None
    for k, (a0, a1, b, on) in enumerate(lines):
        lo, hi, ok = _segment(k, lines, tol)
        valid = _and(_and(on, ok), lo <= hi)
        if valid is False:
            continue
        s = -a1 * p[0] + a0 * p[1]
        sc = clip(s, lo, hi)
        q0, q1 = b * a0 - sc * a1, b * a1 + sc * a0
        dist = ca.if_else(valid, (p[0] - q0) ** 2 + (p[1] - q1) ** 2, np.inf)
        ds, da = -a1 * dp[0] + a0 * dp[1], a0 * dp[0] + a1 * dp[1]
        beyond = _ahead(a0 * p[0] + a1 * p[1] - b, da)
        within = ca.logic_and(_ahead(s - lo, ds), _ahead(hi - s, -ds))
        strip = _and(valid, ca.logic_and(beyond, within))
        e_cand = [strip, a0, a1, b, s, lo, hi]
        v_cand = [dist, q0, q1]
        if edge is None:
            edge, vert = [ca.SX(x) for x in e_cand], [ca.SX(x) for x in v_cand]
        else:
            edge = [ca.if_else(strip, x, y) for x, y in zip(e_cand, edge, strict=True)]
            take = dist < vert[0]
            vert = [ca.if_else(take, x, y) for x, y in zip(v_cand, vert, strict=True)]
    on_edge, a0, a1, b, s, lo, hi = edge
    dist, q0, q1 = vert
    nonempty = dist < np.inf
    t = ca.vertcat(-a1, a0)
    # edge: back across its line, or past an end of the segment
    ds = ca.dot(t, dp)
    da = a0 * dp[0] + a1 * dp[1]
    a_back = ratio(b - a0 * p[0] - a1 * p[1], -da)
    a_edge = ca.fmin(a_back, ca.fmin(ratio(s - hi, ds), ratio(lo - s, -ds)))
    # vertex q: p - q crossing a line through q along an active normal
    # (near_k: p within near of the strip of the active line k; J_near its edge Jacobian)
    a_vert = ca.SX(ca.inf)
    near = near_rel * (1.0 + ca.sqrt((p[0] - q0) ** 2 + (p[1] - q1) ** 2))
    J_near, is_near = ca.DM.zeros(2, 2), ca.SX(0.0)
    for c0, c1, cb, con in lines:
        active = _and(con, ca.fabs(c0 * q0 + c1 * q1 - cb) <= tol)
        h0 = c0 * (p[1] - q1) - c1 * (p[0] - q0)
        h1 = c0 * dp[1] - c1 * dp[0]
        a_j = crossing(h0, h1)
        a_vert = ca.fmin(a_vert, ca.if_else(active, a_j, np.inf))
        tj = ca.vertcat(-c1, c0)
        take = ca.logic_and(ca.logic_not(is_near), ca.logic_and(active, ca.fabs(h0) <= near))
        J_near = ca.if_else(take, tj @ tj.T, J_near)
        is_near = ca.logic_or(is_near, take)
    inside = ca.SX(inside) if inside is True else inside
    q_edge = ca.vertcat(b * a0 + s * t[0], b * a1 + s * t[1])
    v = ca.if_else(inside, p, ca.if_else(on_edge, q_edge, ca.vertcat(q0, q1)))
    zero = ca.DM.zeros(2, 2)
    J = ca.if_else(inside, ca.DM.eye(2), ca.if_else(on_edge, t @ t.T, zero))
    alpha = ca.if_else(inside, a_in, ca.if_else(on_edge, a_edge, a_vert))
    # the Jacobian of the richer neighbouring piece within near: an edge's I if p is that
    # close to K, a vertex's edge Jacobian if p is that close to the edge's strip
    back = ca.logic_and(on_edge, b - a0 * p[0] - a1 * p[1] >= -near)
    J_rich = ca.if_else(
        ca.logic_or(inside, back),
        ca.DM.eye(2),
        ca.if_else(on_edge, t @ t.T, ca.if_else(is_near, J_near, zero)),
    )
    return v, J, alpha, nonempty, J_rich
