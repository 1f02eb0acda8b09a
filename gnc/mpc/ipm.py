"""A stage-wise QP solver for MPC: primal-dual interior point with a Riccati recursion.

Problem (stages ``k = 0..N``, stage variables ``z_k = [xi_k; u_k]`` of ``nx + nu`` entries)::

    min  sum_k 1/2 z_k^T H_k z_k + h_k^T z_k
    s.t. xi_0 = xi0,   xi_{k+1} = A_k xi_k + B_k u_k + b_k   (k < N)
         C z_k <= d_k                                          (nc rows, C the same each stage)

Mehrotra's predictor-corrector (Nocedal & Wright 2006, alg. 16.4; Wright 1997, ch. 10) on the
slack form ``C z + t = d, t >= 0``: each iteration factors the Newton system once by the
backward Riccati recursion (Rao, Wright & Rawlings 1998) on the barrier-modified stage
Hessians ``H_k + C^T diag(lambda / t) C`` and solves it twice (predictor, corrector) by a
backward and a forward sweep; one step length for primal and dual (fraction to the boundary
0.995). The iterations after convergence (``mu`` and the primal residual below ``tol``) are
skipped in the compiled code (a CasADi switch). Self-contained: no BLAS, no plugin.

One iteration is five small SX stage kernels (`_kernels`), each called once per stage:

1. ``bwd_pred`` (stages N..0): the barrier-modified Riccati factor and the predictor's
   back-substitution, its right-hand side formed in the kernel;
2. ``fwd_pred`` (0..N): the predictor's step, its largest step to the boundary, and the three
   sums that give ``mu_aff`` for any step length as a quadratic (no second pass);
3. ``bwd_corr`` / 4. ``fwd_corr``: the corrector's back- and forward substitution on the same
   factor, the right-hand side from the predictor's ``dt dl`` and ``sigma mu``;
5. ``update``: the new iterate, its complementarity sum and primal residual.

The Cholesky factor of ``R + B^T P B`` is kept in inverse-pivot form (one division per pivot,
multiplications on the substitution chain) and the cost-to-go is ``Qb - Y^T Y`` with
``Y = L^-1 Sb``, built from its lower triangle. The kernels are called stage by stage in the
MX graph of the iteration: the stage blocks of the data are pointers into the stacked inputs
and each kernel's outputs feed the next stage's call directly, so the generated C copies
nothing per stage and needs no reversed copies for the backward sweeps.

Why this form, by measurement (``valgrind --tool=callgrind`` instructions per compiled RTI
step of ``voyager_3dof_mpc_tau``, N = 20, walls and speed limits on, along a 200-step closed
loop; the same inputs for every variant of the code):

=====================================================  ==========  ================
version                                                instr/step  IPM iter. (mean)
=====================================================  ==========  ================
elementwise MX per iteration, ``mapaccum`` folds         5.84 M      9.43
fused SX stage kernels (``mapaccum``, reversed copies)   3.21 M      9.43
+ inverse-pivot Cholesky, symmetric ``P`` update         3.13 M      9.43
+ kernels called per stage (no fold copies, no reverse)  2.78 M      9.43
+ warm-start floor 0.2 (was 0.01), no P_next copies      2.48 M      8.34
=====================================================  ==========  ================

The first version spent 60 % of its instructions outside the stage functions: about 50
elementwise MX operations on the stacked ``nc x (N+1)`` arrays and two sparse ``C z``
products per iteration, each a separate loop over a work vector. On C/S Drillship's variant
``thruster`` (six azimuths, 18 states and 12 decisions per stage, where the factor kernel
dominates) the same changes took 31.5 M to 9.2 M instructions per step (IPM iterations 18.9 to
9.5: the floor matters more there, the multipliers of its 49 rows per stage start far from
the central path).

The warm start, measured along the same loops (mean IPM iterations). The first rule floored
slacks and multipliers alike (floors 0.01, 0.05, 0.1, 0.2, 0.5, 1: Voyager tau 9.6, 10.1, 9.0,
8.3, 8.0, 8.2; Voyager thruster 14.6, 10.6, 9.6, 9.5, 10.0, 10.3; Drillship thruster 18.9,
11.2, 11.4, 9.5, 9.3, 8.9). Flooring a multiplier that is small because its row is inactive
moves the point off the central path for nothing, so the slacks are floored and only the
multipliers whose pair's product is below ``warm_mu`` are raised to ``warm_mu / t``
(`riccati_ipm`). With variant tau's present weights, ``bench_mpc``'s 400-step loop in CasADi's
virtual machine (mean / max iterations; (slack floor, ``warm_mu``)): both floored at 0.2
5.54 / 10; (0.2, 0.04) 5.21 / 6; (0.05, 0.01) 4.60 / 7; (0.1, 0.05) 4.54 / 6; (0.05, 0.02)
4.28 / 6; (0.03, 0.02) 4.18 / 5; **(0.05, 0.05) 4.17 / 5**; Voyager thruster 7.74 -> 7.55 (its
iterations follow the relinearised ``T cos alpha, T sin alpha``). Re-centring both onto
``t lam = mu`` with their ratio kept is worse: 21 iterations (often the cap) on variant
thruster, as it moves the slacks of inactive rows far from ``d - C z``. Compiled, on 200 inputs
of that loop (callgrind, instructions per call in the library): 1.51 M -> 1.26 M, 5.46 -> 4.40
iterations. The step lengths and ``lam / t`` use ``1 / t`` and ``1 / lam`` computed once per
iteration (the kernels had one division per row in each of four kernels and two per row in
each ratio test).

A lower QP tolerance buys less (Voyager tau, floor 0.01: 9.6 at 1e-6, 8.2 at 1e-4, with tau
off by 1e-2 N) and a hard cap of 5 iterations moves the first input by up to 0.2 N, so the
tolerance stays. Condensing (60 decisions in variant tau) would need the barrier-weighted
state rows (walls, speeds) recondensed every iteration, ``O(N^2)`` stage products against the
Riccati recursion's ``O(N)``.

``H_k`` must make every ``R_k + B_k^T P B_k`` positive definite (true for an MPC whose stage
Hessian is positive definite in ``u``); the barrier terms only add to it.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from gnc.errors import ArgumentError

__all__ = ["riccati_ipm"]

_TAU = 0.995


def _chol(M: ca.SX) -> ca.SX:
    """Lower Cholesky factor ``L`` of a small dense symmetric SX matrix (unrolled), returned in
    inverse-pivot form: the strictly lower part of ``L`` and ``1 / L_jj`` on the diagonal (the
    substitutions then multiply instead of divide: one division per pivot, off the chain)."""
    n = M.shape[0]
    L = ca.SX.zeros(n, n)
    for j in range(n):
        s = M[j, j] - sum((L[j, k] ** 2 for k in range(j)), ca.SX(0))
        L[j, j] = 1.0 / ca.sqrt(s)
        for i in range(j + 1, n):
            L[i, j] = (M[i, j] - sum((L[i, k] * L[j, k] for k in range(j)), ca.SX(0))) * L[j, j]
    return L


def _forward_sub(L: ca.SX, B: ca.SX) -> ca.SX:
    """``L^-1 B`` (``L`` in the inverse-pivot form of `_chol`; B: n x m)."""
    n, m = L.shape[0], B.shape[1]
    Y = ca.SX.zeros(n, m)
    for i in range(n):
        Y[i, :] = (B[i, :] - sum((L[i, k] * Y[k, :] for k in range(i)), ca.SX.zeros(1, m))) * L[
            i, i
        ]
    return Y


def _back_sub(L: ca.SX, Y: ca.SX) -> ca.SX:
    """``L^-T Y`` (``L`` in the inverse-pivot form of `_chol`)."""
    n, m = L.shape[0], Y.shape[1]
    X = ca.SX.zeros(n, m)
    for i in reversed(range(n)):
        X[i, :] = (
            Y[i, :] - sum((L[k, i] * X[k, :] for k in range(i + 1, n)), ca.SX.zeros(1, m))
        ) * L[i, i]
    return X


def _inv_step(v_inv: ca.SX, dv: ca.SX) -> ca.SX:
    """``1 / a`` for the largest ``a`` with ``v + a dv >= 0`` (``v > 0``; ``v_inv = 1 / v``),
    one stage; below 1 where every ``a`` up to 1 is feasible (the caller takes the max with
    1): the step length with one division per iteration instead of one per row."""
    return ca.mmax(-dv * v_inv)


def _check_elim(name: str, C: np.ndarray, H_sparsity: ca.Sparsity, nx: int, nr: int,
                n_elim: int) -> None:  # fmt: skip
    """The eliminated inputs share no row with the others and have a diagonal cost block."""
    if not n_elim:
        return
    Cs = C[:, nx + nr :]
    if np.any((np.abs(C[:, nx : nx + nr]).sum(1) > 0) & (np.abs(Cs).sum(1) > 0)) or np.any(
        (np.abs(Cs) > 0).sum(1) > 1
    ):
        raise ArgumentError(f"{name}: eliminated inputs share rows with others")
    Hd = ca.DM.ones(H_sparsity)
    if ca.DM(Hd[nx : nx + nr, nx + nr :]).nnz() or ca.DM(Hd[nx + nr :, nx + nr :]).nnz() > n_elim:
        raise ArgumentError(f"{name}: eliminated inputs must have a diagonal cost block")


def _kernels(
    name: str,
    nx: int,
    nr: int,
    ne: int,
    Cd: ca.DM,
    H_sparsity: ca.Sparsity,
    A_sparsity: ca.Sparsity,
    B_sparsity: ca.Sparsity,
) -> dict[str, ca.Function]:
    """The five stage kernels of one interior-point iteration (module docstring), SX."""
    nz, nc = nx + nr + ne, Cd.shape[0]
    ix, ir, ie = slice(0, nx), slice(nx, nx + nr), slice(nx + nr, nz)
    opts = {"cse": True}
    sym = ca.SX.sym
    H, h, A, B, b = sym("H", H_sparsity), sym("h", nz), sym("A", A_sparsity), sym(
        "B", B_sparsity), sym("b", nx)  # fmt: skip
    d, t, lam, z = sym("d", nc), sym("t", nc), sym("lam", nc), sym("z", nz)
    dtdl, sm = sym("dtdl", nc), sym("sigma_mu")
    ti, li = sym("tinv", nc), sym("laminv", nc)  # 1 / t and 1 / lam, once per iteration
    D = lam * ti

    def gradient(corrector: bool) -> ca.SX:
        """``h + C^T gamma`` of the predictor (affine) or corrector right-hand side."""
        gamma = D * (t - d) - ((dtdl - sm) * ti if corrector else 0)
        return h + ca.mtimes(Cd.T, gamma)

    # backward sweep of the predictor: factor (barrier-modified Riccati) and back-substitute
    P, p = sym("P", nx, nx), sym("p", nx)
    Hh = H + ca.mtimes(Cd.T, ca.mtimes(ca.diag(D), Cd))
    Q, S, R = Hh[ix, ix], Hh[ir, ix], Hh[ir, ir]
    if ne:
        hs_inv = 1.0 / ca.diag(Hh[ie, ie])
        E = ca.mtimes(Hh[ix, ie], ca.diag(hs_inv))
        Q = Q - ca.mtimes(E, Hh[ie, ix])
    else:
        hs_inv, E = ca.SX.zeros(0, 1), ca.SX.zeros(nx, 0)
    PA, PB = ca.mtimes(P, A), ca.mtimes(P, B)
    Rb = R + ca.mtimes(B.T, PB)
    Sb = S + ca.mtimes(B.T, PA)
    Qb = Q + ca.mtimes(A.T, PA)
    # Rb = L L^T; Y = L^-1 Sb; K = -L^-T Y; P_k = Qb - Y^T Y, built symmetric from its lower
    # triangle (half the products of Qb + Sb^T K, and no symmetrisation)
    L = _chol(Rb)
    Y = _forward_sub(L, Sb)
    K = -_back_sub(L, Y)
    Pk = ca.SX(nx, nx)
    for i in range(nx):
        for j in range(i + 1):
            Pk[i, j] = Qb[i, j] - ca.dot(Y[:, i], Y[:, j])
            Pk[j, i] = Pk[i, j]
    L = ca.project(L, ca.Sparsity.lower(nr))

    def back(p_: ca.SX, Pn: ca.SX, K_: ca.SX, L_: ca.SX, E_: ca.SX, g: ca.SX) -> tuple:
        v = ca.mtimes(Pn, b) + p_
        rb = g[ir] + ca.mtimes(B.T, v)
        qb = g[ix] - ca.mtimes(E_, g[ie]) + ca.mtimes(A.T, v)
        return qb + ca.mtimes(K_.T, rb), -_back_sub(L_, _forward_sub(L_, rb))

    p_k, kk = back(p, P, K, L, E, gradient(False))
    bwd_pred = ca.Function(
        f"{name}_bwd_pred", [P, p, H, h, A, B, b, d, t, lam, ti],
        [Pk, p_k, K, L, E, hs_inv, kk],
        ["P", "p", "H", "h", "A", "B", "b", "d", "t", "lam", "tinv"],
        ["P_k", "p_k", "K", "L", "E", "hs_inv", "k"], opts,
    )  # fmt: skip

    # symbols of the factor's outputs for the other sweeps (same sparsity)
    Pn = sym("P_next", nx, nx)
    Ks, Ls, Es, hi, ks = (sym(n, bwd_pred.sparsity_out(n)) for n in
                          ("K", "L", "E", "hs_inv", "k"))  # fmt: skip
    p_c, k_c = back(p, Pn, Ks, Ls, Es, gradient(True))
    bwd_corr = ca.Function(
        f"{name}_bwd_corr", [p, Pn, A, B, b, Ks, Ls, Es, h, d, t, lam, ti, dtdl, sm],
        [p_c, k_c],
        ["p", "P_next", "A", "B", "b", "K", "L", "E", "h", "d", "t", "lam", "tinv", "dtdl",
         "sigma_mu"],
        ["p_k", "k"], opts,
    )  # fmt: skip

    xi = sym("xi", nx)

    def forward(g: ca.SX) -> tuple[ca.SX, ca.SX]:
        u = ca.mtimes(Ks, xi) + ks
        s_el = -(ca.mtimes(Es.T, xi) + g[ie] * hi)
        return ca.mtimes(A, xi) + ca.mtimes(B, u) + b, ca.vertcat(xi, u, s_el)

    # forward sweep of the predictor: the step, its length to the boundary, mu_aff's terms
    acc = sym("acc", 4)  # [1 / largest step, sum t lam, sum t dl + lam dt, sum dt dl]
    xn, zn = forward(gradient(False))
    dt = d - ca.mtimes(Cd, zn) - t
    dl = -lam - D * dt
    acc_n = ca.vertcat(
        ca.fmax(acc[0], ca.fmax(_inv_step(ti, dt), _inv_step(li, dl))),
        acc[1] + ca.dot(t, lam),
        acc[2] + ca.dot(t, dl) + ca.dot(lam, dt),
        acc[3] + ca.dot(dt, dl),
    )
    fwd_pred = ca.Function(
        f"{name}_fwd_pred", [xi, acc, Ks, ks, A, B, b, Es, hi, h, d, t, lam, ti, li],
        [xn, acc_n, dt * dl],
        ["xi", "acc", "K", "k", "A", "B", "b", "E", "hs_inv", "h", "d", "t", "lam", "tinv",
         "laminv"],
        ["xi_next", "acc_next", "dtdl"], opts,
    )  # fmt: skip

    # forward sweep of the corrector: the step and its length to the boundary
    amax = sym("amax_inv")  # 1 / the largest step so far
    xn, zn = forward(gradient(True))
    dt = d - ca.mtimes(Cd, zn) - t
    dl = -(t * lam + dtdl - sm + lam * dt) * ti
    fwd_corr = ca.Function(
        f"{name}_fwd_corr",
        [xi, amax, Ks, ks, A, B, b, Es, hi, h, d, t, lam, ti, li, dtdl, sm, z],
        [xn, ca.fmax(amax, ca.fmax(_inv_step(ti, dt), _inv_step(li, dl))), zn - z, dt, dl],
        ["xi", "amax_inv", "K", "k", "A", "B", "b", "E", "hs_inv", "h", "d", "t", "lam", "tinv",
         "laminv", "dtdl", "sigma_mu", "z"], ["xi_next", "amax_inv_next", "dz", "dt", "dl"],
        opts,
    )  # fmt: skip

    # the step: new iterate, its complementarity and residual
    a, sr = sym("a"), sym("sr", 2)
    dz, dts, dls = sym("dz", nz), sym("dt", nc), sym("dl", nc)
    zn, tn, ln = z + a * dz, t + a * dts, lam + a * dls
    sr_n = ca.vertcat(sr[0] + ca.dot(tn, ln),
                      ca.fmax(sr[1], ca.mmax(ca.fabs(ca.mtimes(Cd, zn) + tn - d))))  # fmt: skip
    update = ca.Function(
        f"{name}_update", [sr, z, t, lam, dz, dts, dls, a, d], [sr_n, zn, tn, ln],
        ["sr", "z", "t", "lam", "dz", "dt", "dl", "a", "d"],
        ["sr_next", "z_next", "t_next", "lam_next"], opts,
    )  # fmt: skip
    return {"bwd_pred": bwd_pred, "bwd_corr": bwd_corr, "fwd_pred": fwd_pred,
            "fwd_corr": fwd_corr, "update": update}  # fmt: skip


def riccati_ipm(
    name: str,
    *,
    nx: int,
    nu: int,
    N: int,
    C: np.ndarray,
    H_sparsity: ca.Sparsity,
    A_sparsity: ca.Sparsity,
    B_sparsity: ca.Sparsity,
    max_iter: int = 30,
    tol: float = 1e-10,
    n_elim: int = 0,
    t_min: float = 1.0,
    lam0: float = 1.0,
    warm_floor: float = 0.05,
    warm_mu: float = 0.05,
) -> ca.Function:
    """The QP solver of the module docstring as one `casadi.Function`.

    Parameters
    ----------
    name : str
        Function name (also the prefix of its stage functions).
    nx, nu : int
        Stage state and input sizes.
    N : int
        Stages ``0..N`` (``N + 1`` stage variables, ``N`` dynamics).
    C : numpy.ndarray, shape (nc, nx + nu)
        The stage constraint matrix (constant; its zeros are exploited).
    H_sparsity, A_sparsity, B_sparsity : casadi.Sparsity
        Patterns of ``H_k`` (nz x nz), ``A_k`` (nx x nx), ``B_k`` (nx x (nu - n_elim)).
    max_iter : int
        Interior-point iterations at most.
    tol : float
        Stop when the mean complementarity and the primal residual are below it.
    n_elim : int
        The last ``n_elim`` inputs (slacks of soft constraints) enter no dynamics, share no
        constraint row with the other inputs or each other and have a diagonal cost block:
        they are eliminated per stage (a diagonal Schur complement) before the Riccati
        recursion, which then runs on ``nu - n_elim`` inputs.
    t_min, lam0 : float
        Cold starting point: slacks ``max(d - C z0, t_min)``, multipliers ``lam0``.
    warm_floor, warm_mu : float
        Warm starting point (``t0``, ``lam0`` inputs all positive, e.g. the last solution's):
        slacks ``max(t0, warm_floor)`` (off the boundary, so the first steps are long), then
        multipliers ``max(lam0, warm_mu / t)``: no pair's complementarity below ``warm_mu``
        (an inactive row keeps its slack, the primal residual of the shifted iterate, and gets
        a multiplier on the central path of ``mu = warm_mu``; an active row keeps its
        multiplier). Why these values: the module docstring.

    Returns
    -------
    casadi.Function
        ``(xi0[nx], H[nz x nz (N+1)], h[nz x (N+1)], A[nx x nx N], B[nx x nr N], b[nx x N],
        d[nc x (N+1)], z0[nz x (N+1)], t0[nc x (N+1)], lam0[nc x (N+1)]) -> (z, t, lam,
        iters, mu)``; stage ``k`` is the block of columns ``k``; ``z0`` is the starting point
        (any), ``t0, lam0`` the constraint slacks and multipliers to start from (zeros: cold).
    """
    nz = nx + nu
    C = np.asarray(C, dtype=float)
    nc = C.shape[0]
    Cd = ca.DM(ca.sparsify(ca.DM(C)))
    N1 = N + 1
    nr = nu - n_elim
    _check_elim(name, C, H_sparsity, nx, nr, n_elim)
    kern = _kernels(name, nx, nr, n_elim, Cd, H_sparsity, A_sparsity, B_sparsity)

    # --- one interior-point iteration (MX): the five kernels called stage by stage ----------
    xi0 = ca.MX.sym("xi0", nx)
    H = ca.MX.sym("H", ca.repmat(H_sparsity, 1, N1))
    h = ca.MX.sym("h", nz, N1)
    # the stage data with the last stage's zero dynamics
    A1 = ca.MX.sym("A1", ca.repmat(A_sparsity, 1, N1))
    B1 = ca.MX.sym("B1", ca.repmat(B_sparsity, 1, N1))
    b1 = ca.MX.sym("b1", nx, N1)
    d = ca.MX.sym("d", nc, N1)
    z = ca.MX.sym("z", nz, N1)
    t = ca.MX.sym("t", nc, N1)
    lam = ca.MX.sym("lam", nc, N1)
    mu_in, res_in = ca.MX.sym("mu"), ca.MX.sym("res")
    n_all = nc * N1

    def blocks(M: ca.MX, width: int) -> list[ca.MX]:
        # contiguous nonzeros: the generated C points into M, no copy
        return [M[:, k * width : (k + 1) * width] for k in range(N1)]

    Hk, hk, Ak, Bk, bk, dk = (blocks(M, w) for M, w in
                              ((H, nz), (h, 1), (A1, nx), (B1, nr), (b1, 1), (d, 1)))  # fmt: skip
    zk, tk, lk = blocks(z, 1), blocks(t, 1), blocks(lam, 1)
    tik, lik = blocks(1 / t, 1), blocks(1 / lam, 1)
    stages = range(N1)
    # predictor (affine scaling): factor and back-substitute backwards, then forwards
    # fac[k]: P_{k+1} (the cost-to-go the stage was factored with), K, L, E, hs_inv, k
    fac: list = [None] * N1
    P, p = ca.MX.zeros(nx, nx), ca.MX.zeros(nx, 1)
    for k in reversed(stages):
        Pn = P
        P, p, *f = kern["bwd_pred"](P, p, Hk[k], hk[k], Ak[k], Bk[k], bk[k], dk[k], tk[k], lk[k],
                                    tik[k])  # fmt: skip
        fac[k] = [Pn, *f]
    xi, acc, dtdl = xi0, ca.MX(ca.DM([1, 0, 0, 0])), [None] * N1
    for k in stages:
        Pn, K, L, E, hi, kk = fac[k]
        xi, acc, dtdl[k] = kern["fwd_pred"](xi, acc, K, kk, Ak[k], Bk[k], bk[k], E, hi, hk[k],
                                            dk[k], tk[k], lk[k], tik[k], lik[k])  # fmt: skip
    a_aff, s0, s1, s2 = 1 / acc[0], acc[1], acc[2], acc[3]
    mu = s0 / n_all
    mu_aff = (s0 + a_aff * (s1 + a_aff * s2)) / n_all
    sm = (mu_aff / mu) ** 3 * mu
    # corrector
    kc: list = [None] * N1
    p = ca.MX.zeros(nx, 1)
    for k in reversed(stages):
        Pn, K, L, E, hi, kk = fac[k]
        p, kc[k] = kern["bwd_corr"](p, Pn, Ak[k], Bk[k], bk[k], K, L, E, hk[k], dk[k], tk[k],
                                    lk[k], tik[k], dtdl[k], sm)  # fmt: skip
    xi, amax, steps = xi0, ca.MX(1), [None] * N1
    for k in stages:
        Pn, K, L, E, hi, kk = fac[k]
        xi, amax, *steps[k] = kern["fwd_corr"](
            xi, amax, K, kc[k], Ak[k], Bk[k], bk[k], E, hi, hk[k], dk[k], tk[k], lk[k], tik[k],
            lik[k], dtdl[k], sm, zk[k],
        )  # fmt: skip
    a = ca.fmin(_TAU / amax, 1.0)
    sr, new = ca.MX(ca.DM([0, 0])), []
    for k in stages:
        sr, *nk = kern["update"](sr, zk[k], tk[k], lk[k], *steps[k], a, dk[k])
        new.append(nk)
    z_n, t_n, l_n = (ca.horzcat(*[nk[i] for nk in new]) for i in range(3))
    data = [xi0, H, h, A1, B1, b1, d]
    names = ["xi0", "H", "h", "A1", "B1", "b1", "d"]
    ins = [*data, z, t, lam, mu_in, res_in]
    names = [*names, "z", "t", "lam", "mu", "res"]
    outs = ["z_next", "t_next", "lam_next", "mu_next", "res_next"]
    step = ca.Function(f"{name}_iter", ins, [z_n, t_n, l_n, sr[0] / n_all, sr[1]], names, outs)
    skip = ca.Function(f"{name}_skip", ins, [z, t, lam, mu_in, res_in], names, outs)
    iterate = ca.Function.if_else(f"{name}_iter_or_skip", step, skip)

    # --- the solver -----------------------------------------------------------------------
    xi0 = ca.MX.sym("xi0", nx)
    H = ca.MX.sym("H", ca.repmat(H_sparsity, 1, N1))
    h = ca.MX.sym("h", nz, N1)
    A = ca.MX.sym("A", ca.repmat(A_sparsity, 1, N))
    B = ca.MX.sym("B", ca.repmat(B_sparsity, 1, N))
    b = ca.MX.sym("b", nx, N)
    d = ca.MX.sym("d", nc, N1)
    z0 = ca.MX.sym("z0", nz, N1)
    t0 = ca.MX.sym("t0", nc, N1)
    l0 = ca.MX.sym("lam0", nc, N1)
    # the last stage has no dynamics: zero A, B, b appended
    A1 = ca.horzcat(A, ca.MX(ca.DM(A_sparsity, 0)))
    B1 = ca.horzcat(B, ca.MX(ca.DM(B_sparsity, 0)))
    b1 = ca.horzcat(b, ca.MX.zeros(nx, 1))
    data = [xi0, H, h, A1, B1, b1, d]
    warm = ca.mmin(ca.vertcat(ca.vec(t0), ca.vec(l0))) > 0
    zk = z0
    # a warm start (t0, lam0 positive): slacks floored at `warm_floor`, then each multiplier
    # raised until its pair's product is at least `warm_mu`; zeros: cold
    t_w = ca.fmax(t0, warm_floor)
    l_w = ca.fmax(l0, warm_mu / t_w)
    tk = ca.if_else(warm, t_w, ca.fmax(d - ca.mtimes(Cd, z0), t_min))
    lk = ca.if_else(warm, l_w, lam0 * ca.MX.ones(nc, N1))
    done = ca.MX(0)
    iters = ca.MX(0)
    muk = ca.sum1(ca.sum2(tk * lk)) / n_all
    res = ca.MX(np.inf)
    for _ in range(max_iter):
        zk, tk, lk, muk, res = iterate(1 - done, *data, zk, tk, lk, muk, res)
        iters = iters + (1 - done)
        done = ca.fmax(done, (muk < tol) * (res < tol))
    return ca.Function(
        name,
        [xi0, H, h, A, B, b, d, z0, t0, l0],
        [zk, tk, lk, iters, muk],
        ["xi0", "H", "h", "A", "B", "b", "d", "z0", "t0", "lam0"],
        ["z", "t", "lam", "iters", "mu"],
    )
