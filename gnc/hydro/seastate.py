"""Sea states and their seeded realisations: long- and short-crested seas (NumPy only).

A `SeaState` names an irregular sea by its spectrum (JONSWAP or Pierson-Moskowitz, the spectra
of `gnc.models.waves`), its mean propagation direction and its directional spreading;
`realise_sea` draws its `WaveComponents`, the agreed input of the wave loads
(`gnc.hydro.loads`) and of the high-fidelity plant (`gnc.plant_hifi`).

Frames and conventions (NED, `gnc/codegen/conventions.md`): a component's ``direction``
``chi`` is the direction it *travels towards*, measured in NED like a heading (0 = towards
north, pi/2 = towards east); deep water, ``k = omega^2 / g``. The elevation at a NED point is::

    zeta(t, x, y) = sum_k a_k cos(omega_k t - k_k (x cos chi_k + y sin chi_k) + phi_k)

so ``phi_k`` is the component's phase at the origin. The relative heading of the
hydrodynamic database (`gnc.hydro.database`) is ``beta_k = chi_k - psi``.

Realisation (`realise_sea`): the frequencies, amplitudes and phases are those of
`gnc.models.waves.realise` (one frequency drawn uniformly inside each of ``n_components``
equal bins, so the sea does not repeat; ``a_k = sqrt(2 S(omega_k) d_omega)``; uniform phases),
with a stream of the seed of their own, so a long- and a short-crested sea of one seed share
them. Short-crested seas (``spreading = s``) spread the energy with the cos-2s distribution
about the mean direction ``chi_0`` (Longuet-Higgins et al. 1963)::

    D(chi) = C(s) cos^(2 s)((chi - chi_0) / 2),   C(s) = Gamma(s + 1) / (2 sqrt(pi) Gamma(s + 1/2))

with one direction per component ("single direction per frequency", which keeps the
realisation ergodic and its ``m0`` that of the frequency spectrum): ``directions="random"``
draws each component's direction from ``D`` (inverse of its tabulated distribution function),
``directions="grid"`` uses ``n_directions`` equal-energy directions (the mid-quantiles of
``D``) and deals them to the components in a random order of the seed. The circular moments of
``D`` (the test's reference) are ``E[cos(chi - chi_0)] = s / (s + 1)`` and
``E[cos 2 (chi - chi_0)] = s (s - 1) / ((s + 1) (s + 2))``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from gnc.errors import ArgumentError, check_choice, check_positive

__all__ = [
    "G_DEFAULT",
    "SeaState",
    "WaveComponents",
    "cos2s_moments",
    "cos2s_spreading",
    "elevation",
    "realise_sea",
]

#: Gravity [m/s^2] of the deep-water dispersion relation unless a database gives its own.
G_DEFAULT = 9.81

#: Band of a realisation relative to the peak frequency ``omega_p = 2 pi / Tp``: below
#: ``0.5 omega_p`` a PM/JONSWAP spectrum holds ~1e-9 of its energy, above ``4 omega_p`` ~0.5 %.
_BAND = (0.5, 4.0)

_SPECTRA = ("jonswap", "pm")
_DIRECTIONS = ("random", "grid")


def _vector(name: str, value: object) -> np.ndarray:
    if np.ndim(value) > 1:
        raise ArgumentError(f"{name} must be a 1-D array, got shape {np.shape(value)}")
    arr = np.array(value, dtype=float).reshape(-1)
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"{name} must be finite")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class WaveComponents:
    """The regular components of an irregular sea (deep water).

    Attributes
    ----------
    amplitude : numpy.ndarray, shape (N,)
        Amplitudes ``a_k`` [m], non-negative.
    omega : numpy.ndarray, shape (N,)
        Angular frequencies ``omega_k`` [rad/s], positive.
    phase : numpy.ndarray, shape (N,)
        Phases ``phi_k`` [rad] at the NED origin and ``t = 0``.
    direction : numpy.ndarray, shape (N,)
        NED propagation directions ``chi_k`` [rad] (0 = travelling north, pi/2 = east).
    k : numpy.ndarray, shape (N,)
        Wave numbers [rad/m] (deep water: ``omega^2 / g``).
    """

    amplitude: np.ndarray
    omega: np.ndarray
    phase: np.ndarray
    direction: np.ndarray
    k: np.ndarray

    def __post_init__(self) -> None:
        n = None
        for name in ("amplitude", "omega", "phase", "direction", "k"):
            arr = _vector(name, getattr(self, name))
            if n is not None and arr.size != n:
                raise ArgumentError(f"{name} must have {n} entries like amplitude, got {arr.size}")
            n = arr.size
            object.__setattr__(self, name, arr)
        if np.any(self.amplitude < 0):
            raise ArgumentError("amplitude must be non-negative [m]")
        if np.any(self.omega <= 0) or np.any(self.k < 0):
            raise ArgumentError("omega must be positive [rad/s] and k non-negative [rad/m]")

    @property
    def n(self) -> int:
        """Number of components."""
        return int(self.amplitude.size)

    @property
    def m0(self) -> float:
        """Variance of the elevation ``sum a_k^2 / 2`` [m^2]."""
        return float(0.5 * np.sum(self.amplitude**2))

    def phase_at(self, t: float, x: float, y: float) -> np.ndarray:
        """Phases ``omega_k t - k_k (x cos chi_k + y sin chi_k) + phi_k`` [rad] at NED (x, y)."""
        along = x * np.cos(self.direction) + y * np.sin(self.direction)
        return self.omega * t - self.k * along + self.phase

    def digest(self) -> str:
        """SHA-256 of the components' bytes (a bundle folding them as constants is cached by it)."""
        import hashlib

        h = hashlib.sha256()
        for arr in (self.amplitude, self.omega, self.phase, self.direction, self.k):
            h.update(np.ascontiguousarray(arr, dtype="<f8").tobytes())
        return h.hexdigest()

    @classmethod
    def zero(cls) -> WaveComponents:
        """No waves (an empty set: every load and the elevation are zero)."""
        e = np.zeros(0)
        return cls(amplitude=e, omega=e, phase=e, direction=e, k=e)


def elevation(components: WaveComponents, t: object, x: float = 0.0, y: float = 0.0) -> np.ndarray:
    """Wave elevation ``zeta(t)`` [m] at a fixed NED point (module docstring).

    Parameters
    ----------
    components : WaveComponents
    t : array_like
        Times [s], any shape.
    x, y : float
        NED position [m].

    Returns
    -------
    numpy.ndarray
        ``zeta`` [m] (positive up, as the wave amplitude), shape of ``t``.
    """
    if not isinstance(components, WaveComponents):
        raise ArgumentError(f"components must be WaveComponents, got {type(components).__name__}")
    tt = np.asarray(t, dtype=float)
    c = components
    offset = c.phase - c.k * (x * np.cos(c.direction) + y * np.sin(c.direction))
    out = np.zeros(tt.size)
    flat = tt.reshape(-1)
    for i in range(0, flat.size, 4096):  # bounded memory for long series and many components
        arg = np.multiply.outer(flat[i : i + 4096], c.omega) + offset
        out[i : i + 4096] = np.cos(arg) @ c.amplitude
    return out.reshape(tt.shape)


def cos2s_spreading(chi: object, chi_0: float, s: float) -> np.ndarray:
    """The cos-2s directional distribution ``D(chi)`` [1/rad] (module docstring); integrates
    to 1 over any ``2 pi`` interval."""
    s = check_positive("spreading", s)
    d = np.asarray(chi, dtype=float) - chi_0
    c = math.exp(math.lgamma(s + 1.0) - math.lgamma(s + 0.5)) / (2.0 * math.sqrt(math.pi))
    return c * np.abs(np.cos(0.5 * d)) ** (2.0 * s)


def cos2s_moments(s: float) -> tuple[float, float]:
    """Analytic circular moments ``(E[cos(chi - chi_0)], E[cos 2 (chi - chi_0)])`` of cos-2s."""
    s = check_positive("spreading", s)
    return s / (s + 1.0), s * (s - 1.0) / ((s + 1.0) * (s + 2.0))


def _cos2s_quantiles(q: np.ndarray, s: float) -> np.ndarray:
    """Inverse distribution function of cos-2s about 0 on ``[-pi, pi]`` (tabulated, 20001 nodes)."""
    grid = np.linspace(-np.pi, np.pi, 20001)
    pdf = cos2s_spreading(grid, 0.0, s)
    cdf = np.concatenate([[0.0], np.cumsum(0.5 * (pdf[1:] + pdf[:-1]) * np.diff(grid))])
    cdf /= cdf[-1]
    return np.interp(q, cdf, grid)


@dataclass(frozen=True)
class SeaState:
    """An irregular sea: spectrum, mean direction, spreading and how it is realised.

    Parameters
    ----------
    Hs : float
        Significant wave height [m] (``4 sqrt(m0)``); positive.
    Tp : float
        Peak period [s]; positive.
    gamma : float
        JONSWAP peak enhancement (>= 1; ignored by ``"pm"``).
    spectrum : {"jonswap", "pm"}
        JONSWAP (normalised to ``m0 = Hs^2 / 16``) or Pierson-Moskowitz (`gnc.models.waves`).
    direction : float
        Mean NED propagation direction ``chi_0`` [rad] (0 = waves travel north).
    spreading : float or None
        Exponent ``s`` of cos-2s (e.g. 1 wind sea, 10-75 swell); ``None``: long-crested.
    n_components : int
        Number of regular components (frequency bins).
    seed : int
        Seed of the realisation (frequencies in their bins, phases, directions).
    directions : {"random", "grid"}
        Short-crested seas: a direction drawn per component, or ``n_directions`` equal-energy
        directions dealt to the components (fewer distinct relative headings per step).
    n_directions : int
        Size of the direction grid of ``directions="grid"``.
    omega_min, omega_max : float or None
        Band [rad/s]; ``None``: ``0.5`` and ``4`` times the peak frequency ``2 pi / Tp``.
    """

    Hs: float
    Tp: float
    gamma: float = 3.3
    spectrum: Literal["jonswap", "pm"] = "jonswap"
    direction: float = 0.0
    spreading: float | None = None
    n_components: int = 500
    seed: int = 0
    directions: Literal["random", "grid"] = "random"
    n_directions: int = 9
    omega_min: float | None = None
    omega_max: float | None = None

    def __post_init__(self) -> None:
        sets = object.__setattr__
        sets(self, "Hs", check_positive("sea.Hs", float(self.Hs)))
        sets(self, "Tp", check_positive("sea.Tp", float(self.Tp)))
        check_choice("sea.spectrum", self.spectrum, _SPECTRA)
        check_choice("sea.directions", self.directions, _DIRECTIONS)
        gamma = float(self.gamma)
        if not (math.isfinite(gamma) and gamma >= 1.0):
            raise ArgumentError(f"sea.gamma must be >= 1, got {self.gamma!r}")
        sets(self, "gamma", gamma)
        if not math.isfinite(float(self.direction)):
            raise ArgumentError(f"sea.direction must be finite [rad], got {self.direction!r}")
        sets(self, "direction", float(self.direction))
        if self.spreading is not None:
            sets(self, "spreading", check_positive("sea.spreading", float(self.spreading)))
        for name in ("n_components", "n_directions"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ArgumentError(f"sea.{name} must be a positive integer, got {v!r}")
            sets(self, name, int(v))
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)):
            raise ArgumentError(f"sea.seed must be an integer, got {self.seed!r}")
        if self.seed < 0:
            raise ArgumentError(f"sea.seed must be non-negative, got {self.seed}")
        lo, hi = self.band
        if not 0.0 <= lo < hi:
            raise ArgumentError(f"sea band must satisfy 0 <= omega_min < omega_max, got {lo}, {hi}")

    @property
    def omega_p(self) -> float:
        """Peak frequency ``2 pi / Tp`` [rad/s]."""
        return 2.0 * math.pi / self.Tp

    @property
    def band(self) -> tuple[float, float]:
        """``(omega_min, omega_max)`` of the realisation [rad/s]."""
        lo = _BAND[0] * self.omega_p if self.omega_min is None else float(self.omega_min)
        hi = _BAND[1] * self.omega_p if self.omega_max is None else float(self.omega_max)
        return lo, hi

    @property
    def long_crested(self) -> bool:
        """True without directional spreading."""
        return self.spreading is None

    def spectral_density(self, omega: object) -> np.ndarray:
        """The frequency spectrum ``S(omega)`` [m^2 s/rad] (`gnc.models.waves`)."""
        from gnc.models.waves import jonswap, pierson_moskowitz

        if self.spectrum == "pm":
            return pierson_moskowitz(omega, self.Hs, self.Tp)
        return jonswap(omega, self.Hs, self.Tp, self.gamma, normalise="exact")

    def to_dict(self) -> dict:
        """The fields as plain values (``None`` entries dropped), for logs and scenario files."""
        out = {
            "Hs": self.Hs,
            "Tp": self.Tp,
            "gamma": self.gamma,
            "spectrum": self.spectrum,
            "direction": self.direction,
            "spreading": self.spreading,
            "n_components": self.n_components,
            "seed": self.seed,
            "directions": self.directions,
            "n_directions": self.n_directions,
            "omega_min": self.omega_min,
            "omega_max": self.omega_max,
        }
        return {k: v for k, v in out.items() if v is not None}


def realise_sea(state: SeaState, *, g: float = G_DEFAULT) -> WaveComponents:
    """Draw the seeded `WaveComponents` of a sea state (module docstring).

    Parameters
    ----------
    state : SeaState
    g : float
        Gravity [m/s^2] of the dispersion relation ``k = omega^2 / g``.

    Returns
    -------
    WaveComponents
        ``state.n_components`` components, frequencies ascending (one per bin).

    Examples
    --------
    >>> c = realise_sea(SeaState(Hs=0.04, Tp=1.0, n_components=200, seed=1))
    >>> c.n, bool(abs(4.0 * c.m0**0.5 / 0.04 - 1.0) < 0.02)
    (200, True)
    """
    from gnc.models.waves import realise

    if not isinstance(state, SeaState):
        raise ArgumentError(f"state must be a SeaState, got {type(state).__name__}")
    g = check_positive("g", g)
    freq_seed, dir_seed = np.random.SeedSequence(state.seed).spawn(2)
    lo, hi = state.band
    r = realise(
        state.spectral_density,
        omega_min=lo,
        omega_max=hi,
        n=state.n_components,
        rng=np.random.default_rng(freq_seed),
    )
    n = state.n_components
    if state.spreading is None:
        chi = np.full(n, state.direction)
    else:
        rng = np.random.default_rng(dir_seed)
        if state.directions == "random":
            q = rng.uniform(0.0, 1.0, n)
        else:
            grid = (np.arange(state.n_directions) + 0.5) / state.n_directions
            q = grid[rng.permutation(np.arange(n) % state.n_directions)]
        chi = state.direction + _cos2s_quantiles(q, state.spreading)
    chi = np.mod(chi + np.pi, 2.0 * np.pi) - np.pi
    return WaveComponents(
        amplitude=r.amplitude, omega=r.omega, phase=r.phase, direction=chi, k=r.omega**2 / g
    )
