"""Shared pieces of the control laws: the symbolic helpers (the stateful wrapper is
`gnc.rt.stateful.Stateful`)."""

from __future__ import annotations

from gnc.rt.angles import wrap_angle
from gnc.symbolic import Rz, ssa

__all__ = ["Rz", "ssa", "wrap_angle"]
