"""Per-step azimuth angle cone: slew-rate limit and forbidden sectors as two half-planes
(CasADi SX), shared by the QP (`gnc.allocation.qp`) and the dynamic allocator
(`gnc.allocation.dynamic`).

Angles are ``atan2(Fy, Fx)`` in the body frame (from x toward starboard). Forbidden sectors
``(start, end)`` are counter-clockwise arcs; the allowed angles are split into convex pieces
of at most 180 deg (`gnc.allocation._core.allowed_pieces`: each free arc into
``ceil(width / pi)`` equal pieces). One step keeps the force ``v`` in the cone
``C = {v : angle(v) in [lo, hi]}`` (``hi - lo <= pi``, so ``C`` is the intersection of the two
half-planes ``cross(u_lo, v) >= 0`` and ``cross(v, u_hi) >= 0``, ``u = (cos, sin)``):

- the piece containing the reference angle, the nearest piece if that angle is forbidden;
  with a slew limit the reference is the servo angle ``alpha_prev`` (the allocator's model of
  the servo, carried in its state), otherwise the previous force ``F``, or ``p_ref`` (the
  allocator's unconstrained force, its goal) when ``|F| <= 1e-9 N``, or angle 0. On the
  common boundary of two pieces of one free arc (to 1e-9 rad) the piece nearer to the goal's
  angle is taken, so a force pushed onto that ray continues into the next piece;
- with a slew limit, cut to ``[alpha_prev - w, alpha_prev + w]``, ``w = min(slew dt, pi / 2)``
  (a wider arc is not convex; the half-plane is its conservative convex part), at zero force
  too. If the slew arc misses the piece (the servo points into a forbidden sector: it is
  crossing it) only ``v = 0`` is allowed.

The servo angle then moves by `servo_next`: to the angle of the new force when that force is
not zero (within the slew arc by construction; clipped to it against rounding); at zero force
toward the allowed angle nearest to the goal's, by at most ``w`` (a reversed demand would
otherwise lock the azimuth: the projection of a goal more than 90 deg from every direction of
the cone is ``v = 0``), and held when the goal is below `GOAL_FRACTION` of the thruster's
force limit (near zero demand the direction holds instead of spinning). So the servo angle
never moves more than ``slew dt`` per step and crosses a forbidden sector only at zero force.

Servo range with thrust reversal (an azimuth with ``slew_rate_rad_s`` whose
``actuator.servo_range_rad = (lo, hi)``, as the vessel's calibration maps commands): the servo
angle ``theta`` stays in ``[lo, hi]`` and the force is ``T (cos theta, sin theta)`` with a
signed thrust ``T``. One step's forces form the double cone of the servo arc
``[max(theta - w, lo), min(theta + w, hi)]`` and its reverse; the allocators keep the half
that holds the current force, or, when zero force is reachable in the step (the rate box
holds the origin), the half of the servo angle that lines up with the goal, so a reversed
demand reverses the thrust through zero instead of turning the servo by 180 deg,
`ranged_cone`. When the goal lies on the other
half (its aligned servo angle needs the other thrust sign) the force is also made to shrink
toward zero by one rate step per step (`ranged_shrink`): otherwise a servo at the end of its
range would keep pushing along the range's edge, the nearest direction to the goal, and
never pass through zero to switch.
`ranged_servo_next` moves ``theta`` like `servo_next`, inside the range.

`project_cone` projects onto ``S ∩ C`` for a convex ``S`` with a known projection (the
dynamic allocator's disc ∩ rate box); the QP adds the two half-planes to its polygon
(`cone_lines`, `gnc.allocation._halfplanes`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gnc.allocation._core import clip
from gnc.allocation._halfplanes import Line
from gnc.allocation.outputs import ZERO_FORCE_N
from gnc.errors import ArgumentError
from gnc.symbolic import wrap_turns

__all__ = [
    "GOAL_FRACTION",
    "azimuth_cone",
    "cone_lines",
    "nearest_allowed",
    "project_cone",
    "ranged_cone",
    "ranged_servo_next",
    "ranged_shrink",
    "ray_interval",
    "servo_next",
    "servo_range",
    "slew_half_width",
]

#: Angle [rad] within which a force counts as inside a piece (on its boundary ray).
_ANGLE_TOL = 1e-9
#: Fraction of ``force_max_N`` below which the goal force does not steer a servo at zero force.
GOAL_FRACTION = 1e-3


def slew_half_width(thruster: Any, dt: float) -> float | None:
    """Half-width ``min(slew dt, pi / 2)`` [rad] of the per-step angle arc, or ``None``."""
    if thruster.slew_rate_rad_s is None:
        return None
    return min(float(thruster.slew_rate_rad_s) * dt, np.pi / 2.0)


def servo_range(thruster: Any) -> tuple[float, float] | None:
    """``(lo, hi)`` [rad] of a slew-limited azimuth's servo range with thrust reversal, or
    ``None`` (continuous rotation, or no slew limit: the force angle is then free anyway).

    Raises `ArgumentError` for a range combined with forbidden sectors (not modelled)."""
    act = getattr(thruster, "actuator", None)
    rng = getattr(act, "servo_range_rad", None)
    if rng is None or thruster.slew_rate_rad_s is None:
        return None
    if thruster.forbidden_sectors_rad:
        raise ArgumentError(
            f"thruster {thruster.name}: a servo range together with forbidden sectors is not "
            "modelled by the allocators"
        )
    return float(rng[0]), float(rng[1])


def ranged_cone(
    F, goal, theta, half_width: float, rng: tuple[float, float], step: float | None = None
):
    """Per-step cone of a servo with range and thrust reversal (module docstring), in the
    `azimuth_cone` format ``(active, empty, u_lo, u_hi)``.

    ``F``: previous force [N]; ``goal``: the allocator's unconstrained force [N] (when zero
    force is reachable the half is the one of the servo angle aligned with it); ``theta``:
    servo angle [rad] in ``rng``; ``step``: half-width [N] of the step's rate box around ``F``
    (``None``: no rate limit, zero force is always reachable)."""
    u = ca.vertcat(ca.cos(theta), ca.sin(theta))
    near = ca.SX(1.0) if step is None else ca.mmax(ca.fabs(F)) <= step
    forward = ca.if_else(near, _aligned(theta, goal, rng)[1], ca.dot(F, u) >= 0.0)
    shift = ca.if_else(forward, 0.0, np.pi)
    lo = ca.fmax(theta - half_width, rng[0]) + shift
    hi = ca.fmin(theta + half_width, rng[1]) + shift
    u_lo = ca.vertcat(ca.cos(lo), ca.sin(lo))
    u_hi = ca.vertcat(ca.cos(hi), ca.sin(hi))
    return ca.SX(1.0), ca.SX(0.0), u_lo, u_hi


def _aligned(theta, goal, rng):
    """The servo angle in ``rng`` that lines up with ``goal`` (its angle, or that + pi: the
    one inside the range, else the nearer to it; a tie to the nearer to ``theta``), and
    whether that is the forward one (the goal's own angle)."""
    lo, hi = rng
    a_g = ca.atan2(goal[1], goal[0])
    a_r = wrap_turns(a_g + np.pi)

    def out(a):
        return ca.fmax(ca.fmax(lo - a, a - hi), 0.0)

    d_g, d_r = out(a_g), out(a_r)
    fwd = ca.logic_or(
        d_g < d_r, ca.logic_and(d_g == d_r, ca.fabs(a_g - theta) <= ca.fabs(a_r - theta))
    )
    return clip(ca.if_else(fwd, a_g, a_r), lo, hi), fwd


def ranged_shrink(F, goal, theta, thruster: Any, rng, step: float | None):
    """Whether the force must shrink toward zero this step: the goal (above `GOAL_FRACTION`
    of the limit) needs the other thrust sign than the current force ``F`` [N], and zero
    force is not reachable in one rate step ``step`` [N] (``None``: always reachable)."""
    if step is None:
        return ca.SX(0.0)
    u = ca.vertcat(ca.cos(theta), ca.sin(theta))
    far = ca.mmax(ca.fabs(F)) > step
    g_min = GOAL_FRACTION * float(thruster.force_max_N)
    big = ca.sumsqr(goal) >= g_min**2
    other = _aligned(theta, goal, rng)[1] != (ca.dot(F, u) >= 0.0)
    return ca.logic_and(ca.logic_and(far, big), other)


def ranged_servo_next(theta, v, goal, thruster: Any, half_width: float, rng):
    """Servo angle [rad] in ``rng`` after commanding ``v`` [N] (thrust along ``+-theta``):
    the servo angle of ``v`` (its angle, or that angle + pi when reversed) when ``v`` is not
    zero, else toward the servo angle that lines up with the goal (of the two, the one inside
    the range, or the nearer), held when the goal is below `GOAL_FRACTION` of the limit; by
    at most ``half_width``, clipped to the range."""
    lo, hi = rng
    has_v = ca.sumsqr(v) >= ZERO_FORCE_N**2
    u = ca.vertcat(ca.cos(theta), ca.sin(theta))
    a_v = ca.atan2(v[1], v[0])
    a_s = ca.if_else(ca.dot(v, u) >= 0.0, a_v, wrap_turns(a_v + np.pi))
    g_min = GOAL_FRACTION * float(thruster.force_max_N)
    target = ca.if_else(ca.sumsqr(goal) >= g_min**2, _aligned(theta, goal, rng)[0], theta)
    # above zero force the step is the short way (inside the cone); else the way inside the
    # range (the servo cannot pass through the range's gap)
    d = ca.if_else(has_v, wrap_turns(a_s - theta), target - theta)
    return clip(theta + clip(d, -half_width, half_width), lo, hi)


def _offset(a, start: float, width: float):
    """Angle ``a`` [rad] counter-clockwise from ``start``, in ``[0, 2 pi)``, and its distance
    to the arc ``[start, start + width]`` (0 inside)."""
    d = a - start - 2.0 * np.pi * ca.floor((a - start) / (2.0 * np.pi))
    return d, ca.if_else(d <= width, 0.0, ca.fmin(d - width, 2.0 * np.pi - d))


def _cross(a, b):
    return a[0] * b[1] - a[1] * b[0]


def azimuth_cone(
    F,
    p_ref,
    pieces: list[tuple[float, float]] | None,
    half_width: float | None,
    alpha=None,
):
    """Per-step cone ``[lo, hi]`` (width <= pi) of an azimuth (see the module docstring).

    Parameters
    ----------
    F : casadi.SX, shape (2,)
        Previous force [N] (body frame).
    p_ref : casadi.SX, shape (2,)
        The allocator's unconstrained force [N]: the reference when ``F`` is zero and the
        tie-break on a boundary between two pieces.
    pieces : list of (float, float) or None
        Convex pieces ``(start, width)`` [rad] of the allowed angles
        (`gnc.allocation._core.allowed_pieces`), None without forbidden sectors.
    half_width : float or None
        Half-width [rad] of the slew arc (`slew_half_width`), None without a slew limit.
    alpha : casadi.SX, optional
        Servo angle [rad] before the step: with a slew limit the arc is centred on it (at
        zero force too) instead of on the previous force's angle.

    Returns
    -------
    active, empty : casadi.SX
        ``active`` false: no cone this step (slew only, no servo angle and a zero previous
        force); ``empty``: only ``v = 0`` is allowed (the slew arc misses the chosen piece:
        the servo or the previous force points into a forbidden sector).
    u_lo, u_hi : casadi.SX, shape (2,)
        Unit vectors of ``lo`` and ``hi``.
    """
    unit = ca.DM([1.0, 0.0])
    goal = ca.if_else(ca.norm_2(p_ref) > ZERO_FORCE_N, p_ref, unit)
    a_goal = ca.atan2(goal[1], goal[0])
    if half_width is not None and alpha is not None:  # the servo angle: always a reference
        has, a = ca.SX(1.0), alpha
    else:
        has = ca.norm_2(F) > ZERO_FORCE_N
        ref = ca.if_else(has, F, goal)
        a = ca.atan2(ref[1], ref[0])
    false = ca.SX(0.0)
    if pieces is None:  # slew limit only
        lo, hi, active, empty = a - half_width, a + half_width, has, false
    else:
        # the piece containing a (to _ANGLE_TOL; on the boundary of two adjacent pieces,
        # the one nearer to the goal, so that a wide free arc is crossed without stopping),
        # else the nearest piece
        best = None
        for start, width in pieces:
            d, dist = _offset(a, start, width)
            dist_goal = _offset(a_goal, start, width)[1]
            key = ca.if_else(dist <= _ANGLE_TOL, 0.0, dist)
            cand = (key, dist_goal, d, ca.SX(start), ca.SX(width))
            if best is None:
                best = cand
            else:
                take = ca.logic_or(key < best[0], ca.logic_and(key == best[0], dist_goal < best[1]))
                best = tuple(ca.if_else(take, x, y) for x, y in zip(cand, best, strict=True))
        _, _, d, start, width = best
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


def nearest_allowed(a, pieces: list[tuple[float, float]] | None):
    """The allowed angle [rad] nearest to ``a`` (``a`` itself when it is allowed)."""
    if pieces is None:
        return a
    best, best_dist = a, ca.SX(ca.inf)
    for start, width in pieces:
        d, dist = _offset(a, start, width)
        end = ca.if_else(d - width <= 2.0 * np.pi - d, start + width, start)
        cand = ca.if_else(dist <= 0.0, a, end)
        take = dist < best_dist
        best = ca.if_else(take, cand, best)
        best_dist = ca.if_else(take, dist, best_dist)
    return best


def servo_next(alpha, v, goal, thruster: Any, pieces, half_width: float | None):
    """Servo angle [rad] after a step that commands the force ``v`` (module docstring).

    Parameters
    ----------
    alpha : casadi.SX
        Servo angle before the step [rad], in ``[-pi, pi]``.
    v : casadi.SX, shape (2,)
        The commanded force [N] of this step.
    goal : casadi.SX, shape (2,)
        The allocator's unconstrained force [N] for this azimuth (steers the servo at zero
        force).
    thruster : Thruster
        The azimuth (its ``force_max_N`` scales the goal threshold).
    pieces, half_width
        As for `azimuth_cone`.

    Returns
    -------
    casadi.SX
        The new servo angle in ``[-pi, pi]``; without a slew limit simply the angle of ``v``,
        held at zero force.
    """
    has_v = ca.sumsqr(v) >= ZERO_FORCE_N**2
    a_v = ca.atan2(v[1], v[0])
    if half_width is None:
        return ca.if_else(has_v, a_v, alpha)
    w = half_width
    g_min = GOAL_FRACTION * float(thruster.force_max_N)
    target = ca.if_else(
        ca.sumsqr(goal) >= g_min**2, nearest_allowed(ca.atan2(goal[1], goal[0]), pieces), alpha
    )
    aim = ca.if_else(has_v, a_v, target)
    new = alpha + clip(wrap_turns(aim - alpha), -w, w)  # exactly alpha when held
    return wrap_turns(new)


def cone_lines(u_lo, u_hi, active) -> list[Line]:
    """The cone's two half-planes through the origin, switched on by ``active``."""
    return [Line(u_lo[1], -u_lo[0], 0.0, active), Line(-u_hi[1], u_hi[0], 0.0, active)]


def ray_interval(u, t_max, F=None, r=None):
    """Parameter interval ``[t0, t1]`` of the ray ``t u`` (``t >= 0``, ``u`` a unit vector)
    inside ``{t <= t_max}`` (a disc of radius ``t_max``) and, when given, inside the box
    ``|v - F|_inf <= r``; empty if ``t0 > t1``."""
    t0, t1 = ca.SX(0.0), t_max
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
    counter-clockwise to ``u_hi`` (width <= pi).

    If ``v_base`` lies in ``C`` it is the answer; otherwise the nearest point of ``K`` lies on
    a boundary ray of ``C`` (were it interior to ``C``, it would locally, hence globally, be
    ``Proj_S(p)``), i.e. it is the nearer of the clips of ``p`` onto the two segments
    ``S ∩ ray`` (``intervals``: their ``[t0, t1]``, `ray_interval`). ``fallback``
    (``(v, J)``) is returned when ``K`` is empty."""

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
    ok = in_cone(v_base)
    if fallback is not None:
        none = ca.logic_and(ca.logic_not(ok), best_d == ca.inf)
        best = ca.if_else(none, fallback[0], best)
        best_J = ca.if_else(none, fallback[1], best_J)
    return ca.if_else(ok, v_base, best), ca.if_else(ok, J_base, best_J)
