"""Independent rigid-body oracle: Newton-Euler in the inertial frame vs the body-frame model."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from gnc.models import Restoring, RigidBody, VesselModel, VesselParams
from gnc.models.params import skew


def _bare_body() -> VesselParams:
    I_g = np.array([[1.2, 0.1, -0.05], [0.1, 2.5, 0.08], [-0.05, 0.08, 3.1]])
    return VesselParams(
        name="bare",
        display_name="bare rigid body",
        L=1.0,
        B=0.3,
        T=0.1,
        rigid_body=RigidBody(m=12.0, r_g=np.array([0.05, -0.02, 0.03]), I_g=I_g),
        M_A=np.zeros((6, 6)),
        D=np.zeros((6, 6)),
        restoring=Restoring(),
    )


def _euler_from_R(R: np.ndarray) -> np.ndarray:
    return np.array(
        [np.arctan2(R[2, 1], R[2, 2]), -np.arcsin(R[2, 0]), np.arctan2(R[1, 0], R[0, 0])]
    )


def _R_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = (
        np.cos(phi),
        np.sin(phi),
        np.cos(theta),
        np.sin(theta),
        np.cos(psi),
        np.sin(psi),
    )
    Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    return Rz @ Ry @ Rx


def test_body_frame_model_equals_inertial_newton_euler() -> None:
    """Zero added mass, damping and restoring: 20 s of tumbling agree to 1e-8."""
    p = _bare_body()
    m, r_g, I_g = p.m, p.rigid_body.r_g, p.rigid_body.I_g
    model = VesselModel(p, dof=6)
    F_b = np.array([0.4, -0.3, 0.2])  # body-fixed force at CO [N]
    M_b = np.array([0.05, -0.04, 0.03])  # body-fixed moment about CO [N m]
    tau = np.concatenate([F_b, M_b])
    eta0 = np.array([0.1, -0.2, 0.05, 0.2, -0.3, 0.4])
    nu0 = np.array([0.3, -0.1, 0.05, 0.4, -0.3, 1.1])

    # Oracle state: CG position (NED), CG velocity (NED), R (9), angular momentum about CG (NED).
    R0 = _R_from_euler(*eta0[3:])
    w0 = nu0[3:]
    p_cg0 = eta0[:3] + R0 @ r_g
    v_cg0 = R0 @ (nu0[:3] + np.cross(w0, r_g))
    h0 = R0 @ I_g @ w0
    I_inv = np.linalg.inv(I_g)

    def newton_euler(_t: float, s: np.ndarray) -> np.ndarray:
        R = s[6:15].reshape(3, 3)
        h = s[15:18]
        w_b = I_inv @ (R.T @ h)
        F_n = R @ F_b
        M_cg_n = R @ (M_b - np.cross(r_g, F_b))
        return np.concatenate([s[3:6], F_n / m, (R @ skew(w_b)).ravel(), M_cg_n])

    def body(_t: float, x: np.ndarray) -> np.ndarray:
        return np.array(model.dynamics(x, tau, np.zeros(3))).ravel()

    t_eval = np.linspace(0.0, 20.0, 201)
    opts = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-12, "t_eval": t_eval}
    ref = solve_ivp(newton_euler, (0, 20), np.concatenate([p_cg0, v_cg0, R0.ravel(), h0]), **opts)
    got = solve_ivp(body, (0, 20), np.concatenate([eta0, nu0]), **opts)
    assert ref.success and got.success
    worst = 0.0
    for k in range(len(t_eval)):
        R_ref = ref.y[6:15, k].reshape(3, 3)
        x = got.y[:, k]
        R = _R_from_euler(*x[3:6])
        assert abs(np.cos(x[4])) > 0.05, "test trajectory must stay clear of the Euler singularity"
        p_co_ref = ref.y[0:3, k] - R_ref @ r_g
        w_b_ref = I_inv @ (R_ref.T @ ref.y[15:18, k])
        v_co_ref = R_ref.T @ ref.y[3:6, k] - np.cross(w_b_ref, r_g)
        worst = max(
            worst,
            np.abs(R - R_ref).max(),
            np.abs(x[0:3] - p_co_ref).max(),
            np.abs(x[6:9] - v_co_ref).max(),
            np.abs(x[9:12] - w_b_ref).max(),
        )
    # The body did tumble: the attitude went far from the start.
    assert np.abs(ref.y[6:15, -1] - R0.ravel()).max() > 0.5
    assert worst < 1e-8, worst
