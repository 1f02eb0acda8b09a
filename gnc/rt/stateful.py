"""The one stateful-function wrapper of gnc: holds the state of a pure function and calls it.

Every stateful block is a pure function ``(state, inputs, params) -> (state_next, outputs)``
(``../shared/DESIGN.md``, Artefacts); `Stateful` holds the state array and calls the function
through the runtime call interface (`gnc.rt.runtime`): by port name, outputs dense row-major
and shaped as their ports (a column ``(n, 1)`` is ``(n,)``, a ``1x1`` port ``(1,)``). The
control laws (`gnc.control`) and the passive observer (`gnc.observers.PassiveObserver`) use
it with the compiled library, with ``gnc.codegen.casadi_runtime`` or with a bare
``casadi.Function`` (wrapped in `gnc.codegen.reference.CasadiFunction`, imported only then).
Standard library and NumPy only.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from gnc.errors import ArgumentError, check_finite, check_shape

__all__ = ["Stateful", "as_runtime_function"]


def as_runtime_function(function: Any) -> Callable[..., Mapping[str, np.ndarray]]:
    """``function`` with the runtime call interface (a bare ``casadi.Function`` is wrapped)."""
    if type(function).__module__.split(".")[0] == "casadi":
        from gnc.codegen.reference import CasadiFunction  # build side: only for CasADi input

        return CasadiFunction(function)
    if not callable(function):
        raise ArgumentError(f"function must be callable, got {type(function).__name__}")
    return function


class Stateful:
    """Holds the state array of one pure stateful function and calls it by port name.

    Parameters
    ----------
    function : runtime function or casadi.Function
        A compiled runtime entry (``rt["<name>"]``), a ``casadi_runtime`` entry, or a bare
        ``casadi.Function`` with the same ports: called with keyword arguments, returns a
        mapping of output name to array.
    state_name : str
        Name of the state input; the output ``<state_name>_next`` replaces it after each call.
    state0 : array_like
        Initial state (flattened to a vector).

    Attributes
    ----------
    state : numpy.ndarray
        The held state (the caller may read or overwrite it).

    Examples
    --------
    >>> import casadi as ca
    >>> s, u = ca.SX.sym("s"), ca.SX.sym("u")
    >>> f = ca.Function("acc", [s, u], [s + u, 2 * s], ["s", "u"], ["s_next", "y"])
    >>> acc = Stateful(f, "s", [1.0])
    >>> acc.call(u=2.0)["y"].tolist(), acc.state.tolist()
    ([2.0], [3.0])
    """

    def __init__(self, function: Any, state_name: str, state0: object) -> None:
        self.function = as_runtime_function(function)
        self.state_name = state_name
        n = len(np.asarray(state0, dtype=float).ravel())
        self.state = check_finite(state_name, check_shape(state_name, state0, (n,))).copy()
        self._next = f"{state_name}_next"

    def call(self, **inputs: object) -> dict[str, np.ndarray]:
        """Call the function with the held state, advance it, return the other outputs
        (copies, shaped as their ports)."""
        inputs[self.state_name] = self.state
        out = self.function(**inputs)
        res = {k: np.array(v, dtype=float) for k, v in out.items()}
        self.state = res.pop(self._next).reshape(-1)
        return res
