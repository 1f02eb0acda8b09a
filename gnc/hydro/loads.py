"""First- and second-order wave loads from a `HydroDatabase` for a set of wave components.

A set of ``N`` components (`gnc.hydro.seastate.WaveComponents`: amplitude ``a_k`` [m], frequency
``w_k`` [rad/s], phase ``phi_k`` [rad], NED propagation direction ``chi_k`` [rad], wave number
``k_k`` [rad/m]) acts on a vessel at NED pose ``eta = [x, y, z, phi, theta, psi]``. Per component

    theta_k(t) = w_k t - k_k (x cos chi_k + y sin chi_k) + phi_k     (elevation phase at the origin)
    beta_k     = chi_k - psi                                          (relative heading, database's)

and the loads in body FRD [N, N m] are

- first order: ``tau_wf_i = sum_k a_k Re(X_i(w_k, beta_k) exp(i theta_k))``, ``X`` the force RAO;
- mean drift: ``tau_mean_i = sum_k a_k^2 D_i(w_k, beta_k)``, ``D`` the drift coefficients;
- slowly varying drift, Newman's approximation of the difference-frequency QTF
  ``T_jk = (D_j + D_k) / 2`` (``qtf="newman"``) or ``T_jk = s sqrt(D_j D_k)`` for ``D_j, D_k`` of
  the same sign ``s``, else 0 (``qtf="geometric"``, Standing et al. 1987)::

      tau_2 = sum_j sum_k a_j a_k T_jk cos(theta_j - theta_k)          O(N^2)
            = Re(Y conj(Z)),  Y = sum_k a_k D_k e^{i theta_k},  Z = sum_k a_k e^{i theta_k}
            = |P|^2 - |M|^2,  P = sum_k a_k sqrt(max(D_k, 0)) e^{i theta_k},
                              M = sum_k a_k sqrt(max(-D_k, 0)) e^{i theta_k}   (geometric)

  both O(N) and exact (the Newman form needs no square root, so no care for the sign of ``D``;
  the geometric form splits the signs). ``tau_2`` includes the diagonal ``j = k``, the mean
  drift: ``tau_sv = tau_2 - tau_mean``. `drift_double_sum` keeps the O(N^2) form as the oracle.

Interpolation. The frequencies of the components are fixed, so ``X`` and ``D`` are interpolated in
frequency once, at build time, onto each component's frequency for every database heading;
the relative heading changes with the yaw and is interpolated linearly, periodically, at run
time (symbolically in the compiled plant). ``interpolation="polar"`` (default) interpolates the
amplitude and the phase (unwrapped along frequency, shortest arc between headings) linearly,
``"complex"`` the real and imaginary parts. Outside the frequency grid the force RAO is constant
below the first frequency and zero above the last (it decays like ``exp(-k T)``); the drift
goes linearly to zero between ``w = 0`` and the first frequency and stays constant above the
last (MCSimPython's choices, kept so the two agree on the same components).

In CasADi one SX kernel per component (heading interpolation by a parametric linear
`casadi.interpolant` on the component's own table, exact lookup on a uniform heading grid,
then the loads) is mapped over the components with the sums reduced, inside an MX Function
``<vessel>_wave_load`` that is never inlined: the generated C is a loop over the components
with the tables as one constant array (builds in seconds; N = 500 on CSAD costs about 110 us
per call with ``"polar"``, 60 us with ``"complex"``, ``benchmarks/bench_waveloads.py``). An SX
plant calling `wave_load_sx` keeps that one call. The NumPy evaluation
`WaveLoadModel.evaluate` uses the same tables and arithmetic (tests compare them to 1e-12).

Agreement with MCSimPython 0.1.6 ``WaveLoad`` on the CSAD data: equal to 5e-13 (relative) on
the same components (``tests/test_hydro_loads_mcsim.py``) once its departures are fed or
avoided; each is a departure of MCSimPython, not reproduced here:

1. it evaluates ``amp cos(w t - k x - eps - phase)``, the conjugate of the file's RAO (the
   file's phases are leads, shown by ``tests/test_hydro_csad.py``);
2. it interpolates the file's raw phases (not unwrapped; jumps of several 2 pi between
   neighbouring headings are common) linearly: between such headings its first-order load is
   wrong (we interpolate along the shortest arc, or complex);
3. its second-order load uses the *mean* relative heading of all components (wrong for a
   short-crested sea, and across the 0/2 pi wrap) and the nearest of ``linspace(0, 2 pi, 360)``
   (steps of 360/359 deg), not the heading of each component;
4. its ``__call__`` passes ``eta[-2]`` (the pitch of a 6 DOF pose) as the heading of the
   second-order load;
5. its second-order load ignores the vessel's position;
6. its second-order load uses ``cos((w_i - w_j) t + eps_i - eps_j)``, the phases with the sign
   opposite to its own first-order load and elevation: its wave groups are not those of its
   sea (ours follow the envelope of the elevation exactly);
7. its drift on headings 350-360 deg is held at the 350 deg value (no periodic closure).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np

from gnc.errors import ArgumentError, check_choice, check_shape
from gnc.hydro.database import HydroDatabase

if TYPE_CHECKING:
    import casadi as ca

__all__ = [
    "WaveLoadModel",
    "drift_double_sum",
    "mean_drift_spectrum",
    "wave_load",
    "wave_load_function",
    "wave_load_model",
    "wave_load_sx",
]

_TWO_PI = 2.0 * np.pi
Interpolation = Literal["polar", "complex"]
Qtf = Literal["newman", "geometric"]


class _Components(Protocol):
    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray
    direction: np.ndarray
    k: np.ndarray


def _wrap_from(beta: np.ndarray, h0: float) -> np.ndarray:
    return beta - _TWO_PI * np.floor((beta - h0) / _TWO_PI)


def _freq_weights(grid: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    i = np.clip(np.searchsorted(grid, w, side="right") - 1, 0, grid.size - 2)
    s = (w - grid[i]) / (grid[i + 1] - grid[i])
    return i, s


def _rao_at(db: HydroDatabase, w: np.ndarray, interpolation: str) -> tuple[np.ndarray, np.ndarray]:
    """Force RAO at the component frequencies on the heading grid: two (N, nh, 6) tables,
    (amplitude, phase) or (real, imaginary)."""
    grid = db.omega
    i, s = _freq_weights(grid, w)
    below, above = w < grid[0], w > grid[-1]
    s = np.clip(s, 0.0, 1.0)[:, None, None]
    X = db.force_rao
    if interpolation == "complex":
        Z = X[i] * (1.0 - s) + X[i + 1] * s
        Z[above] = 0.0
        return Z.real, Z.imag
    amp = np.abs(X)
    ph = np.unwrap(np.angle(X), axis=0)
    A = amp[i] * (1.0 - s) + amp[i + 1] * s
    P = ph[i] * (1.0 - s) + ph[i + 1] * s
    A[above] = 0.0
    A[below] = amp[0]
    P[below] = ph[0]
    return A, P


def _drift_at(db: HydroDatabase, w: np.ndarray) -> np.ndarray:
    grid = np.concatenate([[0.0], db.omega])
    D = np.concatenate([np.zeros((1, db.nh, 6)), db.drift])
    i, s = _freq_weights(grid, w)
    s = np.clip(s, 0.0, 1.0)[:, None, None]
    return D[i] * (1.0 - s) + D[i + 1] * s


def _close_heading(T: np.ndarray, *, unwrap: bool = False) -> np.ndarray:
    """Append the first heading after the last one (periodic closure) along axis 1."""
    T = np.concatenate([T, T[:, :1]], axis=1)
    return np.unwrap(T, axis=1) if unwrap else T


@dataclass(frozen=True, eq=False)
class WaveLoadModel:
    """Wave-load tables of one vessel for one set of components, ready to evaluate.

    Build it with `wave_load_model`. Attributes are NumPy arrays, ``N`` components,
    ``nh`` database headings (``nh + 1`` with the periodic closure).

    Attributes
    ----------
    vessel : str
        Vessel name (function names ``<vessel>_wave_load``).
    amplitude, omega, phase, direction, k : (N,) arrays
        The components [m, rad/s, rad, rad (NED, travelling towards), rad/m].
    heading : (nh + 1,) array
        Relative heading grid [rad], periodic: ``heading[-1] = heading[0] + 2 pi``.
    rao_a, rao_b : (N, nh + 1, 6) arrays
        Force RAO at each component's frequency: amplitude [N/m] and phase [rad]
        (``interpolation="polar"``) or real and imaginary parts [N/m] (``"complex"``).
    drift : (N, nh + 1, 6) array
        Mean drift coefficients at each component's frequency [N/m^2, N m/m^2].
    interpolation : {"polar", "complex"}
    qtf : {"newman", "geometric"}
    """

    vessel: str
    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray
    direction: np.ndarray
    k: np.ndarray
    heading: np.ndarray
    rao_a: np.ndarray
    rao_b: np.ndarray
    drift: np.ndarray
    interpolation: Interpolation
    qtf: Qtf

    @property
    def n(self) -> int:
        """Number of components."""
        return int(self.amplitude.size)

    @property
    def drift_dofs(self) -> np.ndarray:
        """Indices of the DOFs with a non-zero drift coefficient somewhere."""
        return np.flatnonzero(np.any(self.drift != 0.0, axis=(0, 1)))

    # ----------------------------------------------------------------- NumPy
    def _theta(self, t: float, eta: np.ndarray) -> np.ndarray:
        along = eta[0] * np.cos(self.direction) + eta[1] * np.sin(self.direction)
        return self.omega * t - self.k * along + self.phase

    def _tables_at(self, psi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        h = self.heading
        beta = _wrap_from(self.direction - psi, h[0])
        j = np.clip(np.searchsorted(h, beta, side="right") - 1, 0, h.size - 2)
        s = ((beta - h[j]) / (h[j + 1] - h[j]))[:, None]
        kk = np.arange(self.n)

        def at(T: np.ndarray) -> np.ndarray:
            return (1.0 - s) * T[kk, j] + s * T[kk, j + 1]

        return at(self.rao_a), at(self.rao_b), at(self.drift)

    def evaluate(self, t: float, eta: object) -> dict[str, np.ndarray]:
        """Loads at time ``t`` [s] and NED pose ``eta`` (6,) [m, rad], NumPy.

        Returns
        -------
        dict
            ``tau_wave``, ``tau_wf``, ``tau_mean``, ``tau_sv``: (6,) body FRD [N, N m], with
            ``tau_wave = tau_wf + tau_mean + tau_sv``.
        """
        eta = check_shape("eta", eta, (6,))
        zero = np.zeros(6)
        if self.n == 0:
            return {"tau_wave": zero, "tau_wf": zero, "tau_mean": zero, "tau_sv": zero}
        a = self.amplitude
        th = self._theta(float(t), eta)
        ra, rb, D = self._tables_at(float(eta[5]))
        if self.interpolation == "polar":
            tau_wf = (a[:, None] * ra * np.cos(th[:, None] + rb)).sum(axis=0)
        else:
            tau_wf = (a[:, None] * (ra * np.cos(th)[:, None] - rb * np.sin(th)[:, None])).sum(0)
        tau_mean = (a**2) @ D
        c, s = a * np.cos(th), a * np.sin(th)
        if self.qtf == "newman":
            tau_2 = (c @ D) * c.sum() + (s @ D) * s.sum()
        else:
            P, M = np.sqrt(np.maximum(D, 0.0)), np.sqrt(np.maximum(-D, 0.0))
            tau_2 = (c @ P) ** 2 + (s @ P) ** 2 - (c @ M) ** 2 - (s @ M) ** 2
        tau_sv = tau_2 - tau_mean
        return {
            "tau_wave": tau_wf + tau_mean + tau_sv,
            "tau_wf": tau_wf,
            "tau_mean": tau_mean,
            "tau_sv": tau_sv,
        }

    # ---------------------------------------------------------------- CasADi
    def sx(self, t: ca.SX, eta: ca.SX) -> dict[str, ca.SX]:
        """The loads as CasADi SX expressions of ``t`` (scalar) and ``eta`` (6,), same keys as
        `evaluate`; the components and tables are constants.

        The expressions are one call of `function` (never inlined), so the C code of a plant
        that uses them keeps the loop over the components instead of N unrolled copies.
        """
        import casadi as ca

        if eta.numel() != 6 or t.numel() != 1:
            raise ArgumentError(f"t must be scalar and eta (6,), got {t.shape} and {eta.shape}")
        out = self.function()(t, ca.vec(eta))
        return dict(zip(("tau_wave", "tau_wf", "tau_mean", "tau_sv"), out, strict=True))

    def _parts(self, t: ca.MX, eta: ca.MX) -> dict[str, ca.MX]:
        import casadi as ca

        zero = ca.MX.zeros(6, 1)
        if self.n == 0:
            return {"tau_wf": zero, "tau_mean": zero, "tau_sv": zero}
        dd = [int(i) for i in self.drift_dofs]
        cols = [self.amplitude, self.omega, self.phase, self.direction, np.cos(self.direction),
                np.sin(self.direction), self.k]
        out = self._component_map()(*[ca.DM(c).T for c in cols], ca.DM(self._tables_flat()),
                                    t, eta[0], eta[1], eta[5])
        tau_wf, mean_d = out[0], out[1]
        if self.qtf == "newman":
            yr, yi, zr, zi = out[2:6]
            tau2_d = yr * zr + yi * zi
        else:
            pr, pi, mr, mi = out[2:6]
            tau2_d = pr**2 + pi**2 - mr**2 - mi**2
        rows_mean = [mean_d[dd.index(i)] if i in dd else ca.MX(0) for i in range(6)]
        rows_sv = [tau2_d[dd.index(i)] - mean_d[dd.index(i)] if i in dd else ca.MX(0)
                   for i in range(6)]
        return {"tau_wf": tau_wf, "tau_mean": ca.vertcat(*rows_mean),
                "tau_sv": ca.vertcat(*rows_sv)}

    def _tables_flat(self) -> np.ndarray:
        """Per component (column) its tables on the heading grid, heading-major, outputs
        fastest: ``[rao_a (6), rao_b (6), drift of drift_dofs]`` per heading."""
        V = np.concatenate([self.rao_a, self.rao_b, self.drift[:, :, self.drift_dofs]], axis=2)
        return V.reshape(self.n, -1).T  # (m (nh + 1), N)

    def _component_map(self) -> ca.Function:
        """The per-component kernel mapped over the N components (a loop in the C code) with
        its outputs summed: ``(a, w, phi, chi, cos chi, sin chi, k_wave, tables; t, x, y,
        psi)`` -> first-order load (6), then per drift DOF the mean and two O(N) factor sums."""
        import casadi as ca

        n, h, dd = self.n, self.heading, self.drift_dofs
        m = 12 + dd.size
        steps = np.diff(h)
        uniform = np.ptp(steps) <= 1e-12 * steps.mean()
        lut = ca.interpolant(
            f"{self.vessel}_wave_tables", "linear", [h], m,
            {"lookup_mode": ["exact" if uniform else "binary"]},
        )
        a, w, phi, chi, cchi, schi, kw = (
            ca.SX.sym(s) for s in ("a", "w", "phi", "chi", "cchi", "schi", "kw")
        )
        T = ca.SX.sym("tables", m * h.size)
        t, x, y, psi = (ca.SX.sym(s) for s in ("t", "x", "y", "psi"))
        beta = chi - psi
        beta = beta - _TWO_PI * ca.floor((beta - h[0]) / _TWO_PI)
        tab = lut(beta, T)
        ra, rb, D = tab[0:6], tab[6:12], tab[12:m]
        th = w * t - kw * (x * cchi + y * schi) + phi
        c, s = a * ca.cos(th), a * ca.sin(th)
        if self.interpolation == "polar":
            wf = a * ra * ca.cos(th + rb)
        else:
            wf = ra * c - rb * s
        if self.qtf == "newman":
            parts = [D * c, D * s, c, s]
        else:
            P, M = ca.sqrt(ca.fmax(D, 0)), ca.sqrt(ca.fmax(-D, 0))
            parts = [P * c, P * s, M * c, M * s]
        kernel = ca.Function(
            f"{self.vessel}_wave_component",
            [a, w, phi, chi, cchi, schi, kw, T, t, x, y, psi],
            [wf, a**2 * D, *parts],
        )
        return kernel.map(f"{self.vessel}_wave_components", "serial", n,
                          [8, 9, 10, 11], [0, 1, 2, 3, 4, 5])

    def function(
        self,
        name: str | None = None,
        *,
        first_order: bool = True,
        mean_drift: bool = True,
        slow_drift: bool = True,
    ) -> ca.Function:
        """``<vessel>_wave_load(t, eta) -> (tau_wave, tau_wf, tau_mean, tau_sv)``.

        ``t`` [s] scalar, ``eta`` (6,) NED pose [m, rad]; outputs (6,) body FRD [N, N m].
        ``tau_wave`` holds the parts selected by the flags; the others are always all three.
        """
        import casadi as ca

        t = ca.MX.sym("t")
        eta = ca.MX.sym("eta", 6)
        parts = self._parts(t, eta)
        total = _select(parts, first_order, mean_drift, slow_drift, ca.MX.zeros(6, 1))
        return ca.Function(
            name or f"{self.vessel}_wave_load",
            [t, eta],
            [total, parts["tau_wf"], parts["tau_mean"], parts["tau_sv"]],
            ["t", "eta"],
            ["tau_wave", "tau_wf", "tau_mean", "tau_sv"],
            {"never_inline": True},
        )


def _select(parts: dict, first_order: bool, mean_drift: bool, slow_drift: bool, zero):
    total = zero
    for flag, key in ((first_order, "tau_wf"), (mean_drift, "tau_mean"), (slow_drift, "tau_sv")):
        if flag:
            total = total + parts[key]
    return total


def _components(waves: _Components) -> tuple[np.ndarray, ...]:
    try:
        arrs = [np.atleast_1d(np.asarray(getattr(waves, f), dtype=float))
                for f in ("amplitude", "omega", "phase", "direction", "k")]
    except AttributeError as exc:
        raise ArgumentError(
            f"waves must have amplitude, omega, phase, direction and k, got {type(waves).__name__}"
        ) from exc
    n = arrs[0].size
    for name, arr in zip(("amplitude", "omega", "phase", "direction", "k"), arrs, strict=True):
        check_shape(f"waves.{name}", arr, (n,))
        if not np.all(np.isfinite(arr)):
            raise ArgumentError(f"waves.{name} must be finite")
    return tuple(arrs)


def wave_load_model(
    db: HydroDatabase,
    waves: _Components,
    *,
    interpolation: Interpolation = "polar",
    qtf: Qtf = "newman",
) -> WaveLoadModel:
    """Interpolate the database in frequency onto the components: a `WaveLoadModel`.

    Parameters
    ----------
    db : HydroDatabase
        Its headings must be a full circle (fewer than ``2 pi`` apart, periodic closure).
    waves : WaveComponents
        The sea (`gnc.hydro.seastate.WaveComponents` or anything with its five arrays).
    interpolation : {"polar", "complex"}
        How the force RAO is interpolated (module docstring).
    qtf : {"newman", "geometric"}
        Off-diagonal approximation of the difference-frequency QTF.

    Raises
    ------
    ArgumentError
        An unknown option, non-finite components, or headings that do not span a circle.
    """
    check_choice("interpolation", interpolation, ("polar", "complex"))
    check_choice("qtf", qtf, ("newman", "geometric"))
    amp, w, ph, chi, k = _components(waves)
    h = db.heading
    dh = np.diff(np.concatenate([h, [h[0] + _TWO_PI]]))
    if h[-1] - h[0] >= _TWO_PI or dh.max() > np.pi / 2:
        raise ArgumentError(
            "wave loads need database headings on a full circle (steps below 90 deg, span "
            f"below 360 deg), got {np.degrees(h[0]):.1f} .. {np.degrees(h[-1]):.1f} deg in "
            f"{h.size} steps"
        )
    ra, rb = _rao_at(db, w, interpolation)
    return WaveLoadModel(
        vessel=db.vessel,
        amplitude=amp,
        omega=w,
        phase=ph,
        direction=chi,
        k=k,
        heading=np.concatenate([h, [h[0] + _TWO_PI]]),
        rao_a=_close_heading(ra),
        rao_b=_close_heading(rb, unwrap=interpolation == "polar"),
        drift=_close_heading(_drift_at(db, w)),
        interpolation=interpolation,
        qtf=qtf,
    )


def wave_load(
    db: HydroDatabase,
    waves: _Components,
    t: float,
    eta: object,
    *,
    first_order: bool = True,
    mean_drift: bool = True,
    slow_drift: bool = True,
    interpolation: Interpolation = "polar",
    qtf: Qtf = "newman",
) -> np.ndarray:
    """Wave load (6,) body FRD [N, N m] at time ``t`` [s] and NED pose ``eta`` (6,), NumPy.

    The parts are selected by the flags; see `wave_load_model` for the options. Building the
    tables costs more than an evaluation: for many calls use
    ``wave_load_model(db, waves).evaluate(t, eta)``.
    """
    parts = wave_load_model(db, waves, interpolation=interpolation, qtf=qtf).evaluate(t, eta)
    return _select(parts, first_order, mean_drift, slow_drift, np.zeros(6))


def wave_load_sx(
    db: HydroDatabase,
    waves: _Components,
    t: ca.SX,
    eta: ca.SX,
    *,
    first_order: bool = True,
    mean_drift: bool = True,
    slow_drift: bool = True,
    interpolation: Interpolation = "polar",
    qtf: Qtf = "newman",
) -> ca.SX:
    """The wave load (6, 1) as a CasADi SX expression of ``t`` and ``eta`` (components folded in).

    The symbolic twin of `wave_load` (same tables, same arithmetic), for the compiled plant.
    """
    import casadi as ca

    parts = wave_load_model(db, waves, interpolation=interpolation, qtf=qtf).sx(t, eta)
    return _select(parts, first_order, mean_drift, slow_drift, ca.SX.zeros(6, 1))


def wave_load_function(
    db: HydroDatabase,
    waves: _Components,
    *,
    name: str | None = None,
    first_order: bool = True,
    mean_drift: bool = True,
    slow_drift: bool = True,
    interpolation: Interpolation = "polar",
    qtf: Qtf = "newman",
) -> ca.Function:
    """``<vessel>_wave_load(t, eta) -> (tau_wave, tau_wf, tau_mean, tau_sv)`` (see
    `WaveLoadModel.function`)."""
    model = wave_load_model(db, waves, interpolation=interpolation, qtf=qtf)
    return model.function(
        name, first_order=first_order, mean_drift=mean_drift, slow_drift=slow_drift
    )


def mean_drift_spectrum(
    db: HydroDatabase, omega: object, S: object, beta: float
) -> np.ndarray:
    """Mean drift load of a long-crested sea from its spectrum: ``2 int S(w) D(w, beta) dw``.

    The realisation-free counterpart of ``tau_mean`` (``sum_k a_k^2 D_k`` with
    ``a_k^2 = 2 S(w_k) dw``), with the same interpolation of ``D`` in frequency and heading as
    `wave_load_model` (trapezoidal rule on the given frequencies).

    Parameters
    ----------
    db : HydroDatabase
    omega : (n,) array
        Frequencies [rad/s], ascending.
    S : (n,) array
        One-sided elevation spectrum [m^2 s/rad].
    beta : float
        Relative heading [rad] (database convention).

    Returns
    -------
    numpy.ndarray
        (6,) body FRD [N, N m].
    """
    w = check_shape("omega", omega, (None,))
    Sv = check_shape("S", S, (w.size,))
    h = np.concatenate([db.heading, [db.heading[0] + _TWO_PI]])
    D = _close_heading(_drift_at(db, w))  # (n, nh + 1, 6)
    b = float(_wrap_from(np.array(beta, dtype=float), h[0]))
    j = int(np.clip(np.searchsorted(h, b, side="right") - 1, 0, h.size - 2))
    s = (b - h[j]) / (h[j + 1] - h[j])
    Db = (1.0 - s) * D[:, j] + s * D[:, j + 1]
    f = 2.0 * Sv[:, None] * Db
    return np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(w)[:, None], axis=0)


def drift_double_sum(
    amplitude: object,
    omega: object,
    theta0: object,
    drift: object,
    t: float,
    *,
    qtf: Qtf = "newman",
) -> float:
    """The O(N^2) second-order load ``sum_j sum_k a_j a_k T_jk cos(theta_j - theta_k)`` (oracle).

    Parameters
    ----------
    amplitude, omega, theta0, drift : (N,) arrays
        Amplitudes [m], frequencies [rad/s], phases at ``t = 0`` [rad] and the drift
        coefficients of one DOF at each component's frequency and heading [N/m^2].
    t : float
        Time [s]; the phase of component ``k`` is ``omega_k t + theta0_k``.
    qtf : {"newman", "geometric"}
        ``T_jk = (D_j + D_k) / 2`` or the signed geometric mean (0 across signs).

    Returns
    -------
    float
        Mean plus slowly varying drift [N or N m].
    """
    check_choice("qtf", qtf, ("newman", "geometric"))
    a = np.asarray(amplitude, dtype=float)
    n = a.size
    w = check_shape("omega", omega, (n,))
    th0 = check_shape("theta0", theta0, (n,))
    D = check_shape("drift", drift, (n,))
    total = 0.0
    for j in range(n):
        for k in range(n):
            if qtf == "newman":
                T = 0.5 * (D[j] + D[k])
            elif D[j] * D[k] > 0.0:
                T = np.sign(D[j]) * np.sqrt(D[j] * D[k])
            else:
                T = 0.0
            total += a[j] * a[k] * T * np.cos((w[j] - w[k]) * t + th0[j] - th0[k])
    return float(total)
