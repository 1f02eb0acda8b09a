"""A random MPC-shaped QP for the stage-wise interior point's tests (`gnc.mpc.ipm`).

Per stage ``z = [x (NX); u (NR); e (NE)]``: input bounds, a soft bound on ``x[0]`` with the
slack ``e``, ``e >= 0``; a random positive definite cost, random stable-ish dynamics. The
dictionary holds the solver's input arrays (stage-major columns) and the per-stage Hessians.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from gnc.mpc.ipm import riccati_ipm

NX, NR, NE, N = 4, 2, 1, 8
NZ = NX + NR + NE


def random_mpc_qp(rng: np.random.Generator) -> dict:
    """The QP's data: ``C``, ``d`` (nc, N+1), ``H`` (list of N+1 (NZ, NZ)), ``h`` (NZ, N+1),
    ``A`` (NX, NX N), ``B`` (NX, NR N), ``b`` (NX, N), ``xi0`` (NX)."""
    rows = []
    for i in range(NR):  # input bounds
        for sgn in (1.0, -1.0):
            r = np.zeros(NZ)
            r[NX + i] = sgn
            rows.append(r)
    for sgn in (1.0, -1.0):  # a soft state bound with the slack
        r = np.zeros(NZ)
        r[0], r[NX + NR] = sgn, -1.0
        rows.append(r)
    r = np.zeros(NZ)
    r[NX + NR] = -1.0
    rows.append(r)
    Hs, hs = [], []
    for _ in range(N + 1):
        M = rng.standard_normal((NX + NR, NX + NR))
        H = np.zeros((NZ, NZ))
        H[: NX + NR, : NX + NR] = M @ M.T + np.eye(NX + NR)
        H[-1, -1] = 2.0
        Hs.append(H)
        h = rng.standard_normal(NZ)
        h[-1] = 5.0
        hs.append(h)
    return {
        "C": np.array(rows),
        "d": np.tile([0.3, 0.3, 0.25, 0.25, 0.08, 0.08, 0.0], (N + 1, 1)).T,
        "H": Hs,
        "h": np.column_stack(hs),
        "A": np.hstack([np.eye(NX) + 0.1 * rng.standard_normal((NX, NX)) for _ in range(N)]),
        "B": np.hstack([0.3 * rng.standard_normal((NX, NR)) for _ in range(N)]),
        "b": np.column_stack([0.05 * rng.standard_normal(NX) for _ in range(N)]),
        "xi0": np.array([0.2, -0.1, 0.05, 0.0]),
    }


def qp_solver(name: str, qp: dict, **options) -> ca.Function:
    """`riccati_ipm` for ``qp``'s structure (``options``: max_iter, tol, warm_floor, ...)."""
    return riccati_ipm(
        name, nx=NX, nu=NR + NE, N=N, C=qp["C"],
        H_sparsity=ca.sparsify(ca.DM(qp["H"][0])).sparsity(),
        A_sparsity=ca.Sparsity.dense(NX, NX), B_sparsity=ca.Sparsity.dense(NX, NR),
        n_elim=NE, **options,
    )  # fmt: skip


def solve_qp(S: ca.Function, qp: dict, z0, t0, lam0) -> dict[str, np.ndarray]:
    """``S`` on ``qp`` from the point ``(z0, t0, lam0)``; outputs as arrays."""
    out = S(
        xi0=qp["xi0"], H=ca.horzcat(*[ca.sparsify(ca.DM(H)) for H in qp["H"]]), h=qp["h"],
        A=qp["A"], B=qp["B"], b=qp["b"], d=qp["d"], z0=z0, t0=t0, lam0=lam0,
    )  # fmt: skip
    return {k: np.array(v) for k, v in out.items()}
