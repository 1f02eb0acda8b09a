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
0.995). The stages are `casadi.Function.mapaccum` folds of small SX functions, so the
generated C is a loop over stages (its size does not grow with N), and the iterations after
convergence (``mu`` and the primal residual below ``tol``) are skipped in the compiled code
(a CasADi switch). Self-contained: no BLAS, no plugin.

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
    """Lower Cholesky factor of a small dense symmetric SX matrix (unrolled)."""
    n = M.shape[0]
    L = ca.SX.zeros(n, n)
    for j in range(n):
        s = M[j, j] - sum((L[j, k] ** 2 for k in range(j)), ca.SX(0))
        L[j, j] = ca.sqrt(s)
        for i in range(j + 1, n):
            L[i, j] = (M[i, j] - sum((L[i, k] * L[j, k] for k in range(j)), ca.SX(0))) / L[j, j]
    return L


def _chol_solve(L: ca.SX, B: ca.SX) -> ca.SX:
    """``(L L^T)^-1 B`` by forward and back substitution (B: n x m)."""
    n, m = L.shape[0], B.shape[1]
    Y = ca.SX.zeros(n, m)
    for i in range(n):
        Y[i, :] = (B[i, :] - sum((L[i, k] * Y[k, :] for k in range(i)), ca.SX.zeros(1, m))) / L[
            i, i
        ]
    X = ca.SX.zeros(n, m)
    for i in reversed(range(n)):
        X[i, :] = (
            Y[i, :] - sum((L[k, i] * X[k, :] for k in range(i + 1, n)), ca.SX.zeros(1, m))
        ) / L[i, i]
    return X


def _reverse(M: ca.MX, width: int) -> ca.MX:
    """Blocks of ``width`` columns in reverse order."""
    if width == 0 or M.numel() == 0:
        return M
    n = M.shape[1] // width
    return ca.horzcat(*[M[:, (n - 1 - k) * width : (n - k) * width] for k in range(n)])


def _max_step(v: ca.MX, dv: ca.MX) -> ca.MX:
    """Largest ``a`` in (0, 1] with ``v + a dv >= 0`` (``v > 0``)."""
    ratio = ca.if_else(dv < 0, -v / dv, 1.0)
    return ca.fmin(1.0, ca.mmin(ratio))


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
    warm_floor: float = 1e-2,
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
    warm_floor : float
        Warm starting point (``t0``, ``lam0`` inputs all positive, e.g. the last solution's):
        each entry at least ``warm_floor`` (off the boundary, so the first steps are long).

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

    # --- stage functions (SX) -------------------------------------------------------------
    # inputs u = [u_r (nr), s (ne)]: the last ne enter no dynamics, no row with u_r, at most one
    # per row, and no cost cross term with u_r, so their block of the barrier Hessian is
    # diagonal and they are eliminated per stage before the Riccati recursion
    nr = nu - n_elim
    ix, ir, ie = slice(0, nx), slice(nx, nx + nr), slice(nx + nr, nz)
    if n_elim:
        Cs = C[:, nx + nr :]
        if np.any((np.abs(C[:, nx : nx + nr]).sum(1) > 0) & (np.abs(Cs).sum(1) > 0)) or np.any(
            (np.abs(Cs) > 0).sum(1) > 1
        ):
            raise ArgumentError(f"{name}: eliminated inputs share rows with others")
        Hd = ca.DM.ones(H_sparsity)
        if (
            ca.DM(Hd[nx : nx + nr, nx + nr :]).nnz()
            or ca.DM(Hd[nx + nr :, nx + nr :]).nnz() > n_elim
        ):
            raise ArgumentError(f"{name}: eliminated inputs must have a diagonal cost block")
    P = ca.SX.sym("P", nx, nx)
    Hk = ca.SX.sym("H", H_sparsity)
    Dk = ca.SX.sym("D", nc)
    Ak = ca.SX.sym("A", A_sparsity)
    Bk = ca.SX.sym("B", B_sparsity)
    Hh = Hk + ca.mtimes(Cd.T, ca.mtimes(ca.diag(Dk), Cd))
    Q, S, R = Hh[ix, ix], Hh[ir, ix], Hh[ir, ir]
    if n_elim:
        hs_inv = 1.0 / ca.diag(Hh[ie, ie])
        E = ca.mtimes(Hh[ix, ie], ca.diag(hs_inv))
        Q = Q - ca.mtimes(E, Hh[ie, ix])
    else:
        hs_inv, E = ca.SX.zeros(0, 1), ca.SX.zeros(nx, 0)
    PA, PB = ca.mtimes(P, Ak), ca.mtimes(P, Bk)
    Rb = R + ca.mtimes(Bk.T, PB)
    Sb = S + ca.mtimes(Bk.T, PA)
    Qb = Q + ca.mtimes(Ak.T, PA)
    L = _chol(Rb)
    K = -_chol_solve(L, Sb)
    Pk = Qb + ca.mtimes(Sb.T, K)
    Pk = 0.5 * (Pk + Pk.T)
    factor = ca.Function(
        f"{name}_factor", [P, Hk, Dk, Ak, Bk], [Pk, P, K, L, E, hs_inv],
        ["P", "H", "D", "A", "B"], ["P_k", "P_next", "K", "L", "E", "hs_inv"],
    )  # fmt: skip

    p = ca.SX.sym("p", nx)
    Pn = ca.SX.sym("Pn", nx, nx)
    gk = ca.SX.sym("g", nz)
    bk = ca.SX.sym("b", nx)
    Ks = ca.SX.sym("K", nr, nx)
    Ls = ca.SX.sym("L", ca.Sparsity.lower(nr))
    Es = ca.SX.sym("E", nx, n_elim)
    hi = ca.SX.sym("hs_inv", n_elim)
    v = ca.mtimes(Pn, bk) + p
    rb = gk[ir] + ca.mtimes(Bk.T, v)
    qb = gk[ix] - ca.mtimes(Es, gk[ie]) + ca.mtimes(Ak.T, v)
    kk = -_chol_solve(Ls, rb)
    back = ca.Function(
        f"{name}_back", [p, Pn, gk, Ak, Bk, bk, Ks, Ls, Es], [qb + ca.mtimes(Ks.T, rb), kk],
        ["p", "P_next", "g", "A", "B", "b", "K", "L", "E"], ["p_k", "k"],
    )  # fmt: skip

    xi = ca.SX.sym("xi", nx)
    kks = ca.SX.sym("k", nr)
    u = ca.mtimes(Ks, xi) + kks
    s_el = -(ca.mtimes(Es.T, xi) + gk[ie] * hi)
    fwd = ca.Function(
        f"{name}_fwd", [xi, Ks, kks, Ak, Bk, bk, Es, hi, gk],
        [ca.mtimes(Ak, xi) + ca.mtimes(Bk, u) + bk, ca.vertcat(xi, u, s_el)],
        ["xi", "K", "k", "A", "B", "b", "E", "hs_inv", "g"], ["xi_next", "z"],
    )  # fmt: skip

    factor_fold = factor.mapaccum(f"{name}_factor_fold", N1)
    back_fold = back.mapaccum(f"{name}_back_fold", N1)
    fwd_fold = fwd.mapaccum(f"{name}_fwd_fold", N1)

    # --- one interior-point iteration (MX) ------------------------------------------------
    xi0 = ca.MX.sym("xi0", nx)
    H = ca.MX.sym("H", ca.repmat(H_sparsity, 1, N1))
    h = ca.MX.sym("h", nz, N1)
    A = ca.MX.sym("A", ca.repmat(A_sparsity, 1, N))
    B = ca.MX.sym("B", ca.repmat(B_sparsity, 1, N))
    b = ca.MX.sym("b", nx, N)
    d = ca.MX.sym("d", nc, N1)
    z = ca.MX.sym("z", nz, N1)
    t = ca.MX.sym("t", nc, N1)
    lam = ca.MX.sym("lam", nc, N1)
    # the last stage has no dynamics: zero A, B, b appended
    A1 = ca.horzcat(A, ca.MX(ca.DM(A_sparsity, 0)))
    B1 = ca.horzcat(B, ca.MX(ca.DM(B_sparsity, 0)))
    b1 = ca.horzcat(b, ca.MX.zeros(nx, 1))
    Ar, Br, br = _reverse(A1, nx), _reverse(B1, nr), _reverse(b1, 1)

    Dm = lam / t
    _, Pnext_r, K_r, L_r, E_r, hi_r = factor_fold(
        ca.MX.zeros(nx, nx), _reverse(H, nz), _reverse(Dm, 1), Ar, Br
    )
    K_f, E_f, hi_f = _reverse(K_r, nx), _reverse(E_r, n_elim), _reverse(hi_r, 1)

    def solve(g: ca.MX) -> ca.MX:
        _, k_r = back_fold(ca.MX.zeros(nx, 1), Pnext_r, _reverse(g, 1), Ar, Br, br, K_r, L_r, E_r)
        _, zs = fwd_fold(xi0, K_f, _reverse(k_r, 1), A1, B1, b1, E_f, hi_f, g)
        return zs

    Cz = ca.mtimes(Cd, z)
    r_C = Cz + t - d
    n_all = nc * N1
    mu = ca.sum1(ca.sum2(t * lam)) / n_all
    # predictor (affine scaling)
    z_aff = solve(h + ca.mtimes(Cd.T, Dm * (t - d)))
    dz = z_aff - z
    dt_a = -r_C - ca.mtimes(Cd, dz)
    dl_a = -lam - Dm * dt_a
    a_aff = ca.fmin(_max_step(t, dt_a), _max_step(lam, dl_a))
    mu_aff = ca.sum1(ca.sum2((t + a_aff * dt_a) * (lam + a_aff * dl_a))) / n_all
    sigma = (mu_aff / mu) ** 3
    # corrector
    r_tl = t * lam + dt_a * dl_a - sigma * mu
    z_c = solve(h + ca.mtimes(Cd.T, lam + (lam * r_C - r_tl) / t - Dm * Cz))
    dz = z_c - z
    dt_c = -r_C - ca.mtimes(Cd, dz)
    dl_c = -(r_tl + lam * dt_c) / t
    a = _TAU * ca.fmin(_max_step(t, dt_c), _max_step(lam, dl_c))
    a = ca.fmin(a, 1.0)
    z_n, t_n, l_n = z + a * dz, t + a * dt_c, lam + a * dl_c
    mu_n = ca.sum1(ca.sum2(t_n * l_n)) / n_all
    res_n = ca.mmax(ca.fabs(ca.mtimes(Cd, z_n) + t_n - d))
    ins = [xi0, H, h, A, B, b, d, z, t, lam]
    names = ["xi0", "H", "h", "A", "B", "b", "d", "z", "t", "lam"]
    step = ca.Function(
        f"{name}_iter",
        ins,
        [z_n, t_n, l_n, mu_n, res_n],
        names,
        ["z_next", "t_next", "lam_next", "mu", "res"],
    )
    skip = ca.Function(
        f"{name}_skip", ins, [z, t, lam, mu, ca.mmax(ca.fabs(r_C))], names,
        ["z_next", "t_next", "lam_next", "mu", "res"],
    )  # fmt: skip
    iterate = ca.Function.if_else(f"{name}_iter_or_skip", step, skip)

    # --- the solver -----------------------------------------------------------------------
    z0 = ca.MX.sym("z0", nz, N1)
    t0 = ca.MX.sym("t0", nc, N1)
    l0 = ca.MX.sym("lam0", nc, N1)
    # a warm start (t0, lam0 positive) is pushed off the boundary by `warm_floor`; zeros: cold
    warm = ca.mmin(ca.vertcat(ca.vec(t0), ca.vec(l0))) > 0
    zk = z0
    tk = ca.if_else(warm, ca.fmax(t0, warm_floor), ca.fmax(d - ca.mtimes(Cd, z0), t_min))
    lk = ca.if_else(warm, ca.fmax(l0, warm_floor), lam0 * ca.MX.ones(nc, N1))
    done = ca.MX(0)
    iters = ca.MX(0)
    muk = ca.sum1(ca.sum2(tk * lk)) / n_all
    for _ in range(max_iter):
        zk, tk, lk, muk, res = iterate(1 - done, xi0, H, h, A, B, b, d, zk, tk, lk)
        iters = iters + (1 - done)
        done = ca.fmax(done, (muk < tol) * (res < tol))
    return ca.Function(
        name,
        [xi0, H, h, A, B, b, d, z0, t0, l0],
        [zk, tk, lk, iters, muk],
        ["xi0", "H", "h", "A", "B", "b", "d", "z0", "t0", "lam0"],
        ["z", "t", "lam", "iters", "mu"],
    )
