"""Frame changes between the vessel's NED/FRD conventions and ROS's ENU/FLU (REP-103, REP-105).

The vessel side computes in the basin's NED frame with a body frame x forward, y starboard,
z down (FRD; Fossen). ROS nodes expect a world frame x east, y north, z up (ENU; the
``odom`` / ``map`` frames of REP-105) and a body frame x forward, y left, z up (FLU;
``base_link`` of REP-103). The two fixed frame changes are

- NED -> ENU: ``T_w = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]`` (``x_enu = y_ned``,
  ``y_enu = x_ned``, ``z_enu = -z_ned``; a half turn about ``(1, 1, 0)/sqrt(2)``),
- FRD -> FLU: ``T_b = diag(1, -1, -1)`` (y and z negated; a half turn about x),

both their own inverses. A body attitude ``R_ned_frd`` (body -> NED) becomes
``R_enu_flu = T_w R_ned_frd T_b``; for a level vessel the ENU yaw is ``pi/2 - psi_ned``.
Body velocities and rates map with ``T_b`` (``v``, ``w``, ``q``, ``r`` negated); a covariance
``P`` of a linear change ``y = J x`` maps to ``J P J^T``.

ROS conventions kept here: quaternions in the order ``(x, y, z, w)`` with ``w >= 0``;
covariances 6x6, row-major, in the order ``(x, y, z, rot x, rot y, rot z)`` (pose, in the
world frame) and ``(vx, vy, vz, wx, wy, wz)`` (twist, in the child frame). The 3 DOF estimate
does not observe heave, roll and pitch: their variances are `UNOBSERVED_VARIANCE` (1e6, the
"very large variance" REP-105 consumers such as robot_localization read as unknown), their
correlations zero. An estimate without any covariance (the passive observer) gives
`unknown_covariance`: ``-1`` in element 0 and zeros elsewhere (the sensor_msgs convention).

Only NumPy and the standard library are imported (the module runs on the vessel).

Examples
--------
A point 1 m north, 2 m east, 0.5 m below the origin, and a vessel heading north:

>>> enu_from_ned([1.0, 2.0, 0.5]).tolist()
[2.0, 1.0, -0.5]
>>> round(yaw_enu_from_ned(0.0), 6)  # north is +90 deg from ENU x (east)
1.570796
>>> vessel_quaternion_enu_flu(0.0, 0.0, 0.0).round(6).tolist()  # (x, y, z, w)
[0.0, 0.0, 0.707107, 0.707107]
"""

from __future__ import annotations

import math

import numpy as np

from gnc.errors import ArgumentError, check_shape
from gnc.rt.angles import wrap_angle

__all__ = [
    "T_FRD_FLU",
    "T_NED_ENU",
    "UNOBSERVED_VARIANCE",
    "enu_from_ned",
    "flu_from_frd",
    "ned_from_enu",
    "pose_covariance_enu",
    "quaternion_from_matrix",
    "quaternion_from_yaw",
    "rotation_ned_frd",
    "twist_covariance_flu",
    "unknown_covariance",
    "vessel_quaternion_enu_flu",
    "yaw_enu_from_ned",
    "yaw_from_quaternion",
    "yaw_ned_from_enu",
]

#: NED <-> ENU change of world-frame coordinates (its own inverse).
T_NED_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: FRD <-> FLU change of body-frame coordinates (its own inverse).
T_FRD_FLU = np.diag([1.0, -1.0, -1.0])
#: Variance [m^2, rad^2, (m/s)^2, (rad/s)^2] published for a quantity the 3 DOF estimate does not
#: observe (heave, roll, pitch and their rates).
UNOBSERVED_VARIANCE = 1e6


def enu_from_ned(p_ned: object) -> np.ndarray:
    """World-frame vector(s) NED -> ENU: ``(x, y, z) -> (y, x, -z)``.

    Parameters
    ----------
    p_ned : array_like, shape (3,) or (n, 3)
        Positions [m] or velocities [m/s] in NED.

    Returns
    -------
    numpy.ndarray
        The same vector(s) in ENU.
    """
    p = np.asarray(p_ned, dtype=float)
    if p.shape[-1:] != (3,):
        raise ArgumentError(f"p_ned must end in a dimension of 3, got shape {p.shape}")
    return p @ T_NED_ENU.T + 0.0


def ned_from_enu(p_enu: object) -> np.ndarray:
    """World-frame vector(s) ENU -> NED (the same swap and sign: the change is an involution)."""
    p = np.asarray(p_enu, dtype=float)
    if p.shape[-1:] != (3,):
        raise ArgumentError(f"p_enu must end in a dimension of 3, got shape {p.shape}")
    return p @ T_NED_ENU.T + 0.0


def flu_from_frd(v_frd: object) -> np.ndarray:
    """Body-frame vector(s) FRD <-> FLU: ``(x, y, z) -> (x, -y, -z)`` (velocities, rates
    ``(p, q, r) -> (p, -q, -r)``, forces, moments; an involution, so also FLU -> FRD)."""
    v = np.asarray(v_frd, dtype=float)
    if v.shape[-1:] != (3,):
        raise ArgumentError(f"v_frd must end in a dimension of 3, got shape {v.shape}")
    return v * np.array([1.0, -1.0, -1.0]) + 0.0  # + 0.0: no -0.0 in a message


def yaw_enu_from_ned(psi_ned: float) -> float:
    """ENU yaw of a level vessel [rad] in ``[-pi, pi)``: ``pi/2 - psi_ned`` (heading from north,
    clockwise -> angle from east, anticlockwise)."""
    return float(wrap_angle(0.5 * math.pi - float(psi_ned)))


def yaw_ned_from_enu(yaw_enu: float) -> float:
    """NED heading [rad] in ``[-pi, pi)`` of an ENU yaw: ``pi/2 - yaw_enu``."""
    return float(wrap_angle(0.5 * math.pi - float(yaw_enu)))


def rotation_ned_frd(phi: float, theta: float, psi: float) -> np.ndarray:
    """Body -> NED rotation ``R = Rz(psi) Ry(theta) Rx(phi)`` (zyx Euler angles [rad], Fossen)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
            [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
            [-st, ct * sf, ct * cf],
        ]
    )


def quaternion_from_matrix(R: object) -> np.ndarray:
    """Unit quaternion ``(x, y, z, w)`` (ROS order, ``w >= 0``) of a rotation matrix.

    Shepperd's method: the largest of the four squared components is taken from the diagonal,
    the others from the off-diagonal sums, so the result is accurate for every rotation.
    """
    m = check_shape("R", R, (3, 3))
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    cands = (tr, m[0, 0], m[1, 1], m[2, 2])
    k = int(np.argmax(cands))
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif k == 1:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif k == 2:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    out = np.array(q)
    out /= np.linalg.norm(out)
    return -out if out[3] < 0.0 else out


def quaternion_from_yaw(yaw: float) -> np.ndarray:
    """Quaternion ``(x, y, z, w)`` of a rotation by ``yaw`` [rad] about z (``w >= 0``)."""
    h = 0.5 * float(wrap_angle(float(yaw), upper=True))
    return np.array([0.0, 0.0, math.sin(h), math.cos(h)])


def vessel_quaternion_enu_flu(phi: float, theta: float, psi: float) -> np.ndarray:
    """Attitude of ``base_link`` (FLU) in the ENU world frame, ``(x, y, z, w)``, from the NED/FRD
    zyx Euler angles ``(phi, theta, psi)`` [rad]: the quaternion of
    ``T_NED_ENU R_ned_frd T_FRD_FLU``."""
    return quaternion_from_matrix(T_NED_ENU @ rotation_ned_frd(phi, theta, psi) @ T_FRD_FLU)


def yaw_from_quaternion(q: object) -> float:
    """Yaw [rad] of the x axis of a quaternion ``(x, y, z, w)``, projected on the horizontal
    plane (``atan2(R[1, 0], R[0, 0])``); the quaternion is normalised first.

    Raises
    ------
    ArgumentError
        ``q`` is not 4 finite numbers of norm above 1e-6 (no rotation to take a yaw from).
    """
    a = np.asarray(q, dtype=float).reshape(-1)
    if a.size != 4 or not np.all(np.isfinite(a)):
        raise ArgumentError(f"a quaternion must be 4 finite numbers, got {a.tolist()}")
    n = float(np.linalg.norm(a))
    if n < 1e-6:
        raise ArgumentError(f"a quaternion must have a nonzero norm, got {n:.3g}")
    x, y, z, w = a / n
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _embed(J: np.ndarray, P: np.ndarray, unobserved: tuple[int, ...]) -> np.ndarray:
    C = J @ P @ J.T
    C = 0.5 * (C + C.T)
    for i in unobserved:
        C[i, i] = UNOBSERVED_VARIANCE
    return C


#: d(x, y, z, roll, pitch, yaw)_ENU / d(x, y, psi)_NED of a level vessel.
_J_POSE = np.zeros((6, 3))
_J_POSE[0, 1] = _J_POSE[1, 0] = 1.0
_J_POSE[5, 2] = -1.0
#: d(vx, vy, vz, wx, wy, wz)_FLU / d(u, v, r)_FRD.
_J_TWIST = np.zeros((6, 3))
_J_TWIST[0, 0] = 1.0
_J_TWIST[1, 1] = -1.0
_J_TWIST[5, 2] = -1.0


def pose_covariance_enu(P_eta: object) -> np.ndarray:
    """ROS pose covariance (6, 6) in the ENU world frame of a 3 DOF NED pose covariance.

    Parameters
    ----------
    P_eta : array_like, shape (3, 3)
        Covariance of ``[x, y, psi]`` (NED) [m^2, m rad, rad^2].

    Returns
    -------
    numpy.ndarray
        ``J P J^T`` in the order ``(x, y, z, rot x, rot y, rot z)`` (ENU), with
        ``x_enu = y_ned``, ``y_enu = x_ned``, ``yaw_enu = pi/2 - psi`` (so ``d yaw = -d psi``);
        z, roll, pitch unobserved (`UNOBSERVED_VARIANCE`, zero correlation). Flatten with
        ``.ravel()`` (row-major) for a message.
    """
    return _embed(_J_POSE, check_shape("P_eta", P_eta, (3, 3)), (2, 3, 4))


def twist_covariance_flu(P_nu: object) -> np.ndarray:
    """ROS twist covariance (6, 6) in the FLU body frame of a 3 DOF FRD velocity covariance.

    Parameters
    ----------
    P_nu : array_like, shape (3, 3)
        Covariance of ``[u, v, r]`` (FRD body) [(m/s)^2, m/s rad/s, (rad/s)^2].

    Returns
    -------
    numpy.ndarray
        ``J P J^T`` in the order ``(vx, vy, vz, wx, wy, wz)`` (FLU): ``vx = u``, ``vy = -v``,
        ``wz = -r``; heave, roll and pitch rates unobserved (`UNOBSERVED_VARIANCE`).
    """
    return _embed(_J_TWIST, check_shape("P_nu", P_nu, (3, 3)), (2, 3, 4))


def unknown_covariance() -> np.ndarray:
    """The ROS "covariance unknown" matrix (6, 6): ``-1`` in element ``[0, 0]``, zeros elsewhere."""
    C = np.zeros((6, 6))
    C[0, 0] = -1.0
    return C
