"""`casadi_runtime`: the runtime interface backed by the CasADi Functions themselves.

The closed-loop harness runs the same loop through CasADi and through the compiled library
and compares; both return dense row-major arrays by output name, converted by the same
`gnc.rt.runtime.Port` code.
"""

from __future__ import annotations

import types
from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from gnc.codegen.bundle import Bundle, describe_function
from gnc.errors import ArgumentError, CodegenError
from gnc.rt.runtime import FunctionInfo, FunctionMap, Port, check_inputs

__all__ = ["CasadiFunction", "CasadiRuntime", "casadi_runtime"]


class CasadiFunction:
    """One bundle function evaluated by CasADi, with the interface of a compiled function."""

    def __init__(self, f: ca.Function) -> None:
        entry = describe_function(f)
        self._f = f
        self.info = FunctionInfo.from_entry(entry)
        self.name = f.name()
        self._in = tuple(Port(p) for p in entry["inputs"])
        self._out = tuple(Port(p) for p in entry["outputs"])
        self._sp_in = [f.sparsity_in(i) for i in range(f.n_in())]
        self.input_names = tuple(p.name for p in self._in)
        self.output_names = tuple(p.name for p in self._out)
        self._outputs = types.MappingProxyType({p.name: p.value for p in self._out})

    @property
    def inputs(self) -> Mapping[str, np.ndarray]:
        """The input buffers (dense row-major, by port name); write them, then `evaluate`."""
        return types.MappingProxyType({p.name: p.value for p in self._in})

    @property
    def outputs(self) -> Mapping[str, np.ndarray]:
        """The output buffers of the last call."""
        return self._outputs

    def __call__(self, /, **inputs: object) -> Mapping[str, np.ndarray]:
        """Evaluate with every input by name; return the output mapping (reused buffers)."""
        check_inputs(self.name, self.input_names, inputs)
        return self.call(*(inputs[n] for n in self.input_names))

    def call(self, *args: object) -> Mapping[str, np.ndarray]:
        """Inputs in port order; same result as calling by name."""
        if len(args) != len(self._in):
            raise ArgumentError(f"{self.name} takes {len(self._in)} inputs, got {len(args)}")
        for port, value in zip(self._in, args, strict=True):
            port.set(value, self.name)
        return self.evaluate()

    def evaluate(self) -> Mapping[str, np.ndarray]:
        """Evaluate on the current contents of the `inputs` buffers (written in place)."""
        dms = []
        for port, sp in zip(self._in, self._sp_in, strict=True):
            port.pack()
            dms.append(ca.DM(sp, port.raw))
        try:
            res = self._f.call(dms)
        except RuntimeError as exc:
            raise CodegenError(f"{self.name} failed in CasADi: {exc}") from exc
        for port, dm in zip(self._out, res, strict=True):
            port.set_nonzeros(np.asarray(dm.nonzeros(), dtype=float))
        return self._outputs


class CasadiRuntime(FunctionMap):
    """The same interface as `gnc.rt.runtime.Runtime`, backed by CasADi (``hash`` is None)."""

    _holder = "bundle"

    def __init__(self, bundle: Bundle) -> None:
        self.name = bundle.name
        self.hash = None
        self.manifest = bundle.manifest
        self._functions = {f.name(): CasadiFunction(f) for f in bundle.functions}
        self.functions: Mapping[str, FunctionInfo] = types.MappingProxyType(
            {k: f.info for k, f in self._functions.items()}
        )
        self.manifest_json = {
            "bundle": bundle.name,
            "meta": bundle.meta,
            "functions": [describe_function(f) for f in bundle.functions],
        }

    def close(self) -> None:
        """No-op (interface parity with `gnc.rt.runtime.Runtime`)."""

    def __repr__(self) -> str:
        return f"<CasadiRuntime {self.name} ({len(self)} functions)>"


def casadi_runtime(
    bundle: Bundle | Sequence[ca.Function], *, name: str = "casadi"
) -> CasadiRuntime:
    """A runtime evaluating the bundle's functions with CasADi, with the compiled runtime's
    interface (`gnc.rt.runtime.Runtime`): the same call styles, output shapes and buffers.

    Parameters
    ----------
    bundle : Bundle or sequence of casadi.Function
        The functions (a bare sequence is wrapped in ``Bundle(name, functions)``).
    name : str
        Name of that bundle.

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x", 2)
    >>> crt = casadi_runtime(Bundle("toy", [ca.Function("toy_twice", [x], [2 * x], ["x"], ["y"])]))
    >>> crt.toy_twice(x=[1.0, 2.0])["y"].tolist()
    [2.0, 4.0]
    """
    if isinstance(bundle, Sequence) and not isinstance(bundle, (str, bytes)):
        bundle = Bundle(name, list(bundle))
    if not isinstance(bundle, Bundle):
        raise ArgumentError(
            "bundle must be a gnc.codegen.Bundle or a sequence of casadi.Function, "
            f"got {type(bundle).__name__}"
        )
    return CasadiRuntime(bundle)
