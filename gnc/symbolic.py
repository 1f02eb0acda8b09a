"""Symbolic helpers shared by the models, controllers and observers (CasADi expressions).

The NumPy twins used at run time live in :mod:`gnc.rt.angles` and :mod:`gnc.rt.kinematics`.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

__all__ = ["Rz", "ssa"]


def ssa(a: Any) -> Any:
    """Smallest signed angle of a CasADi expression (any shape), in ``[-pi, pi]``."""
    return ca.atan2(ca.sin(a), ca.cos(a))


def Rz(psi: ca.SX) -> ca.SX:
    """3 DOF rotation ``R(psi)`` (body -> NED) acting on ``[x, y, psi]`` (Fossen 2021, eq. 2.64)."""
    c, s = ca.cos(psi), ca.sin(psi)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
