"""Closed-loop poles in words: real poles as real, complex pairs once with zeta and w_n.

For a pole ``s`` in the s-plane the natural frequency is ``w_n = |s|`` [rad/s] and the damping
ratio ``zeta = -Re(s) / |s|`` (a stable real pole has ``zeta = 1``). A z-plane pole ``z`` of a
design sampled at ``dt`` is read through its s-plane equivalent ``s = log(z) / dt``, the
convention of python-control's ``damp``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gnc.errors import check_positive

__all__ = ["PoleMode", "format_poles", "pole_modes"]

#: A pole whose imaginary part is below this fraction of its modulus counts as real (an
#: eigenvalue solver splits a double real pole into a pair ~1e-8 apart).
REAL_TOL = 1e-6


@dataclass(frozen=True)
class PoleMode:
    """One real pole, or one complex-conjugate pair (listed once, ``Im >= 0``).

    Attributes
    ----------
    pole : complex
        The pole as designed (s-plane, or z-plane for a sampled design).
    s : complex
        Its s-plane equivalent [rad/s] (``log(z) / dt`` for a sampled design).
    real : bool
        A real pole (``False``: the pair ``pole``, ``conj(pole)``).
    zeta : float
        Damping ratio ``-Re(s) / |s|`` [-].
    omega_n : float
        Natural frequency ``|s|`` [rad/s].
    """

    pole: complex
    s: complex
    real: bool
    zeta: float
    omega_n: float


def pole_modes(poles: object, *, dt: float | None = None) -> list[PoleMode]:
    """Group poles into real poles and complex pairs, slowest first.

    Parameters
    ----------
    poles : array_like of complex
        Closed-loop poles: s-plane [rad/s], or z-plane when ``dt`` is given.
    dt : float, optional
        Sample time [s] of a sampled design.

    Returns
    -------
    list of PoleMode
        One entry per real pole and per complex pair, ordered by ``omega_n``.

    Examples
    --------
    >>> modes = pole_modes([-1, -1 + 1j, -1 - 1j])
    >>> [(m.real, round(m.zeta, 3), round(m.omega_n, 3)) for m in modes]
    [(True, 1.0, 1.0), (False, 0.707, 1.414)]
    """
    p = np.asarray(poles, dtype=complex).ravel()
    if dt is not None:
        dt = check_positive("dt", dt)
        s_all = np.log(p) / dt
    else:
        s_all = p
    modes = []
    for pole, s in zip(p, s_all, strict=True):
        mod = abs(s)
        real = abs(s.imag) <= REAL_TOL * max(mod, 1e-300)
        if not real and s.imag < 0:
            continue  # the pair is listed once, by its upper member
        zeta = -s.real / mod if mod > 0 else math.nan
        if real:
            pole, s = complex(pole.real, 0.0), complex(s.real, 0.0)
            zeta = -float(np.sign(s.real)) if mod > 0 else math.nan
        modes.append(PoleMode(complex(pole), complex(s), bool(real), float(zeta), float(mod)))
    return sorted(modes, key=lambda m: (m.omega_n, not m.real))


def _complex(v: complex, real: bool, digits: int = 4) -> str:
    return f"{v.real:.{digits}g}" if real else f"{v.real:.{digits}g} +- {v.imag:.4g}j"


def format_poles(poles: object, *, dt: float | None = None, prefix: str = "") -> str:
    """Lines describing the closed-loop poles (see `pole_modes`), one per real pole or pair.

    Parameters
    ----------
    poles : array_like of complex
        s-plane poles [rad/s], or z-plane poles when ``dt`` is given.
    dt : float, optional
        Sample time [s] of a sampled design (the s-plane equivalent is shown beside ``z``).
    prefix : str
        Put before every line (``"# "`` makes the lines TOML comments).
    """
    lines = []
    for m in pole_modes(poles, dt=dt):
        if dt is None:
            where = f"s = {_complex(m.s, m.real)}"
        else:
            where = f"z = {_complex(m.pole, m.real, 6)} (s = {_complex(m.s, m.real)})"
        kind = "real" if m.real else "pair"
        lines.append(
            f"{prefix}  {kind:4}  {where:40}  zeta {m.zeta:6.3f}  w_n {m.omega_n:.4g} rad/s"
        )
    return "\n".join(lines)
