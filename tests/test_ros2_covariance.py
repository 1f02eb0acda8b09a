"""The EKF covariance reaches the ROS 2 odometry: the real stack (compiled Voyager bundle)
exposes it as `ControlStack.P_hat`, the loop adapter passes it on as `TickOutput.P_hat`, and
the odometry carries it rotated into ENU / FLU; the passive observer has none (unknown)."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.hardware import dds as dds
from gnc.hardware.gnc_stack import GncStackAdapter
from gnc.hardware.interfaces import Command
from gnc.rt import runtime
from gnc.rt.stack import ControlStack


@pytest.fixture(scope="module")
def rt(voyager_library):
    return runtime.load(voyager_library)


def _run(rt, observer, n=150):
    stack = ControlStack(rt, observer=observer)
    ad = GncStackAdapter(stack)
    rng = np.random.default_rng(0)
    R = rt.manifest.ekf.R_pose
    out = None
    for k in range(n):  # a vessel holding still, measured with the EKF's own pose noise
        pose = rng.multivariate_normal(np.zeros(3), R)
        out = ad.tick(0.02 * k, pose, None, Command(mode="dp", eta_ref=np.zeros(3)))
    return stack, out


def test_ekf_covariance_is_published_rotated(rt):
    stack, out = _run(rt, "ekf")
    P = out.P_hat
    assert P is not None and P.shape == (6, 6)
    np.testing.assert_array_equal(P, stack.P_hat)
    np.testing.assert_allclose(P, P.T, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(P) > 0.0)
    ekf = rt.manifest.ekf
    # filtered: each position/heading variance below its prior and below what one measurement
    # alone gives plus a period's prediction, and above the process noise it is predicted with
    for i in range(3):
        assert ekf.Q[i, i] <= P[i, i] < min(ekf.P0[i, i], 2.0 * ekf.R_pose[i, i] + ekf.Q[i, i])
    msg = dds.odometry_from_state(out.x_hat, t_wall=0.0, P=P)
    C = np.asarray(msg.pose.covariance).reshape(6, 6)
    T = np.asarray(msg.twist.covariance).reshape(6, 6)
    # x_enu = y_ned, y_enu = x_ned, yaw_enu = -psi (+ const); vx = u, vy = -v, wz = -r
    assert (C[0, 0], C[1, 1], C[5, 5]) == (P[1, 1], P[0, 0], P[2, 2])
    assert (C[0, 1], C[0, 5], C[1, 5]) == (P[0, 1], -P[1, 2], -P[0, 2])
    assert (T[0, 0], T[1, 1], T[5, 5]) == (P[3, 3], P[4, 4], P[5, 5])
    assert (T[0, 1], T[0, 5], T[1, 5]) == (-P[3, 4], -P[3, 5], P[4, 5])


def test_passive_observer_has_no_covariance(rt):
    stack, out = _run(rt, "passive", n=5)
    assert stack.P_hat is None and out.P_hat is None
    msg = dds.odometry_from_state(out.x_hat, t_wall=0.0, P=out.P_hat)
    assert msg.pose.covariance[0] == -1.0 and not any(msg.pose.covariance[1:])
    assert msg.twist.covariance[0] == -1.0
