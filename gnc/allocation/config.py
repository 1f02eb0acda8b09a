"""Frozen, validated option sets of the three allocators (NumPy only)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gnc.errors import ArgumentError, check_choice, check_positive

__all__ = ["DynamicConfig", "PinvConfig", "QpConfig"]


def _weights(name: str, value: tuple[float, ...] | None, *, strict: bool = True) -> None:
    if value is None:
        return
    arr = np.asarray(value, dtype=float)
    if arr.ndim != 1 or not np.all(np.isfinite(arr)) or np.any(arr <= 0.0 if strict else arr < 0):
        raise ArgumentError(f"{name} must be a tuple of positive numbers, got {value!r}")


def _dof(dof: int) -> None:
    check_choice("dof", dof, (3, 6))


@dataclass(frozen=True)
class PinvConfig:
    """Weighted pseudo-inverse allocation options.

    Parameters
    ----------
    dof : {3, 6}
        Allocated DOF (``[X, Y, N]`` or all six).
    thrust_weight : tuple of float, optional
        Weight per thruster (``W`` in ``min f^T W f``; default all 1).
    regularisation : float
        Relative Tikhonov term of the (iterated, hence exact) inverse of ``B W^-1 B^T``;
        keeps a failure-induced rank loss finite.
    refinements : int
        Iterations of the iterated Tikhonov inverse (each multiplies the residual by about
        ``regularisation / sigma_min^2``).
    """

    dof: int = 3
    thrust_weight: tuple[float, ...] | None = None
    regularisation: float = 1e-8
    refinements: int = 4

    def __post_init__(self) -> None:
        _dof(self.dof)
        _weights("thrust_weight", self.thrust_weight)
        check_positive("regularisation", self.regularisation)
        if not isinstance(self.refinements, int) or not 1 <= self.refinements <= 20:
            raise ArgumentError(f"refinements must be an int in [1, 20], got {self.refinements!r}")


@dataclass(frozen=True)
class QpConfig:
    """Constrained QP allocation options.

    ``min 1/2 f^T W f + sum_j w_j (q1 |s_j| + 1/2 q2 s_j^2)`` subject to ``B f - s = tau``,
    the actuator limits (azimuth disc as the inscribed regular ``n_polygon``-gon with vertices
    at angles ``2 pi k / n_polygon``) and, with ``rate_limits``, ``|f - f_prev| <= rate dt``;
    azimuths with ``slew_rate_rad_s`` or ``forbidden_sectors_rad`` also keep their force in a
    per-step convex angle sector (see `gnc.allocation.qp`).
    The L1 part makes the slack exact (zero) whenever the demand is feasible and ``q1`` exceeds
    the multipliers; the quadratic part makes the optimum unique when it is not.

    Parameters
    ----------
    dof : {3, 6}
        Allocated DOF.
    dt : float
        Sample time [s] of the rate limits.
    thrust_weight : tuple of float, optional
        Weight per thruster (default all 1).
    tau_priority : tuple of float, optional
        Relative weight ``w_j`` of each generalised-force error (``(1, 1, 10)`` puts yaw
        before surge and sway); default `gnc.allocation._core.load_error_weights`: 1 on
        forces, ``1 / l^2`` [1/m^2] on moments (``l`` the thrusters' RMS arm).
    slack_l1, slack_quadratic : float
        ``q1`` [1/N] and ``q2`` [1/N^2] (times ``w_j``).
    n_polygon : int
        Sides of the azimuth polygon (>= 16).
    rate_limits : bool
        Enforce each thruster's ``rate_limit_N_s`` per step from the previous forces.
    max_iter : int
        Iterations of the dual semismooth Newton solver (each ends at the maximiser of the
        piecewise quadratic dual along its direction or a few kinks along it), plus
        one last step if still moving; the limits hold exactly whatever the count.
    """

    dof: int = 3
    dt: float = 0.02
    thrust_weight: tuple[float, ...] | None = None
    tau_priority: tuple[float, ...] | None = None
    slack_l1: float = 1e3
    slack_quadratic: float = 1e3
    n_polygon: int = 16
    rate_limits: bool = True
    max_iter: int = 30

    def __post_init__(self) -> None:
        _dof(self.dof)
        check_positive("dt", self.dt)
        _weights("thrust_weight", self.thrust_weight)
        _weights("tau_priority", self.tau_priority)
        if self.tau_priority is not None and len(self.tau_priority) != self.dof:
            raise ArgumentError(
                f"tau_priority must have {self.dof} entries, got {self.tau_priority!r}"
            )
        check_positive("slack_l1", self.slack_l1)
        check_positive("slack_quadratic", self.slack_quadratic)
        if not isinstance(self.n_polygon, int) or self.n_polygon < 16:
            raise ArgumentError(f"n_polygon must be an int >= 16, got {self.n_polygon!r}")
        if not isinstance(self.max_iter, int) or not 1 <= self.max_iter <= 200:
            raise ArgumentError(f"max_iter must be an int in [1, 200], got {self.max_iter!r}")


@dataclass(frozen=True)
class DynamicConfig:
    """Maneuvering-based dynamic allocation (CLF filter + exact discrete CBF) options.

    Parameters
    ----------
    dof : {3, 6}
        Allocated DOF.
    dt : float
        Sample time [s]; must not exceed the barrier time constant ``rho``.
    gamma : float
        Steepest-descent gain of the null-space (thrust-magnitude) update [1/s].
    mu : float
        Gain of the tracking term of the null-space update [1/s]; ``mu dt < 1``.
    rho : float
        Barrier time constant [s] (class-K gain ``1/rho``): ``h(f_next) >= (1 - dt/rho) h(f)``.
    zeta : float
        Regularisation [N] of the CLF feedback ``-U e / (|e| + zeta)``; needs ``U dt < 2 zeta``
        for every actuator's rate ``U``.
    tracking_weight : float
        Weight ``c`` of the generalised-force tracking term ``c |B f_next - tau|_Q^2`` of the
        per-step CLF-CBF QP (a soft CLF on the manifold ``B f = tau``); it keeps the
        prioritised generalised force when actuators saturate.
    newton_iterations : int
        Most semismooth Newton steps of the per-step CLF-CBF QP (warm-started, stopped early
        once converged; every candidate is feasible, so the limits hold whatever the count).
    smoothing : float
        Exponential smoothing factor ``r`` in ``(0, 1]`` of the estimated tau derivative.
    default_rate_limit_N_s : float
        Rate ``U`` [N/s] of thrusters without ``rate_limit_N_s``.
    thrust_weight : tuple of float, optional
        Weight per thruster (default all 1).
    tau_priority : tuple of float, optional
        Weights ``Q`` of the generalised-force error (``(1, 1, 10)``: yaw before surge, sway);
        default `gnc.allocation._core.load_error_weights`: 1 on forces, ``1 / l^2`` [1/m^2]
        on moments (``l`` the thrusters' RMS arm), so N m and N are weighed alike.
    azimuth_weight : float
        Weight [1] of the azimuth deviation from ``azimuth_ref_rad`` (force component normal
        to the reference direction) in the null-space cost; 0 disables it.
    azimuth_ref_rad : tuple of float, optional
        Reference angle per azimuth thruster, in layout order (default 0).
    """

    dof: int = 3
    dt: float = 0.02
    gamma: float = 0.1
    mu: float = 0.5
    rho: float = 0.1
    zeta: float = 0.01
    tracking_weight: float = 1e3
    newton_iterations: int = 4
    smoothing: float = 0.1
    default_rate_limit_N_s: float = 0.5
    thrust_weight: tuple[float, ...] | None = None
    tau_priority: tuple[float, ...] | None = None
    azimuth_weight: float = 0.0
    azimuth_ref_rad: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        _dof(self.dof)
        for name in ("dt", "gamma", "mu", "rho", "zeta", "default_rate_limit_N_s"):
            check_positive(name, getattr(self, name))
        check_positive("tracking_weight", self.tracking_weight)
        if not isinstance(self.newton_iterations, int) or not 1 <= self.newton_iterations <= 50:
            raise ArgumentError(
                f"newton_iterations must be an int in [1, 50], got {self.newton_iterations!r}"
            )
        check_positive("azimuth_weight", self.azimuth_weight, strict=False)
        if self.dt > self.rho:
            raise ArgumentError(
                "dt must not exceed the barrier time constant rho, "
                f"got dt={self.dt}, rho={self.rho}"
            )
        if self.mu * self.dt >= 1.0:
            raise ArgumentError(f"need mu * dt < 1, got mu={self.mu}, dt={self.dt}")
        if self.gamma * self.dt >= 1.0:
            raise ArgumentError(f"need gamma * dt < 1, got gamma={self.gamma}, dt={self.dt}")
        if not 0.0 < self.smoothing <= 1.0:
            raise ArgumentError(f"smoothing must be in (0, 1], got {self.smoothing!r}")
        _weights("thrust_weight", self.thrust_weight)
        _weights("tau_priority", self.tau_priority)
        if self.tau_priority is not None and len(self.tau_priority) != self.dof:
            raise ArgumentError(
                f"tau_priority must have {self.dof} entries, got {self.tau_priority!r}"
            )
