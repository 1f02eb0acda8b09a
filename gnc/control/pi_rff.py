"""PI-RFF velocity controller (testbed paper) with anti-windup.

::

    nu_err = nu - nu_d,   xi_{k+1} = xi_k + dt xi_dot
    a_d = nu_d_dot - K_p nu_err - K_i xi,   tau_cmd = M a_d + D nu_d

``nu_d_dot`` is an input (from a reference model or guidance; no finite differences).
Anti-windup with the load achieved for the previous command, ``dtau = tau_ach - tau_cmd_prev``:
back-calculation ``xi_dot = nu_err - K_i^-1 M^-1 dtau / T_t`` (default ``T_t = K_p / K_i`` per
DOF), or conditional integration (see `gnc.control.dp_pid`). State ``z = [xi; tau_cmd_prev]``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from gnc.control.dp_pid import ANTI_WINDUP, AntiWindup, anti_windup_increment
from gnc.design._common import check_mass_damping, per_dof
from gnc.design.velocity import VelocityGains
from gnc.errors import check_choice, check_positive
from gnc.rt.stateful import Stateful

__all__ = ["PiRff", "pi_rff_function"]


def pi_rff_function(
    prefix: str,
    gains: VelocityGains,
    M: object,
    D: object,
    dt: float,
    *,
    anti_windup: AntiWindup = "back_calculation",
    tracking_time: object | None = None,
    saturation_tol: object = 1e-6,
) -> ca.Function:
    """``<prefix>_pi_rff(z, nu, nu_d, nu_d_dot, tau_ach) -> z_next, tau_cmd``.

    Parameters
    ----------
    prefix : str
    gains : VelocityGains
    M, D : array_like (3, 3)
        Controller model (3 DOF inertia and linear damping).
    dt : float
        Sample time [s].
    anti_windup : {"back_calculation", "conditional", "none"}
    tracking_time : float or (3,), optional
        Back-calculation tracking time [s]; default ``K_p / K_i`` per DOF.
    saturation_tol : float or (3,)
        Saturation threshold on ``|dtau|`` for conditional integration.

    Returns
    -------
    casadi.Function
        Inputs ``z`` (6: ``[xi; tau_cmd_prev]``), ``nu`` (3, body [m/s, m/s, rad/s]),
        ``nu_d`` (3), ``nu_d_dot`` (3), ``tau_ach`` (3: achieved load of the previous
        command; ``z[3:6]`` if unknown). Outputs ``z_next`` (6), ``tau_cmd`` (3).
    """
    dt = check_positive("dt", dt)
    check_choice("anti_windup", anti_windup, ANTI_WINDUP)
    Mn, Dn = check_mass_damping(M, D)
    kp, ki = np.diag(gains.K_p), np.diag(gains.K_i)
    if tracking_time is None:
        T_t = np.where(ki > 0, np.abs(kp) / np.where(ki > 0, ki, 1.0), 1.0)
        T_t = np.maximum(T_t, 2 * dt)
    else:
        T_t = per_dof("tracking_time", tracking_time)
    tol = per_dof("saturation_tol", saturation_tol)
    z = ca.SX.sym("z", 6)
    nu, nu_d, nu_d_dot, tau_ach = (ca.SX.sym(n, 3) for n in ("nu", "nu_d", "nu_d_dot", "tau_ach"))
    xi, tau_prev = z[0:3], z[3:6]
    e = nu - nu_d
    a_d = nu_d_dot - ca.DM(gains.K_p) @ e - ca.DM(gains.K_i) @ xi
    tau = ca.DM(Mn) @ a_d + ca.DM(Dn) @ nu_d
    # the integral term acts on accelerations: express the load gap as one
    da = ca.DM(np.linalg.inv(Mn)) @ (tau_ach - tau_prev)
    if anti_windup == "conditional":
        inc = anti_windup_increment(e, tau_ach - tau_prev, gains.K_i, anti_windup, T_t, tol)
    else:
        inc = anti_windup_increment(e, da, gains.K_i, anti_windup, T_t, tol)
    xi_next = xi + dt * inc
    return ca.Function(
        f"{prefix}_pi_rff",
        [z, nu, nu_d, nu_d_dot, tau_ach],
        [ca.vertcat(xi_next, tau), tau],
        ["z", "nu", "nu_d", "nu_d_dot", "tau_ach"],
        ["z_next", "tau_cmd"],
    )


class PiRff(Stateful):
    """Python holder of the PI-RFF state ``z = [xi; tau_cmd_prev]``."""

    def __init__(self, function: ca.Function, z0: object | None = None) -> None:
        super().__init__(function, "z", np.zeros(6) if z0 is None else z0)

    def step(
        self, nu: object, nu_d: object, nu_d_dot: object, tau_ach: object | None = None
    ) -> np.ndarray:
        """One tick; returns ``tau_cmd`` (3, body) [N, N, N m]."""
        ach = self.state[3:6].copy() if tau_ach is None else tau_ach
        return self.call(nu=nu, nu_d=nu_d, nu_d_dot=nu_d_dot, tau_ach=ach)["tau_cmd"]

    @property
    def xi(self) -> np.ndarray:
        """Integral of the velocity error [m, m, rad]."""
        return self.state[0:3].copy()
