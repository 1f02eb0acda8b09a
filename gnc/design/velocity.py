"""Velocity-loop (PI-RFF) gain design: LQR and pole placement on the error system.

The PI-RFF law (testbed paper) on the 3 DOF plant ``M nu_dot + D nu = tau``::

    nu_err = nu - nu_d,   xi_dot = nu_err
    a_d = nu_d_dot - K_p nu_err - K_i xi,   tau_cmd = M a_d + D nu_d

gives the error system ``z = [xi; nu_err]``::

    z_dot = A z + B mu,   A = [[0, I], [0, -M^-1 D]],   B = [0; I],   mu = -[K_i, K_p] z

The discrete-time variants design for the sampled loop actually run by
`gnc.control.PiRff`: ``xi`` integrated by forward Euler, ``mu`` held over the sample::

    xi_{k+1} = xi_k + dt e_k,   e_{k+1} = Phi e_k + Gamma mu_k
    Phi = expm(-M^-1 D dt),   Gamma = int_0^dt expm(-M^-1 D s) ds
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
from gnc.errors import ArgumentError, check_finite, check_positive, check_shape
from gnc.models.integrators import LinearModel

__all__ = [
    "VelocityGains",
    "design_velocity_bandwidth",
    "design_velocity_lqr",
    "design_velocity_place",
    "mass_damping_from_linearization",
    "omega_n_from_bandwidth",
    "velocity_error_system",
    "velocity_error_system_discrete",
]


@dataclass(frozen=True)
class VelocityGains:
    """Result of a velocity-loop design.

    Attributes
    ----------
    K_p : numpy.ndarray, shape (3, 3)
        Proportional gain on ``nu - nu_d`` [1/s].
    K_i : numpy.ndarray, shape (3, 3)
        Integral gain on ``xi`` [1/s^2].
    poles : numpy.ndarray, shape (6,)
        Closed-loop poles of the error system: s-plane [rad/s] for a continuous design,
        z-plane for a discrete one (``dt`` set).
    method : str
        ``"lqr"``, ``"place"`` or ``"bandwidth"``.
    dt : float or None
        Controller sample time [s] of a discrete design, ``None`` for continuous.
    """

    K_p: np.ndarray
    K_i: np.ndarray
    poles: np.ndarray
    method: str
    dt: float | None = None

    def __post_init__(self) -> None:
        freeze_gains(self, ("K_p", "K_i"))

    @property
    def K(self) -> np.ndarray:
        """Stacked feedback ``K = [K_i, K_p]``, shape (3, 6)."""
        return np.hstack([self.K_i, self.K_p])

    @property
    def continuous_poles(self) -> np.ndarray:
        """Closed-loop poles in the s-plane (``log(z) / dt`` for a discrete design) [rad/s]."""
        if self.dt is None:
            return self.poles
        return np.log(self.poles.astype(complex)) / self.dt


def velocity_error_system(M: object, D: object) -> tuple[np.ndarray, np.ndarray]:
    """Continuous error system ``(A, B)`` of the PI-RFF loop, shapes (6, 6) and (6, 3).

    Examples
    --------
    >>> import numpy as np
    >>> A, B = velocity_error_system(np.eye(3), 2 * np.eye(3))
    >>> A[3:, 3:].diagonal().tolist(), B[3:].diagonal().tolist()
    ([-2.0, -2.0, -2.0], [1.0, 1.0, 1.0])
    """
    M, D = check_mass_damping(M, D)
    A = np.zeros((6, 6))
    A[:3, 3:] = np.eye(3)
    A[3:, 3:] = -np.linalg.solve(M, D)
    B = np.vstack([np.zeros((3, 3)), np.eye(3)])
    return A, B


def velocity_error_system_discrete(
    M: object, D: object, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Sampled error system ``(A_d, B_d)`` of the run-time loop (forward-Euler integrator, ZOH).

    Returns
    -------
    A_d : numpy.ndarray, shape (6, 6)
        ``[[I, dt I], [0, Phi]]``.
    B_d : numpy.ndarray, shape (6, 3)
        ``[0; Gamma]``.
    """
    M, D = check_mass_damping(M, D)
    dt = check_positive("dt", dt)
    Phi, Gamma = zoh(-np.linalg.solve(M, D), np.eye(3), dt)
    A_d = np.block([[np.eye(3), dt * np.eye(3)], [np.zeros((3, 3)), Phi]])
    B_d = np.vstack([np.zeros((3, 3)), Gamma])
    return A_d, B_d


def mass_damping_from_linearization(lin: LinearModel) -> tuple[np.ndarray, np.ndarray]:
    """Recover ``(M, D)`` from a 3 DOF linearisation: ``nu_dot = -M^-1 D nu + M^-1 tau``.

    Parameters
    ----------
    lin : LinearModel
        ``gnc.models.linearize`` of a 3 DOF model (``A`` (6, 6), ``B`` (6, 3)).
    """
    A = check_shape("lin.A", lin.A, (6, 6))
    B = check_shape("lin.B", lin.B, (6, 3))
    M = np.linalg.inv(B[3:, :])
    D = -M @ A[3:, 3:]
    return M, D


def _finish(K: np.ndarray, A: np.ndarray, B: np.ndarray, method: str, dt: float | None):
    K = np.real_if_close(np.asarray(K, dtype=float))
    poles = np.linalg.eigvals(A - B @ K)
    if dt is None:
        check_hurwitz(poles, what="velocity error system A - B K")
    else:
        check_schur(poles, what="sampled velocity error system A_d - B_d K")
    return VelocityGains(K_p=K[:, 3:], K_i=K[:, :3], poles=poles, method=method, dt=dt)


def design_velocity_lqr(
    M: object,
    D: object,
    *,
    Q: object | None = None,
    R: object | None = None,
    max_integral: object = 0.5,
    max_error: object = (0.05, 0.05, 0.1),
    max_accel: object = (0.2, 0.2, 0.5),
    dt: float | None = None,
) -> VelocityGains:
    """LQR gains ``K = [K_i, K_p]`` minimising ``int z^T Q z + mu^T R mu``.

    Parameters
    ----------
    M, D : array_like, shape (3, 3)
        Design-model inertia [kg, kg m^2] and linear damping [N s/m, N m s/rad].
    Q : array_like, shape (6, 6), optional
        State weight on ``z = [xi; nu_err]``. Default: Bryson's rule
        ``diag(1/max_integral^2, 1/max_error^2)``.
    R : array_like, shape (3, 3), optional
        Input weight on ``mu`` [m/s^2, rad/s^2]. Default: ``diag(1/max_accel^2)``.
    max_integral, max_error, max_accel : float or array_like (3,)
        Allowed ``xi`` [m, m, rad], ``nu_err`` [m/s, m/s, rad/s] and ``mu`` for Bryson's rule.
    dt : float, optional
        Controller sample time [s]: discrete LQR (``control.dlqr``) on the sampled error system.

    Returns
    -------
    VelocityGains

    Raises
    ------
    ParameterError
        If the closed loop is not Hurwitz (continuous) or not Schur (discrete).

    Examples
    --------
    >>> import numpy as np
    >>> g = design_velocity_lqr(np.diag([16.4, 27.4, 1.35]), np.diag([3.4, 3.4, 0.31]))
    >>> bool(np.all(g.poles.real < 0))
    True
    """
    if dt is None:
        A, B = velocity_error_system(M, D)
    else:
        A, B = velocity_error_system_discrete(M, D, dt)
    if Q is None:
        q = np.concatenate([per_dof("max_integral", max_integral), per_dof("max_error", max_error)])
        Q = np.diag(1.0 / q**2)
    if R is None:
        R = np.diag(1.0 / per_dof("max_accel", max_accel) ** 2)
    Q = check_finite("Q", check_shape("Q", Q, (6, 6)))
    R = check_finite("R", check_shape("R", R, (3, 3)))
    if dt is None:
        K, _, _ = control.lqr(A, B, Q, R)
    else:
        K, _, _ = control.dlqr(A, B, Q, R)
    return _finish(K, A, B, "lqr", dt)


def design_velocity_place(
    M: object, D: object, *, poles: object, dt: float | None = None
) -> VelocityGains:
    """Pole placement (``control.place``) of the error system.

    Parameters
    ----------
    M, D : array_like, shape (3, 3)
    poles : array_like, shape (6,)
        Desired closed-loop poles: s-plane [rad/s]; for a discrete design (``dt`` set) they are
        mapped to ``exp(s dt)``. No pole may repeat more than 3 times (rank of B).
    dt : float, optional
        Controller sample time [s].
    """
    p = np.asarray(poles, dtype=complex)
    if p.shape != (6,):
        raise ArgumentError(f"poles must be (6,), got {p.shape}")
    check_hurwitz(p, what="requested poles")
    if dt is None:
        A, B = velocity_error_system(M, D)
        target = p
    else:
        A, B = velocity_error_system_discrete(M, D, dt)
        target = np.exp(p * dt)
    K = control.place(A, B, target)
    return _finish(K, A, B, "place", dt)


def omega_n_from_bandwidth(bandwidth: object, damping: object) -> np.ndarray:
    """Natural frequency of ``w_n^2 / (s^2 + 2 zeta w_n s + w_n^2)`` with a -3 dB ``bandwidth``.

    ``w_b = w_n sqrt(1 - 2 zeta^2 + sqrt(4 zeta^4 - 4 zeta^2 + 2))`` (Fossen 2021, eq. 15.25).
    """
    return natural_frequency(bandwidth, None, per_dof("damping", damping))


def design_velocity_bandwidth(
    M: object,
    D: object,
    *,
    bandwidth: object | None = None,
    omega_n: object | None = None,
    damping: object = 1.0,
    dt: float | None = None,
) -> VelocityGains:
    """Gains placing each DOF's error poles at ``s^2 + 2 zeta w_n s + w_n^2``.

    Continuous: ``K_i = W^2``, ``K_p = 2 Z W - M^-1 D`` (exact for any M, D: the closed loop
    decouples). Discrete (``dt``): per-DOF placement of ``z = exp(s dt)`` on the sampled model,
    which needs ``M^-1 D`` diagonal.

    Parameters
    ----------
    M, D : array_like, shape (3, 3)
    bandwidth : float or array_like (3,)
        Closed-loop -3 dB bandwidth per DOF [rad/s] (converted by `omega_n_from_bandwidth`).
    omega_n : float or array_like (3,)
        Natural frequency per DOF [rad/s] instead of ``bandwidth`` (give exactly one).
    damping : float or array_like (3,)
        Relative damping ratio per DOF (positive).
    dt : float, optional
        Controller sample time [s].
    """
    M, D = check_mass_damping(M, D)
    z = per_dof("damping", damping)
    wn = natural_frequency(bandwidth, omega_n, z)
    MiD = np.linalg.solve(M, D)
    # s-plane roots of s^2 + 2 z w s + w^2, one pair per DOF
    s1 = -z * wn + np.sqrt((z**2 - 1.0).astype(complex)) * wn
    s2 = -z * wn - np.sqrt((z**2 - 1.0).astype(complex)) * wn
    if dt is None:
        A, B = velocity_error_system(M, D)
        K = np.hstack([np.diag(wn**2), 2.0 * np.diag(z * wn) - MiD])
        return _finish(K, A, B, "bandwidth", None)
    dt = check_positive("dt", dt)
    if np.max(np.abs(MiD - np.diag(np.diag(MiD)))) > 1e-12 * max(1.0, np.abs(MiD).max()):
        raise ArgumentError(
            "a discrete bandwidth design needs M^-1 D diagonal; use design_velocity_place "
            "or design_velocity_lqr for a coupled model"
        )
    A, B = velocity_error_system_discrete(M, D, dt)
    phi = np.diag(A[3:, 3:])
    gam = np.diag(B[3:, :])
    zs = np.real(np.exp(s1 * dt) + np.exp(s2 * dt))
    zp = np.real(np.exp(s1 * dt) * np.exp(s2 * dt))
    # char. poly per DOF: z^2 + (g kp - phi - 1) z + (phi - g kp + dt g ki)
    kp = (phi + 1.0 - zs) / gam
    ki = (zp - phi + gam * kp) / (dt * gam)
    K = np.hstack([np.diag(ki), np.diag(kp)])
    return _finish(K, A, B, "bandwidth", dt)
