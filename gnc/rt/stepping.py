"""Step a function through a run without copying: per-step rows of caller arrays, and state
fed back from one step to the next.

A simulation period is called thousands of times a run with the same pattern: some inputs
come from row ``n`` of a precomputed array (the disturbance series), some outputs go to row
``n`` of a log, and some outputs are the next step's inputs (the plant and tick states).
`stepper` returns an object whose ``step(n)`` does that. On a compiled function
(`gnc.rt.compiled.CompiledFunction`) it is a `PointerStepper`: the C function's argument and
result pointers are aimed at the caller's rows (no copy in or out), and each fed-back pair
alternates between two buffers, through two pointer sets used on even and odd steps (no
copy either). On any other function with ``inputs`` / ``outputs`` buffers and ``evaluate``
(the CasADi reference runtime, `gnc.codegen.casadi_runtime`) it is a `CopyStepper`, which
copies the same values; both give the same numbers as writing the buffers and calling
``evaluate`` by hand, because the function reads and writes the same values either way.

A stepper owns its buffers (a `PointerStepper` even its own work arrays and memory object):
nothing of one run is left in the function's shared buffers for the next. It is meant for one
thread; close it (or use it as a context manager) to release the memory object.
"""

from __future__ import annotations

import ctypes
import types
from collections.abc import Mapping
from typing import Any

import numpy as np

from gnc.errors import ArgumentError, CodegenError, DimensionError
from gnc.rt.compiled import CompiledFunction, _checkout_lock, _closed_call

__all__ = ["CopyStepper", "PointerStepper", "stepper"]


def _check_rows(name: str, port_size: int, arr: object, *, writes: bool) -> np.ndarray:
    """A bound array: 2-D, float64, C-contiguous, ``port_size`` columns (writeable for outputs)."""
    if not isinstance(arr, np.ndarray) or arr.dtype != np.float64 or arr.ndim != 2:
        raise ArgumentError(f"rows[{name!r}] must be a 2-D float64 array")
    if arr.shape[1] != port_size:
        raise DimensionError(
            f"rows[{name!r}] must be (n, {port_size}), got ({arr.shape[0]}, {arr.shape[1]})"
        )
    if not arr.flags.c_contiguous:
        raise ArgumentError(f"rows[{name!r}] must be C-contiguous (its rows are C buffers)")
    if writes and not arr.flags.writeable:
        raise ArgumentError(f"rows[{name!r}] must be writeable (an output is written into it)")
    return arr


def _check_plan(
    fn: Any, rows: Mapping[str, np.ndarray], feedback: Mapping[str, str]
) -> tuple[dict[str, int], dict[str, int], int]:
    """Port sizes by name and the number of steps (fewest rows), after checking the names."""
    ins = {n: int(np.prod(fn.info.inputs[n])) for n in fn.input_names}
    outs = {n: int(np.prod(fn.info.outputs[n])) for n in fn.output_names}
    for out, inp in feedback.items():
        if out not in outs or inp not in ins:
            raise ArgumentError(
                f"{fn.name}: feedback {out!r} -> {inp!r} must map an output "
                f"({', '.join(outs)}) to an input ({', '.join(ins)})"
            )
        if outs[out] != ins[inp]:
            raise DimensionError(
                f"{fn.name}: feedback {out!r} ({outs[out]}) -> {inp!r} ({ins[inp]}) sizes differ"
            )
    if len(set(feedback.values())) != len(feedback):
        raise ArgumentError(f"{fn.name}: two feedbacks into one input")
    fed = set(feedback) | set(feedback.values())
    for name, arr in rows.items():
        if name in fed:
            raise ArgumentError(f"{fn.name}: port {name!r} is both fed back and bound to rows")
        if name not in ins and name not in outs:
            raise ArgumentError(
                f"{fn.name} has no port {name!r}; the ports are "
                f"{', '.join((*ins, *outs))}"
            )
        _check_rows(name, ins.get(name, outs.get(name, 0)), arr, writes=name in outs)
    n_steps = min((int(a.shape[0]) for a in rows.values()), default=2**62)
    return ins, outs, n_steps


class PointerStepper:
    """`stepper` of a compiled function: its C pointers aimed at the caller's rows.

    Parameters
    ----------
    fn : CompiledFunction
    rows : mapping
        Port name -> 2-D float64 C-contiguous array ``(n_steps, size)``: step ``n`` reads
        (inputs) or writes (outputs) row ``n``. The arrays are kept alive by the stepper.
    feedback : mapping
        Output name -> input name: the output of step ``n`` is the input of step ``n + 1``.

    Attributes
    ----------
    inputs, outputs : mapping
        The stepper's own buffers of the ports neither bound nor fed back (write the inputs
        in place before a step; the outputs hold the last step's values).
    n_steps : int
        Steps the bound rows allow (``step(n)`` needs ``0 <= n < n_steps``).
    """

    def __init__(
        self, fn: CompiledFunction, rows: Mapping[str, np.ndarray], feedback: Mapping[str, str]
    ) -> None:
        ins, _outs, self.n_steps = _check_plan(fn, rows, feedback)
        self.name = fn.name
        if fn.threads == "exclusive":
            fn._workspace()  # a foreign thread: ConcurrencyError
        ws = fn._new_workspace()  # own ports, pointer arrays, work arrays and memory object
        self._fn_owner = fn
        self._ws = ws
        by_name = {p.name: p for p in (*ws.ins, *ws.outs)}
        for name in (*rows, *feedback, *feedback.values()):
            if by_name[name].kind != "vector":
                raise ArgumentError(f"{fn.name}: port {name!r} is not a dense vector")
        in_index = {p.name: i for i, p in enumerate(ws.ins)}
        out_index = {p.name: i for i, p in enumerate(ws.outs)}
        # the odd steps' pointer set: a copy of the even one with every fed-back pair swapped
        arg1 = (ctypes.c_void_p * len(ws.arg))(*ws.arg)
        res1 = (ctypes.c_void_p * len(ws.res))(*ws.res)
        self._current: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        for out, inp in feedback.items():
            i, j = in_index[inp], out_index[out]
            arg1[i], res1[j] = ws.res[j], ws.arg[i]
            # step n reads the input port's buffer on even n, the output port's on odd n
            self._current[inp] = (by_name[inp].value, by_name[out].value)
        self._arrays = dict(rows)  # alive as long as their rows are pointed at
        self._sets = tuple(
            (ws.arg, arg1, in_index[name]) if name in ins else (ws.res, res1, out_index[name])
            for name in rows
        )
        self._binds = (
            tuple((p0, i, a.ctypes.data, a.strides[0]) for (p0, _p1, i), a in
                  zip(self._sets, rows.values(), strict=True)),
            tuple((p1, i, a.ctypes.data, a.strides[0]) for (_p0, p1, i), a in
                  zip(self._sets, rows.values(), strict=True)),
        )  # fmt: skip
        self._cargs = (ws.cargs, (arg1, res1, *ws.cargs[2:]))
        self._ptrs = (arg1, res1)
        self._pack, self._unpack = ws.pack, ws.unpack  # non-vector ports (never bound)
        bound = set(rows) | set(feedback) | set(feedback.values())
        self.inputs = types.MappingProxyType(
            {p.name: p.value for p in ws.ins if p.name not in bound}
        )
        self.outputs = types.MappingProxyType(
            {p.name: p.value for p in ws.outs if p.name not in bound}
        )
        self._call = fn._fn
        self._release = fn._release
        self._closed = False
        fn._steppers.add(self)

    def current_at(self, name: str, n: int) -> np.ndarray:
        """The buffer of the fed-back input ``name`` that step ``n`` reads (written by step
        ``n - 1``; write the initial state into ``current_at(name, 0)``)."""
        try:
            return self._current[name][n & 1]
        except KeyError:
            raise ArgumentError(
                f"{self.name}: {name!r} is not a fed-back input ({', '.join(self._current)})"
            ) from None

    def step(self, n: int) -> None:
        """Run step ``n``: bound rows ``n``, fed-back inputs from step ``n - 1``."""
        if not 0 <= n < self.n_steps:
            raise ArgumentError(f"{self.name}: step {n} outside the bound rows [0, {self.n_steps})")
        parity = n & 1
        for ptrs, i, base, stride in self._binds[parity]:
            ptrs[i] = base + n * stride
        for port in self._pack:
            port.pack()
        if self._call(*self._cargs[parity]) != 0:
            if self._closed:
                raise CodegenError(f"{self.name}: the stepper or its runtime was closed")
            raise CodegenError(
                f"{self.name} returned a non-zero status (solver failure or bad input)"
            )
        for port in self._unpack:
            port.unpack()

    def close(self) -> None:
        """Release the memory object; later steps raise (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._call = _closed_call
        self._binds = ((), ())
        self._arrays = {}
        if self._release is not None:
            self._release.restype = None
            with _checkout_lock:
                self._release(ctypes.c_int(self._ws.mem))
        self._fn_owner._steppers.discard(self)

    def __enter__(self) -> PointerStepper:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class CopyStepper:
    """`stepper` of a function without C pointers (``inputs`` / ``outputs`` / ``evaluate``):
    the same steps by copying rows in and out and the fed-back outputs into their inputs."""

    def __init__(self, fn: Any, rows: Mapping[str, np.ndarray], feedback: Mapping[str, str]):
        ins, _outs, self.n_steps = _check_plan(fn, rows, feedback)
        self.name = fn.name
        self._fn = fn
        fin, fout = fn.inputs, fn.outputs
        self._in_rows = tuple((fin[n], a) for n, a in rows.items() if n in ins)
        self._out_rows = tuple((fout[n], a) for n, a in rows.items() if n not in ins)
        self._fed = tuple((fin[i], fout[o]) for o, i in feedback.items())
        self._current = {i: fin[i] for i in feedback.values()}
        bound = set(rows) | set(feedback) | set(feedback.values())
        self.inputs = types.MappingProxyType({k: v for k, v in fin.items() if k not in bound})
        self.outputs = types.MappingProxyType({k: v for k, v in fout.items() if k not in bound})
        self._closed = False

    def current_at(self, name: str, n: int) -> np.ndarray:
        """As `PointerStepper.current_at` (here always the function's input buffer)."""
        try:
            return self._current[name]
        except KeyError:
            raise ArgumentError(
                f"{self.name}: {name!r} is not a fed-back input ({', '.join(self._current)})"
            ) from None

    def step(self, n: int) -> None:
        """As `PointerStepper.step`."""
        if self._closed:
            raise CodegenError(f"{self.name}: the stepper was closed")
        if not 0 <= n < self.n_steps:
            raise ArgumentError(f"{self.name}: step {n} outside the bound rows [0, {self.n_steps})")
        for buf, arr in self._in_rows:
            buf[:] = arr[n]
        self._fn.evaluate()
        for buf, arr in self._out_rows:
            arr[n] = buf
        for dst, src in self._fed:
            dst[:] = src

    def close(self) -> None:
        """Later steps raise (idempotent)."""
        self._closed = True

    def __enter__(self) -> CopyStepper:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def stepper(
    fn: Any,
    *,
    rows: Mapping[str, np.ndarray] | None = None,
    feedback: Mapping[str, str] | None = None,
) -> PointerStepper | CopyStepper:
    """A stepper of ``fn``: `PointerStepper` for a compiled function, else `CopyStepper`.

    Parameters
    ----------
    fn : CompiledFunction or function with ``inputs``, ``outputs``, ``evaluate``
    rows : mapping, optional
        Port -> ``(n_steps, size)`` float64 C-contiguous array; step ``n`` uses row ``n``.
    feedback : mapping, optional
        Output -> input: step ``n``'s output is step ``n + 1``'s input.

    Examples
    --------
    A plant period run for N steps, its disturbance rows in, its log rows out, its state
    carried over: ``with stepper(period, rows={"env": env, "row": log}, feedback={"x_next":
    "x"}) as st: st.current_at("x", 0)[:] = x0; [st.step(n) for n in range(N)]``.
    """
    rows = dict(rows or {})
    feedback = dict(feedback or {})
    if isinstance(fn, CompiledFunction):
        return PointerStepper(fn, rows, feedback)
    return CopyStepper(fn, rows, feedback)
