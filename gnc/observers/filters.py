"""Per-tick NumPy wrappers of the observer Functions (no CasADi import).

The wrappers call the Functions through the runtime call interface
``runtime[name](**inputs) -> mapping of output arrays``, so they work unchanged with the
compiled library (`gnc.rt.runtime.load`) and with ``gnc.codegen.casadi_runtime`` (the same
interface and output shapes). Outputs are copied (runtime buffers are reused).

Measurements holding NaN or inf are rejected with a `MeasurementWarning` and counted, never
passed to the filter.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from gnc.errors import ArgumentError, check_finite, check_positive, check_shape
from gnc.rt.stateful import Stateful

__all__ = ["Ekf", "MeasurementWarning", "PassiveObserver", "warn_rejected"]


class MeasurementWarning(UserWarning):
    """A measurement was rejected before reaching the filter (NaN or inf entries)."""


def warn_rejected(kind: str, count: int, *, stacklevel: int) -> None:
    """Warn that a ``kind`` measurement with NaN/inf was rejected (``count`` so far)."""
    warnings.warn(
        f"{kind} measurement with NaN/inf rejected ({count} so far)",
        MeasurementWarning,
        stacklevel=stacklevel + 1,
    )


def _chi2_ppf(p: float, m: int) -> float:
    # Wilson-Hilferty would do, but scipy is a dependency of gnc; import lazily.
    from scipy.stats import chi2

    return float(chi2.ppf(p, m))


class Ekf:
    """Extended Kalman filter holding ``x_hat`` and ``P``; one call per tick.

    Parameters
    ----------
    runtime : mapping-like
        ``runtime[name](**inputs)`` interface holding ``<prefix>_<variant>_predict`` and the
        ``_update_*`` Functions you call.
    prefix : str
        ``model.prefix``, e.g. ``"voyager_3dof"``.
    dt : float
        Step of the compiled predict Function [s].
    x0 : array_like
        Initial state estimate, (n,) (``[eta; nu]`` then the bias, if any).
    P0 : array_like
        Initial covariance, (n, n), symmetric positive definite.
    Q : array_like
        Process noise covariance per step ``dt``, (n, n).
    R_pose, R_imu, R_velocity : array_like or None
        Measurement covariances (None: that update is not available).
    gate_probability : float
        NIS gate probability; threshold ``chi2.ppf(p, m)``. ``1.0`` disables the gate.
    variant : {"ekf", "ekf_bias"}
        Which Function set to call.
    nu_c : array_like or None
        Known NED current passed to the model (default: zero, 2 or 3 entries).
    recover : bool
        Pose updates through the recovering gate ``<prefix>_<variant>_update_pose_recover``
        (`gnc.observers.ekf`: covariance inflation after consecutive rejections, then a
        re-initialisation from the measurement), as the fused control tick runs them; False:
        the plain NIS gate.

    Attributes
    ----------
    n_gated : int
        Updates rejected by the NIS gate.
    n_invalid : int
        Measurements rejected for NaN/inf entries.
    nis : float
        NIS of the last update attempt (NaN if none).
    rejected_streak : int
        Consecutive pose updates rejected by the gate (``recover``: the gate's own count).
    n_reinit : int
        Re-initialisations from a pose measurement (``recover`` only).
    """

    def __init__(
        self,
        runtime: Any,
        *,
        prefix: str,
        dt: float,
        x0: object,
        P0: object,
        Q: object,
        R_pose: object | None = None,
        R_imu: object | None = None,
        R_velocity: object | None = None,
        gate_probability: float = 0.9999,
        variant: str = "ekf",
        nu_c: object | None = None,
        recover: bool = False,
    ) -> None:
        self._rt = runtime
        self.dt = check_positive("dt", dt)
        x0 = check_finite("x0", np.asarray(x0, dtype=float).reshape(-1))
        n = x0.size
        self.n = n
        self._x = x0.copy()
        self._P = check_finite("P0", check_shape("P0", P0, (n, n))).copy()
        self._Q = check_finite("Q", check_shape("Q", Q, (n, n))).copy()
        dof = 3 if n in (6, 9) else 6
        self.dof = dof
        self._R = {}
        for key, R in (("pose", R_pose), ("imu", R_imu), ("velocity", R_velocity)):
            if R is not None:
                R = check_finite(f"R_{key}", np.atleast_2d(np.asarray(R, dtype=float)))
                self._R[key] = R
        p = float(gate_probability)
        if not 0.0 < p <= 1.0:
            raise ArgumentError(f"gate_probability must be in (0, 1], got {p}")
        self._gate = {
            k: (np.inf if p >= 1.0 else _chi2_ppf(p, R.shape[0])) for k, R in self._R.items()
        }
        self._nu_c = np.zeros(2 if dof == 3 else 3) if nu_c is None else np.asarray(nu_c, float)
        base = f"{prefix}_{variant}"
        self._names = {
            r: f"{base}_{r}" for r in ("predict", "update_pose", "update_imu", "update_velocity")
        }
        self.recover = bool(recover)
        self._streak = np.zeros(1)
        self.n_reinit = 0
        self.n_gated = 0
        self.n_invalid = 0
        self.n_updates = 0
        self.nis = float("nan")

    @property
    def x_hat(self) -> np.ndarray:
        """State estimate (copy), (n,): ``[eta; nu]`` (and the bias)."""
        return self._x.copy()

    @property
    def P(self) -> np.ndarray:
        """Covariance (copy), (n, n)."""
        return self._P.copy()

    @property
    def gate(self) -> dict[str, float]:
        """NIS thresholds per measurement kind."""
        return dict(self._gate)

    def reset(self, x0: object, P0: object) -> None:
        """Re-initialise the estimate and covariance."""
        self._x = check_finite("x0", check_shape("x0", x0, (self.n,))).copy()
        self._P = check_finite("P0", check_shape("P0", P0, (self.n, self.n))).copy()
        self._streak[0] = 0.0

    def predict(self, tau: object, dt: float | None = None) -> np.ndarray:
        """Propagate over ``dt`` (an integer multiple of the compiled step) with load ``tau``.

        Parameters
        ----------
        tau : array_like
            Commanded load ``[X, Y, N]`` (3 DOF) [N, N m], body frame, held over ``dt``.
        dt : float, optional
            Interval [s]; default the compiled step.

        Returns
        -------
        numpy.ndarray
            The new ``x_hat`` (copy).
        """
        tau = check_finite("tau", check_shape("tau", tau, (self.dof,)))
        k = 1
        if dt is not None:
            k = round(float(dt) / self.dt)
            if k < 1 or abs(k * self.dt - float(dt)) > 1e-9 * max(1.0, float(dt)):
                raise ArgumentError(
                    f"dt must be a positive integer multiple of the compiled step {self.dt} s, "
                    f"got {dt}"
                )
        f = self._rt[self._names["predict"]]
        for _ in range(k):
            out = f(x=self._x, P=self._P, tau=tau, nu_c=self._nu_c, Q=self._Q)
            self._x = np.array(out["x_next"], dtype=float).reshape(self.n)
            self._P = np.array(out["P_next"], dtype=float).reshape(self.n, self.n)
        return self._x.copy()

    @property
    def rejected_streak(self) -> int:
        """Consecutive pose updates rejected by the gate."""
        return int(self._streak[0])

    def _update(self, kind: str, z: object, **extra: object) -> bool:
        if kind not in self._R:
            raise ArgumentError(f"no R_{kind} was given; this Ekf cannot update_{kind}")
        R = self._R[kind]
        z = np.asarray(z, dtype=float).reshape(-1)
        if z.shape != (R.shape[0],):
            raise ArgumentError(f"z must be ({R.shape[0]},) for update_{kind}, got {z.shape}")
        if not np.all(np.isfinite(z)):
            self.n_invalid += 1
            warn_rejected(kind, self.n_invalid, stacklevel=3)
            return False
        recover = kind == "pose" and self.recover
        if recover:
            f = self._rt[f"{self._names['update_pose']}_recover"]
            out = f(x=self._x, P=self._P, c=self._streak, z=z, R=R, gate=self._gate[kind])
        else:
            f = self._rt[self._names[f"update_{kind}"]]
            out = f(x=self._x, P=self._P, z=z, R=R, gate=self._gate[kind], **extra)
        self.nis = float(np.asarray(out["nis"]).reshape(-1)[0])
        ok = float(np.asarray(out["accepted"]).reshape(-1)[0]) > 0.5
        self.n_updates += 1
        if recover:  # the gate's own count, inflated P on a rejection, a re-initialisation
            self._streak[0] = float(np.asarray(out["c_next"]).reshape(-1)[0])
            self.n_reinit += int(float(np.asarray(out["reinit"]).reshape(-1)[0]) > 0.5)
        else:
            self._streak[0] = 0.0 if ok else self._streak[0] + 1.0
        if recover or ok:
            self._x = np.array(out["x_next"], dtype=float).reshape(self.n)
            self._P = np.array(out["P_next"], dtype=float).reshape(self.n, self.n)
        if not ok:
            self.n_gated += 1
        return ok

    def update_pose(self, z: object) -> bool:
        """Motion-capture pose update, ``z = [x, y, psi]`` (3 DOF) or ``eta`` (6 DOF) [m, rad].

        Returns True if accepted (False: gated out or NaN; the estimate is unchanged, with
        ``recover`` the covariance may have been inflated). With ``recover`` a
        re-initialisation from ``z`` counts as accepted.
        """
        return self._update("pose", z)

    def update_imu(self, z: object, tau: object) -> bool:
        """IMU update, ``z = [r, f_x, f_y]`` (3 DOF) or ``[p, q, r, f_x, f_y, f_z]`` (6 DOF)."""
        tau = check_finite("tau", check_shape("tau", tau, (self.dof,)))
        return self._update("imu", z, tau=tau, nu_c=self._nu_c)

    def update_velocity(self, z: object) -> bool:
        """Body-velocity update, ``z = nu`` [m/s, rad/s]."""
        return self._update("velocity", z)


class PassiveObserver:
    """Nonlinear passive observer holding its state; one `step` per tick.

    Parameters
    ----------
    runtime : mapping-like
        Holds ``<prefix>_passive_observer``.
    prefix : str
        ``model.prefix`` (3 DOF).
    x0 : array_like or None
        Initial observer state (15,) ``[xi (6); eta (3); nu (3); b (3)]``; default zeros.
    omega_wave : float
        Peak frequency ``2 pi / T_p`` [rad/s] of the sea the wave model is tuned to; 0 (the
        default): calm water, no wave model (`gnc.observers.passive`).
    """

    def __init__(
        self,
        runtime: Any,
        *,
        prefix: str,
        x0: object | None = None,
        omega_wave: float = 0.0,
    ) -> None:
        x0 = np.zeros(15) if x0 is None else check_shape("x0", x0, (15,))
        self._s = Stateful(runtime[f"{prefix}_passive_observer"], "x", x0)
        self.omega_wave = float(omega_wave)
        if not (math.isfinite(self.omega_wave) and self.omega_wave >= 0.0):
            raise ArgumentError(f"omega_wave must be >= 0 rad/s, got {omega_wave!r}")
        self.n_invalid = 0
        self._out: dict[str, np.ndarray] = {}

    @property
    def state(self) -> np.ndarray:
        """Observer state (copy), (15,)."""
        return self._s.state.copy()

    def step(self, y: object | None, tau: object) -> dict[str, np.ndarray]:
        """Advance one step with pose measurement ``y`` (None/NaN: dead reckoning).

        Returns
        -------
        dict
            Copies of ``eta_hat``, ``nu_hat``, ``b_hat``, ``eta_w_hat`` (each (3,)).
        """
        tau = check_finite("tau", check_shape("tau", tau, (3,)))
        valid = 1.0
        if y is None:
            y, valid = np.zeros(3), 0.0
        else:
            y = check_shape("y", y, (3,))
            if not np.all(np.isfinite(y)):
                self.n_invalid += 1
                warn_rejected("pose", self.n_invalid, stacklevel=2)
                y, valid = np.zeros(3), 0.0
        out = self._s.call(y=y, tau=tau, valid=valid, omega_wave=self.omega_wave)
        self._out = {k: out[k] for k in ("eta_hat", "nu_hat", "b_hat", "eta_w_hat")}
        return dict(self._out)
