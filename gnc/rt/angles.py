"""Angle wrapping, the one NumPy implementation used on the run-time side.

``wrap_angle`` maps angles [rad] to ``[-pi, pi)`` (NumPy arrays or floats). The symbolic
twin for CasADi expressions is :func:`gnc.symbolic.ssa`.

Examples
--------
>>> round(float(wrap_angle(3 * np.pi / 2)), 6)
-1.570796
>>> wrap_angle(np.array([0.0, 2 * np.pi + 0.1])).round(6).tolist()
[0.0, 0.1]
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["wrap_angle"]


def wrap_angle(a: Any) -> Any:
    """Wrap angles [rad] to ``[-pi, pi)``; a float in gives a float out."""
    if isinstance(a, float | int):
        return (float(a) + np.pi) % (2.0 * np.pi) - np.pi
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi

