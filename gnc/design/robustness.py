"""Robustness of a design against plant inertia and damping errors (default +-30 %).

The controller keeps its design model ``(M_hat, D_hat)``; the plant has ``(s_M M_hat,
s_D D_hat)``. For each scale pair the closed-loop poles and the step metrics per DOF
(rise time 10-90 %, 2 % settling time, overshoot) of the linear loop are reported.

Velocity loop (PI-RFF with feed-forward ``D_hat nu_d``, ``nu_d`` a step, ``nu_d_dot = 0``)::

    xi_dot = nu - nu_d
    M nu_dot = M_hat (-K_p (nu - nu_d) - K_i xi) + D_hat nu_d - D nu

DP loop (``psi = 0``, ``eta_d`` a step, no feed-forward)::

    xi_dot = eta - eta_d,   eta_dot = nu,   M nu_dot = -K_p (eta - eta_d) - K_d nu - K_i xi - D nu
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from gnc.design._common import check_mass_damping
from gnc.design.dp import DpGains
from gnc.design.velocity import VelocityGains

__all__ = ["RobustnessCase", "dp_robustness", "velocity_robustness"]

DEFAULT_SCALES = (0.7, 1.0, 1.3)


@dataclass(frozen=True)
class RobustnessCase:
    """Closed-loop behaviour for one plant scaling.

    Attributes
    ----------
    scale_M, scale_D : float
        Plant ``M = scale_M M_hat``, ``D = scale_D D_hat``.
    poles : numpy.ndarray
        Closed-loop poles [rad/s].
    stable : bool
        All poles in the open left half plane.
    rise_time, settling_time : numpy.ndarray, shape (3,)
        Per DOF (surge, sway, yaw) [s]; NaN if unstable.
    overshoot : numpy.ndarray, shape (3,)
        Per DOF [%].
    """

    scale_M: float
    scale_D: float
    poles: np.ndarray
    stable: bool
    rise_time: np.ndarray
    settling_time: np.ndarray
    overshoot: np.ndarray


def _metrics(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, ...]:
    rise, settle, over = np.full(3, np.nan), np.full(3, np.nan), np.full(3, np.nan)
    for i in range(3):
        sys = control.ss(A, B[:, [i]], C[[i], :], 0.0)
        info = control.step_info(sys, SettlingTimeThreshold=0.02, RiseTimeLimits=(0.1, 0.9))
        rise[i], settle[i], over[i] = info["RiseTime"], info["SettlingTime"], info["Overshoot"]
    return rise, settle, over


def _case(A: np.ndarray, B: np.ndarray, C: np.ndarray, sM: float, sD: float) -> RobustnessCase:
    poles = np.linalg.eigvals(A)
    stable = bool(np.all(poles.real < 0.0))
    if stable:
        rise, settle, over = _metrics(A, B, C)
    else:
        rise = settle = over = np.full(3, np.nan)
    return RobustnessCase(sM, sD, poles, stable, rise, settle, over)


def velocity_robustness(
    gains: VelocityGains,
    M: object,
    D: object,
    *,
    scales: tuple[float, ...] = DEFAULT_SCALES,
) -> tuple[RobustnessCase, ...]:
    """Poles and step metrics of the PI-RFF loop for every ``(scale_M, scale_D)`` in scales^2.

    Parameters
    ----------
    gains : VelocityGains
    M, D : array_like, shape (3, 3)
        The design model used by the controller.
    scales : tuple of float
        Plant scale factors (default 0.7, 1.0, 1.3, i.e. +-30 %).
    """
    Mh, Dh = check_mass_damping(M, D)
    cases = []
    for sM in scales:
        for sD in scales:
            Mp, Dp = sM * Mh, sD * Dh
            Mi = np.linalg.inv(Mp)
            A = np.block(
                [
                    [np.zeros((3, 3)), np.eye(3)],
                    [-Mi @ Mh @ gains.K_i, -Mi @ (Mh @ gains.K_p + Dp)],
                ]
            )
            B = np.vstack([-np.eye(3), Mi @ (Mh @ gains.K_p + Dh)])
            C = np.hstack([np.zeros((3, 3)), np.eye(3)])
            cases.append(_case(A, B, C, sM, sD))
    return tuple(cases)


def dp_robustness(
    gains: DpGains,
    M: object,
    D: object,
    *,
    scales: tuple[float, ...] = DEFAULT_SCALES,
) -> tuple[RobustnessCase, ...]:
    """Poles and step metrics of the linearised DP loop for every plant scaling (see module)."""
    Mh, Dh = check_mass_damping(M, D)
    cases = []
    Z, I3 = np.zeros((3, 3)), np.eye(3)
    for sM in scales:
        for sD in scales:
            Mi = np.linalg.inv(sM * Mh)
            A = np.block(
                [
                    [Z, I3, Z],
                    [Z, Z, I3],
                    [-Mi @ gains.K_i, -Mi @ gains.K_p, -Mi @ (gains.K_d + sD * Dh)],
                ]
            )
            B = np.vstack([-I3, Z, Mi @ gains.K_p])
            C = np.hstack([Z, I3, Z])
            cases.append(_case(A, B, C, sM, sD))
    return tuple(cases)
