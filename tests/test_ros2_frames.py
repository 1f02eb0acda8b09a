"""NED/FRD -> ENU/FLU frame changes (REP-103/105) against scipy's rotations composed from the
two fixed frame-change quaternions, and the covariance rotation against a Monte Carlo oracle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gnc.errors import ArgumentError
from gnc.hardware import ros_frames as rf

# The fixed frame changes as scipy rotations, built from their geometric description alone:
# NED -> ENU is a half turn about (1, 1, 0)/sqrt(2), FRD -> FLU a half turn about x.
W = Rotation.from_rotvec(math.pi * np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0))
B = Rotation.from_rotvec([math.pi, 0.0, 0.0])
RNG = np.random.default_rng(17)


def _same_rotation(q1: np.ndarray, q2: np.ndarray) -> bool:
    return min(np.linalg.norm(q1 - q2), np.linalg.norm(q1 + q2)) < 1e-12


def test_fixed_frame_changes_are_the_half_turns():
    np.testing.assert_allclose(W.as_matrix(), rf.T_NED_ENU, atol=1e-15)
    np.testing.assert_allclose(B.as_matrix(), rf.T_FRD_FLU, atol=1e-15)
    # north is ENU y, east is ENU x, down is -z
    np.testing.assert_allclose(rf.enu_from_ned([1.0, 0.0, 0.0]), [0.0, 1.0, 0.0])
    np.testing.assert_allclose(rf.enu_from_ned([0.0, 1.0, 0.0]), [1.0, 0.0, 0.0])
    np.testing.assert_allclose(rf.enu_from_ned([0.0, 0.0, 1.0]), [0.0, 0.0, -1.0])
    p = RNG.normal(size=(20, 3))
    np.testing.assert_allclose(rf.enu_from_ned(p), W.apply(p), atol=1e-12)
    np.testing.assert_allclose(rf.ned_from_enu(rf.enu_from_ned(p)), p, atol=1e-15)
    np.testing.assert_allclose(rf.flu_from_frd(p), B.apply(p), atol=1e-12)
    with pytest.raises(ArgumentError, match="dimension of 3"):
        rf.enu_from_ned([1.0, 2.0])


@pytest.mark.parametrize("k", range(40))
def test_attitude_quaternion_matches_scipy_composition(k):
    phi, theta = RNG.uniform(-0.6, 0.6, size=2)
    psi = RNG.uniform(-math.pi, math.pi)
    if k < 10:  # the level vessel of the 3 DOF estimate
        phi = theta = 0.0
    body_in_ned = Rotation.from_euler("ZYX", [psi, theta, phi])  # Fossen's zyx convention
    oracle = (W * body_in_ned * B).as_quat()  # scipy: (x, y, z, w), the ROS order
    q = rf.vessel_quaternion_enu_flu(phi, theta, psi)
    assert q[3] >= 0.0 and abs(np.linalg.norm(q) - 1.0) < 1e-12
    assert _same_rotation(q, oracle), (q, oracle)
    np.testing.assert_allclose(rf.rotation_ned_frd(phi, theta, psi), body_in_ned.as_matrix(),
                               atol=1e-12)  # fmt: skip
    if k < 10:
        # level: a pure yaw of pi/2 - psi about ENU z
        yaw = rf.yaw_enu_from_ned(psi)
        assert abs(math.remainder(yaw - (math.pi / 2 - psi), 2 * math.pi)) < 1e-12
        assert _same_rotation(rf.quaternion_from_yaw(yaw), q)
        assert abs(math.remainder(rf.yaw_from_quaternion(q) - yaw, 2 * math.pi)) < 1e-12
        assert abs(math.remainder(rf.yaw_ned_from_enu(yaw) - psi, 2 * math.pi)) < 1e-12


def test_quaternion_from_matrix_covers_every_branch():
    for R in Rotation.random(200, random_state=3):
        q = rf.quaternion_from_matrix(R.as_matrix())
        assert _same_rotation(q, R.as_quat())
    for axis in np.eye(3):  # half turns: the trace branch cannot be used
        R = Rotation.from_rotvec(math.pi * axis)
        assert _same_rotation(rf.quaternion_from_matrix(R.as_matrix()), R.as_quat())


def test_heading_examples():
    # heading north (psi 0) is ENU yaw +90 deg, east (psi 90 deg) is ENU yaw 0
    assert rf.yaw_enu_from_ned(0.0) == pytest.approx(math.pi / 2)
    assert rf.yaw_enu_from_ned(math.pi / 2) == pytest.approx(0.0)
    assert rf.yaw_enu_from_ned(-math.pi / 2) == pytest.approx(-math.pi)
    with pytest.raises(ArgumentError, match="nonzero norm"):
        rf.yaw_from_quaternion([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ArgumentError, match="finite"):
        rf.yaw_from_quaternion([0.0, 0.0, math.nan, 1.0])


def _random_spd(n: int) -> np.ndarray:
    A = RNG.normal(size=(n, n))
    return A @ A.T / n + 0.05 * np.eye(n)


def test_covariances_against_monte_carlo_of_the_nonlinear_conversion():
    """Samples of the NED/FRD state, each converted with scipy's rotations (position by W,
    yaw of the composed attitude, body velocity and rate by B): their sample covariance is
    the published one."""
    mu = np.array([1.0, -2.0, 0.7, 0.3, -0.1, 0.05])
    D = np.diag([0.2, 0.2, 0.1, 0.1, 0.1, 0.06])  # standard deviations [m, rad, m/s, rad/s]
    P = D @ _random_spd(6) @ D
    n = 40000
    xs = RNG.multivariate_normal(mu, P, size=n)
    pos = W.apply(np.column_stack([xs[:, 0], xs[:, 1], np.zeros(n)]))
    level = np.column_stack([xs[:, 2], np.zeros(n), np.zeros(n)])  # zyx: psi, theta, phi
    att = W * Rotation.from_euler("ZYX", level) * B
    yaw = np.unwrap(att.as_euler("ZYX")[:, 0])
    vel = B.apply(np.column_stack([xs[:, 3], xs[:, 4], np.zeros(n)]))
    rate = B.apply(np.column_stack([np.zeros(n), np.zeros(n), xs[:, 5]]))
    pose_s = np.cov(np.column_stack([pos[:, 0], pos[:, 1], yaw]).T)
    twist_s = np.cov(np.column_stack([vel[:, 0], vel[:, 1], rate[:, 2]]).T)
    C_pose = rf.pose_covariance_enu(P[:3, :3])
    C_twist = rf.twist_covariance_flu(P[3:, 3:])
    idx = [0, 1, 5]  # x, y, rot z / vx, vy, wz
    tol = 0.04 * np.sqrt(np.outer(np.diag(pose_s), np.diag(pose_s)))
    assert np.all(np.abs(C_pose[np.ix_(idx, idx)] - pose_s) < tol)
    tol = 0.04 * np.sqrt(np.outer(np.diag(twist_s), np.diag(twist_s)))
    assert np.all(np.abs(C_twist[np.ix_(idx, idx)] - twist_s) < tol)
    for C in (C_pose, C_twist):
        np.testing.assert_array_equal(np.diag(C)[2:5], [rf.UNOBSERVED_VARIANCE] * 3)
        off = C.copy()
        off[np.ix_(idx, idx)] = 0.0
        np.fill_diagonal(off, 0.0)
        assert not off.any()  # unobserved axes uncorrelated
        np.testing.assert_array_equal(C, C.T)
    # exact signs: x_enu = y_ned, yaw_enu = -psi, vy = -v, wz = -r
    assert C_pose[0, 1] == pytest.approx(P[1, 0]) and C_pose[0, 5] == pytest.approx(-P[1, 2])
    assert C_twist[0, 1] == pytest.approx(-P[3, 4]) and C_twist[1, 5] == pytest.approx(P[4, 5])


def test_unknown_covariance_is_the_ros_convention():
    C = rf.unknown_covariance()
    assert C.shape == (6, 6) and C.ravel()[0] == -1.0 and not C.ravel()[1:].any()
