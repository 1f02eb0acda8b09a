"""3 DOF kinematics in NumPy: the rotation ``R(psi)`` and the body <-> NED velocity maps.

Horizontal-plane model (Fossen 2021, eq. 2.64 and 7.2): pose ``eta = [x, y, psi]`` in NED
[m, m, rad], body velocity ``nu = [u, v, r]`` [m/s, m/s, rad/s], and::

    eta_dot = R(psi) nu,   R(psi) = [[cos psi, -sin psi, 0], [sin psi, cos psi, 0], [0, 0, 1]]

``R(psi)`` maps body-frame vectors (x forward, y starboard) to NED; ``R(psi)^T`` maps NED to
body. Every function broadcasts over leading axes: ``psi`` of shape ``(...)`` goes with
vectors of shape ``(..., 3)``. The CasADi twin of `Rz` is :func:`gnc.symbolic.Rz`.

Examples
--------
>>> Rz(np.pi / 2).round(12).tolist()
[[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
>>> body_to_ned(np.pi / 2, [1.0, 0.0, 0.1]).round(12).tolist()  # heading east: moves east
[0.0, 1.0, 0.1]
>>> dead_reckon([0.0, 0.0, 0.0], np.array([[1.0, 0.0, 0.0]] * 3), 0.5).tolist()
[[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 0.0, 0.0]]
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gnc.errors import ArgumentError, check_shape

__all__ = ["Rz", "body_to_ned", "dead_reckon", "ned_to_body"]


def Rz(psi: Any) -> np.ndarray:
    """The 3 DOF rotation ``R(psi)`` (body -> NED, Fossen 2021, eq. 2.64).

    Parameters
    ----------
    psi : float or array_like, shape (...)
        Heading [rad].

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
    """
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    R = np.zeros((*psi.shape, 3, 3))
    R[..., 0, 0], R[..., 0, 1] = c, -s
    R[..., 1, 0], R[..., 1, 1] = s, c
    R[..., 2, 2] = 1.0
    return R


def _rotate(psi: Any, vec: Any, sign: float) -> np.ndarray:
    """``R(sign psi) vec`` for ``sign`` +1 (body -> NED) or -1 (NED -> body)."""
    psi, vec = np.asarray(psi, dtype=float), np.asarray(vec, dtype=float)
    c, s = np.cos(psi), sign * np.sin(psi)
    out = np.empty(np.broadcast_shapes((*psi.shape, 3), vec.shape))
    out[..., 0] = c * vec[..., 0] - s * vec[..., 1]
    out[..., 1] = s * vec[..., 0] + c * vec[..., 1]
    out[..., 2] = vec[..., 2]
    return out


def body_to_ned(psi: Any, nu: Any) -> np.ndarray:
    """``R(psi) nu``: a body vector ``[u, v, r]`` as the NED rate ``[x_dot, y_dot, psi_dot]``.

    Parameters
    ----------
    psi : float or array_like, shape (...)
        Heading [rad].
    nu : array_like, shape (..., 3)
        Body-frame vector (velocity [m/s, m/s, rad/s], or any ``[X, Y, N]`` triple).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
    """
    return _rotate(psi, nu, 1.0)


def ned_to_body(psi: Any, v: Any) -> np.ndarray:
    """``R(psi)^T v``: a NED vector ``[v_N, v_E, psi_dot]`` in the body frame.

    Parameters
    ----------
    psi : float or array_like, shape (...)
        Heading [rad].
    v : array_like, shape (..., 3)
        NED-frame vector (e.g. ``eta_dot`` [m/s, m/s, rad/s], or a load ``[F_N, F_E, N]``).

    Returns
    -------
    numpy.ndarray, shape (..., 3)
    """
    return _rotate(psi, v, -1.0)


def dead_reckon(eta0: Any, nu: Any, dt: float) -> np.ndarray:
    """Poses from integrating ``eta_dot = R(psi) nu`` with forward Euler from ``eta0``.

    ``eta_{k+1} = eta_k + dt R(psi_k) nu_k``; the last velocity sample is not used.

    Parameters
    ----------
    eta0 : array_like, shape (3,)
        Initial NED pose ``[x, y, psi]`` [m, m, rad].
    nu : array_like, shape (n, 3)
        Body velocity ``[u, v, r]`` at each step [m/s, m/s, rad/s].
    dt : float
        Step [s].

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        ``eta_k`` for ``k = 0 .. n-1`` (heading not wrapped).
    """
    eta0 = check_shape("eta0", eta0, (3,))
    nu = check_shape("nu", nu, (None, 3))
    if nu.shape[0] == 0:
        raise ArgumentError("nu must hold at least one sample, got (0, 3)")
    psi = eta0[2] + np.concatenate([[0.0], np.cumsum(nu[:-1, 2]) * dt])
    v = body_to_ned(psi, nu)
    eta = np.empty((nu.shape[0], 3))
    eta[:, 0] = eta0[0] + np.concatenate([[0.0], np.cumsum(v[:-1, 0]) * dt])
    eta[:, 1] = eta0[1] + np.concatenate([[0.0], np.cumsum(v[:-1, 1]) * dt])
    eta[:, 2] = psi
    return eta
