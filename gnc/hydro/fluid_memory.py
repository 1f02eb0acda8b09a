"""Fluid memory of the Cummins equation as a fitted state-space model (NumPy/SciPy only).

The radiation load of a hull moving with body velocity ``nu`` (6 DOF, body FRD, zero speed)
in the time domain is Cummins' convolution::

    (M_RB + A_inf) nu_dot + mu + C eta = tau,   mu(t) = int_0^t K(t - s) nu(s) ds

with the retardation (memory) kernel ``K(t)`` (6 x 6, [kg/s^2, ...] per DOF pair) whose
Fourier transform is fixed by the frequency-domain added mass ``A(w)`` and damping ``B(w)``
(Ogilvie 1964)::

    K_ij(jw) = B_ij(w) + j w (A_ij(w) - A_inf_ij)
    K_ij(t) = (2/pi) int_0^inf B_ij(w) cos(w t) dw

Each DOF pair ``ij`` that matters is fitted by a rational transfer function (Perez and Fossen
2008, "Time- vs. frequency-domain identification of parametric radiation force models")::

    K_ij(s) ~ P(s) / Q(s),   deg Q = n, deg P = n - 1 (relative degree 1), P(0) = 0,  Q Hurwitz

The zero at ``s = 0`` makes ``B(0) = 0`` and ``A(0)`` finite; relative degree 1 makes the kernel
``K(0+) = lim s K(s)`` finite, as the physics requires. The fit (`fit_kernel`):

1. frequency and magnitude scaling (``s' = s / w_s``, ``w_s`` the frequency of the peak of
   ``|B_ij|``), a linearised Sanathanan-Koerner iteration on ``Q(s) H(s) = R(s)`` for the
   initial poles (unstable ones reflected into the left half plane);
2. nonlinear least squares (`scipy.optimize.least_squares`) of the residuals of ``A(w)`` and
   ``B(w)`` themselves, with ``Q`` a product of factors ``s^2 + a s + b`` (and ``s + c`` for odd
   ``n``) parametrised by ``log a, log b, log c`` so every iterate is Hurwitz, and the
   numerator (plus ``A_inf`` when estimated) solved linearly for each ``Q`` (variable
   projection);
3. the order is the lowest ``n`` in ``orders`` whose fit error meets ``tolerance``.

**Fit error measure** (per pair ``ij``, over the database's frequencies ``w_k``)::

    e_B = max_k |B_fit(w_k) - B(w_k)| / max_k |B(w_k)|
    e_A = max_k |A_fit(w_k) - A(w_k)| / max_k |A(w_k)|

i.e. the worst error relative to the peak magnitude of that coefficient over the frequency
grid (for off-diagonal pairs too), ``e = max(e_A, e_B)``.

**A_inf.** With ``a_inf="estimate"`` (data without, or with a poor, infinite-frequency added
mass, e.g. strip theory), ``A_inf_ij`` is a free linear parameter of the same fit:
``B(w) + j w A(w) = K(jw) + j w A_inf``, so the estimate is the constant that makes ``A(w)``
Kramers-Kronig consistent with ``B(w)`` under the fitted kernel; it is the high-frequency
asymptote of the fitted ``A(w) = A_inf - K(0+) / w^2 + O(w^-4)``. Pairs not fitted keep the
highest-frequency value ``A(w_max)``. `estimate_added_mass_inf` returns the estimate alone.

**Stability and passivity.** Poles are in the open left half plane by construction (verified
after the fit). A diagonal kernel must be passive, ``Re K_ii(jw) = B_ii(w) >= 0`` for all
``w``: for each ``Q`` the numerator is the least-squares solution subject to ``B_fit >= 0`` on a
logarithmic grid spanning the data's range widened by three decades (an NNLS least-distance
problem), the bands where ``B_fit < 0`` are then found exactly (real roots of the numerator
polynomial of ``Re K(jw)`` in ``w^2``) and their minima added to the grid (cutting planes)
until the violation is below ``passivity_tolerance``. The assembled 6 x 6 model is checked for
``lambda_min(Re K(jw) + Re K(jw)^T) / 2 >= 0`` on the dense grid (`PassivityReport`). With
``couplings="bounded"`` (default) each off-diagonal fit is held to ``|B_ij| <= sqrt(B_ii B_jj)``
of the fitted diagonals (the 2 x 2 principal minors, necessary for the 6 x 6 condition and
sufficient for a 2 x 2 block such as heave-pitch) by the same cutting planes; with
``couplings="free"`` the couplings are fitted independently and the 6 x 6 check only reports
(on CSAD it fails just above the data's highest frequency, 9.8-11 rad/s, where heave and
pitch damping fall steeply).

The assembled `FluidMemory` is one block-diagonal state space, body FRD, 6 DOF::

    x_r_dot = Ar x_r + Br nu,    mu = Cr x_r

Each fitted pair owns a balanced realisation (its states, driven by ``nu_j``, feeding
``mu_i``); pairs ``ij`` and ``ji`` with equal data share the fit, not the states.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from gnc.errors import ArgumentError, check_choice, check_finite, check_positive, check_shape
from gnc.hydro.kernel_fit import KernelFit, dense_grid, fit_kernel

if TYPE_CHECKING:
    from gnc.hydro.database import HydroDatabase

__all__ = [
    "FluidMemory",
    "KernelFit",
    "PassivityReport",
    "estimate_added_mass_inf",
    "fit_fluid_memory",
    "fit_kernel",
    "retardation_from_damping",
    "select_pairs",
]

log = logging.getLogger(__name__)

# ---------------------------------------------------------------------------------------------
# pair selection, assembly, checks


def select_pairs(A: object, B: object, *, threshold: float = 0.05) -> tuple[tuple[int, int], ...]:
    """The DOF pairs whose memory is fitted: every diagonal pair with damping, plus couplings.

    A coupling ``ij`` (``i != j``) counts when its coupling index::

        c_ij = max( max_w |B_ij| / sqrt(max_w |B_ii| max_w |B_jj|),
                    ptp_w A_ij / sqrt(ptp_w A_ii ptp_w A_jj) )

    (``ptp`` = max - min over the frequencies: the frequency-dependent part of the added mass,
    independent of ``A_inf``) reaches ``threshold``. For a port-starboard symmetric ship at zero
    speed these are surge-heave, surge-pitch, heave-pitch (longitudinal) and sway-roll, sway-yaw,
    roll-yaw (lateral), whichever the data make significant.

    Parameters
    ----------
    A, B : (nw, 6, 6) arrays
        Added mass and damping over frequency.
    threshold : float
        Relative coupling threshold (default 0.05).

    Returns
    -------
    tuple of (int, int)
        Pairs ``(i, j)`` in row-major order.
    """
    Av = check_finite("A", check_shape("A", A, (None, 6, 6)))
    Bv = check_finite("B", check_shape("B", B, (Av.shape[0], 6, 6)))
    thr = check_positive("threshold", threshold)
    bmax = np.max(np.abs(Bv), axis=0)
    aptp = np.ptp(Av, axis=0)
    pairs = []
    for i in range(6):
        for j in range(6):
            if i == j:
                if bmax[i, i] > 0.0:
                    pairs.append((i, j))
                continue
            cb = bmax[i, j] / np.sqrt(bmax[i, i] * bmax[j, j]) if bmax[i, i] * bmax[j, j] else 0.0
            den = np.sqrt(aptp[i, i] * aptp[j, j])
            ca_ = aptp[i, j] / den if den > 0.0 else 0.0
            if max(cb, ca_) >= thr and bmax[i, j] > 0.0:
                pairs.append((i, j))
    return tuple(pairs)


@dataclass(frozen=True)
class PassivityReport:
    """Passivity of a 6 x 6 memory model: ``Re K(jw) + Re K(jw)^T >= 0`` for all ``w``.

    Attributes
    ----------
    min_eig_fit : float
        ``min_w lambda_min(sym Re K_fit(jw))`` on the dense grid, relative to
        ``max_k lambda_max(sym B(w_k))`` of the data (>= 0: passive).
    omega_min : float
        Frequency [rad/s] of that minimum.
    violations : tuple of (float, float)
        Frequency intervals [rad/s] where the relative eigenvalue is below ``-tolerance``.
    min_eig_data : float
        The same measure for the data ``B(w_k)`` at the database's frequencies.
    tolerance : float
        Relative tolerance used for ``violations``.
    """

    min_eig_fit: float
    omega_min: float
    violations: tuple[tuple[float, float], ...]
    min_eig_data: float
    tolerance: float

    @property
    def passive(self) -> bool:
        """No violation beyond the tolerance."""
        return not self.violations


@dataclass(frozen=True, eq=False)
class FluidMemory:
    """The radiation memory of a hull as one state space (body FRD, 6 DOF, SI).

    ``x_r_dot = Ar x_r + Br nu``, ``mu = Cr x_r``, where ``nu`` is the body velocity
    ``[u, v, w, p, q, r]`` and ``mu = int_0^t K(t - s) nu(s) ds`` [N, N m] the memory load on the
    left of Cummins' equation ``(M_RB + A_inf) nu_dot + mu + ... = tau`` (subtract it from the
    applied loads). The state starts at zero with the vessel at rest.

    Attributes
    ----------
    Ar : (n, n) array
        Block-diagonal state matrix [1/s], Hurwitz.
    Br : (n, 6) array
        Input matrix.
    Cr : (6, n) array
        Output matrix.
    A_inf : (6, 6) array
        Infinite-frequency added mass [kg, kg m, kg m^2] to add to the rigid-body mass matrix.
    fits : tuple of KernelFit
        The fitted pairs, in state order (block ``k`` owns ``fits[k].order`` states).
    a_inf_source : str
        ``"database"`` or ``"estimated"`` (module docstring).
    passivity : PassivityReport
        Check of the assembled model.
    omega : (nw,) array
        The frequencies the fit used [rad/s].
    """

    Ar: np.ndarray
    Br: np.ndarray
    Cr: np.ndarray
    A_inf: np.ndarray
    fits: tuple[KernelFit, ...]
    a_inf_source: str
    passivity: PassivityReport
    omega: np.ndarray = field(repr=False)

    def __post_init__(self) -> None:
        n = int(sum(f.order for f in self.fits))
        check_shape("Ar", self.Ar, (n, n))
        check_shape("Br", self.Br, (n, 6))
        check_shape("Cr", self.Cr, (6, n))
        check_shape("A_inf", self.A_inf, (6, 6))
        for name in ("Ar", "Br", "Cr", "A_inf", "omega"):
            arr = np.array(getattr(self, name), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_states(self) -> int:
        """Number of memory states ``n``."""
        return int(self.Ar.shape[0])

    @property
    def pairs(self) -> tuple[tuple[int, int], ...]:
        """The fitted DOF pairs ``(i, j)`` in state order."""
        return tuple((f.i, f.j) for f in self.fits)

    @property
    def errors(self) -> dict[tuple[int, int], tuple[float, float]]:
        """Fit errors ``(e_A, e_B)`` per fitted pair (module docstring)."""
        return {(f.i, f.j): (f.error_A, f.error_B) for f in self.fits}

    @property
    def poles(self) -> np.ndarray:
        """Eigenvalues of ``Ar`` [1/s]."""
        return np.linalg.eigvals(self.Ar)

    def kernel(self, omega: object) -> np.ndarray:
        """``K(j omega)``, (nw, 6, 6) complex, of the fitted model (zero for unfitted pairs)."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        out = np.zeros((w.size, 6, 6), dtype=complex)
        for f in self.fits:
            out[:, f.i, f.j] += f.kernel(w)
        return out

    def added_mass(self, omega: object) -> np.ndarray:
        """Fitted ``A(w) = A_inf + Im K(jw) / w``, (nw, 6, 6), ``omega > 0`` [rad/s]."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        return self.A_inf[None] + self.kernel(w).imag / w[:, None, None]

    def damping(self, omega: object) -> np.ndarray:
        """Fitted ``B(w) = Re K(jw)``, (nw, 6, 6)."""
        return self.kernel(omega).real

    def impulse_response(self, t: object) -> np.ndarray:
        """Retardation functions ``K(t) = Cr exp(Ar t) Br``, (nt, 6, 6), ``t >= 0`` [s]."""
        tv = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((tv.size, 6, 6))
        for f in self.fits:
            out[:, f.i, f.j] += f.impulse_response(tv)
        return out

    def symbolic(self, x_r: Any, nu: Any) -> tuple[Any, Any]:
        """CasADi expressions ``(x_r_dot, mu)`` for symbolic ``x_r`` (n,) and ``nu`` (6,).

        The matrices enter as sparse constants (only the block-diagonal structure), so the
        generated C holds the fitted coefficients and no zeros. Needs CasADi (design extra).
        """
        import casadi as ca

        Ar, Br, Cr = (ca.sparsify(ca.DM(m)) for m in (self.Ar, self.Br, self.Cr))
        return ca.mtimes(Ar, x_r) + ca.mtimes(Br, nu), ca.mtimes(Cr, x_r)


def retardation_from_damping(omega: object, B: object, t: object) -> np.ndarray:
    """``K(t) = (2/pi) int_0^w_max B(w) cos(w t) dw`` of the piecewise-linear ``B`` of the data.

    ``B(0) = 0`` is prepended (zero-speed radiation damping vanishes at zero frequency) and the
    integral is truncated at the highest frequency of the data. Each linear piece is integrated
    exactly (Filon's idea: ``int (b0 + s (w - w0)) cos(w t) dw = [B sin(w t) / t + s cos(w t) /
    t^2]``), so a coarse frequency grid is no limit on ``t``; for ``t`` with ``t dw < 1e-2`` over
    every piece the trapezoidal rule is used instead.

    Parameters
    ----------
    omega : (nw,) array
        Frequencies [rad/s], ascending.
    B : (nw, ...) array
        Damping at ``omega`` (any trailing shape, e.g. (nw, 6, 6)).
    t : (nt,) array
        Times [s], ``t >= 0``.

    Returns
    -------
    (nt, ...) array
        The retardation functions at ``t``.
    """
    w = check_finite("omega", check_shape("omega", omega, (None,)))
    Bv = np.asarray(B, dtype=float)
    if Bv.shape[:1] != w.shape:
        raise ArgumentError(f"B must have {w.size} frequencies first, got shape {Bv.shape}")
    tv = np.atleast_1d(np.asarray(t, dtype=float))
    w0 = np.concatenate([[0.0], w])
    B0 = np.concatenate([np.zeros((1, *Bv.shape[1:])), Bv]).reshape(w0.size, -1)
    dw = np.diff(w0)
    slope = np.diff(B0, axis=0) / dw[:, None]
    out = np.empty((tv.size, B0.shape[1]))
    for k, tk in enumerate(tv):
        if tk * dw.max() < 1e-2:
            c = np.cos(w0 * tk)[:, None] * B0
            out[k] = np.sum(0.5 * (c[1:] + c[:-1]) * dw[:, None], axis=0)
        else:
            sin_t, cos_t = np.sin(w0 * tk) / tk, np.cos(w0 * tk) / tk**2
            out[k] = B0[-1] * sin_t[-1] + np.sum(slope * np.diff(cos_t)[:, None], axis=0)
    return (2.0 / np.pi) * out.reshape(tv.size, *Bv.shape[1:])


def _passivity(fm_kernel: Any, omega: np.ndarray, B: np.ndarray, tol: float) -> PassivityReport:
    wd = dense_grid(omega)
    Kd = fm_kernel(wd).real
    lam = np.linalg.eigvalsh(0.5 * (Kd + np.swapaxes(Kd, 1, 2)))[:, 0]
    lam_data = np.linalg.eigvalsh(0.5 * (B + np.swapaxes(B, 1, 2)))
    scale = float(np.max(lam_data[:, -1]))
    scale = scale if scale > 0.0 else 1.0
    rel = lam / scale
    bad = rel < -tol
    intervals = []
    k = 0
    while k < wd.size:
        if bad[k]:
            m = k
            while m + 1 < wd.size and bad[m + 1]:
                m += 1
            intervals.append((float(wd[k]), float(wd[m])))
            k = m + 1
        else:
            k += 1
    kmin = int(np.argmin(rel))
    return PassivityReport(min_eig_fit=float(rel[kmin]), omega_min=float(wd[kmin]),
                           violations=tuple(intervals),
                           min_eig_data=float(np.min(lam_data[:, 0]) / scale), tolerance=tol)


def _fit_arrays(
    omega: np.ndarray,
    A: np.ndarray,
    B: np.ndarray,
    A_inf: np.ndarray | None,
    *,
    pairs: Sequence[tuple[int, int]] | None,
    threshold: float,
    orders: Iterable[int],
    tolerance: float,
    passivity_tolerance: float,
    couplings: str = "bounded",
    max_pole: float | None = None,
) -> FluidMemory:
    check_choice("couplings", couplings, ("bounded", "free"))
    w = check_finite("omega", check_shape("omega", omega, (None,)))
    Av = check_finite("A", check_shape("A", A, (w.size, 6, 6)))
    Bv = check_finite("B", check_shape("B", B, (w.size, 6, 6)))
    if pairs is None:
        pairs = select_pairs(Av, Bv, threshold=threshold)
    pairs = tuple((int(i), int(j)) for i, j in pairs)
    for i, j in pairs:
        if not (0 <= i < 6 and 0 <= j < 6):
            raise ArgumentError(f"pairs must hold DOF indices 0..5, got ({i}, {j})")
    orders = tuple(orders)
    done: dict[tuple[int, int], KernelFit] = {}
    # diagonals first: with couplings="bounded" each off-diagonal fit keeps
    # |B_ij| <= sqrt(B_ii B_jj) of the fitted diagonals
    for i, j in sorted(pairs, key=lambda p: p[0] != p[1]):
        mirror = done.get((j, i))
        same = mirror is not None and np.allclose(Av[:, i, j], Av[:, j, i], rtol=1e-9, atol=0.0) \
            and np.allclose(Bv[:, i, j], Bv[:, j, i], rtol=1e-9, atol=0.0)
        if same and (A_inf is None or A_inf[i, j] == A_inf[j, i]):
            done[(i, j)] = replace(mirror, i=i, j=j)
            continue
        bound = None
        if couplings == "bounded" and i != j and (i, i) in done and (j, j) in done:
            fi, fj = done[(i, i)], done[(j, j)]

            def bound(wq: np.ndarray, fi: KernelFit = fi, fj: KernelFit = fj) -> np.ndarray:
                return np.sqrt(np.maximum(fi.damping(wq), 0.0) * np.maximum(fj.damping(wq), 0.0))

        done[(i, j)] = fit_kernel(
            w, Av[:, i, j], Bv[:, i, j], A_inf=None if A_inf is None else float(A_inf[i, j]),
            i=i, j=j, orders=orders, tolerance=tolerance,
            passivity_tolerance=passivity_tolerance, damping_bound=bound, max_pole=max_pole,
        )
    fits = [done[p] for p in pairs]
    if A_inf is None:
        a_inf = Av[-1].copy()  # unfitted pairs: the highest-frequency value
        for f in fits:
            a_inf[f.i, f.j] = f.A_inf
        source = "estimated"
    else:
        a_inf = np.array(A_inf, dtype=float)
        source = "database"

    def kernel(wq: np.ndarray) -> np.ndarray:
        out = np.zeros((wq.size, 6, 6), dtype=complex)
        for f in fits:
            out[:, f.i, f.j] += f.kernel(wq)
        return out

    report = _passivity(kernel, w, Bv, passivity_tolerance)
    if not report.passive:
        log.warning("fluid memory not passive on %s (min relative eigenvalue %.3g; data %.3g)",
                    report.violations, report.min_eig_fit, report.min_eig_data)
    return _assemble(fits, a_inf, source, report, w)


def _assemble(
    fits: Sequence[KernelFit], a_inf: np.ndarray, source: str, report: PassivityReport,
    omega: np.ndarray,
) -> FluidMemory:
    """The block-diagonal `FluidMemory` of per-pair fits (module docstring)."""
    n = sum(f.order for f in fits)
    Ar, Br, Cr = np.zeros((n, n)), np.zeros((n, 6)), np.zeros((6, n))
    k = 0
    for f in fits:
        sl = slice(k, k + f.order)
        Ar[sl, sl] = f.a
        Br[sl, f.j] = np.reshape(f.b, -1)
        Cr[f.i, sl] = np.reshape(f.c, -1)
        k += f.order
    return FluidMemory(Ar=Ar, Br=Br, Cr=Cr, A_inf=a_inf, fits=tuple(fits),
                       a_inf_source=source, passivity=report, omega=omega)


def fit_fluid_memory(
    db: HydroDatabase,
    *,
    a_inf: Literal["database", "estimate"] = "database",
    pairs: Sequence[tuple[int, int]] | None = None,
    threshold: float = 0.05,
    orders: Iterable[int] = range(2, 11),
    tolerance: float = 0.02,
    passivity_tolerance: float = 1e-3,
    couplings: Literal["bounded", "free"] = "bounded",
    max_pole: float | None = None,
) -> FluidMemory:
    """Fit the fluid memory of a hydrodynamic database as one state space.

    Parameters
    ----------
    db : HydroDatabase
        Uses ``omega`` [rad/s], ``A``, ``B`` (nw, 6, 6) and ``A_inf`` (6, 6), body FRD, SI.
    a_inf : {"database", "estimate"}
        Trust ``db.A_inf``, or estimate it from ``A(w)``, ``B(w)`` in the fit (module
        docstring; ``FluidMemory.a_inf_source`` says which was used).
    pairs : sequence of (int, int), optional
        The DOF pairs to fit; default `select_pairs` with ``threshold``.
    threshold : float
        Coupling threshold of `select_pairs`.
    orders : iterable of int
        Candidate orders per pair (>= 2); the lowest meeting ``tolerance`` is used.
    tolerance : float
        Fit-error tolerance ``max(e_A, e_B)`` per pair (module docstring).
    passivity_tolerance : float
        Relative tolerance of the passivity checks.
    couplings : {"bounded", "free"}
        ``"bounded"``: each off-diagonal fit keeps ``|B_ij(w)| <= sqrt(B_ii(w) B_jj(w))`` of the
        fitted diagonals (the 2 x 2 condition of ``B(w) >= 0``, by cutting planes), so the
        assembled model is passive outside the data's range too; ``"free"``: couplings fitted
        independently (faster, CSAD ~2 s instead of ~10 s; passivity only reported).
    max_pole : float, optional
        Largest pole magnitude [rad/s] of any pair (default ``10 max(db.omega)``); an explicit
        RK4 step ``dt`` of the compiled plant is stable for ``max_pole dt < 2.78``.

    Returns
    -------
    FluidMemory
        ``Ar``, ``Br``, ``Cr``, the ``A_inf`` used, per-pair fits and errors, the passivity report.

    Raises
    ------
    ArgumentError
        Bad options or data (see `fit_kernel`).
    """
    check_choice("a_inf", a_inf, ("database", "estimate"))
    return _fit_arrays(np.asarray(db.omega), np.asarray(db.A), np.asarray(db.B),
                       None if a_inf == "estimate" else np.asarray(db.A_inf),
                       pairs=pairs, threshold=threshold, orders=orders, tolerance=tolerance,
                       passivity_tolerance=passivity_tolerance, couplings=couplings,
                       max_pole=max_pole)


def estimate_added_mass_inf(
    omega: object,
    A: object,
    B: object,
    *,
    pairs: Sequence[tuple[int, int]] | None = None,
    threshold: float = 0.05,
    tolerance: float = 0.02,
) -> np.ndarray:
    """Estimate the infinite-frequency added mass ``A_inf`` (6, 6) from ``A(w)``, ``B(w)``.

    Each fitted pair's ``A_inf_ij`` is the free constant of its rational fit
    ``B + j w A = K(jw) + j w A_inf`` (module docstring): the value that makes ``A(w)``
    consistent with ``B(w)`` by Kramers-Kronig under the fitted kernel. Pairs not fitted
    (below the coupling threshold) take ``A(w_max)``.

    Parameters
    ----------
    omega : (nw,) array
        Frequencies [rad/s].
    A, B : (nw, 6, 6) arrays
        Added mass and damping (body FRD, SI).
    pairs, threshold, tolerance
        As in `fit_fluid_memory`.

    Returns
    -------
    (6, 6) array
        ``A_inf`` [kg, kg m, kg m^2].
    """
    fm = _fit_arrays(np.asarray(omega, dtype=float), np.asarray(A, dtype=float),
                     np.asarray(B, dtype=float), None, pairs=pairs, threshold=threshold,
                     orders=range(2, 11), tolerance=tolerance, passivity_tolerance=1e-3,
                     couplings="free")
    return np.array(fm.A_inf)
