"""The compiled function of a loaded library: its ports, buffers, thread policy and checks.

Part of the casadi-free run time (`gnc.rt.runtime` re-exports everything here): `Port` converts
CasADi's compressed-column storage to dense row-major NumPy in one place; `CompiledFunction`
owns the preallocated buffers of one C function and checks, before any call, that the
manifest's ports agree with the library's own ``<fn>_name_*`` and ``<fn>_sparsity_*``.
"""

from __future__ import annotations

import ctypes
import difflib
import threading
import types
import weakref
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from gnc.errors import (
    ArgumentError,
    CodegenError,
    ConcurrencyError,
    DimensionError,
    check_choice,
)

__all__ = [
    "THREAD_POLICIES",
    "CompiledFunction",
    "FunctionInfo",
    "Port",
    "check_inputs",
]

_ndarray = np.ndarray
_get_ident = threading.get_ident


class Port:
    """One input or output of a compiled function: the single place where CasADi's storage
    (column-major nonzeros of a compressed-column sparsity) meets dense row-major NumPy.

    Parameters
    ----------
    entry : mapping
        The manifest entry of the port: ``name``, ``size`` ``[nrow, ncol]``, ``shape`` (the
        NumPy shape), ``nnz``, ``dense`` and, when not dense, ``colind`` (ncol + 1) and
        ``row`` (nnz) of the compressed-column sparsity.

    Attributes
    ----------
    value : numpy.ndarray
        Dense row-major array of ``shape`` (the user-facing buffer).
    raw : numpy.ndarray
        The ``nnz`` nonzeros in CasADi's order (the buffer handed to C). For dense vectors
        ``raw`` is a view of ``value`` (no copy).
    """

    __slots__ = (
        "_cols",
        "_flat",
        "_idx",
        "kind",
        "name",
        "ncol",
        "nnz",
        "nrow",
        "raw",
        "shape",
        "value",
    )

    def __init__(self, entry: Mapping[str, object]) -> None:
        self.name = str(entry["name"])
        self.nrow, self.ncol = (int(s) for s in entry["size"])  # type: ignore[union-attr]
        self.shape = tuple(int(s) for s in entry["shape"])  # type: ignore[union-attr]
        self.nnz = int(entry["nnz"])  # type: ignore[arg-type]
        if int(np.prod(self.shape)) != self.nrow * self.ncol:
            raise CodegenError(
                f"port {self.name}: shape {self.shape} does not hold size {self.nrow}x{self.ncol}"
            )
        self.value = np.zeros(self.shape)
        self._flat = self.value.reshape(-1)
        dense = bool(entry["dense"])
        self._idx: np.ndarray | None = None
        if dense and (self.nrow == 1 or self.ncol == 1):
            self.kind = "vector"
            self.raw = self._flat
        elif dense:
            self.kind = "dense"
            self.raw = np.zeros(self.nnz)
        else:
            self.kind = "sparse"
            colind = np.asarray(entry["colind"], dtype=np.int64)
            row = np.asarray(entry["row"], dtype=np.int64)
            if (
                colind.shape != (self.ncol + 1,)
                or row.shape != (self.nnz,)
                or colind[-1] != self.nnz
            ):
                raise CodegenError(f"port {self.name}: inconsistent sparsity in the manifest")
            col = np.repeat(np.arange(self.ncol, dtype=np.int64), np.diff(colind))
            self._idx = row * self.ncol + col  # row-major flat index of each nonzero
            self.raw = np.zeros(self.nnz)
        # column-major view of value for dense matrices: raw.reshape(ncol, nrow) == value.T
        self._cols = self.raw.reshape(self.ncol, self.nrow) if self.kind == "dense" else None

    def set(self, value: object, where: str) -> None:
        """Copy a user array into the buffers (inputs); raise `DimensionError` on a bad shape."""
        if type(value) is not np.ndarray or value.shape != self.shape:
            value = self._coerce(value, where)
        np.copyto(self.value, value)
        self.pack()

    def pack(self) -> None:
        """Refresh ``raw`` from ``value`` (inputs; no-op for dense vectors)."""
        if self.kind == "dense":
            np.copyto(self._cols, self.value.T)
        elif self.kind == "sparse":
            np.take(self._flat, self._idx, out=self.raw)

    def _coerce(self, value: object, where: str) -> np.ndarray:
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ArgumentError(
                f"{where}: input {self.name} must be a numeric array, got {value!r}"
            ) from exc
        if arr.shape == self.shape:
            return arr
        if (
            arr.size == self.value.size
            and len(self.shape) == 1
            and arr.ndim <= 2
            and (arr.ndim < 2 or 1 in arr.shape)
        ):
            return arr.reshape(self.shape)  # (n, 1), (1, n) or a scalar for a vector port
        raise DimensionError(
            f"{where}: input {self.name} must be {_fmt(self.shape)}, got {_fmt(arr.shape)}"
        )

    def unpack(self) -> None:
        """Refresh ``value`` from ``raw`` (outputs; no-op for dense vectors)."""
        if self.kind == "dense":
            np.copyto(self.value, self._cols.T)
        elif self.kind == "sparse":
            self._flat[self._idx] = self.raw

    def set_nonzeros(self, nz: np.ndarray) -> None:
        """Load ``raw`` from CasADi-ordered nonzeros and refresh ``value`` (reference runtime)."""
        np.copyto(self.raw, np.asarray(nz, dtype=float).reshape(self.nnz))
        self.unpack()


def _closed_call(*_: object) -> int:
    return -1


def _fmt(shape: tuple[int, ...]) -> str:
    return "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"


@dataclass(frozen=True)
class FunctionInfo:
    """Names and NumPy shapes of a function's ports: ``inputs``/``outputs`` map name -> shape."""

    name: str
    inputs: Mapping[str, tuple[int, ...]]
    outputs: Mapping[str, tuple[int, ...]]
    needs_mem: bool = False

    @classmethod
    def from_entry(cls, entry: Mapping[str, object]) -> FunctionInfo:
        """Build from a manifest ``functions`` entry."""
        return cls(
            name=str(entry["name"]),
            inputs={str(p["name"]): tuple(p["shape"]) for p in entry["inputs"]},  # type: ignore[union-attr,index]
            outputs={str(p["name"]): tuple(p["shape"]) for p in entry["outputs"]},  # type: ignore[union-attr,index]
            needs_mem=bool(entry.get("needs_mem", False)),  # type: ignore[union-attr]
        )


def check_inputs(name: str, names: tuple[str, ...], inputs: Mapping[str, object]) -> None:
    """Raise `ArgumentError` naming the missing and unknown inputs of function ``name``."""
    missing = [n for n in names if n not in inputs]
    unknown = [n for n in inputs if n not in names]
    parts = []
    if missing:
        parts.append("missing input(s) " + ", ".join(missing))
    if unknown:
        hints = [
            f"{u}"
            + (f" (did you mean {m[0]}?)" if (m := difflib.get_close_matches(u, names, 1)) else "")
            for u in unknown
        ]
        parts.append("unknown input(s) " + ", ".join(hints))
    if parts:
        raise ArgumentError(f"{name}: " + "; ".join(parts) + f"; the inputs are {', '.join(names)}")


def _library_sparsity(lib: ctypes.CDLL, sym: str, which: str, i: int, int_type: type) -> tuple:
    """``(nrow, ncol, colind, row)`` of port ``i`` from the library's ``<sym>_sparsity_<which>``.

    CasADi's compressed format: ``[nrow, ncol, 1]`` for a dense matrix, else
    ``[nrow, ncol, colind (ncol + 1), row (nnz)]``; ``colind`` / ``row`` are ``None`` if dense.
    """
    fn = getattr(lib, f"{sym}_sparsity_{which}")
    fn.restype = ctypes.POINTER(int_type)
    fn.argtypes = [int_type]
    ptr = fn(i)
    if not ptr:
        raise CodegenError(f"{sym}: the library has no sparsity for {which}put {i}")
    nrow, ncol, flag = int(ptr[0]), int(ptr[1]), int(ptr[2])
    limit = 1 << 24
    if not (0 <= nrow < limit and 0 <= ncol < limit):
        raise CodegenError(f"{sym}: implausible sparsity {nrow}x{ncol} in the library")
    if flag == 1:  # the dense flag (colind[0] of a sparse pattern is always 0)
        return nrow, ncol, None, None
    colind = [int(ptr[2 + k]) for k in range(ncol + 1)]
    nnz = colind[-1]
    if not 0 <= nnz <= nrow * ncol:
        raise CodegenError(f"{sym}: implausible sparsity (nnz {nnz}) in the library")
    row = [int(ptr[3 + ncol + k]) for k in range(nnz)]
    return nrow, ncol, colind, row


def _check_ports_against_library(
    lib: ctypes.CDLL, sym: str, entry: Mapping[str, object], int_type: type
) -> None:
    """Refuse a manifest whose port names, counts or sparsity differ from the library's own."""
    for which, key in (("in", "inputs"), ("out", "outputs")):
        ports = entry[key]  # type: ignore[index]
        try:
            n_fn = getattr(lib, f"{sym}_n_{which}")
            name_fn = getattr(lib, f"{sym}_name_{which}")
        except AttributeError as exc:
            raise CodegenError(f"the library does not export {sym}_n_{which}") from exc
        n_fn.restype = int_type
        n_fn.argtypes = []
        name_fn.restype = ctypes.c_char_p
        name_fn.argtypes = [int_type]
        n = int(n_fn())
        if n != len(ports):  # type: ignore[arg-type]
            raise CodegenError(
                f"{sym}: the library has {n} {key}, the manifest {len(ports)} (edited manifest?)"  # type: ignore[arg-type]
            )
        for i, port in enumerate(ports):  # type: ignore[arg-type]
            raw = name_fn(i)
            name = raw.decode("ascii", "replace") if raw else ""
            if name != port["name"]:
                raise CodegenError(
                    f"{sym}: {key[:-1]} {i} is {name!r} in the library, "
                    f"{port['name']!r} in the manifest (edited manifest?)"
                )
            nrow, ncol, colind, row = _library_sparsity(lib, sym, which, i, int_type)
            m_nrow, m_ncol = (int(v) for v in port["size"])
            dense = colind is None
            nnz = nrow * ncol if dense else colind[-1]
            ok = (nrow, ncol, nnz, dense) == (m_nrow, m_ncol, int(port["nnz"]), bool(port["dense"]))
            if ok and not dense:
                ok = [int(c) for c in port["colind"]] == colind and [
                    int(r) for r in port["row"]
                ] == row
            if not ok:
                raise CodegenError(
                    f"{sym}: {key[:-1]} {port['name']} is {nrow}x{ncol} (nnz {nnz}) in the "
                    f"library but {m_nrow}x{m_ncol} (nnz {port['nnz']}) in the manifest "
                    "(edited manifest?)"
                )


#: Thread policies of a loaded library (see `CompiledFunction`).
THREAD_POLICIES: tuple[str, ...] = ("shared", "exclusive")
_checkout_lock = threading.Lock()  # the generated checkout/release use unlocked statics


class _Workspace:
    """The buffers of one evaluation context: ports, pointer arrays, work vectors, memory."""

    __slots__ = (
        "arg",
        "cargs",
        "ins",
        "items",
        "iw",
        "mem",
        "n_in",
        "outputs",
        "outs",
        "pack",
        "res",
        "unpack",
        "w",
    )  # fmt: skip

    def __init__(self, entry: Mapping[str, object], sizes: tuple[int, int, int, int],
                 int_type: type, mem: int) -> None:  # fmt: skip
        sz_arg, sz_res, sz_iw, sz_w = sizes
        self.ins = tuple(Port(p) for p in entry["inputs"])  # type: ignore[union-attr]
        self.outs = tuple(Port(p) for p in entry["outputs"])  # type: ignore[union-attr]
        self.n_in = len(self.ins)
        self.items = tuple((p.name, p, p.value, p.shape) for p in self.ins)
        self.pack = tuple(p for p in self.ins if p.kind != "vector")
        self.unpack = tuple(p for p in self.outs if p.kind != "vector")
        self.arg = (ctypes.c_void_p * max(sz_arg, 1))()
        self.res = (ctypes.c_void_p * max(sz_res, 1))()
        for i, p in enumerate(self.ins):
            self.arg[i] = p.raw.ctypes.data
        for i, p in enumerate(self.outs):
            self.res[i] = p.raw.ctypes.data
        self.iw = np.zeros(
            max(sz_iw, 1), dtype=np.int64 if ctypes.sizeof(int_type) == 8 else np.int32
        )
        self.w = np.zeros(max(sz_w, 1))
        self.outputs = types.MappingProxyType({p.name: p.value for p in self.outs})
        self.mem = mem
        self.cargs = (
            self.arg,
            self.res,
            ctypes.c_void_p(self.iw.ctypes.data),
            ctypes.c_void_p(self.w.ctypes.data),
            ctypes.c_int(mem),
        )


class CompiledFunction:
    """One function of a loaded library, with its preallocated buffers.

    Call it with every input by name: ``f(x=..., tau=..., nu_c=...)`` returns a read-only
    mapping ``output name -> ndarray`` (reused buffers; see the module docstring). For the
    tightest loops, `call` takes the inputs positionally in port order.

    Threads
    -------
    ``threads="shared"`` (default): safe to share between threads. `evaluate` and the
    `inputs` / `outputs` buffers belong to the function and every evaluation on them holds
    the function's lock (memory-safe; coordinate who writes the inputs). `__call__` and
    `call` from a thread other than the one that loaded the library run on that thread's own
    buffers and memory object (allocated at its first call), so concurrent calls never share
    a work array and return what serial calls return. ``threads="exclusive"``: any call from
    a thread other than the owner (the loading thread, or the last to call `bind_thread`)
    raises `gnc.errors.ConcurrencyError`.
    """

    def __init__(
        self,
        lib: ctypes.CDLL,
        entry: Mapping[str, object],
        int_type: type,
        *,
        threads: str = "shared",
    ) -> None:
        check_choice("threads", threads, THREAD_POLICIES)
        self.info = FunctionInfo.from_entry(entry)
        self.name = self.info.name
        sym = self.name
        try:
            fn = getattr(lib, sym)
            work = getattr(lib, f"{sym}_work")
        except AttributeError as exc:
            raise CodegenError(
                f"the library does not export {sym} (foreign or stale library?)"
            ) from exc
        _check_ports_against_library(lib, sym, entry, int_type)
        sizes = [int_type(0) for _ in range(4)]
        work.restype = ctypes.c_int
        if work(*(ctypes.byref(s) for s in sizes)) != 0:
            raise CodegenError(f"{sym}_work failed")
        sz = tuple(int(s.value) for s in sizes)
        expected = entry["work"]
        if list(sz) != [int(expected[k]) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")]:  # type: ignore[index]
            raise CodegenError(
                f"{sym}: work sizes of the library differ from the manifest (foreign library?)"
            )
        n_in, n_out = len(entry["inputs"]), len(entry["outputs"])  # type: ignore[arg-type]
        if sz[0] < n_in or sz[1] < n_out:
            raise CodegenError(f"{sym}: work sizes smaller than the number of ports")
        self._entry = entry
        self._sizes = sz
        self._int_type = int_type
        # memory objects (solvers): incref once, check out one memory per workspace
        self._lib = lib
        self._decref = getattr(lib, f"{sym}_decref", None)
        self._release = getattr(lib, f"{sym}_release", None)
        self._checkout = getattr(lib, f"{sym}_checkout", None)
        incref = getattr(lib, f"{sym}_incref", None)
        if incref is not None:
            incref.restype = None
            incref()
        if self._checkout is not None:
            self._checkout.restype = ctypes.c_int
        fn.restype = ctypes.c_int
        fn.argtypes = None
        self._fn = fn
        self._closed = False
        self._steppers: weakref.WeakSet = weakref.WeakSet()  # `gnc.rt.stepping`, closed with it
        self._threads = threads
        self._exclusive = threads == "exclusive"
        self._lock = threading.Lock()  # guards the owner's workspace (C call and buffers)
        self._ws_lock = threading.Lock()  # guards the creation of private workspaces
        self._owner = threading.get_ident()
        self._ws = self._new_workspace()
        self._private: dict[int, _Workspace] = {}
        ws = self._ws
        self._in = ws.ins
        self._out = ws.outs
        self.input_names = tuple(p.name for p in ws.ins)
        self.output_names = tuple(p.name for p in ws.outs)
        self._n_in = ws.n_in

    def _new_workspace(self) -> _Workspace:
        mem = 0
        if self._checkout is not None:
            with _checkout_lock:
                mem = int(self._checkout())
            if mem < 0:
                raise CodegenError(f"{self.name}_checkout failed (out of memory objects)")
        return _Workspace(self._entry, self._sizes, self._int_type, mem)  # type: ignore[arg-type]

    def bind_thread(self) -> None:
        """Make the calling thread the owner (hand the function over to a worker thread)."""
        with self._lock:
            self._owner = threading.get_ident()

    def _workspace(self) -> _Workspace:
        """The workspace of the calling thread (`__call__` / `call`)."""
        tid = threading.get_ident()
        if tid == self._owner:
            return self._ws
        if self._exclusive:
            raise ConcurrencyError(
                f"{self.name} belongs to thread {self._owner}, called from thread {tid}; "
                "load with threads='shared', give each thread its own runtime, or bind_thread()"
            )
        ws = self._private.get(tid)
        if ws is None:
            with self._ws_lock:
                ws = self._private.get(tid)
                if ws is None:
                    ws = self._private[tid] = self._new_workspace()
        return ws

    @property
    def threads(self) -> str:
        """The thread policy: ``"shared"`` or ``"exclusive"`` (see the class docstring)."""
        return self._threads

    @property
    def inputs(self) -> Mapping[str, np.ndarray]:
        """The input buffers (dense row-major, by port name), alive as long as the function.

        The fastest way to call: write them in place and `evaluate` (no copy per call).
        """
        return types.MappingProxyType({p.name: p.value for p in self._ws.ins})

    @property
    def outputs(self) -> Mapping[str, np.ndarray]:
        """The output buffers of the last `evaluate` (and of the owner thread's calls)."""
        return self._ws.outputs

    def __call__(self, /, **inputs: object) -> Mapping[str, np.ndarray]:
        """Evaluate with every input by name; return the output mapping (reused buffers)."""
        ws = self._ws if _get_ident() == self._owner else self._workspace()
        if len(inputs) != ws.n_in:
            check_inputs(self.name, self.input_names, inputs)
        lock = self._lock if ws is self._ws else None
        if lock is not None:
            lock.acquire()
        try:
            try:
                for name, port, buf, shape in ws.items:
                    value = inputs[name]
                    if type(value) is _ndarray and value.shape == shape:
                        buf[...] = value  # faster than np.copyto for small arrays
                    else:
                        port.set(value, self.name)
            except KeyError:
                check_inputs(self.name, self.input_names, inputs)
                raise
            return self._run(ws)
        finally:
            if lock is not None:
                lock.release()

    def call(self, *args: object) -> Mapping[str, np.ndarray]:
        """Positional fast path: inputs in port order (``input_names``); same result."""
        ws = self._ws if _get_ident() == self._owner else self._workspace()
        if len(args) != ws.n_in:
            raise ArgumentError(
                f"{self.name} takes {ws.n_in} inputs ({', '.join(self.input_names)}), "
                f"got {len(args)}"
            )
        lock = self._lock if ws is self._ws else None
        if lock is not None:
            lock.acquire()
        try:
            for (_, port, buf, shape), value in zip(ws.items, args, strict=True):
                if type(value) is _ndarray and value.shape == shape:
                    buf[...] = value  # faster than np.copyto for small arrays
                else:
                    port.set(value, self.name)
            return self._run(ws)
        finally:
            if lock is not None:
                lock.release()

    def evaluate(self) -> Mapping[str, np.ndarray]:
        """Evaluate on the current contents of the `inputs` buffers (write them in place).

        Holds the function's lock (``shared``) or refuses a foreign thread (``exclusive``).
        """
        if self._exclusive and _get_ident() != self._owner:
            self._workspace()  # raises ConcurrencyError
        with self._lock:
            return self._run(self._ws)

    def _run(self, ws: _Workspace) -> Mapping[str, np.ndarray]:
        """Pack the inputs, run the C function, unpack the outputs (the caller holds the lock)."""
        for port in ws.pack:  # dense vectors are views of their buffers: nothing to pack
            port.pack()
        if self._fn(*ws.cargs) != 0:
            self._fail()
        for port in ws.unpack:
            port.unpack()
        return ws.outputs

    def _fail(self) -> None:
        if self._closed:
            raise CodegenError(f"{self.name}: the runtime was closed")
        raise CodegenError(f"{self.name} returned a non-zero status (solver failure or bad input)")

    def close(self) -> None:
        """Release the memory objects and the reference count (idempotent)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._fn = _closed_call
            for st in list(self._steppers):
                st.close()
            if self._release is not None:
                self._release.restype = None
                with _checkout_lock:
                    for ws in (self._ws, *self._private.values()):
                        self._release(ctypes.c_int(ws.mem))
            if self._decref is not None:
                self._decref.restype = None
                self._decref()

    def __repr__(self) -> str:
        ins = ", ".join(f"{k}{_fmt(v)}" for k, v in self.info.inputs.items())
        outs = ", ".join(f"{k}{_fmt(v)}" for k, v in self.info.outputs.items())
        return f"<compiled {self.name}({ins}) -> {outs}>"
