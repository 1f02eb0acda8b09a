"""DP-loop (PID) gain design: per-DOF bandwidth placement or LQR at zero speed.

The run-time law (`gnc.control.DpPid`)::

    tau = -K_p R(psi)^T eta_err - K_d R(psi)^T eta_err_dot - K_i R(psi)^T xi,   xi_dot = eta_err

linearised at ``psi = 0`` and zero speed on ``M nu_dot + D nu = tau`` gives, per DOF with the
integral state, the closed-loop characteristic polynomial
``det(M s^3 + (D + K_d) s^2 + K_p s + K_i)``. The design state is ``z = [xi; eta; nu]`` (9).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from gnc.design._common import (
    check_hurwitz,
    check_mass_damping,
    check_schur,
    freeze_gains,
    natural_frequency,
    per_dof,
    zoh,
)
from gnc.errors import check_finite, check_positive, check_shape
from gnc.models.integrators import LinearModel

__all__ = [
    "DpGains",
    "design_dp_lqr",
    "design_dp_pid",
    "dp_closed_loop",
    "dp_plant",
    "dp_plant_from_linearization",
]


@dataclass(frozen=True)
class DpGains:
    """Result of a DP-loop design.

    Attributes
    ----------
    K_p : numpy.ndarray, shape (3, 3)
        Position gain [N/m, N/m, N m/rad].
    K_d : numpy.ndarray, shape (3, 3)
        Velocity gain on ``R^T eta_err_dot`` [N s/m, N m s/rad].
    K_i : numpy.ndarray, shape (3, 3)
        Integral gain on ``R^T xi`` [N/(m s), N m/(rad s)].
    poles : numpy.ndarray, shape (9,)
        Closed-loop poles of the linearised loop (s-plane, or z-plane if ``dt`` is set).
    method : str
        ``"pid"`` or ``"lqr"``.
    dt : float or None
        Sample time [s] of a discrete design.
    """

    K_p: np.ndarray
    K_d: np.ndarray
    K_i: np.ndarray
    poles: np.ndarray
    method: str
    dt: float | None = None

    def __post_init__(self) -> None:
        freeze_gains(self, ("K_p", "K_d", "K_i"))

    @property
    def K(self) -> np.ndarray:
        """Stacked feedback on ``z = [xi; eta; nu]``: ``[K_i, K_p, K_d]``, shape (3, 9)."""
        return np.hstack([self.K_i, self.K_p, self.K_d])


def dp_plant(M: object, D: object) -> tuple[np.ndarray, np.ndarray]:
    """Zero-speed DP plant with integrator, ``z = [xi; eta; nu]``: ``(A, B)`` (9, 9), (9, 3)."""
    M, D = check_mass_damping(M, D)
    A = np.zeros((9, 9))
    A[0:3, 3:6] = np.eye(3)
    A[3:6, 6:9] = np.eye(3)
    A[6:9, 6:9] = -np.linalg.solve(M, D)
    B = np.vstack([np.zeros((6, 3)), np.linalg.inv(M)])
    return A, B


def dp_plant_from_linearization(lin: LinearModel) -> tuple[np.ndarray, np.ndarray]:
    """Augment a 3 DOF linearisation (at zero speed) with the pose integrator ``xi_dot = eta``."""
    A6 = check_shape("lin.A", lin.A, (6, 6))
    B6 = check_shape("lin.B", lin.B, (6, 3))
    A = np.zeros((9, 9))
    A[0:3, 3:6] = np.eye(3)
    A[3:9, 3:9] = A6
    B = np.vstack([np.zeros((3, 3)), B6])
    return A, B


def dp_closed_loop(gains: DpGains, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Closed-loop matrix ``A - B [K_i, K_p, K_d]`` of a (9, 9) DP plant."""
    return A - B @ gains.K


def design_dp_pid(
    M: object,
    D: object,
    *,
    bandwidth: object | None = None,
    omega_n: object | None = None,
    damping: object = 1.0,
    integral_ratio: object = 0.25,
) -> DpGains:
    """PID gains placing each DOF at ``(s + a)(s^2 + 2 zeta w_n s + w_n^2)``, ``a = ratio w_n``.

    With ``W = diag(w_n)``, ``Z = diag(zeta)``, ``Ai = diag(a)``::

        K_p = M (W^2 + 2 Z W Ai),   K_d = M (2 Z W + Ai) - D,   K_i = M Ai W^2

    exact for any symmetric M (the closed loop ``M^-1``-decouples).

    Parameters
    ----------
    M, D : array_like, shape (3, 3)
    bandwidth : float or array_like (3,)
        -3 dB bandwidth per DOF [rad/s] of the dominant pair, converted to ``w_n``.
    omega_n : float or array_like (3,)
        Natural frequency per DOF [rad/s] instead of ``bandwidth`` (give exactly one).
    damping : float or array_like (3,)
    integral_ratio : float or array_like (3,)
        Integral pole over natural frequency (positive).

    Raises
    ------
    ParameterError
        If the closed loop is not Hurwitz.
    """
    M, D = check_mass_damping(M, D)
    z = per_dof("damping", damping)
    W = np.diag(natural_frequency(bandwidth, omega_n, z))
    Z = np.diag(z)
    Ai = np.diag(per_dof("integral_ratio", integral_ratio)) @ W
    K_p = M @ (W @ W + 2.0 * Z @ W @ Ai)
    K_d = M @ (2.0 * Z @ W + Ai) - D
    K_i = M @ Ai @ W @ W
    A, B = dp_plant(M, D)
    poles = np.linalg.eigvals(A - B @ np.hstack([K_i, K_p, K_d]))
    check_hurwitz(poles, what="DP closed loop A - B K")
    return DpGains(K_p=K_p, K_d=K_d, K_i=K_i, poles=poles, method="pid")


def design_dp_lqr(
    A: object,
    B: object,
    *,
    Q: object | None = None,
    R: object | None = None,
    max_integral: object = (0.5, 0.5, 0.2),
    max_error: object = (0.1, 0.1, 0.05),
    max_velocity: object = (0.1, 0.1, 0.1),
    max_force: object = (1.0, 1.0, 0.5),
    dt: float | None = None,
) -> DpGains:
    """LQR gains on the zero-speed DP plant ``z = [xi; eta; nu]`` (from `dp_plant` or
    `dp_plant_from_linearization`).

    Parameters
    ----------
    A, B : array_like, shapes (9, 9), (9, 3)
    Q, R : array_like, optional
        Weights; default by Bryson's rule from the ``max_*`` arguments.
    max_integral : float or (3,)
        Allowed ``xi`` [m s, m s, rad s].
    max_error : float or (3,)
        Allowed pose error [m, m, rad].
    max_velocity : float or (3,)
        Allowed velocity [m/s, m/s, rad/s].
    max_force : float or (3,)
        Allowed load [N, N, N m].
    dt : float, optional
        Discrete LQR on the ZOH-sampled plant (sample time [s]).
    """
    A = check_finite("A", check_shape("A", A, (9, 9)))
    B = check_finite("B", check_shape("B", B, (9, 3)))
    if Q is None:
        q = np.concatenate(
            [
                per_dof("max_integral", max_integral),
                per_dof("max_error", max_error),
                per_dof("max_velocity", max_velocity),
            ]
        )
        Q = np.diag(1.0 / q**2)
    if R is None:
        R = np.diag(1.0 / per_dof("max_force", max_force) ** 2)
    Q = check_finite("Q", check_shape("Q", Q, (9, 9)))
    R = check_finite("R", check_shape("R", R, (3, 3)))
    if dt is None:
        K, _, _ = control.lqr(A, B, Q, R)
        poles = check_hurwitz(np.linalg.eigvals(A - B @ K), what="DP closed loop A - B K")
    else:
        dt = check_positive("dt", dt)
        Ad, Bd = zoh(A, B, dt)
        K, _, _ = control.dlqr(Ad, Bd, Q, R)
        poles = check_schur(np.linalg.eigvals(Ad - Bd @ K), what="sampled DP loop")
    K = np.asarray(K, dtype=float)
    return DpGains(K_p=K[:, 3:6], K_d=K[:, 6:9], K_i=K[:, 0:3], poles=poles, method="lqr", dt=dt)
