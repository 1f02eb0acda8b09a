"""Shared pieces of the run-time control laws: symbolic helpers and the stateful wrapper."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from gnc.errors import check_finite, check_shape
from gnc.rt.angles import wrap_angle
from gnc.symbolic import Rz, ssa

__all__ = ["Rz", "Stateful", "ssa", "wrap_angle"]


class Stateful:
    """Holds the state array of one pure stateful Function and calls it by port name.

    Parameters
    ----------
    function : casadi.Function or callable
        A casadi Function, or a compiled runtime entry (``rt["<name>"]``) with the same ports:
        called with keyword arguments, returns a mapping of output name to array.
    state_name : str
        Name of the state input; the output ``<state_name>_next`` replaces it after each call.
    state0 : array_like
        Initial state.
    """

    def __init__(self, function: Callable[..., Mapping], state_name: str, state0: object) -> None:
        self.function = function
        self.state_name = state_name
        n = len(np.asarray(state0, dtype=float).ravel())
        self.state = check_finite(state_name, check_shape(state_name, state0, (n,))).copy()

    def call(self, **inputs: object) -> dict[str, np.ndarray]:
        """Call the function with the held state, advance it, return the other outputs."""
        kwargs = {k: np.asarray(v, dtype=float) for k, v in inputs.items()}
        kwargs[self.state_name] = self.state
        out = self.function(**kwargs)
        res = {k: np.array(v, dtype=float).ravel() for k, v in out.items()}
        self.state = res.pop(f"{self.state_name}_next")
        return res
