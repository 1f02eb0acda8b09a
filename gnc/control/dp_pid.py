"""DP PID with ``R(psi)^T`` rotation, reference feed-forward and anti-windup (testbed paper).

::

    eta_err = [x - x_d, y - y_d, ssa(psi - psi_d)],   eta_err_dot = R(psi) nu - eta_d_dot
    tau_cmd = -K_p R^T eta_err - K_d R^T eta_err_dot - K_i R^T xi  [+ M nu_d_dot + D nu_d]
    nu_d = R^T eta_d_dot,   nu_d_dot = R^T eta_d_ddot - S(r) R^T eta_d_dot

The integrator ``xi`` (NED) advances by forward Euler. Anti-windup uses the load the allocator
achieved for the previous command, ``dtau = tau_ach - tau_cmd_prev`` (body frame):

- ``"back_calculation"``: ``xi_dot = eta_err - R K_i^-1 dtau / T_t`` (per-DOF tracking time
  ``T_t``), which drives the integral term to the achievable load;
- ``"conditional"``: a body-frame DOF stops integrating while ``|dtau_i| > tol_i`` and its
  increment would push the command further into saturation;
- ``"none"``.

The state is ``z = [xi; tau_cmd_prev]`` (6).
"""

from __future__ import annotations

from typing import Literal

import casadi as ca
import numpy as np

from gnc.control._common import Rz, ssa
from gnc.design._common import check_mass_damping, per_dof
from gnc.design.dp import DpGains
from gnc.errors import ArgumentError, check_choice, check_positive
from gnc.rt.stateful import Stateful

__all__ = ["AntiWindup", "DpPid", "anti_windup_increment", "dp_pid_function"]

AntiWindup = Literal["back_calculation", "conditional", "none"]
ANTI_WINDUP = ("back_calculation", "conditional", "none")


def anti_windup_increment(
    inc_b: ca.SX,
    dtau: ca.SX,
    K_i: np.ndarray,
    mode: str,
    T_t: np.ndarray,
    tol: np.ndarray,
) -> ca.SX:
    """Body-frame integrator rate after anti-windup (shared by DP PID and PI-RFF).

    Parameters
    ----------
    inc_b : SX (3,)
        Raw integrator rate in the body frame (the error).
    dtau : SX (3,)
        Achieved minus commanded quantity of the previous tick, in the units of ``K_i xi``
        (load for DP, acceleration for PI-RFF back-calculation).
    K_i : ndarray (3, 3)
        Integral gain mapping xi to the commanded quantity.
    mode : {"back_calculation", "conditional", "none"}
    T_t : ndarray (3,)
        Tracking times [s] (back-calculation).
    tol : ndarray (3,)
        Saturation thresholds on ``|dtau|`` (conditional).
    """
    if mode == "none":
        return inc_b
    if mode == "back_calculation":
        Kinv = np.linalg.pinv(K_i)
        return inc_b - ca.DM(Kinv) @ (dtau / ca.DM(T_t))
    # conditional: freeze DOF i if saturated and the increment deepens the saturation
    effect = -ca.DM(np.diag(np.diag(K_i))) @ inc_b  # change of the command per unit time
    over = -dtau  # tau_cmd_prev - tau_ach: direction in which the command exceeds
    sat = ca.fabs(dtau) > ca.DM(tol)
    deepen = effect * over > 0
    return ca.vertcat(
        *[ca.if_else(ca.logic_and(sat[i], deepen[i]), 0.0, inc_b[i]) for i in range(3)]
    )


def _tracking_time(gains: DpGains) -> np.ndarray:
    kp, kd, ki = np.diag(gains.K_p), np.diag(gains.K_d), np.diag(gains.K_i)
    Ti = np.where(ki > 0, kp / np.where(ki > 0, ki, 1.0), 1.0)
    Td = np.where(kp > 0, kd / np.where(kp > 0, kp, 1.0), 1.0)
    return np.sqrt(np.maximum(Ti * Td, 1e-6))


def dp_pid_function(
    prefix: str,
    gains: DpGains,
    dt: float,
    *,
    M: object | None = None,
    D: object | None = None,
    feedforward: bool = True,
    anti_windup: AntiWindup = "back_calculation",
    tracking_time: object | None = None,
    saturation_tol: object = 1e-6,
) -> ca.Function:
    """``<prefix>_dp_pid(z, eta, nu, eta_d, eta_d_dot, eta_d_ddot, tau_ach) -> z_next, tau_cmd``.

    Parameters
    ----------
    prefix : str
    gains : DpGains
    dt : float
        Controller sample time [s].
    M, D : array_like (3, 3), optional
        Feed-forward model; required when ``feedforward`` is true.
    feedforward : bool
        Add ``M nu_d_dot + D nu_d``.
    anti_windup : {"back_calculation", "conditional", "none"}
    tracking_time : float or (3,), optional
        Back-calculation tracking time [s]; default ``sqrt(T_i T_d)`` per DOF.
    saturation_tol : float or (3,)
        ``|dtau|`` above which a DOF counts as saturated (conditional mode) [N, N, N m].

    Returns
    -------
    casadi.Function
        Inputs ``z`` (6: ``[xi; tau_cmd_prev]``), ``eta`` (3, NED pose), ``nu`` (3, body
        velocity), ``eta_d``, ``eta_d_dot``, ``eta_d_ddot`` (3 each, NED, from the reference
        filter), ``tau_ach`` (3: load achieved by the allocator for the previous command; pass
        ``z[3:6]`` if unknown). Outputs ``z_next`` (6), ``tau_cmd`` (3, body [N, N, N m]).
    """
    dt = check_positive("dt", dt)
    check_choice("anti_windup", anti_windup, ANTI_WINDUP)
    if tracking_time is None:
        T_t = _tracking_time(gains)
    else:
        T_t = per_dof("tracking_time", tracking_time)
    tol = per_dof("saturation_tol", saturation_tol)
    z = ca.SX.sym("z", 6)
    eta, nu = ca.SX.sym("eta", 3), ca.SX.sym("nu", 3)
    eta_d, eta_d_dot, eta_d_ddot = (ca.SX.sym(n, 3) for n in ("eta_d", "eta_d_dot", "eta_d_ddot"))
    tau_ach = ca.SX.sym("tau_ach", 3)
    xi, tau_prev = z[0:3], z[3:6]
    R = Rz(eta[2])
    e = ca.vertcat(eta[0] - eta_d[0], eta[1] - eta_d[1], ssa(eta[2] - eta_d[2]))
    e_dot = R @ nu - eta_d_dot
    Kp, Kd, Ki = ca.DM(gains.K_p), ca.DM(gains.K_d), ca.DM(gains.K_i)
    tau = -Kp @ (R.T @ e) - Kd @ (R.T @ e_dot) - Ki @ (R.T @ xi)
    if feedforward:
        if M is None or D is None:
            raise ArgumentError("feedforward=True needs the model M and D")
        Mn, Dn = check_mass_damping(M, D)
        r = nu[2]
        S = ca.vertcat(ca.horzcat(0, -r, 0), ca.horzcat(r, 0, 0), ca.horzcat(0, 0, 0))
        nu_d = R.T @ eta_d_dot
        nu_d_dot = R.T @ eta_d_ddot - S @ nu_d
        tau = tau + ca.DM(Mn) @ nu_d_dot + ca.DM(Dn) @ nu_d
    dtau = tau_ach - tau_prev
    inc_b = anti_windup_increment(R.T @ e, dtau, gains.K_i, anti_windup, T_t, tol)
    xi_next = xi + dt * (R @ inc_b)
    return ca.Function(
        f"{prefix}_dp_pid",
        [z, eta, nu, eta_d, eta_d_dot, eta_d_ddot, tau_ach],
        [ca.vertcat(xi_next, tau), tau],
        ["z", "eta", "nu", "eta_d", "eta_d_dot", "eta_d_ddot", "tau_ach"],
        ["z_next", "tau_cmd"],
    )


class DpPid(Stateful):
    """Python holder of the DP PID state ``z = [xi; tau_cmd_prev]``.

    Call `step` once per tick with the reference filter's outputs; pass the allocator's achieved
    load for the previous command as ``tau_ach`` (``None``: no saturation information).
    """

    def __init__(self, function: ca.Function, z0: object | None = None) -> None:
        super().__init__(function, "z", np.zeros(6) if z0 is None else z0)

    def step(
        self,
        eta: object,
        nu: object,
        eta_d: object,
        eta_d_dot: object,
        eta_d_ddot: object,
        tau_ach: object | None = None,
    ) -> np.ndarray:
        """One tick; returns ``tau_cmd`` (3, body) [N, N, N m]."""
        ach = self.state[3:6].copy() if tau_ach is None else tau_ach
        out = self.call(
            eta=eta, nu=nu, eta_d=eta_d, eta_d_dot=eta_d_dot, eta_d_ddot=eta_d_ddot, tau_ach=ach
        )
        return out["tau_cmd"]

    @property
    def xi(self) -> np.ndarray:
        """Integral of the pose error (NED) [m s, m s, rad s]."""
        return self.state[0:3].copy()
