"""The interior-point QP's warm start (`gnc.mpc.ipm`, the RTI's per-tick QP): started from a
perturbed problem's solution it reaches the same optimum as a cold start in fewer iterations,
and the five stage kernels give the same Newton step as a dense KKT solve."""

from __future__ import annotations

import numpy as np
from mpc_random_qp import NR, NX, NZ, N, qp_solver, random_mpc_qp, solve_qp


def test_warm_start_same_optimum_fewer_iterations() -> None:
    rng = np.random.default_rng(7)
    qp = random_mpc_qp(rng)
    S = qp_solver("t_ipm_warm", qp, max_iter=60, tol=1e-10)
    nc = qp["C"].shape[0]
    zeros_c = np.zeros((nc, N + 1))
    cold = solve_qp(S, qp, np.zeros((NZ, N + 1)), zeros_c, zeros_c)
    # the next tick's QP: the same structure, a moved initial state and linear terms
    nxt = dict(qp, xi0=qp["xi0"] + 0.02, h=qp["h"] + 0.05 * rng.standard_normal(qp["h"].shape))
    ref = solve_qp(S, nxt, np.zeros((NZ, N + 1)), zeros_c, zeros_c)
    warm = solve_qp(S, nxt, cold["z"], cold["t"], cold["lam"])
    n_warm, n_ref = warm["iters"].item(), ref["iters"].item()
    assert n_warm < n_ref < 60, (n_warm, n_ref)
    np.testing.assert_allclose(warm["z"], ref["z"], atol=1e-7)
    # feasible: dynamics and rows
    Z = warm["z"]
    np.testing.assert_allclose(Z[:NX, 0], nxt["xi0"], atol=1e-12)
    for k in range(N):
        A = nxt["A"][:, k * NX : (k + 1) * NX]
        B = nxt["B"][:, k * NR : (k + 1) * NR]
        x_next = A @ Z[:NX, k] + B @ Z[NX : NX + NR, k] + nxt["b"][:, k]
        np.testing.assert_allclose(Z[:NX, k + 1], x_next, atol=1e-7)
    assert np.max(qp["C"] @ Z - nxt["d"]) <= 1e-8


def test_first_iteration_is_the_dense_newton_step() -> None:
    """One Mehrotra iteration (max_iter = 1) from a given interior point equals the same
    predictor-corrector step computed with a dense solve of the whole KKT system (NumPy)."""
    rng = np.random.default_rng(11)
    qp = random_mpc_qp(rng)
    S1 = qp_solver("t_ipm_one", qp, max_iter=1, tol=1e-300, warm_floor=1e-300, warm_mu=0.0)
    C, d = qp["C"], qp["d"]
    nc, N1 = C.shape[0], N + 1
    z = 0.1 * rng.standard_normal((NZ, N1))
    t = rng.uniform(0.5, 1.5, (nc, N1))
    lam = rng.uniform(0.5, 1.5, (nc, N1))
    got = solve_qp(S1, qp, z, t, lam)
    # dense reference: variables [z (all stages); nu (dynamics multipliers, x_0 and N steps)]
    n_z = NZ * N1
    Hd = np.zeros((n_z, n_z))
    for k in range(N1):
        Hd[k * NZ : (k + 1) * NZ, k * NZ : (k + 1) * NZ] = qp["H"][k]
    Eq = np.zeros((NX * N1, n_z))
    e = np.zeros(NX * N1)
    Eq[:NX, :NX] = np.eye(NX)
    e[:NX] = qp["xi0"]
    for k in range(N):
        r = slice((k + 1) * NX, (k + 2) * NX)
        Eq[r, k * NZ : k * NZ + NX] = -qp["A"][:, k * NX : (k + 1) * NX]
        Eq[r, k * NZ + NX : k * NZ + NX + NR] = -qp["B"][:, k * NR : (k + 1) * NR]
        Eq[r, (k + 1) * NZ : (k + 1) * NZ + NX] = np.eye(NX)
        e[r] = qp["b"][:, k]
    Cb = np.kron(np.eye(N1), C)
    zv, tv, lv, dv = z.T.ravel(), t.T.ravel(), lam.T.ravel(), d.T.ravel()
    hv = qp["h"].T.ravel()

    def newton(r_tl: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        # H dz + C^T dl + E^T dnu = -(H z + h + C^T lam + E^T nu) with nu chosen freely (the
        # Riccati solve returns the new z, so solve for z_new = z + dz directly)
        D = lv / tv
        r_C = Cb @ zv + tv - dv
        K = np.block([[Hd + Cb.T @ (D[:, None] * Cb), Eq.T], [Eq, np.zeros((Eq.shape[0],) * 2)]])
        g = hv + Cb.T @ (lv - r_tl / tv + D * (r_C - Cb @ zv))
        sol = np.linalg.solve(K, np.concatenate([-g, e]))
        dz = sol[:n_z] - zv
        dt = -r_C - Cb @ dz
        dl = -(r_tl + lv * dt) / tv
        return dz, dt, dl

    def max_step(v: np.ndarray, dv_: np.ndarray) -> float:
        neg = dv_ < 0
        return min(1.0, float(np.min(-v[neg] / dv_[neg]))) if neg.any() else 1.0

    dz, dt, dl = newton(tv * lv)
    a_aff = min(max_step(tv, dt), max_step(lv, dl))
    mu = tv @ lv / tv.size
    mu_aff = (tv + a_aff * dt) @ (lv + a_aff * dl) / tv.size
    sigma = (mu_aff / mu) ** 3
    dz, dt2, dl2 = newton(tv * lv + dt * dl - sigma * mu)
    a = 0.995 * min(max_step(tv, dt2), max_step(lv, dl2))
    np.testing.assert_allclose(got["z"].T.ravel(), zv + a * dz, atol=1e-10)
    np.testing.assert_allclose(got["t"].T.ravel(), tv + a * dt2, atol=1e-10)
    np.testing.assert_allclose(got["lam"].T.ravel(), lv + a * dl2, atol=1e-10)
