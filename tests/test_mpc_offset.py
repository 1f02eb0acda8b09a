"""Offset-free MPC (`gnc.mpc.ocp`'s disturbance input ``d`` and target, `gnc.mpc.disturbance`):
the steady offset of DP under a constant current on the ideal plant.

Oracle for the offset without ``d``: the finite-horizon LQ law of the OCP linearised at rest,
solved here by batch least squares in NumPy (not the interior point, not the SQP), whose fixed
point under the current's load ``L`` is ``G_e e = (G_u - I) L`` (``u_0 = G_e e + G_u u_prev``
at rest, ``u_0 = u_prev = -L``). With the estimate fed as ``d`` the offset must vanish.
"""

from __future__ import annotations

import numpy as np
import pytest

from gnc.models import VesselModel, fleet, rk4
from gnc.models.integrators import step_jacobian
from gnc.mpc import MpcConfig, build_ocp
from gnc.mpc.disturbance import DISTURBANCE_STATE_SIZE, disturbance_estimator
from gnc.mpc.ocp import holding_load
from gnc.mpc.solver import mpc_function

VESSEL, DT, N = "voyager", 0.02, 20
CURRENT = np.array([0.04, -0.03])  # NED [m/s]


@pytest.fixture(scope="module")
def parts() -> dict:
    params = fleet.load(VESSEL)
    cfg = MpcConfig(N=N, dt=DT)
    model = VesselModel(params, dof=3)
    return {
        "params": params,
        "cfg": cfg,
        "F": mpc_function(params, cfg),
        "plant": rk4(model, DT),
        "model": model,
        "est": disturbance_estimator(params, dt=DT, T=cfg.disturbance_T),
    }


def _closed_loop(parts: dict, *, offset_free: bool, seconds: float) -> dict:
    """DP at the origin on the ideal plant (the model's RK4) in the current, the MPC's tau
    applied directly; ``d`` = the estimate or zero."""
    F, plant, est = parts["F"], parts["plant"], parts["est"]
    x, w = np.zeros(6), np.zeros(F.size1_in("w"))
    u, z = np.zeros(3), np.zeros(DISTURBANCE_STATE_SIZE)
    zeros = np.zeros(3 * (N + 1))
    for _ in range(round(seconds / DT)):
        z, d = (np.array(v).ravel() for v in est(z, x, u))
        out = F(x0=x, eta_ref=zeros, nu_ref=zeros, u_prev=u, w=w, mask=np.ones(3),
                d=d if offset_free else np.zeros(3))  # fmt: skip
        assert float(out["status"]) in (0.0, 1.0)
        u, w = np.array(out["tau"]).ravel(), np.array(out["w_next"]).ravel()
        x = np.array(plant(x, u, CURRENT)).ravel()
    return {"x": x, "u": u, "d": d}


def _lq_law(parts: dict) -> tuple[np.ndarray, np.ndarray]:
    """``u_0 = G_x x0 + G_u u_prev``: the unconstrained OCP linearised at rest (batch LQ)."""
    cfg = parts["cfg"]
    ocp = build_ocp(VESSEL, cfg)
    A, B = (np.array(m) for m in step_jacobian(parts["plant"])(np.zeros(6), np.zeros(3), 0))
    Q = np.diag(np.concatenate([cfg.weight("Q_eta"), cfg.weight("Q_nu")]))
    R = np.eye(3) * cfg.weight("R")[0]
    S = np.eye(3) * cfg.weight("R_rate")[0]
    # X = Phi x0 + Gam U over stages 1..N, U = [u_0; ...; u_{N-1}]
    Phi = np.vstack([np.linalg.matrix_power(A, k) for k in range(1, N + 1)])
    Gam = np.zeros((6 * N, 3 * N))
    for k in range(1, N + 1):
        for j in range(k):
            Gam[6 * (k - 1) : 6 * k, 3 * j : 3 * j + 3] = np.linalg.matrix_power(A, k - 1 - j) @ B
    Qb = np.kron(np.eye(N), Q)
    Qb[-6:, -6:] = ocp.P_N
    # rate terms: D U - E u_prev, D the first difference
    D = np.eye(3 * N) - np.eye(3 * N, k=-3)
    E = np.zeros((3 * N, 3))
    E[0:3] = np.eye(3)
    Sb, Rb = np.kron(np.eye(N), S), np.kron(np.eye(N), R)
    H = Gam.T @ Qb @ Gam + Rb + D.T @ Sb @ D
    # stage 0's state term e_0' Q e_0 does not depend on U
    Gx = -np.linalg.solve(H, Gam.T @ Qb @ Phi)[0:3]
    Gu = np.linalg.solve(H, D.T @ Sb @ E)[0:3]
    return Gx, Gu


def _current_load(parts: dict, psi: float) -> np.ndarray:
    """The body load [N, N, N m] of the current on the hull at rest at heading ``psi``."""
    model = parts["model"]
    _, M = holding_load(model)
    x = np.array([0.0, 0.0, psi, 0.0, 0.0, 0.0])
    acc = np.array(model.dynamics(x, np.zeros(3), CURRENT)).ravel()[3:6]
    return M @ acc


def test_constant_current_offset_closed_form_and_offset_free(parts) -> None:
    """Without ``d`` the steady pose offset equals the LQ law's fixed point (closed form, 2 %);
    with the estimate fed as ``d`` the offset is gone (below 1e-4 m / rad, < 1 % of it) and
    the estimate equals the current's load in NED."""
    plain = _closed_loop(parts, offset_free=False, seconds=30.0)
    assert np.max(np.abs(plain["x"][3:6])) < 1e-5  # at rest
    L = _current_load(parts, plain["x"][2])
    np.testing.assert_allclose(plain["u"], -L, atol=1e-5)
    Gx, Gu = _lq_law(parts)
    e_cf = np.linalg.solve(Gx[:, 0:3], (Gu - np.eye(3)) @ L)
    assert np.linalg.norm(plain["x"][0:3]) > 5e-3  # a real offset to remove
    np.testing.assert_allclose(plain["x"][0:3], e_cf, rtol=0.02, atol=2e-4)

    free = _closed_loop(parts, offset_free=True, seconds=30.0)
    assert np.max(np.abs(free["x"][0:3])) < max(1e-4, 0.01 * np.max(np.abs(e_cf)))
    L_free = _current_load(parts, free["x"][2])
    c, s = np.cos(free["x"][2]), np.sin(free["x"][2])
    d_true = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ L_free  # body -> NED
    np.testing.assert_allclose(free["d"], d_true, atol=2e-4)


def test_thruster_variant_is_offset_free(parts) -> None:
    """Variant ``thruster`` (its target: the R-weighted least-norm allocation of the holding
    load): with the estimate fed as ``d`` the pose offset under the current vanishes too."""
    cfg = MpcConfig(N=N, dt=DT, variant="thruster")
    F = mpc_function(parts["params"], cfg)
    plant, est = parts["plant"], parts["est"]
    x, w = np.zeros(6), np.zeros(F.size1_in("w"))
    up, tau, z = np.zeros(F.size1_in("u_prev")), np.zeros(3), np.zeros(DISTURBANCE_STATE_SIZE)
    zeros = np.zeros(3 * (N + 1))
    for _ in range(round(30.0 / DT)):
        z, d = (np.array(v).ravel() for v in est(z, x, tau))
        out = {k: np.array(v).ravel() for k, v in F(
            x0=x, eta_ref=zeros, nu_ref=zeros, u_prev=up, w=w, mask=np.ones(3), d=d
        ).items()}  # fmt: skip
        assert out["status"][0] in (0.0, 1.0)
        tau, w, up = out["tau"], out["w_next"], np.concatenate([out["f"], out["alpha"]])
        x = np.array(plant(x, tau, CURRENT)).ravel()
    L = _current_load(parts, x[2])
    np.testing.assert_allclose(tau, -L, atol=1e-5)  # holding the current's load
    assert np.max(np.abs(x[0:3])) < 1e-4, x
