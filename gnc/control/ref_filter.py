"""Third-order reference filter for DP (testbed paper; Fossen 2021, sec. 12.1).

State ``x_d = [eta_d; eta_d_dot; eta_d_ddot]`` (9, NED), input the target pose ``eta_r`` (3)::

    x_d_dot = A_d x_d + B_d eta_r
    A_d = [[0, I, 0], [0, 0, I], [-Omega^3, -(2 Delta + I) Omega^2, -(2 Delta + I) Omega]]
    B_d = [0; 0; Omega^3]

Per DOF the characteristic polynomial is ``(s + w)(s^2 + 2 delta w s + w^2)``.

Discretisation: exact for a target held over the sample (zero-order hold), by one matrix
exponential of ``[[A_d, B_d], [0, 0]] dt`` (stable for every ``dt > 0``). Optional velocity and
acceleration limits are applied after the exact step by clamping ``eta_d_dot`` and
``eta_d_ddot`` to ``+-v_max``, ``+-a_max`` (a projection; the filter is then no longer linear).
The yaw target is taken relative to the filter's yaw, ``psi_d + ssa(psi_r - psi_d)``, so the
filter turns the short way; the yaw state is wrapped to ``[-pi, pi]`` after every step (the
filter dynamics are invariant to a common 2 pi shift of ``psi_d`` and the target).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from gnc.control._common import ssa
from gnc.design._common import zoh
from gnc.design.gains import RefFilterGains
from gnc.errors import check_positive
from gnc.rt.stateful import Stateful

__all__ = ["RefFilter", "ref_filter_function", "ref_filter_matrices"]


def ref_filter_matrices(omega: object, delta: object) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``(A_d, B_d)`` of the filter, shapes (9, 9) and (9, 3)."""
    g = RefFilterGains(omega=omega, delta=delta)
    W, Z, I3 = np.diag(g.omega), np.diag(g.delta), np.eye(3)
    A = np.zeros((9, 9))
    A[0:3, 3:6] = I3
    A[3:6, 6:9] = I3
    A[6:9, 0:3] = -(W @ W @ W)
    A[6:9, 3:6] = -(2.0 * Z + I3) @ W @ W
    A[6:9, 6:9] = -(2.0 * Z + I3) @ W
    B = np.vstack([np.zeros((6, 3)), W @ W @ W])
    return A, B


def ref_filter_function(prefix: str, gains: RefFilterGains, dt: float) -> ca.Function:
    """``<prefix>_ref_filter(x_d, eta_r) -> x_d_next, eta_d, eta_d_dot, eta_d_ddot``.

    Parameters
    ----------
    prefix : str
        Function-name prefix (``voyager_3dof``).
    gains : RefFilterGains
    dt : float
        Sample time [s].

    Returns
    -------
    casadi.Function
        Inputs ``x_d`` (9), ``eta_r`` (3: x [m], y [m], psi [rad], NED); outputs ``x_d_next``
        (9) and its three blocks ``eta_d``, ``eta_d_dot``, ``eta_d_ddot`` (3 each).
    """
    dt = check_positive("dt", dt)
    A, B = ref_filter_matrices(gains.omega, gains.delta)
    Phi, Gamma = zoh(A, B, dt)
    x_d = ca.SX.sym("x_d", 9)
    eta_r = ca.SX.sym("eta_r", 3)
    psi_t = x_d[2] + ssa(eta_r[2] - x_d[2])
    target = ca.vertcat(eta_r[0], eta_r[1], psi_t)
    xn = ca.DM(Phi) @ x_d + ca.DM(Gamma) @ target
    v, a = xn[3:6], xn[6:9]
    if np.any(np.isfinite(gains.v_max)):
        vm = ca.DM(np.where(np.isfinite(gains.v_max), gains.v_max, 1e300))
        v = ca.fmin(ca.fmax(v, -vm), vm)
    if np.any(np.isfinite(gains.a_max)):
        am = ca.DM(np.where(np.isfinite(gains.a_max), gains.a_max, 1e300))
        a = ca.fmin(ca.fmax(a, -am), am)
    eta = ca.vertcat(xn[0], xn[1], ssa(xn[2]))
    x_next = ca.vertcat(eta, v, a)
    return ca.Function(
        f"{prefix}_ref_filter",
        [x_d, eta_r],
        [x_next, eta, v, a],
        ["x_d", "eta_r"],
        ["x_d_next", "eta_d", "eta_d_dot", "eta_d_ddot"],
    )


class RefFilter(Stateful):
    """Python holder of the filter state.

    Parameters
    ----------
    function : casadi.Function or runtime entry
        `ref_filter_function` (or its compiled twin).
    eta0 : array_like (3,)
        Initial pose of the filter (usually the vessel's), at rest.

    Examples
    --------
    >>> from gnc.design import RefFilterGains
    >>> f = ref_filter_function("demo", RefFilterGains(omega=0.5), 0.02)
    >>> rf = RefFilter(f, [0.0, 0.0, 0.0])
    >>> out = rf.step([1.0, 0.0, 0.0])
    >>> bool(0.0 < out["eta_d"][0] < 1e-5)
    True
    """

    def __init__(self, function: ca.Function, eta0: object) -> None:
        x0 = np.zeros(9)
        x0[0:3] = np.asarray(eta0, dtype=float)
        super().__init__(function, "x_d", x0)

    def step(self, eta_r: object) -> dict[str, np.ndarray]:
        """Advance one sample towards ``eta_r``; returns ``eta_d``, ``eta_d_dot``,
        ``eta_d_ddot`` (of the new state)."""
        return self.call(eta_r=eta_r)
