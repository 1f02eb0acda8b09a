"""Angle wrapping, the one NumPy implementation (run-time and build-time side alike).

``wrap_angle`` maps angles [rad] to ``[-pi, pi)`` (NumPy arrays or floats), or with
``upper=True`` to ``(-pi, pi]``, the range of ``atan2`` and of the allocators' servo angles.
The symbolic twin for CasADi expressions is :func:`gnc.symbolic.ssa`.

Examples
--------
>>> round(float(wrap_angle(3 * np.pi / 2)), 6)
-1.570796
>>> wrap_angle(np.array([0.0, 2 * np.pi + 0.1])).round(6).tolist()
[0.0, 0.1]
>>> wrap_angle(np.pi), wrap_angle(-np.pi, upper=True)
(-3.141592653589793, 3.141592653589793)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["wrap_angle", "wrap_float"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi
#: Scalar types of the float path (a tuple: a union built per call costs ~1 us, the hot path
#: of the simulation loop and the sequencer calls this twice per tick).
_SCALARS = (float, int, np.floating, np.integer)


def wrap_float(a: float, upper: bool = False) -> float:
    """`wrap_angle` of one Python float [rad], without its type dispatch (the per-tick path
    of the goal sequencer and the simulation loop); bit-identical to `wrap_angle`.

    Parameters
    ----------
    a : float
        Angle [rad] (a Python float or a NumPy float64 scalar).
    upper : bool
        As `wrap_angle`: ``[-pi, pi)`` (default) or ``(-pi, pi]``.

    Returns
    -------
    float

    Examples
    --------
    >>> wrap_float(3 * math.pi / 2) == wrap_angle(3 * math.pi / 2)
    True
    """
    w = (a + _PI) % _TWO_PI - _PI  # in [-pi, pi] (pi only by rounding of the modulo)
    if upper:
        return w + _TWO_PI if w <= -_PI else w
    return w - _TWO_PI if w >= _PI else w


def wrap_angle(a: Any, *, upper: bool = False) -> Any:
    """Wrap angles [rad] into ``[-pi, pi)``, or into ``(-pi, pi]`` with ``upper``.

    Parameters
    ----------
    a : float or array_like
        Angles [rad], any shape.
    upper : bool
        ``False`` (default): ``[-pi, pi)``, so ``pi`` maps to ``-pi`` (headings, errors).
        ``True``: ``(-pi, pi]``, the range of ``atan2``; used for azimuth angles, so that the
        hardware command of a servo at ``pi`` (the allocators' servo angles lie in
        ``[-pi, pi]``) is not flipped to ``-pi``, outside a servo range ending at ``pi``.

    Returns
    -------
    float or numpy.ndarray
        A Python float for a scalar ``a`` (float, int or NumPy scalar), else a float array of
        the shape of ``a``. The scalar and the array path give bit-identical values.
    """
    if isinstance(a, _SCALARS) and not isinstance(a, bool):
        return wrap_float(float(a), upper)
    w = np.mod(np.asarray(a, dtype=float) + np.pi, _TWO_PI) - np.pi
    if upper:
        return np.where(w <= -np.pi, w + _TWO_PI, w)
    return np.where(w >= np.pi, w - _TWO_PI, w)
