"""do-mpc, the MPC peer users know, solves the same OCP (gnc.mpc.dompc) to the same optimum as
the compiled solver chain's converged mode (the whole input sequence, both variants)."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.mpc import MpcConfig, build_ocp
from gnc.mpc.dompc import dompc_controller
from gnc.mpc.solver import mpc_function


# do-mpc calls numpy functions on CasADi values (casadi's FutureWarning about it, issue #2959)
@pytest.mark.filterwarnings("ignore::FutureWarning")
@pytest.mark.parametrize("variant", ["tau", "thruster"])
def test_dompc_reaches_the_same_optimum(variant: str) -> None:
    cfg = MpcConfig(
        N=10, variant=variant, solver="sqp", max_iter=60, tol=1e-6, qp_tol=1e-13,
        qp_max_iter=60,
    )  # fmt: skip
    F = mpc_function("voyager", cfg)
    ocp = build_ocp("voyager", cfg)
    N = cfg.N
    x0 = np.array([0.4, -0.3, 0.5, 0.05, -0.02, 0.03])
    goal = np.array([-0.5, 0.8, -0.4])
    eta_ref, nu_ref = np.tile(goal, N + 1), np.zeros(3 * (N + 1))
    mask = np.ones(F.size1_in("mask"))
    if variant == "tau":
        u_prev = np.array([0.05, -0.1, 0.02])
    else:
        a = np.array([0.2, -0.1])
        u_prev = np.array([0.1, 0.3 * np.cos(a[0]), 0.3 * np.sin(a[0]), 0.2 * np.cos(a[1]),
                           0.2 * np.sin(a[1]), *a])  # fmt: skip
    out = {k: np.array(v).ravel() for k, v in F(
        x0=x0, eta_ref=eta_ref, nu_ref=nu_ref, u_prev=u_prev, w=np.zeros(F.size1_in("w")),
        mask=mask,
    ).items()}  # fmt: skip
    assert out["status"][0] == 0
    W = out["w_next"][: ocp.nw].reshape(N + 1, ocp.nzw)  # shifted by one stage
    u_ours = W[:-1, 6 : 6 + ocp.m]  # stages 1..N-1 (and the repeated last)
    p = np.array(ocp.parameters(x0, eta_ref, nu_ref, u_prev, mask, np.zeros(3))).ravel()
    i = 6 + 6 * (N + 1)
    u_prev_dec = p[i : i + ocp.m]
    u_lo, u_hi = (np.array(v).ravel() for v in ocp.limits(mask))
    mpc = dompc_controller(ocp, p[6 : 6 + 3 * (N + 1)], nu_ref, u_lo=u_lo, u_hi=u_hi)
    xa = np.concatenate([x0, u_prev_dec])
    mpc.x0 = xa
    mpc.u0 = u_prev_dec
    mpc.set_initial_guess()
    u0 = np.asarray(mpc.make_step(xa)).ravel()
    assert mpc.solver_stats["success"]
    u_dompc = np.array([np.asarray(mpc.opt_x_num["_u", k, 0]).ravel() for k in range(N)])
    tau0, _, _ = (np.array(v).ravel() for v in ocp.outputs(u0, mask))
    np.testing.assert_allclose(out["tau"], tau0, atol=1e-6)
    np.testing.assert_allclose(u_ours[: N - 1], u_dompc[1:], atol=1e-5)
