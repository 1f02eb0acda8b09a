"""Shared helpers of the design package: input checks, stability checks, discretisation."""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from gnc.errors import ArgumentError, ParameterError, check_finite, check_positive, check_shape

__all__ = [
    "check_hurwitz",
    "check_mass_damping",
    "check_schur",
    "freeze_gains",
    "natural_frequency",
    "per_dof",
    "zoh",
]


def check_mass_damping(M: object, D: object) -> tuple[np.ndarray, np.ndarray]:
    """Validate a 3 DOF inertia ``M`` (SPD) and damping ``D`` (3x3) and return them as arrays."""
    M = check_finite("M", check_shape("M", M, (3, 3)))
    D = check_finite("D", check_shape("D", D, (3, 3)))
    Ms = 0.5 * (M + M.T)
    if np.min(np.linalg.eigvalsh(Ms)) <= 0.0:
        eig = np.linalg.eigvalsh(Ms)
        raise ParameterError(f"M must be positive definite, got eigenvalues {eig}")
    return M, D


def freeze_gains(obj: object, names: tuple[str, ...]) -> None:
    """Validate and freeze the (3, 3) gain matrices ``names`` and the ``poles`` of a frozen
    gains dataclass (read-only copies, so a design result cannot be altered in place)."""
    for name in names:
        arr = check_finite(name, check_shape(name, getattr(obj, name), (3, 3))).copy()
        arr.setflags(write=False)
        object.__setattr__(obj, name, arr)
    poles = np.asarray(obj.poles, dtype=complex).copy()  # type: ignore[attr-defined]
    poles.setflags(write=False)
    object.__setattr__(obj, "poles", poles)


def per_dof(name: str, value: object, *, positive: bool = True) -> np.ndarray:
    """Broadcast a scalar or a 3-vector (one entry per DOF: surge, sway, yaw) to shape (3,)."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    arr = check_finite(name, check_shape(name, arr, (3,)))
    if positive and np.any(arr <= 0.0):
        raise ArgumentError(f"{name} must be positive per DOF, got {arr.tolist()}")
    return arr


def _fmt_poles(poles: np.ndarray) -> str:
    return ", ".join(f"{complex(p):.4g}" for p in poles)


def check_hurwitz(poles: np.ndarray, *, what: str = "A - B K") -> np.ndarray:
    """Raise `ParameterError` naming the poles with ``Re >= 0``; return ``poles`` otherwise."""
    poles = np.asarray(poles, dtype=complex)
    bad = poles[poles.real >= 0.0]
    if bad.size:
        raise ParameterError(
            f"{what} is not Hurwitz: poles with non-negative real part: {_fmt_poles(bad)}"
        )
    return poles


def check_schur(poles: np.ndarray, *, what: str = "A_d - B_d K") -> np.ndarray:
    """Raise `ParameterError` naming the poles with ``|z| >= 1``; return ``poles`` otherwise."""
    poles = np.asarray(poles, dtype=complex)
    bad = poles[np.abs(poles) >= 1.0]
    if bad.size:
        raise ParameterError(
            f"{what} is not Schur stable: poles on or outside the unit circle: {_fmt_poles(bad)}"
        )
    return poles


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(Phi, Gamma)`` by one matrix exponential.

    ``expm([[A, B], [0, 0]] dt) = [[Phi, Gamma], [0, I]]`` (Van Loan).
    """
    dt = check_positive("dt", dt)
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A
    big[:n, n:] = B
    E = sla.expm(big * dt)
    return E[:n, :n], E[:n, n:]


def natural_frequency(bandwidth: object | None, omega_n: object | None, damping: np.ndarray):
    """Per-DOF natural frequency from exactly one of ``bandwidth`` (-3 dB) or ``omega_n``.

    ``w_b = w_n sqrt(1 - 2 zeta^2 + sqrt(4 zeta^4 - 4 zeta^2 + 2))`` (Fossen 2021, eq. 15.25).
    """
    if (bandwidth is None) == (omega_n is None):
        raise ArgumentError("give exactly one of bandwidth or omega_n")
    if omega_n is not None:
        return per_dof("omega_n", omega_n)
    wb = per_dof("bandwidth", bandwidth)
    z = damping
    return wb / np.sqrt(1.0 - 2.0 * z**2 + np.sqrt(4.0 * z**4 - 4.0 * z**2 + 2.0))
