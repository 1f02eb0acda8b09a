"""Constant-velocity pose-only Kalman filter (NumPy, vectorised over runs): the baseline.

The lab's current setup: state ``[eta; eta_dot]`` in NED (6), white-acceleration model of
intensity ``q_a`` per DOF, motion-capture pose updates, no vessel model and no load input::

    F = [[I, dt I], [0, I]],   Q = q_a^2 [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]],   H = [I, 0]

The body velocity estimate is ``nu = R(psi)^T eta_dot``.
"""

from __future__ import annotations

import numpy as np

from gnc.errors import check_positive, check_shape
from gnc.rt.angles import wrap_angle
from gnc.rt.kinematics import ned_to_body

__all__ = ["cv_filter"]


def cv_filter(
    z: object, *, dt: float, q_a: object, R: object, x0: object, P0: object
) -> tuple[np.ndarray, np.ndarray]:
    """Run the constant-velocity filter on pose sequences of several runs.

    Parameters
    ----------
    z : array_like
        Poses, (runs, steps, 3) ``[x, y, psi]`` [m, rad]; NaN rows are skipped (dropouts).
    dt : float
        Step [s].
    q_a : array_like
        White-acceleration intensities (3,) [m/s^2/sqrt(s), rad/s^2/sqrt(s)].
    R : array_like
        Pose covariance (3, 3).
    x0 : array_like
        Initial state (runs, 6) ``[eta; eta_dot]``.
    P0 : array_like
        Initial covariance (6, 6).

    Returns
    -------
    eta_hat : numpy.ndarray
        (runs, steps, 3), estimates after each update.
    nu_hat : numpy.ndarray
        (runs, steps, 3), body velocity ``R(psi_hat)^T eta_dot_hat``.
    """
    z = np.asarray(z, dtype=float)
    if z.ndim != 3 or z.shape[2] != 3:
        raise ValueError(f"z must be (runs, steps, 3), got {z.shape}")
    nr, ns, _ = z.shape
    dt = check_positive("dt", dt)
    q = check_shape("q_a", q_a, (3,))
    R = check_shape("R", R, (3, 3))
    x = check_shape("x0", x0, (nr, 6)).copy()
    P = np.broadcast_to(check_shape("P0", P0, (6, 6)), (nr, 6, 6)).copy()
    I3 = np.eye(3)
    F = np.block([[I3, dt * I3], [np.zeros((3, 3)), I3]])
    Qa = np.diag(q**2)
    Q = np.block([[dt**3 / 3 * Qa, dt**2 / 2 * Qa], [dt**2 / 2 * Qa, dt * Qa]])
    H = np.hstack([I3, np.zeros((3, 3))])
    eta_hat = np.empty((nr, ns, 3))
    nu_hat = np.empty((nr, ns, 3))
    for k in range(ns):
        x = x @ F.T
        P = F @ P @ F.T + Q
        zk = z[:, k, :]
        ok = np.all(np.isfinite(zk), axis=1)
        if np.any(ok):
            y = zk - x[:, 0:3]
            y[:, 2] = wrap_angle(y[:, 2])
            S = H @ P @ H.T + R
            K = np.linalg.solve(S, (P @ H.T).transpose(0, 2, 1)).transpose(0, 2, 1)
            dx = np.einsum("rij,rj->ri", K, y)
            IKH = np.eye(6) - K @ H
            Pj = IKH @ P @ IKH.transpose(0, 2, 1) + K @ R @ K.transpose(0, 2, 1)
            x = np.where(ok[:, None], x + dx, x)
            P = np.where(ok[:, None, None], 0.5 * (Pj + Pj.transpose(0, 2, 1)), P)
        eta_hat[:, k] = x[:, 0:3]
        nu_hat[:, k] = ned_to_body(x[:, 2], x[:, 3:6])
    return eta_hat, nu_hat
