"""One retardation kernel ``K_ij(s)`` fitted as a rational, stable, passive state space.

The algorithm, the error measure and the passivity treatment are described in
`gnc.hydro.fluid_memory`, which assembles these per-pair fits into one 6 DOF model. NumPy/SciPy
only.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as sla
from scipy.optimize import least_squares, minimize_scalar, nnls

from gnc.errors import ArgumentError, check_finite, check_positive, check_shape

__all__ = ["KernelFit", "dense_grid", "fit_kernel"]

log = logging.getLogger(__name__)

_DENSE_DECADES = 3.0  # the passivity grid spans the data's range widened by this many decades
_THETA_MAX = 14.0  # |log| of the factor coefficients in s': poles within ~1e-3..1e3 w_s


@dataclass(frozen=True, eq=False)
class KernelFit:
    """A rational fit of one retardation kernel ``K_ij(s)``, realised as a state space.

    Attributes
    ----------
    i, j : int
        The pair: load in DOF ``i`` due to the velocity of DOF ``j`` (0..5, body FRD).
    order : int
        Number of states ``n`` (degree of ``Q``).
    a : (n, n) array
        State matrix [1/s] of a balanced realisation ``K(s) = c (s I - a)^-1 b``.
    b : (n, 1) array
        Input matrix (input ``nu_j`` [m/s or rad/s]).
    c : (1, n) array
        Output matrix (output ``mu_i`` [N or N m]).
    poles : (n,) complex array
        Poles [1/s], all with negative real part.
    A_inf : float
        Infinite-frequency added mass of the pair used by (or estimated in) the fit.
    error_A, error_B : float
        Fit errors ``e_A``, ``e_B`` (module docstring) over the fitted frequencies.
    tolerance : float
        The tolerance the order was chosen for; ``met`` says whether it was reached.
    min_damping : float
        For a diagonal pair, ``min_w Re K(jw) / max_k |B(w_k)|`` over all ``w > 0`` (>= 0 when
        passive): the bands where ``Re K < 0`` are found exactly from the real roots of the
        numerator polynomial of ``Re K(jw)`` in ``w^2``, the minimum in each by bounded search;
        for an off-diagonal pair fitted with a ``damping_bound``,
        ``min_w (bound(w) - |B_fit(w)|) / max_k |B(w_k)|`` on the dense grid; else NaN.
    omega_min : float
        Frequency [rad/s] of that minimum (NaN if none).
    """

    i: int
    j: int
    order: int
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    poles: np.ndarray
    A_inf: float
    error_A: float
    error_B: float
    tolerance: float
    min_damping: float = float("nan")
    omega_min: float = float("nan")

    @property
    def error(self) -> float:
        """``max(e_A, e_B)``."""
        return max(self.error_A, self.error_B)

    @property
    def met(self) -> bool:
        """Whether the fit error meets the tolerance."""
        return self.error <= self.tolerance

    @property
    def stable(self) -> bool:
        """All poles in the open left half plane."""
        return bool(np.all(self.poles.real < 0.0))

    def kernel(self, omega: object) -> np.ndarray:
        """``K_ij(j omega)`` (complex, [kg/s, ...]) of the fit at the frequencies ``omega``."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        return _ss_freq(self.a, self.b, self.c, w)

    def added_mass(self, omega: object) -> np.ndarray:
        """Fitted ``A_ij(w) = A_inf + Im K(jw) / w`` (``omega > 0``)."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        return self.A_inf + self.kernel(w).imag / w

    def damping(self, omega: object) -> np.ndarray:
        """Fitted ``B_ij(w) = Re K(jw)``."""
        return self.kernel(omega).real

    def impulse_response(self, t: object) -> np.ndarray:
        """``K_ij(t) = c exp(a t) b`` for ``t >= 0`` [s]."""
        return _ss_impulse(self.a, self.b, self.c, np.atleast_1d(np.asarray(t, dtype=float)))


def _ss_freq(a: np.ndarray, b: np.ndarray, c: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``c (j w I - a)^-1 b`` at every ``w`` (one batched solve)."""
    n = a.shape[0]
    lhs = 1j * w[:, None, None] * np.eye(n)[None] - a[None]
    x = np.linalg.solve(lhs, np.broadcast_to(b.astype(complex), (w.size, n, 1)))
    return (c[0] @ x[:, :, 0].T).reshape(w.size)


def _ss_impulse(a: np.ndarray, b: np.ndarray, c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``c exp(a t) b`` by the matrix exponential (robust to repeated poles)."""
    return np.array([(c @ sla.expm(a * tk) @ b)[0, 0] for tk in t])


# ---------------------------------------------------------------------------------------------
# polynomials in the scaled frequency s' = s / w_s (numpy.polyval order: highest power first)


def _q_from_theta(theta: np.ndarray, n: int) -> np.ndarray:
    """Monic Hurwitz polynomial of degree ``n`` from log-parameters of its factors."""
    e = np.exp(theta)
    q = np.array([1.0])
    for m in range(n // 2):
        q = np.convolve(q, [1.0, e[2 * m], e[2 * m + 1]])
    if n % 2:
        q = np.convolve(q, [1.0, e[-1]])
    return q


def _theta_from_roots(roots: np.ndarray, n: int) -> np.ndarray:
    """Log-parameters of the factors of ``prod (s - r)``; roots must lie in Re < 0."""
    cplx = sorted((r for r in roots if r.imag > 1e-12 * max(1.0, abs(r))), key=lambda r: -r.real)
    real = sorted(float(r.real) for r in roots if abs(r.imag) <= 1e-12 * max(1.0, abs(r)))
    theta: list[float] = []
    for r in cplx:
        theta += [np.log(-2.0 * r.real), np.log(abs(r) ** 2)]
    if n % 2:  # the real root closest to the origin gets the first-order factor
        last = real.pop()
    while real:
        r1, r2 = real.pop(), real.pop()
        theta += [np.log(-(r1 + r2)), np.log(r1 * r2)]
    if n % 2:
        theta.append(np.log(-last))
    return np.array(theta)


def _reflect(roots: np.ndarray) -> np.ndarray:
    """Mirror roots with Re >= 0 into the left half plane (|r| kept, tiny ones nudged)."""
    out = np.array(roots, dtype=complex)
    mag = np.maximum(np.abs(out), 1e-3)
    bad = out.real >= -1e-6 * mag
    out[bad] = -np.maximum(np.abs(out[bad].real), 1e-3 * mag[bad]) + 1j * out[bad].imag
    return out


@dataclass(frozen=True)
class _PairData:
    w: np.ndarray  # [rad/s]
    A: np.ndarray
    B: np.ndarray
    A_inf: float | None  # None: estimate
    ws: float  # frequency scale [rad/s]
    sA: float  # scales of the error measure
    sB: float
    diagonal: bool
    w_pass: np.ndarray  # passivity grid [rad/s]
    bound: Callable[[np.ndarray], np.ndarray] | None = None  # |B_fit| <= bound (off-diagonal)
    max_pole: float = np.inf  # [rad/s]
    # the bound (>= 0) at w_pass and on the dense grid, evaluated once per grid
    b_pass: np.ndarray | None = field(init=False, default=None)
    b_dense: np.ndarray | None = field(init=False, default=None)

    def __post_init__(self) -> None:
        if self.bound is not None:
            object.__setattr__(self, "b_pass", np.maximum(self.bound(self.w_pass), 0.0))
            object.__setattr__(self, "b_dense", np.maximum(self.bound(dense_grid(self.w)), 0.0))


def _basis(d: _PairData, q: np.ndarray, n: int, w: np.ndarray) -> np.ndarray:
    """Columns ``s'^(m+1) / Q(s')``, m = 0..n-2, at ``s' = j w / w_s`` (complex)."""
    sp = 1j * w / d.ws
    qv = np.polyval(q, sp)
    return np.stack([sp ** (m + 1) / qv for m in range(n - 1)], axis=1)


def _design(d: _PairData, q: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Linear least-squares problem ``M x ~ y`` for the numerator (and A_inf) given ``Q``."""
    phi = _basis(d, q, n, d.w)  # K = sB * phi @ p
    rows_b = d.sB * phi.real / d.sB
    rows_a = d.sB * phi.imag / d.w[:, None] / d.sA
    yb = d.B / d.sB
    ya = d.A / d.sA
    if d.A_inf is None:
        rows_b = np.hstack([rows_b, np.zeros((d.w.size, 1))])
        rows_a = np.hstack([rows_a, np.full((d.w.size, 1), 1.0 / d.sA)])
    else:
        ya = ya - d.A_inf / d.sA
    return np.vstack([rows_b, rows_a]), np.concatenate([yb, ya])


def _sk_init(d: _PairData, n: int, iterations: int = 30) -> np.ndarray:
    """Sanathanan-Koerner iteration for ``Q`` (monic, degree n, scaled s'); returns roots."""
    sp = 1j * d.w / d.ws
    H = (d.B + 1j * d.w * d.A) / d.sB  # = K + j w A_inf: numerator degree n + 1 if estimated
    Hk = H if d.A_inf is None else H - 1j * d.w * d.A_inf / d.sB
    top = n + 1 if d.A_inf is None else n - 1  # numerator powers s'^1 .. s'^top
    q_prev = np.ones(d.w.size, dtype=complex)
    q = np.poly(-np.ones(n))
    wr = 1.0
    wi = d.sB / (d.w * d.sA)  # imaginary part of K is w (A - A_inf): weight to the A measure
    for _ in range(iterations):
        cols = [sp ** (m + 1) for m in range(top)]
        cols += [-Hk * sp**m for m in range(n)]
        M = np.stack(cols, axis=1) / q_prev[:, None]
        y = Hk * sp**n / q_prev
        Mr = np.vstack([wr * M.real, wi[:, None] * M.imag])
        yr = np.concatenate([wr * y.real, wi * y.imag])
        scale = np.linalg.norm(Mr, axis=0)
        scale[scale == 0.0] = 1.0
        x = np.linalg.lstsq(Mr / scale, yr, rcond=None)[0] / scale
        q = np.concatenate([[1.0], x[top:][::-1]])
        q_prev = np.polyval(q, sp)
    return _reflect(np.roots(q))


def _lstsq(
    M: np.ndarray, y: np.ndarray, Gh: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    """``argmin ||M x - y||``, subject to ``G x >= h`` when ``Gh = (G, h)`` is given (h <= 0).

    The constrained problem is reduced to a least-distance problem and solved by NNLS
    (Lawson and Hanson 1974, ch. 23): with ``M = U S V^T``, ``z = S V^T x - U^T y``,
    minimise ``||z||`` subject to ``G V S^-1 z >= h - G V S^-1 U^T y``.
    """
    scale = np.linalg.norm(M, axis=0)
    scale[scale == 0.0] = 1.0
    Ms = M / scale
    x = np.linalg.lstsq(Ms, y, rcond=None)[0]
    if Gh is not None:
        G, h = Gh
        Gs = G / scale
        if np.min(Gs @ x - h) < 0.0:
            U, sv, Vt = np.linalg.svd(Ms, full_matrices=False)
            keep = sv > sv[0] * 1e-12
            U, sv, Vt = U[:, keep], sv[keep], Vt[keep]
            Gp = (Gs @ Vt.T) / sv
            hp = h - Gp @ (U.T @ y)
            Eh = np.vstack([Gp.T, hp[None, :]])
            fh = np.zeros(Eh.shape[0])
            fh[-1] = 1.0
            u = nnls(Eh, fh, maxiter=50 * Eh.shape[1])[0]
            r = Eh @ u - fh
            if abs(r[-1]) > 1e-14:  # feasible (x = 0 is, h <= 0): the least-distance solution
                z = -r[:-1] / r[-1]
                x = Vt.T @ ((z + U.T @ y) / sv)
    return x / scale


def _residual(theta: np.ndarray, d: _PairData, n: int) -> np.ndarray:
    q = _q_from_theta(theta, n)
    M, y = _design(d, q, n)
    return M @ _lstsq(M, y, _passivity_rows(d, q, n)) - y


def _passivity_rows(
    d: _PairData, q: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray] | None:
    """Constraints ``G x >= h`` on the passivity grid: ``B_fit >= 0`` (diagonal pairs) or
    ``|B_fit| <= bound`` (off-diagonal pairs with a bound); ``None`` without constraints."""
    if d.w_pass.size == 0 or not (d.diagonal or d.bound is not None):
        return None
    G = _basis(d, q, n, d.w_pass).real  # G x = B_fit / sB
    if d.A_inf is None:
        G = np.hstack([G, np.zeros((G.shape[0], 1))])
    if d.diagonal:
        return G, np.zeros(G.shape[0])
    b = d.b_pass / d.sB
    return np.vstack([-G, G]), -np.concatenate([b, b])


def _solve_linear(theta: np.ndarray, d: _PairData, n: int) -> tuple[np.ndarray, np.ndarray, float]:
    q = _q_from_theta(theta, n)
    M, y = _design(d, q, n)
    x = _lstsq(M, y, _passivity_rows(d, q, n))
    a_inf = float(x[n - 1]) if d.A_inf is None else float(d.A_inf)
    return q, x[: n - 1], a_inf


def _realise(q: np.ndarray, p: np.ndarray, d: _PairData, n: int):
    """Balanced realisation of ``K(s) = sB * sum p_m (s/ws)^(m+1) / Q(s/ws)``."""
    # controllable canonical form in s', then s = ws s': a = ws a', c = sB c', b = b'
    an = np.zeros((n, n))
    an[0, :] = -q[1:]
    an[1:, :-1] = np.eye(n - 1)
    bn = np.zeros((n, 1))
    bn[0, 0] = 1.0
    num = np.zeros(n)  # coefficients of s'^(n-1) .. s'^0 of P
    for m, pm in enumerate(p):
        num[n - 1 - (m + 1)] = pm
    cn = num[None, :] * (d.sB * d.ws)
    a, b, c = d.ws * an, bn, cn
    return _balance(a, b, c)


def _balance(a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Square-root balanced realisation (equal, diagonal Gramians)."""
    Wc = sla.solve_continuous_lyapunov(a, -b @ b.T)
    Wo = sla.solve_continuous_lyapunov(a.T, -c.T @ c)
    try:
        Lc = np.linalg.cholesky((Wc + Wc.T) / 2)
        Lo = np.linalg.cholesky((Wo + Wo.T) / 2)
    except np.linalg.LinAlgError:  # a (numerically) non-minimal fit: keep the canonical form
        return a, b, c
    U, s, Vt = np.linalg.svd(Lo.T @ Lc)
    s_half = np.sqrt(s)
    T = Lc @ Vt.T / s_half
    Ti = (U / s_half).T @ Lo.T
    return Ti @ a @ T, Ti @ b, c @ T


def dense_grid(w: np.ndarray) -> np.ndarray:
    """The passivity grid: 1200 log-spaced frequencies, the data range widened 3 decades."""
    return np.logspace(
        np.log10(w[0]) - _DENSE_DECADES, np.log10(w[-1]) + _DENSE_DECADES, 1200
    )


def _errors(d: _PairData, fit: KernelFit) -> tuple[float, float]:
    eA = float(np.max(np.abs(fit.added_mass(d.w) - d.A)) / d.sA)
    eB = float(np.max(np.abs(fit.damping(d.w) - d.B)) / d.sB)
    return eA, eB


def _fit_order(d: _PairData, n: int, i: int, j: int, tol: float, ptol: float) -> KernelFit:
    # every pole within |p| <= max_pole: s^2 + a s + b with a <= P, b <= P^2 and s + c with
    # c <= P (P = max_pole / w_s) keeps both roots of each factor within P
    logP = np.log(d.max_pole / d.ws)
    hi = np.array([logP, 2.0 * logP] * (n // 2) + [logP] * (n % 2))
    lo = np.full(n, -_THETA_MAX)
    theta = _theta_from_roots(_sk_init(d, n), n)
    theta = np.clip(theta, lo + 1e-6, hi - 1e-6)
    for it in range(6):  # warm-started refits after the first are kept short
        sol = least_squares(_residual, theta, args=(d, n), bounds=(lo, hi),
                            max_nfev=(100 if it == 0 else 25) * n)
        theta = sol.x
        fit = _make_fit(theta, d, n, i, j, tol)
        if not fit.min_damping < -ptol:  # NaN: no condition
            break
        # cutting planes: add the frequencies of the violations to the passivity grid
        wd = dense_grid(d.w)
        bd = _margin(d, fit)
        dips = wd[1:-1][(bd[1:-1] < 0) & (bd[1:-1] <= bd[:-2]) & (bd[1:-1] <= bd[2:])]
        d = replace(d, w_pass=np.unique(np.concatenate([d.w_pass, dips, [fit.omega_min]])))
    return fit


def _margin(d: _PairData, fit: KernelFit) -> np.ndarray:
    """The passivity margin [kg/s, ...] on the dense grid: ``B_fit`` (diagonal) or
    ``bound - |B_fit|``."""
    wd = dense_grid(d.w)
    if d.diagonal:
        return fit.damping(wd)
    return d.b_dense - np.abs(fit.damping(wd))


def _negative_bands(q: np.ndarray, p: np.ndarray, n: int, ws: float) -> list[tuple[float, float]]:
    """Exact frequency bands [rad/s] where ``Re K(jw) < 0``, from the polynomial numerator.

    ``Re K(jw) = E(jw) / |Q(jw)|^2`` with ``E`` the even part of ``N(s) Q(-s)``; with ``x = w^2``
    it is a real polynomial ``F(x)`` whose positive roots bound the bands.
    """
    num = np.zeros(n)
    for m, pm in enumerate(p):
        num[n - 1 - (m + 1)] = pm
    q_neg = q * (-1.0) ** np.arange(n, -1, -1)
    r = np.polymul(num, q_neg)[::-1]  # ascending powers of s'
    F = np.array([r[2 * k] * (-1.0) ** k for k in range((r.size + 1) // 2)])  # ascending in x
    F = np.trim_zeros(F, "b")
    if F.size < 2:
        return []
    roots = np.roots(F[::-1])
    x = np.sort(roots.real[(np.abs(roots.imag) <= 1e-9 * np.abs(roots)) & (roots.real > 0.0)])
    edges = np.concatenate([[0.0], x, [np.inf]])
    bands = []
    for lo, hi in itertools.pairwise(edges):
        if not np.isfinite(hi):
            mid = (lo + 1.0) * 2.0
        else:
            mid = hi / 2.0 if lo == 0.0 else np.sqrt(lo * hi)
        if np.polyval(F[::-1], mid) < 0.0:
            bands.append((ws * np.sqrt(lo), ws * np.sqrt(hi)))
    return bands


def _min_damping(fit: KernelFit, bands: list[tuple[float, float]], wd: np.ndarray):
    """``(min B_fit, its frequency)``: the minimum in each negative band, else on the grid."""
    bd = fit.damping(wd)
    k = int(np.argmin(bd))
    best = (float(bd[k]), float(wd[k]))
    for lo, hi in bands:
        lo_ = np.log(max(lo, wd[0] * 1e-3))
        hi_ = np.log(min(hi, wd[-1] * 1e3))
        if hi_ <= lo_:
            continue
        res = minimize_scalar(lambda x: float(fit.damping(np.exp(x))[0]), bounds=(lo_, hi_),
                              method="bounded", options={"xatol": 1e-9})
        if res.fun < best[0]:
            best = (float(res.fun), float(np.exp(res.x)))
    return best


def _make_fit(theta: np.ndarray, d: _PairData, n: int, i: int, j: int, tol: float) -> KernelFit:
    q, p, a_inf = _solve_linear(theta, d, n)
    a, b, c = _realise(q, p, d, n)
    poles = np.roots(q) * d.ws
    fit = KernelFit(i=i, j=j, order=n, a=a, b=b, c=c, poles=poles, A_inf=a_inf,
                    error_A=np.inf, error_B=np.inf, tolerance=tol)
    eA, eB = _errors(d, fit)
    min_b, w_min = float("nan"), float("nan")
    if d.diagonal:
        min_b, w_min = _min_damping(fit, _negative_bands(q, p, n, d.ws), dense_grid(d.w))
        min_b /= d.sB
    elif d.bound is not None:
        wd = dense_grid(d.w)
        mg = _margin(d, fit)
        k = int(np.argmin(mg))
        min_b, w_min = float(mg[k] / d.sB), float(wd[k])
    return KernelFit(i=i, j=j, order=n, a=a, b=b, c=c, poles=poles, A_inf=a_inf,
                     error_A=eA, error_B=eB, tolerance=tol, min_damping=min_b, omega_min=w_min)


def fit_kernel(
    omega: object,
    A: object,
    B: object,
    *,
    A_inf: float | None = None,
    i: int = 0,
    j: int = 0,
    orders: Iterable[int] = range(2, 11),
    tolerance: float = 0.02,
    passivity_tolerance: float = 1e-3,
    damping_bound: Callable[[np.ndarray], np.ndarray] | None = None,
    max_pole: float | None = None,
) -> KernelFit:
    """Fit one retardation kernel ``K_ij(s)`` to ``A_ij(w)``, ``B_ij(w)``.

    Parameters
    ----------
    omega : (nw,) array
        Frequencies [rad/s], positive, ascending.
    A, B : (nw,) arrays
        Added mass and potential damping of the pair at ``omega`` (SI, body FRD).
    A_inf : float, optional
        Infinite-frequency added mass of the pair; ``None`` estimates it in the same fit.
    i, j : int
        The pair's DOF indices (0..5); ``i == j`` enforces passivity (``B_fit >= 0``).
    orders : iterable of int
        Candidate orders (>= 2), tried in ascending order.
    tolerance : float
        Fit-error tolerance on ``max(e_A, e_B)`` (module docstring); the lowest order that
        meets it is returned, otherwise the order with the smallest error (``fit.met`` False).
    passivity_tolerance : float
        A diagonal fit counts as passive when ``min_w B_fit(w) >= -passivity_tolerance *
        max_k |B(w_k)|`` for all ``w`` (module docstring of `gnc.hydro.fluid_memory`).
    damping_bound : callable, optional
        Off-diagonal pairs only: ``|B_fit(w)| <= damping_bound(w)`` [kg/s, ...] (e.g.
        ``sqrt(B_ii(w) B_jj(w))`` of the fitted diagonals, the 2 x 2 condition of
        ``B(w) >= 0``), enforced by cutting planes at the dense grid's violations; its margin is
        ``min_damping``. A fit that meets ``tolerance`` only without the bound is returned with
        a warning.
    max_pole : float, optional
        Largest pole magnitude [rad/s] allowed (default ``10 max(omega)``): the fastest memory
        state of the compiled plant, whose explicit RK4 step ``dt`` needs ``|p| dt < 2.78``.

    Returns
    -------
    KernelFit
        The fitted, stable kernel and its errors.

    Raises
    ------
    ArgumentError
        Bad frequencies, non-finite data, an order below 2 or a data set too short for it.

    Examples
    --------
    A second-order kernel ``K(s) = 120 s / (s^2 + 0.84 s + 1.44)`` is recovered exactly:

    >>> import numpy as np
    >>> w = np.linspace(0.1, 15.0, 60)
    >>> s = 1j * w
    >>> K = 120.0 * s / (s**2 + 0.84 * s + 1.44)
    >>> fit = fit_kernel(w, 37.5 + K.imag / w, K.real, i=2, j=2, tolerance=1e-6)
    >>> fit.order, fit.stable, round(fit.A_inf, 6)
    (2, True, 37.5)
    >>> np.round(np.sort_complex(fit.poles), 6)
    array([-0.42-1.1241j, -0.42+1.1241j])
    """
    w = check_finite("omega", check_shape("omega", omega, (None,)))
    nw = w.size
    Av = check_finite("A", check_shape("A", A, (nw,)))
    Bv = check_finite("B", check_shape("B", B, (nw,)))
    if nw < 3 or w[0] <= 0.0 or np.any(np.diff(w) <= 0.0):
        raise ArgumentError("omega must hold at least 3 positive, strictly ascending values")
    tol = check_positive("tolerance", tolerance)
    ptol = check_positive("passivity_tolerance", passivity_tolerance, strict=False)
    pmax = 10.0 * float(w[-1]) if max_pole is None else check_positive("max_pole", max_pole)
    order_list = sorted({int(n) for n in orders})
    if not order_list or order_list[0] < 2:
        raise ArgumentError(f"orders must be integers >= 2, got {order_list}")
    if 2 * order_list[-1] + 1 > 2 * nw:
        raise ArgumentError(f"order {order_list[-1]} needs more than {nw} frequencies")
    sB = float(np.max(np.abs(Bv)))
    sA = float(np.max(np.abs(Av)))
    if sB == 0.0:
        raise ArgumentError(f"B[{i}{j}] is zero at every frequency: no memory to fit")
    if sA == 0.0:
        sA = sB / float(w[np.argmax(np.abs(Bv))])
    d = _PairData(w=w, A=Av, B=Bv, A_inf=None if A_inf is None else float(A_inf),
                  ws=float(w[np.argmax(np.abs(Bv))]), sA=sA, sB=sB, diagonal=(i == j),
                  w_pass=dense_grid(w)[::5] if i == j else np.empty(0),
                  bound=None if i == j else damping_bound, max_pole=pmax)
    best: KernelFit | None = None
    unbounded: KernelFit | None = None  # off-diagonal fits that miss the damping bound
    for n in order_list:
        fit = _fit_order(d, n, i, j, tol, ptol)
        log.debug("K%d%d order %d: e_A %.4f e_B %.4f", i + 1, j + 1, n, fit.error_A, fit.error_B)
        if not fit.stable:
            continue
        if fit.min_damping < -ptol:
            if not d.diagonal and fit.met and unbounded is None:
                unbounded = fit
            continue
        if fit.met:
            return fit
        if best is None or fit.error < best.error:
            best = fit
    if best is None and unbounded is not None:
        log.warning("K%d%d: no fit within the damping bound (margin %.3g at %.3g rad/s)",
                    i + 1, j + 1, unbounded.min_damping, unbounded.omega_min)
        return unbounded
    if best is None:
        raise ArgumentError(f"no stable, passive fit of K{i + 1}{j + 1} for orders {order_list}")
    log.warning("K%d%d: best fit error %.3g above tolerance %.3g (order %d)",
                i + 1, j + 1, best.error, tol, best.order)
    return best
