"""Wave spectra and seeded irregular-sea realisations (NumPy/SciPy only).

One-sided spectra of the wave elevation in angular frequency ``omega`` [rad/s], ``S(omega)``
in m^2 s/rad, so that the zeroth moment ``m0 = int S domega = Hs^2 / 16``:

- Pierson-Moskowitz (two-parameter / Bretschneider form, in Hz as in IEC 62600-2)::

      S(f) = (5/16) Hs^2 f_p^4 f^-5 exp(-(5/4) (f_p / f)^4),   f_p = 1 / Tp

- JONSWAP: ``S_J(f) = C(gamma) S_PM(f) gamma^r``,
  ``r = exp(-(f - f_p)^2 / (2 sigma^2 f_p^2))``, ``sigma = 0.07`` for ``f <= f_p`` else 0.09.
  ``C(gamma)`` is Goda's ``1 - 0.287 ln(gamma)`` (``normalise="goda"``, as in IEC 62600-2 and
  mhkit) or the exact factor that makes ``m0 = Hs^2 / 16`` (``normalise="exact"``).

``S(omega) = S(f) / (2 pi)`` with ``f = omega / (2 pi)``.

A realisation is a sum of cosines ``zeta(t) = sum_i a_i cos(omega_i t + phi_i)`` with
``a_i = sqrt(2 S(omega_i) d_omega)``, uniform random phases and one frequency drawn uniformly
inside each bin, so the sea does not repeat after ``2 pi / d_omega``. The same
`WaveRealisation` serves a later wave-load model (force RAOs multiply ``a_i`` per component).

`fit_wave_model` fits the linear second-order wave model of Fossen (2021, sec. 10.2.3)
``h(s) = K_w s / (s^2 + 2 lambda omega_0 s + omega_0^2)`` to a spectrum, giving the dominant
wave frequency and relative damping used by the passive observer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.optimize import least_squares

from gnc.errors import ArgumentError, check_choice, check_positive, check_shape

__all__ = [
    "WaveModelFit",
    "WaveRealisation",
    "fit_wave_model",
    "jonswap",
    "pierson_moskowitz",
    "realise",
    "spectral_moment",
]

_TWO_PI = 2.0 * np.pi


def _omega_array(omega: object) -> np.ndarray:
    w = np.atleast_1d(np.asarray(omega, dtype=float))
    if w.ndim != 1 or np.any(~np.isfinite(w)) or np.any(w < 0.0):
        raise ArgumentError("omega must be a 1-D array of finite, non-negative frequencies [rad/s]")
    return w


def pierson_moskowitz(omega: object, Hs: float, Tp: float) -> np.ndarray:
    """Pierson-Moskowitz (Bretschneider) spectrum ``S(omega)``.

    Parameters
    ----------
    omega : array_like
        Angular frequencies [rad/s], non-negative; ``S(0) = 0``.
    Hs : float
        Significant wave height [m].
    Tp : float
        Peak period [s].

    Returns
    -------
    numpy.ndarray
        ``S(omega)`` [m^2 s/rad], same shape as ``omega``.

    Examples
    --------
    >>> w = np.linspace(0.0, 200.0, 200001)
    >>> round(float(np.trapezoid(pierson_moskowitz(w, 0.04, 1.0), w)) * 16 / 0.04**2, 3)
    1.0
    """
    w = _omega_array(omega)
    Hs = check_positive("Hs", Hs)
    Tp = check_positive("Tp", Tp)
    f = w / _TWO_PI
    fp = 1.0 / Tp
    out = np.zeros_like(f)
    pos = f > 0.0
    fpos = f[pos]
    out[pos] = (5.0 / 16.0) * Hs**2 * fp**4 * fpos**-5 * np.exp(-1.25 * (fp / fpos) ** 4)
    return out / _TWO_PI


def _peak_enhancement(w: np.ndarray, Tp: float, gamma: float) -> np.ndarray:
    f = w / _TWO_PI
    fp = 1.0 / Tp
    sigma = np.where(f <= fp, 0.07, 0.09)
    return gamma ** np.exp(-((f - fp) ** 2) / (2.0 * sigma**2 * fp**2))


def jonswap(
    omega: object,
    Hs: float,
    Tp: float,
    gamma: float = 3.3,
    *,
    normalise: Literal["exact", "goda"] = "exact",
) -> np.ndarray:
    """JONSWAP spectrum ``S(omega)``.

    Parameters
    ----------
    omega : array_like
        Angular frequencies [rad/s].
    Hs : float
        Significant wave height [m].
    Tp : float
        Peak period [s].
    gamma : float
        Peak-enhancement factor (>= 1; 1 gives Pierson-Moskowitz).
    normalise : {"exact", "goda"}
        ``"exact"``: scaled so that ``m0 = Hs^2 / 16`` (integrated numerically on a fixed fine
        grid, independent of ``omega``); ``"goda"``: the factor ``1 - 0.287 ln(gamma)``.

    Returns
    -------
    numpy.ndarray
        ``S(omega)`` [m^2 s/rad].
    """
    w = _omega_array(omega)
    gamma = float(gamma)
    if not np.isfinite(gamma) or gamma < 1.0:
        raise ArgumentError(f"gamma must be >= 1, got {gamma!r}")
    check_choice("normalise", normalise, ("exact", "goda"))
    S = pierson_moskowitz(w, Hs, Tp) * _peak_enhancement(w, Tp, gamma)
    if normalise == "goda":
        return (1.0 - 0.287 * np.log(gamma)) * S
    # m0 of the un-normalised spectrum on a grid relative to the peak frequency.
    wp = _TWO_PI / Tp
    grid = np.linspace(0.0, 40.0 * wp, 80001)
    m0 = np.trapezoid(pierson_moskowitz(grid, Hs, Tp) * _peak_enhancement(grid, Tp, gamma), grid)
    return S * (Hs**2 / 16.0) / m0


def spectral_moment(omega: object, S: object, n: int = 0) -> float:
    """Spectral moment ``m_n = int omega^n S(omega) domega`` (trapezoidal rule)."""
    w = _omega_array(omega)
    s = check_shape("S", S, (w.size,))
    return float(np.trapezoid(w**n * s, w))


@dataclass(frozen=True)
class WaveRealisation:
    """A seeded irregular sea as a sum of cosines (one direction, deep water).

    Attributes
    ----------
    omega : numpy.ndarray
        Component frequencies [rad/s], shape (n,), one per bin, non-repeating.
    amplitude : numpy.ndarray
        Component amplitudes ``sqrt(2 S(omega_i) d_omega)`` [m], shape (n,).
    phase : numpy.ndarray
        Random phases [rad], shape (n,).
    d_omega : float
        Bin width [rad/s].
    """

    omega: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    d_omega: float

    def elevation(self, t: object) -> np.ndarray:
        """Wave elevation ``zeta(t) = sum_i a_i cos(omega_i t + phi_i)`` [m] at times ``t`` [s]."""
        tt = np.asarray(t, dtype=float)
        arg = np.multiply.outer(tt, self.omega) + self.phase
        return np.cos(arg) @ self.amplitude

    def elevation_rate(self, t: object) -> np.ndarray:
        """Time derivative of `elevation` [m/s]."""
        tt = np.asarray(t, dtype=float)
        arg = np.multiply.outer(tt, self.omega) + self.phase
        return -np.sin(arg) @ (self.amplitude * self.omega)

    @property
    def m0(self) -> float:
        """Variance of the realisation ``sum a_i^2 / 2`` [m^2]."""
        return float(0.5 * np.sum(self.amplitude**2))


def realise(
    spectrum: object,
    *,
    omega_min: float,
    omega_max: float,
    n: int,
    rng: np.random.Generator,
) -> WaveRealisation:
    """Draw a seeded realisation of a spectrum.

    Parameters
    ----------
    spectrum : callable
        ``S(omega) -> ndarray`` [m^2 s/rad], e.g. ``lambda w: jonswap(w, 0.04, 1.0)``.
    omega_min, omega_max : float
        Frequency band [rad/s], ``0 <= omega_min < omega_max``.
    n : int
        Number of components (bins of width ``(omega_max - omega_min) / n``).
    rng : numpy.random.Generator
        Source of the random frequencies (uniform within each bin) and phases.

    Returns
    -------
    WaveRealisation
    """
    if not callable(spectrum):
        raise ArgumentError("spectrum must be a callable S(omega)")
    if not isinstance(rng, np.random.Generator):
        raise ArgumentError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if not isinstance(n, int) or n < 1:
        raise ArgumentError(f"n must be a positive integer, got {n!r}")
    omega_max = check_positive("omega_max", omega_max)
    omega_min = check_positive("omega_min", omega_min, strict=False)
    if omega_min >= omega_max:
        raise ArgumentError(f"omega_min must be < omega_max, got {omega_min} >= {omega_max}")
    dw = (omega_max - omega_min) / n
    w = omega_min + dw * (np.arange(n) + rng.uniform(0.0, 1.0, n))
    S = np.asarray(spectrum(w), dtype=float)
    amp = np.sqrt(2.0 * np.maximum(S, 0.0) * dw)
    phase = rng.uniform(0.0, _TWO_PI, n)
    return WaveRealisation(omega=w, amplitude=amp, phase=phase, d_omega=dw)


@dataclass(frozen=True)
class WaveModelFit:
    """Linear second-order wave model ``K_w s / (s^2 + 2 lambda omega_0 s + omega_0^2)``.

    Attributes
    ----------
    omega_0 : float
        Dominant wave frequency [rad/s].
    lambda_ : float
        Relative damping ratio [-].
    sigma : float
        Intensity, ``K_w = 2 lambda omega_0 sigma`` [m].
    """

    omega_0: float
    lambda_: float
    sigma: float

    def spectrum(self, omega: object) -> np.ndarray:
        """Power spectral density of the model output (one-sided, same units as the fit)."""
        w = _omega_array(omega)
        lw = self.lambda_ * self.omega_0
        num = 4.0 * (lw * self.sigma) ** 2 * w**2
        return num / ((self.omega_0**2 - w**2) ** 2 + 4.0 * (lw * w) ** 2)


def fit_wave_model(omega: object, S: object) -> WaveModelFit:
    """Least-squares fit of the linear wave model to a spectrum (Fossen 2021, sec. 10.2.3).

    ``omega_0`` starts at the spectral peak, ``sigma^2`` is fixed at the peak value
    ``max S`` (the model's peak equals ``sigma^2``) and ``lambda`` is fitted.
    """
    w = _omega_array(omega)
    s = check_shape("S", S, (w.size,))
    k = int(np.argmax(s))
    w0 = float(w[k])
    sigma = float(np.sqrt(s[k]))

    def resid(p: np.ndarray) -> np.ndarray:
        return WaveModelFit(float(p[0]), float(p[1]), sigma).spectrum(w) - s

    sol = least_squares(resid, x0=[w0, 0.1], bounds=([0.5 * w0, 1e-3], [2.0 * w0, 2.0]))
    return WaveModelFit(omega_0=float(sol.x[0]), lambda_=float(sol.x[1]), sigma=sigma)
