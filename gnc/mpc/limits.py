"""Actuator limits of the two MPC variants, from the fleet file's thrusters (design side).

Variant ``thruster``: per-stage decision variables, one group per thruster in
``params.thrusters`` order (`ThrusterDecisions`):

========== ================ ===================================================================
kind       variables         limits (the basin plant's, `gnc.models.actuators`)
========== ================ ===================================================================
fixed      ``F`` [N]         ``[force_min_N, force_max_N]``, rate ``r`` [N/s]
azimuth    ``T`` [N],        ``T`` in ``[-F_max, F_max]`` with a servo range (thrust reversal),
           ``alpha`` [rad]   ``[0, F_max]`` without (continuous rotation); ``alpha`` in the servo
                             range (unbounded without), ``|d alpha| <= slew_rate_rad_s dt``;
                             ``|dT| <= r dt``
vectored   ``Fx, Fy`` [N]    ``|Fx|, |Fy| <= force_max_N`` (Voith-Schneider), rate ``r`` each
========== ================ ===================================================================

The force rate ``r`` is the slower of the actuator's spin-up / spin-down rate limits
(``[thrusters.actuator]`` ``spin_rate_*_N_s``, the plant's), else the thruster's
``rate_limit_N_s`` (the allocators'), else ``default_rate_limit_N_s`` (the bundle allocator's
default). A failed thruster (``mask`` 0) has its force bounds scaled to zero.

Variant ``tau``: the box of the attainable generalised force (`tau_box`). Per axis ``i`` the
extreme ``sum_t max_{f_t} B_i f_t`` over each thruster's own set (closed form: interval, disc
``F_max ||(b_x, b_y)||`` or box ``F_max (|b_x| + |b_y|)``) gives an outer box; it is shrunk by
the largest factor ``c`` for which all 8 corners are attainable at once (one linear programme,
the azimuth discs replaced by inscribed 32-gons, so the result is an inner box: every tau in
it has an allocation within the limits). With thrusters masked out the compiled function scales
each thruster's share of the extremes by its mask (``c`` kept). The tau rate box is
``sum_j |B_ij| r_j`` (outer).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

from gnc.allocation.layout import configuration_matrix, force_slices
from gnc.errors import ParameterError

__all__ = ["TauBox", "ThrusterDecisions", "force_rate", "tau_box", "thruster_decisions"]

_POLYGON = 32


def force_rate(thruster: object, default_rate_limit_N_s: float) -> float:
    """Force rate limit [N/s] of one thruster (module docstring: plant's, allocator's, default)."""
    act = thruster.actuator  # type: ignore[attr-defined]
    rates = [r for r in (act.spin_rate_up_N_s, act.spin_rate_down_N_s) if r is not None]
    if rates:
        return float(min(rates))
    if thruster.rate_limit_N_s is not None:  # type: ignore[attr-defined]
        return float(thruster.rate_limit_N_s)  # type: ignore[attr-defined]
    return float(default_rate_limit_N_s)


@dataclass(frozen=True)
class TauBox:
    """Attainable generalised-force box of variant ``tau`` (module docstring).

    Attributes
    ----------
    lo_share, hi_share : numpy.ndarray, shape (n_thr, 3)
        Each thruster's share of the per-axis extremes [N, N, N m] (already scaled by ``c``);
        the box with mask ``m`` is ``[m @ lo_share, m @ hi_share]``.
    scale : float
        The inscribed factor ``c`` in (0, 1].
    rate : numpy.ndarray, shape (3,)
        Per-axis rate limit [N/s, N/s, N m/s].
    """

    lo_share: np.ndarray
    hi_share: np.ndarray
    scale: float
    rate: np.ndarray

    @property
    def lo(self) -> np.ndarray:
        """Lower corner with every thruster healthy."""
        return self.lo_share.sum(axis=0)

    @property
    def hi(self) -> np.ndarray:
        """Upper corner with every thruster healthy."""
        return self.hi_share.sum(axis=0)


def _thruster_extremes(t: object, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis min and max of ``B f`` over one thruster's set (``B`` its columns, 3 x n)."""
    F = t.force_max_N  # type: ignore[attr-defined]
    if t.kind == "fixed":  # type: ignore[attr-defined]
        a, b = B[:, 0] * t.force_min_N, B[:, 0] * F  # type: ignore[attr-defined]
        return np.minimum(a, b), np.maximum(a, b)
    if t.kind == "azimuth":  # type: ignore[attr-defined]
        ext = F * np.hypot(B[:, 0], B[:, 1])
    else:
        ext = F * (np.abs(B[:, 0]) + np.abs(B[:, 1]))
    return -ext, ext


def _set_rows(t: object, n: int) -> tuple[np.ndarray, np.ndarray, list[tuple[float, float]]]:
    """Inner polyhedral description ``A f <= b`` and variable bounds of one thruster's set."""
    F = t.force_max_N  # type: ignore[attr-defined]
    if t.kind == "fixed":  # type: ignore[attr-defined]
        return np.zeros((0, n)), np.zeros(0), [(t.force_min_N, F)]  # type: ignore[attr-defined]
    if t.kind == "vectored":  # type: ignore[attr-defined]
        return np.zeros((0, n)), np.zeros(0), [(-F, F), (-F, F)]
    th = 2 * np.pi * np.arange(_POLYGON) / _POLYGON
    A = np.column_stack([np.cos(th), np.sin(th)])
    return A, np.full(_POLYGON, F * math.cos(np.pi / _POLYGON)), [(-F, F), (-F, F)]


def tau_box(params: object, default_rate_limit_N_s: float = 2.0, *, inner: bool = True) -> TauBox:
    """Attainable tau box and tau rate box of the vessel (module docstring).

    Parameters
    ----------
    params : VesselParams
    default_rate_limit_N_s : float
        Rate of thrusters with none in the fleet file [N/s].
    inner : bool
        ``True``: the inner box (every tau in it attainable); ``False``: the per-axis extremes
        (each axis alone attainable; the allocator meets what it can of a corner).

    Returns
    -------
    TauBox
    """
    B = configuration_matrix(params, 3)
    slices = force_slices(params)
    thrusters = params.thrusters  # type: ignore[attr-defined]
    lo = np.zeros((len(thrusters), 3))
    hi = np.zeros((len(thrusters), 3))
    rate = np.zeros(3)
    for i, (t, sl) in enumerate(zip(thrusters, slices, strict=True)):
        lo[i], hi[i] = _thruster_extremes(t, B[:, sl])
        rate += np.abs(B[:, sl]).sum(axis=1) * force_rate(t, default_rate_limit_N_s)
    L, H = lo.sum(axis=0), hi.sum(axis=0)
    if not inner:
        return TauBox(lo_share=lo, hi_share=hi, scale=1.0, rate=rate)
    corners = [np.where(np.array(bits), H, L) for bits in itertools.product((0, 1), repeat=3)]
    nf = B.shape[1]
    # variables: [f_corner_0 (nf), ..., f_corner_7 (nf), c]; maximise c
    nv = 8 * nf + 1
    A_eq = np.zeros((8 * 3, nv))
    A_ub_rows, b_ub, bounds = [], [], []
    for j, corner in enumerate(corners):
        A_eq[3 * j : 3 * j + 3, j * nf : (j + 1) * nf] = B
        A_eq[3 * j : 3 * j + 3, -1] = -corner
        for t, sl in zip(thrusters, slices, strict=True):
            A_t, b_t, bnd = _set_rows(t, sl.stop - sl.start)
            for row, rhs in zip(A_t, b_t, strict=True):
                full = np.zeros(nv)
                full[j * nf + sl.start : j * nf + sl.stop] = row
                A_ub_rows.append(full)
                b_ub.append(rhs)
            bounds += bnd
    bounds.append((0.0, 1.0))
    cost = np.zeros(nv)
    cost[-1] = -1.0
    res = linprog(
        cost,
        A_ub=np.array(A_ub_rows) if A_ub_rows else None,
        b_ub=np.array(b_ub) if b_ub else None,
        A_eq=A_eq,
        b_eq=np.zeros(8 * 3),
        bounds=bounds,
        method="highs",
    )
    if res.status != 0 or res.x[-1] <= 1e-6:
        raise ParameterError(
            f"{params.name}: the thrusters attain no tau box around zero (LP: {res.message})"  # type: ignore[attr-defined]
        )
    c = float(res.x[-1])
    return TauBox(lo_share=c * lo, hi_share=c * hi, scale=c, rate=rate)


@dataclass(frozen=True)
class ThrusterDecisions:
    """Per-stage decision layout of variant ``thruster`` (module docstring).

    Attributes
    ----------
    labels : tuple of str
        One per decision variable: ``tunnel``, ``port_T``, ``port_alpha``, ``vsp_Fx``, ...
    owner : numpy.ndarray of int, shape (m,)
        Index of the thruster of each variable (into ``params.thrusters``).
    is_angle : numpy.ndarray of bool, shape (m,)
        True for azimuth angles.
    lb, ub : numpy.ndarray, shape (m,)
        Bounds of a healthy thruster (``+-inf``: none); forces are scaled by the mask.
    rate : numpy.ndarray, shape (m,)
        Largest change per second [N/s or rad/s] (``inf``: none).
    wrap : numpy.ndarray of bool, shape (m,)
        Continuous-rotation azimuth angles (their output is wrapped into ``(-pi, pi]``).
    """

    labels: tuple[str, ...]
    owner: np.ndarray
    is_angle: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    rate: np.ndarray
    wrap: np.ndarray

    @property
    def m(self) -> int:
        """Decision variables per stage."""
        return len(self.labels)


def thruster_decisions(params: object, default_rate_limit_N_s: float = 2.0) -> ThrusterDecisions:
    """The per-stage decision variables of variant ``thruster`` and their limits."""
    labels, owner, angle, lb, ub, rate, wrap = [], [], [], [], [], [], []
    for i, t in enumerate(params.thrusters):  # type: ignore[attr-defined]
        r = force_rate(t, default_rate_limit_N_s)
        F = t.force_max_N
        if t.kind == "fixed":
            rows = [(t.name, False, t.force_min_N, F, r, False)]
        elif t.kind == "vectored":
            rows = [
                (f"{t.name}_Fx", False, -F, F, r, False),
                (f"{t.name}_Fy", False, -F, F, r, False),
            ]
        else:
            rng = t.actuator.servo_range_rad
            slew = math.inf if t.slew_rate_rad_s is None else t.slew_rate_rad_s
            a_lo, a_hi = rng if rng is not None else (-math.inf, math.inf)
            rows = [
                (f"{t.name}_T", False, -F if rng is not None else 0.0, F, r, False),
                (f"{t.name}_alpha", True, a_lo, a_hi, slew, rng is None),
            ]
        for label, is_a, lo_, hi_, rt, wr in rows:
            labels.append(label)
            owner.append(i)
            angle.append(is_a)
            lb.append(lo_)
            ub.append(hi_)
            rate.append(rt)
            wrap.append(wr)
    return ThrusterDecisions(
        labels=tuple(labels),
        owner=np.array(owner, dtype=int),
        is_angle=np.array(angle, dtype=bool),
        lb=np.array(lb, dtype=float),
        ub=np.array(ub, dtype=float),
        rate=np.array(rate, dtype=float),
        wrap=np.array(wrap, dtype=bool),
    )
