"""Symbolic helpers shared by the models, controllers and observers (CasADi expressions).

The NumPy twins used at run time live in :mod:`gnc.rt.angles` and :mod:`gnc.rt.kinematics`.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

__all__ = ["Rz", "ssa", "wrap_turns"]


def ssa(a: Any) -> Any:
    """Smallest signed angle of a CasADi expression (any shape), in ``[-pi, pi]``."""
    return ca.atan2(ca.sin(a), ca.cos(a))


def wrap_turns(a: Any) -> Any:
    """Angle ``a`` [rad] of a CasADi expression wrapped into ``(-pi, pi]`` by whole turns.

    ``a + 2 pi floor((pi - a) / (2 pi))``: `ssa` without its three libm calls
    (``atan2(sin a, cos a)``, the costliest instructions of the compiled allocators);
    ``a`` itself for ``|a| < pi``, else equal to `ssa` to round-off of ``a``.
    """
    return a + 2.0 * math.pi * ca.floor((math.pi - a) * (0.5 / math.pi))


def Rz(psi: Any) -> Any:
    """3 DOF rotation ``R(psi)`` (body -> NED) acting on ``[x, y, psi]`` (Fossen 2021, eq. 2.64).

    ``psi`` is a scalar ``casadi.SX`` or ``casadi.MX`` expression [rad]; the 3x3 result has
    structural zeros, so ``Rz(psi) @ v`` and ``Rz(psi).T @ v`` are exactly the planar
    rotation of ``v[0:2]`` with ``v[2]`` passed through (no ``0 * v`` terms: an infinite
    ``v[2]`` does not reach the first two rows). The NumPy twin is `gnc.rt.kinematics.Rz`.
    """
    c, s = ca.cos(psi), ca.sin(psi)
    z = type(c)(1, 1)  # a structural zero of the expression's type
    return ca.vertcat(ca.horzcat(c, -s, z), ca.horzcat(s, c, z), ca.horzcat(z, z, 1))
