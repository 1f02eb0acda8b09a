"""Symbolic building blocks shared by the allocators (CasADi SX), and the numeric convex
split of an azimuth's allowed angles (`allowed_pieces`)."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gnc.allocation.layout import configuration_matrix, force_slices
from gnc.errors import ArgumentError

__all__ = [
    "DEMAND_FACTOR",
    "Layout",
    "allowed_pieces",
    "box_disc_geometry",
    "clamp_limits",
    "clip",
    "masked_pinv",
    "project_box_disc",
    "project_limits",
    "sane",
    "sane_mask",
]

_TWO_PI = 2.0 * np.pi

#: A generalised-force demand beyond ``DEMAND_FACTOR`` times what the thrusters can give
#: (per DOF, `Layout.tau_reach`) is absurd: the compiled allocators clip it to that bound.
DEMAND_FACTOR = 1e3


def allowed_pieces(sectors: tuple[tuple[float, float], ...]) -> list[tuple[float, float]] | None:
    """Convex pieces ``(start, width)`` [rad] of the angles outside the forbidden sectors.

    A sector ``(start, end)`` [rad] (angle from body x toward starboard) is the arc swept
    counter-clockwise (increasing angle) from ``start`` to ``end``; the allowed arcs are the
    complement on the circle, each split into ``ceil(width / pi)`` equal pieces of at most
    ``pi`` (each piece is then a convex cone: two half-planes through the origin).
    Returns ``None`` without sectors; raises `ArgumentError` if the sectors cover every angle.
    """
    if not sectors:
        return None
    arcs = []  # forbidden arcs as [a, b] within [0, 2 pi], split at 0
    for start, end in sectors:
        width = end - start
        if not 0.0 < width <= _TWO_PI:
            width = float(np.mod(width, _TWO_PI))
        a = float(np.mod(start, _TWO_PI))
        if a + width > _TWO_PI:
            arcs += [(a, _TWO_PI), (0.0, a + width - _TWO_PI)]
        else:
            arcs.append((a, a + width))
    arcs.sort()
    free, cur = [], 0.0
    for a, b in arcs:
        if a > cur:
            free.append((cur, a))
        cur = max(cur, b)
    if cur < _TWO_PI:
        free.append((cur, _TWO_PI))
    if not free:
        raise ArgumentError(f"forbidden sectors {sectors!r} cover every azimuth angle")
    if len(free) > 1 and free[0][0] == 0.0 and free[-1][1] == _TWO_PI:  # join across 0
        free = [(free[-1][0], free[0][1] + _TWO_PI), *free[1:-1]]
    pieces = []
    for a, b in free:
        k = max(1, int(np.ceil((b - a) / np.pi - 1e-12)))
        w = (b - a) / k
        pieces += [(a + j * w, w) for j in range(k)]
    return pieces


def clip(x, lo, hi):
    """Element-wise ``min(max(x, lo), hi)``."""
    return ca.fmin(ca.fmax(x, lo), hi)


def sane(x, bound, default=0.0):
    """Element-wise ``x`` where ``|x| <= bound``, else ``default`` (NaN and inf included:
    the comparison is false for them), and whether every entry passed.

    ``bound`` is a float or a vector like ``x``; ``default`` a float or a vector like ``x``.
    """
    ok = ca.fabs(x) <= bound
    return ca.if_else(ok, x, default), ca.mmin(ok)


def sane_mask(mask):
    """A health mask clipped to ``[0, 1]``, a non-finite entry read as 0 (failed: an unknown
    thruster is not commanded), and whether every entry was finite."""
    ok = ca.fabs(mask) < ca.inf
    return ca.if_else(ok, clip(mask, 0.0, 1.0), 0.0), ca.mmin(ok)


def box_disc_geometry(F, r, rad):
    """The part of `project_box_disc` that does not depend on the projected point: ``[rad,
    rad^2 (1 + tol), 8 x (edge candidate (2), its feasibility)]`` (26,), for the box
    ``|v - F|_inf <= r`` and the disc ``|v| <= rad`` (computed once per step, used by every
    projection of the step)."""
    tol = 1e-12
    rows = [rad, rad**2 * (1.0 + tol) + 1e-300]
    for axis in (0, 1):
        other = 1 - axis
        for side in (-1.0, 1.0):
            edge = F[axis] + side * r
            disc = rad**2 - edge**2
            root = ca.sqrt(ca.fmax(disc, 0.0))
            for sgn in (-1.0, 1.0):
                q = [None, None]
                q[axis] = edge
                q[other] = sgn * root
                ok = ca.logic_and(disc >= 0.0, ca.fabs(q[other] - F[other]) <= r * (1.0 + tol))
                rows += [q[0], q[1], ok]
    return ca.vertcat(*rows)


def project_box_disc(p, F, r, geometry):
    """Exact projection of ``p`` (2) onto ``{|v - F|_inf <= r} ∩ {|v| <= rad}`` and its
    generalised Jacobian (2, 2); ``F`` must lie in both sets. ``geometry``: the sets'
    `box_disc_geometry` (it holds ``rad``)."""
    tol = 1e-12
    rad, rad2_tol = geometry[0], geometry[1]

    def in_disc(q):
        return ca.sumsqr(q) <= rad2_tol

    def in_box(q):
        return ca.logic_and(
            ca.fabs(q[0] - F[0]) <= r * (1.0 + tol), ca.fabs(q[1] - F[1]) <= r * (1.0 + tol)
        )

    lo, hi = F - r, F + r
    p_box = clip(p, lo, hi)
    J_box = ca.diag(ca.logic_and(p > lo, p < hi))
    n_p = ca.sqrt(ca.sumsqr(p))
    n = p / (n_p + 1e-300)
    p_disc = ca.if_else(n_p > rad, rad * n, p)
    J_disc = ca.if_else(n_p > rad, (rad / (n_p + 1e-300)) * (ca.DM.eye(2) - n @ n.T), ca.DM.eye(2))
    best, best_d = p_box, ca.inf
    for k in range(8):
        g = geometry[2 + 3 * k : 5 + 3 * k]
        cand, ok = g[0:2], g[2]
        dist = ca.sumsqr(cand - p)
        take = ca.logic_and(ok, dist < best_d)
        best = ca.if_else(take, cand, best)
        best_d = ca.if_else(take, dist, best_d)
    zero = ca.DM.zeros(2, 2)
    v = ca.if_else(in_disc(p_box), p_box, ca.if_else(in_box(p_disc), p_disc, best))
    J = ca.if_else(in_disc(p_box), J_box, ca.if_else(in_box(p_disc), J_disc, zero))
    return v, J


def load_error_weights(params: Any, dof: int) -> np.ndarray:
    """Default weights ``Q`` of the generalised-force error: forces and moments alike in N.

    1 on each force; ``1 / l_j^2`` [1/m^2] on the moment about body axis ``j``, with ``l_j``
    the RMS distance of the thrusters from that axis (yaw: sqrt(x^2 + y^2) of the thruster
    positions [m], BODY frame, origin CO). A moment error of ``l_j`` N m then costs what an
    error of 1 N does: the error a pair of thrusters at the mean arm would make, instead of
    counting 1 N m as 1 N (which lets a least-squares allocator trade yaw for surge and sway
    on a vessel whose arms are well under 1 m).
    """
    r = np.array([t.position for t in params.thrusters], dtype=float)  # (n_thr, 3) [m]
    # perpendicular distance to the x, y and z body axes (roll, pitch and yaw arms)
    arms = {
        "K": np.sqrt(np.mean(r[:, 1] ** 2 + r[:, 2] ** 2)),
        "M": np.sqrt(np.mean(r[:, 0] ** 2 + r[:, 2] ** 2)),
        "N": np.sqrt(np.mean(r[:, 0] ** 2 + r[:, 1] ** 2)),
    }
    axes = ("X", "Y", "N") if dof == 3 else ("X", "Y", "Z", "K", "M", "N")
    w = [1.0 if a in "XYZ" else 1.0 / max(arms[a], 1e-3) ** 2 for a in axes]
    return np.asarray(w)


class Layout:
    """Numeric layout data of one vessel for one DOF set (built once, read-only)."""

    def __init__(self, params: Any, dof: int, thrust_weight: tuple[float, ...] | None) -> None:
        self.params = params
        self.dof = dof
        self.B = configuration_matrix(params, dof)
        self.nt, self.nf = self.B.shape
        self.thrusters = tuple(params.thrusters)
        self.n_thr = len(self.thrusters)
        self.slices = force_slices(params)
        w = np.ones(self.n_thr) if thrust_weight is None else np.asarray(thrust_weight, float)
        if w.shape != (self.n_thr,):
            raise ArgumentError(
                f"thrust_weight must have {self.n_thr} entries (one per thruster), got {w.shape[0]}"
            )
        self.w_thr = w
        self.w_f = np.concatenate([[w[i]] * t.n_forces for i, t in enumerate(self.thrusters)])
        self.prefix = f"{params.name}_3dof" if dof == 3 else params.name
        # largest force [N] per entry of f, and the largest |tau_j| the thrusters can give
        scale = []
        for t in self.thrusters:
            s = max(abs(t.force_min_N), t.force_max_N) if t.kind == "fixed" else t.force_max_N
            scale += [float(s)] * t.n_forces
        self.f_scale = np.asarray(scale)
        self.tau_reach = np.abs(self.B) @ self.f_scale
        self.tau_weight = load_error_weights(params, dof)
        self.az = [i for i, t in enumerate(self.thrusters) if t.kind == "azimuth"]

    def expand(self, per_thruster: ca.SX) -> ca.SX:
        """Repeat a per-thruster vector to the force vector."""
        return ca.vertcat(
            *[ca.repmat(per_thruster[i], t.n_forces, 1) for i, t in enumerate(self.thrusters)]
        )


def masked_pinv(layout: Layout, m_f: ca.SX, reg: float, refinements: int) -> ca.SX:
    """Weighted, masked pseudo-inverse ``B_W^+ = W_m^-1 B^T (B W_m^-1 B^T)^-1`` as SX.

    ``W_m^-1 = diag(m_f / w)`` (failed forces get zero inverse weight, hence zero force). The
    inverse is the iterated Tikhonov one, ``K_{j+1} = K_j + K_0 (I - B K_j)`` with
    ``K_0 = W_m^-1 B^T (B W_m^-1 B^T + eps I)^-1``; it equals ``B_W^+`` to rounding for a
    full-rank ``B W_m^-1 B^T`` and stays finite (least-squares) when a failure costs rank.
    """
    B = ca.DM(layout.B)
    Winv = ca.diag(m_f / ca.DM(layout.w_f))
    A = B @ Winv @ B.T
    eps = reg * float(np.trace(layout.B @ np.diag(1.0 / layout.w_f) @ layout.B.T))
    K0 = Winv @ B.T @ ca.inv(A + eps * ca.DM.eye(layout.nt))
    K = K0
    for _ in range(refinements):
        K = K + K0 @ (ca.DM.eye(layout.nt) - B @ K)
    return K


def clamp_limits(layout: Layout, f: ca.SX) -> ca.SX:
    """Clamp any force vector into the thruster limits, whatever its entries.

    Non-finite entries become 0; fixed: clip to ``[min(f_min, 0), max(f_max, 0)]`` (off is
    always possible); vectored: the box ``|Fx|, |Fy| <= f_max``; azimuth: the box of the disc
    first (so the norm cannot overflow), then radially onto the disc ``|F| <= f_max``.
    Values already inside are returned unchanged (bit for bit).
    """
    f = sane(f, ca.inf)[0]
    out = []
    for t, sl in zip(layout.thrusters, layout.slices, strict=True):
        fi = f[sl.start : sl.stop]
        if t.kind == "fixed":
            out.append(clip(fi, min(t.force_min_N, 0.0), max(t.force_max_N, 0.0)))
        elif t.kind == "vectored":
            out.append(clip(fi, -t.force_max_N, t.force_max_N))
        else:
            R = t.force_max_N
            fb = clip(fi, -R, R)
            n = ca.sqrt(ca.sumsqr(fb))
            out.append(ca.if_else(n > R, fb * (R / ca.fmax(n, R)), fb))
    return ca.vertcat(*out)


def project_limits(layout: Layout, f: ca.SX, m_f: ca.SX) -> ca.SX:
    """Project ``f`` onto the actuator limits (clip; azimuth radially onto its disc)."""
    out = []
    for t, sl in zip(layout.thrusters, layout.slices, strict=True):
        fi = f[sl.start : sl.stop]
        if t.kind == "fixed":
            out.append(ca.fmin(ca.fmax(fi, t.force_min_N), t.force_max_N))
        elif t.kind == "vectored":
            out.append(ca.fmin(ca.fmax(fi, -t.force_max_N), t.force_max_N))
        else:
            R = t.force_max_N
            n = ca.sqrt(ca.sumsqr(fi))
            out.append(fi * ca.if_else(n > R, R / (n + 1e-300), 1.0))
    return ca.vertcat(*out) * m_f
