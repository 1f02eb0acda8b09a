"""Load a compiled gnc library and call its functions with NumPy arrays, without CasADi.

This module needs only the standard library and NumPy, so that it runs on a bare Raspberry Pi
image. It reads the ``manifest.json`` that `gnc.codegen.build` writes beside the library,
validates the library against it (file hash, architecture, work sizes, integer width) and
exposes every function by name:

>>> rt = load(path)                                          # doctest: +SKIP
>>> out = rt.voyager_rk4_step(x=x, tau=tau, nu_c=nu_c)       # doctest: +SKIP
>>> x_next = out["x_next"].copy()                            # doctest: +SKIP

Buffers
-------
Every function owns preallocated input, output and work buffers (allocated once at load;
nothing is allocated on the hot path). A call returns a read-only mapping
``output name -> numpy.ndarray`` whose arrays are those buffers: they are overwritten by the
next call of the same function, so copy what you keep. Output arrays are dense, C-contiguous
(row-major) and shaped as in the manifest: a CasADi column ``(n, 1)`` becomes shape ``(n,)``,
any other ``(n, m)`` stays ``(n, m)``. CasADi's column-major compressed-column storage is
converted in one place, `Port`; dense vectors are used in place (zero copy). Objects are not
thread-safe: use one `Runtime` per thread.
"""

from __future__ import annotations

import ctypes
import difflib
import hashlib
import json
import logging
import platform
import types
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gnc.errors import ArgumentError, CodegenError, DimensionError

__all__ = [
    "MANIFEST_FORMAT",
    "MANIFEST_NAME",
    "CompiledFunction",
    "FunctionInfo",
    "FunctionMap",
    "Port",
    "Runtime",
    "composite_hash",
    "file_sha256",
    "load",
    "machine",
]

_log = logging.getLogger(__name__)

#: File name of the manifest beside every library.
MANIFEST_NAME = "manifest.json"
#: ``manifest["format"]`` value and version understood by this runtime.
MANIFEST_FORMAT = ("gnc-codegen-manifest", 1)

_ELF_MACHINE = {62: "x86_64", 183: "aarch64", 40: "arm", 3: "i386", 243: "riscv64"}
_ndarray = np.ndarray
_MACHINE_ALIASES = {"amd64": "x86_64", "x64": "x86_64", "arm64": "aarch64"}


def machine(name: str | None = None) -> str:
    """Normalised CPU architecture name (``x86_64``, ``aarch64``), default this machine's."""
    m = (platform.machine() if name is None else name).lower()
    return _MACHINE_ALIASES.get(m, m)


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def composite_hash(hash_inputs: Mapping[str, object]) -> str:
    """The bundle hash: SHA-256 of the canonical JSON of ``hash_inputs``.

    ``hash_inputs`` holds the SHA-256 of the generated C source, of the parameter fingerprint
    and of the meta data, the casadi and gnc versions, the compiler, its version, the flags
    and the target (see `gnc.codegen.build`).
    """
    text = json.dumps(hash_inputs, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def _elf_machine(path: Path) -> str | None:
    with open(path, "rb") as fh:
        head = fh.read(20)
    if len(head) < 20 or head[:4] != b"\x7fELF":
        return None
    order = "little" if head[5] == 1 else "big"
    code = int.from_bytes(head[18:20], order)
    return _ELF_MACHINE.get(code, f"elf-machine-{code}")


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


class CompiledFunction:
    """One function of a loaded library, with its preallocated buffers.

    Call it with every input by name: ``f(x=..., tau=..., nu_c=...)`` returns a read-only
    mapping ``output name -> ndarray`` (reused buffers; see the module docstring). For the
    tightest loops, `call` takes the inputs positionally in port order.
    """

    def __init__(self, lib: ctypes.CDLL, entry: Mapping[str, object], int_type: type) -> None:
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
        sizes = [int_type(0) for _ in range(4)]
        work.restype = ctypes.c_int
        if work(*(ctypes.byref(s) for s in sizes)) != 0:
            raise CodegenError(f"{sym}_work failed")
        sz_arg, sz_res, sz_iw, sz_w = (int(s.value) for s in sizes)
        expected = entry["work"]
        if [sz_arg, sz_res, sz_iw, sz_w] != [
            int(expected[k]) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")
        ]:  # type: ignore[index]
            raise CodegenError(
                f"{sym}: work sizes of the library differ from the manifest (foreign library?)"
            )
        self._in = tuple(Port(p) for p in entry["inputs"])  # type: ignore[union-attr]
        self._out = tuple(Port(p) for p in entry["outputs"])  # type: ignore[union-attr]
        if sz_arg < len(self._in) or sz_res < len(self._out):
            raise CodegenError(f"{sym}: work sizes smaller than the number of ports")
        self.input_names = tuple(p.name for p in self._in)
        self.output_names = tuple(p.name for p in self._out)
        self._n_in = len(self._in)
        self._in_items = tuple((p.name, p, p.value, p.shape) for p in self._in)
        self._pack = tuple(p for p in self._in if p.kind != "vector")
        self._unpack = tuple(p for p in self._out if p.kind != "vector")
        # pointer arrays and work vectors, allocated once
        self._arg = (ctypes.c_void_p * max(sz_arg, 1))()
        self._res = (ctypes.c_void_p * max(sz_res, 1))()
        for i, p in enumerate(self._in):
            self._arg[i] = p.raw.ctypes.data
        for i, p in enumerate(self._out):
            self._res[i] = p.raw.ctypes.data
        self._iw = np.zeros(
            max(sz_iw, 1), dtype=np.int64 if ctypes.sizeof(int_type) == 8 else np.int32
        )
        self._w = np.zeros(max(sz_w, 1))
        self._outputs = types.MappingProxyType({p.name: p.value for p in self._out})
        # memory objects (solvers): incref once, check out one memory for this object
        self._lib = lib
        self._decref = getattr(lib, f"{sym}_decref", None)
        self._release = getattr(lib, f"{sym}_release", None)
        incref = getattr(lib, f"{sym}_incref", None)
        checkout = getattr(lib, f"{sym}_checkout", None)
        if incref is not None:
            incref.restype = None
            incref()
        mem = 0
        if checkout is not None:
            checkout.restype = ctypes.c_int
            mem = int(checkout())
            if mem < 0:
                raise CodegenError(f"{sym}_checkout failed (out of memory objects)")
        self._mem = mem
        fn.restype = ctypes.c_int
        fn.argtypes = None
        self._fn = fn
        self._cargs = (
            self._arg,
            self._res,
            ctypes.c_void_p(self._iw.ctypes.data),
            ctypes.c_void_p(self._w.ctypes.data),
            ctypes.c_int(mem),
        )
        self._closed = False

    @property
    def inputs(self) -> Mapping[str, np.ndarray]:
        """The input buffers (dense row-major, by port name), alive as long as the function.

        The fastest way to call: write them in place and `evaluate` (no copy per call).
        """
        return types.MappingProxyType({p.name: p.value for p in self._in})

    @property
    def outputs(self) -> Mapping[str, np.ndarray]:
        """The output buffers of the last call (same arrays the calls return)."""
        return self._outputs

    def __call__(self, /, **inputs: object) -> Mapping[str, np.ndarray]:
        """Evaluate with every input by name; return the output mapping (reused buffers)."""
        if len(inputs) != self._n_in:
            check_inputs(self.name, self.input_names, inputs)
        try:
            for name, port, buf, shape in self._in_items:
                value = inputs[name]
                if type(value) is _ndarray and value.shape == shape:
                    buf[...] = value  # faster than np.copyto for small arrays
                else:
                    port.set(value, self.name)
        except KeyError:
            check_inputs(self.name, self.input_names, inputs)
            raise
        return self.evaluate()

    def call(self, *args: object) -> Mapping[str, np.ndarray]:
        """Positional fast path: inputs in port order (``input_names``); same result."""
        if len(args) != self._n_in:
            raise ArgumentError(
                f"{self.name} takes {self._n_in} inputs ({', '.join(self.input_names)}), "
                f"got {len(args)}"
            )
        for (_, port, buf, shape), value in zip(self._in_items, args, strict=True):
            if type(value) is _ndarray and value.shape == shape:
                buf[...] = value  # faster than np.copyto for small arrays
            else:
                port.set(value, self.name)
        return self.evaluate()

    def evaluate(self) -> Mapping[str, np.ndarray]:
        """Evaluate on the current contents of the `inputs` buffers (write them in place).

        The one place where inputs are packed, the C function runs and outputs are unpacked;
        `__call__` and `call` fill the buffers and end here.
        """
        for port in self._pack:  # dense vectors are views of their buffers: nothing to pack
            port.pack()
        if self._fn(*self._cargs) != 0:
            self._fail()
        for port in self._unpack:
            port.unpack()
        return self._outputs

    def _fail(self) -> None:
        if self._closed:
            raise CodegenError(f"{self.name}: the runtime was closed")
        raise CodegenError(f"{self.name} returned a non-zero status (solver failure or bad input)")

    def close(self) -> None:
        """Release the memory object and the reference count (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._fn = _closed_call
        if self._release is not None:
            self._release.restype = None
            self._release(ctypes.c_int(self._mem))
        if self._decref is not None:
            self._decref.restype = None
            self._decref()

    def __repr__(self) -> str:
        ins = ", ".join(f"{k}{_fmt(v)}" for k, v in self.info.inputs.items())
        outs = ", ".join(f"{k}{_fmt(v)}" for k, v in self.info.outputs.items())
        return f"<compiled {self.name}({ins}) -> {outs}>"


class FunctionMap:
    """Functions by name (``rt["f"]``, ``rt.f``, ``"f" in rt``, iteration, ``len``).

    Shared by `Runtime` and `gnc.codegen.CasadiRuntime` so both answer alike; subclasses set
    ``name`` and ``_functions``.
    """

    name: str
    _functions: dict
    _holder = "library"  # what the error messages call the container

    def __getitem__(self, name: str):
        try:
            return self._functions[name]
        except KeyError:
            close = difflib.get_close_matches(name, list(self._functions), 1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ArgumentError(
                f"{self.name}: no function {name!r}{hint}; "
                f"the {self._holder} has {', '.join(self._functions)}"
            ) from None

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        funcs = self.__dict__.get("_functions", {})
        if name in funcs:
            return funcs[name]
        raise AttributeError(f"{type(self).__name__} has no attribute or function {name!r}")

    def __contains__(self, name: object) -> bool:
        return name in self._functions

    def __iter__(self) -> Iterator[str]:
        return iter(self._functions)

    def __len__(self) -> int:
        return len(self._functions)


class Runtime(FunctionMap):
    """A loaded library: functions by name (``rt["f"]`` or ``rt.f``), ``meta``, ``manifest``,
    ``hash``. Create with `load`.

    Attributes
    ----------
    functions : Mapping[str, FunctionInfo]
        Every function with its port names and shapes.
    meta : dict
        The bundle's meta data (e.g. ``dt``, thruster layout, gains), as written at build.
    """

    def __init__(self, path: Path, manifest: Mapping[str, object], lib: ctypes.CDLL) -> None:
        self.path = path
        self.directory = path.parent
        self.manifest = manifest
        self.hash = str(manifest["hash"])
        self.meta = json.loads(json.dumps(manifest.get("meta") or {}))
        self.name = str(manifest["bundle"])
        self._lib = lib
        int_type = ctypes.c_longlong if int(manifest["casadi_int_size"]) == 8 else ctypes.c_int  # type: ignore[arg-type]
        self._functions = {
            str(e["name"]): CompiledFunction(lib, e, int_type) for e in manifest["functions"]
        }  # type: ignore[union-attr,index]
        self.functions: Mapping[str, FunctionInfo] = types.MappingProxyType(
            {k: f.info for k, f in self._functions.items()}
        )

    def close(self) -> None:
        """Release every function's memory object."""
        for f in self._functions.values():
            f.close()

    def __enter__(self) -> Runtime:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<Runtime {self.name} {self.hash[:12]} ({len(self)} functions) at {self.path}>"


def _read_manifest(path: Path) -> tuple[Path, dict]:
    """Resolve ``path`` (library, manifest or directory) to (library path, manifest)."""
    if path.is_dir():
        mpath = path / MANIFEST_NAME
    elif path.name == MANIFEST_NAME:
        mpath = path
    else:
        mpath = path.parent / MANIFEST_NAME
    if not mpath.is_file():
        raise CodegenError(
            f"no {MANIFEST_NAME} beside {path}: not a gnc library (build it with gnc.codegen.build)"
        )
    try:
        manifest = json.loads(mpath.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CodegenError(f"corrupt manifest {mpath}: {exc}") from exc
    if (
        not isinstance(manifest, dict)
        or (manifest.get("format"), manifest.get("format_version")) != MANIFEST_FORMAT
    ):
        raise CodegenError(
            f"{mpath} is not a gnc manifest of format {MANIFEST_FORMAT[0]} v{MANIFEST_FORMAT[1]}"
        )
    lib_path = mpath.parent / str(manifest.get("library", ""))
    if path.is_file() and path.name != MANIFEST_NAME and path.resolve() != lib_path.resolve():
        raise CodegenError(f"{path} is not the library named by its manifest ({lib_path.name})")
    return lib_path, manifest


def _check_expected(
    manifest: Mapping[str, object], expected: Mapping[str, Mapping[str, object]]
) -> None:
    infos = {str(e["name"]): FunctionInfo.from_entry(e) for e in manifest["functions"]}  # type: ignore[union-attr,index]
    for fname, ports in expected.items():
        if fname not in infos:
            raise CodegenError(
                f"the library {manifest['bundle']} has no function {fname}; "
                f"it has {', '.join(infos)}"
            )
        info = infos[fname]
        have = {**info.inputs, **info.outputs}
        for port, shape in ports.items():
            want = (int(shape),) if isinstance(shape, int) else tuple(int(s) for s in shape)  # type: ignore[union-attr]
            if port not in have:
                raise CodegenError(f"{fname} has no port {port}; its ports are {', '.join(have)}")
            if have[port] != want:
                raise CodegenError(
                    f"{fname}: port {port} is {_fmt(have[port])} in the library, "
                    f"expected {_fmt(want)}"
                )


def load(
    path: str | Path,
    *,
    expected_hash: str | None = None,
    expected_functions: Mapping[str, Mapping[str, object]] | None = None,
) -> Runtime:
    """Load and validate a compiled gnc library.

    Parameters
    ----------
    path : str or Path
        The library file, its ``manifest.json``, or the build directory.
    expected_hash : str, optional
        Refuse the library unless its bundle hash equals this (full hex or a prefix of >= 12).
    expected_functions : mapping, optional
        ``{function: {port: shape}}``; refuse the library unless each port has that shape.

    Returns
    -------
    Runtime

    Raises
    ------
    CodegenError
        Missing, corrupt, truncated or foreign library; hash or shape mismatch; a library
        built for another architecture or integer width.
    """
    path = Path(path)
    if not path.exists():
        raise CodegenError(f"{path} does not exist (build the bundle with gnc.codegen.build)")
    lib_path, manifest = _read_manifest(path)
    if not lib_path.is_file():
        raise CodegenError(f"library {lib_path} named by the manifest is missing")
    digest = file_sha256(lib_path)
    if digest != manifest.get("library_sha256"):
        raise CodegenError(
            f"{lib_path} does not match its manifest (sha256 {digest[:12]} != "
            f"{str(manifest.get('library_sha256'))[:12]}): truncated, corrupt or foreign library; "
            "rebuild it"
        )
    hash_inputs = manifest.get("hash_inputs")
    if not isinstance(hash_inputs, dict) or composite_hash(hash_inputs) != manifest.get("hash"):
        raise CodegenError(
            f"{lib_path}: manifest hash does not match its hash inputs (edited manifest?)"
        )
    src = lib_path.parent / str(manifest.get("source", ""))
    if (
        manifest.get("source")
        and src.is_file()
        and file_sha256(src) != hash_inputs.get("source_sha256")
    ):
        raise CodegenError(f"{src} does not match the manifest's source hash (edited source?)")
    h = str(manifest["hash"])
    if expected_hash is not None:
        ok = (
            h == expected_hash
            if len(expected_hash) >= 64
            else (len(expected_hash) >= 12 and h.startswith(expected_hash))
        )
        if not ok:
            raise CodegenError(
                f"{lib_path}: hash {h[:16]} is not the expected {expected_hash[:16]} "
                "(stale library?)"
            )
    here = machine()
    arch = str(manifest.get("arch"))
    elf = _elf_machine(lib_path)
    if elf is None:
        raise CodegenError(f"{lib_path} is not an ELF shared library")
    if arch != here or elf != here:
        raise CodegenError(
            f"{lib_path} was built for {arch} (ELF {elf}, target {manifest.get('target')}); "
            f"this machine is {here}"
        )
    if expected_functions is not None:
        _check_expected(manifest, expected_functions)
    try:
        lib = ctypes.CDLL(str(lib_path.resolve()))
    except OSError as exc:
        raise CodegenError(f"cannot load {lib_path}: {exc}") from exc
    prefix = str(manifest["c_prefix"])
    try:
        isz = getattr(lib, f"{prefix}_casadi_int_size")
        rsz = getattr(lib, f"{prefix}_casadi_real_size")
    except AttributeError as exc:
        raise CodegenError(
            f"{lib_path} does not export {prefix}_casadi_int_size: foreign library"
        ) from exc
    isz.restype = rsz.restype = ctypes.c_int
    if isz() != int(manifest["casadi_int_size"]) or rsz() != 8:
        raise CodegenError(
            f"{lib_path}: integer/real width {isz()}/{rsz()} differs from the manifest"
        )
    rt = Runtime(lib_path, manifest, lib)
    _log.info("loaded %s (%s, %d functions)", lib_path, h[:12], len(rt))
    return rt
