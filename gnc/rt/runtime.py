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
converted in one place, `Port`; dense vectors are used in place (zero copy).

Threads: a compiled function may be shared between threads (``threads="shared"``, the
default: locked evaluation of the shared buffers, private buffers per calling thread for
``f(...)`` and ``f.call``), or owned by one thread (``threads="exclusive"``: a call from
another thread raises `gnc.errors.ConcurrencyError`); see `CompiledFunction`.

Trust: a library is loaded only if its folder and files are this user's and not writable
by others, its manifest's meta, ports and parameters match the digests its bundle hash
covers, its signature (HMAC under this user's key, `gnc.rt.cachetrust`) is intact, and every
port agrees with the library's own sparsity functions; see `load`.
"""

from __future__ import annotations

import ctypes
import difflib
import hashlib
import json
import logging
import os
import platform
import types
from collections.abc import Iterator, Mapping
from pathlib import Path

from gnc.errors import ArgumentError, CodegenError, check_choice
from gnc.rt import cachetrust
from gnc.rt import configfile as cf
from gnc.rt.compiled import (
    THREAD_POLICIES,
    CompiledFunction,
    FunctionInfo,
    Port,
    _fmt,
    check_inputs,
)
from gnc.rt.manifest import Manifest

__all__ = [
    "MANIFEST_FORMAT",
    "MANIFEST_NAME",
    "MANIFEST_SCHEMA",
    "THREAD_POLICIES",
    "TRUST_MODES",
    "CompiledFunction",
    "FunctionInfo",
    "FunctionMap",
    "Port",
    "Runtime",
    "check_inputs",
    "composite_hash",
    "default_cache_dir",
    "file_sha256",
    "load",
    "machine",
    "verify",
]

_log = logging.getLogger(__name__)

#: File name of the manifest beside every library.
MANIFEST_NAME = "manifest.json"
#: ``manifest["format"]`` value and version understood by this runtime.
MANIFEST_FORMAT = ("gnc-codegen-manifest", 1)

_ELF_MACHINE = {62: "x86_64", 183: "aarch64", 40: "arm", 3: "i386", 243: "riscv64"}
_MACHINE_ALIASES = {"amd64": "x86_64", "x64": "x86_64", "arm64": "aarch64"}


def machine(name: str | None = None) -> str:
    """Normalised CPU architecture name (``x86_64``, ``aarch64``), default this machine's."""
    m = (platform.machine() if name is None else name).lower()
    return _MACHINE_ALIASES.get(m, m)


def default_cache_dir() -> Path:
    """``$GNC_CACHE_DIR`` if set, else ``~/.cache/gnc``."""
    env = os.environ.get("GNC_CACHE_DIR")
    return Path(env).expanduser() if env else Path.home() / ".cache" / "gnc"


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
    """A loaded library: functions by name (``rt["f"]`` or ``rt.f``), ``manifest``, ``hash``.
    Create with `load`.

    Attributes
    ----------
    functions : Mapping[str, FunctionInfo]
        Every function with its port names and shapes.
    manifest : gnc.rt.manifest.Manifest
        The bundle contract (rates, thruster layout, tick layouts, EKF noise, mode codes,
        gains), as written at build and checked at load.
    manifest_json : Mapping
        The whole ``manifest.json`` as read (ports, hashes, signature, toolchain).
    """

    def __init__(
        self,
        path: Path,
        manifest: Mapping[str, object],
        lib: ctypes.CDLL,
        *,
        threads: str = "shared",
    ) -> None:
        self.path = path
        self.directory = path.parent
        self.manifest_json = manifest
        self.hash = str(manifest["hash"])
        self.manifest = Manifest.from_json(manifest.get("meta"), source=f"manifest of {path}")
        self.name = str(manifest["bundle"])
        self._lib = lib
        int_type = ctypes.c_longlong if int(manifest["casadi_int_size"]) == 8 else ctypes.c_int  # type: ignore[arg-type]
        self._functions = {
            str(e["name"]): CompiledFunction(lib, e, int_type, threads=threads)
            for e in manifest["functions"]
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


class _FileName(cf.Str):
    """A plain file name inside the library folder (no separators, no ``..``)."""

    def check(self, value: object, path: tuple[str, ...]) -> str:
        v = super().check(value, path)
        if not v or "/" in v or "\\" in v or v in (".", "..") or "\x00" in v:
            raise cf.ConfigError(f"{cf._where(path)} must be a plain file name, got {v!r}")
        return v


_DIM = cf.Int(min=0, max=1 << 24)
_INDEX_LIST = cf.ArrayOf(_DIM, max_len=1 << 24)
_PORT = cf.Table(
    {
        "name": cf.Str(),
        "size": cf.ArrayOf(_DIM, min_len=2, max_len=2),
        "shape": cf.ArrayOf(_DIM, min_len=1, max_len=2),
        "nnz": _DIM,
        "dense": cf.Bool(),
        "colind": _INDEX_LIST,
        "row": _INDEX_LIST,
    },
    required=("name", "size", "shape", "nnz", "dense"),
)
_FUNCTION = cf.Table(
    {
        "name": cf.Str(),
        "inputs": cf.ArrayOf(_PORT, max_len=1000),
        "outputs": cf.ArrayOf(_PORT, max_len=1000),
        "work": cf.Table(
            {k: cf.Int(min=0, max=1 << 40) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")},
            required=("sz_arg", "sz_res", "sz_iw", "sz_w"),
        ),
        "symbols": cf.ArrayOf(cf.Str()),
        "needs_mem": cf.Bool(),
    },
    required=("name", "inputs", "outputs", "work"),
)
#: The typed schema of ``manifest.json`` (checked before anything in it is used).
MANIFEST_SCHEMA = cf.Table(
    {
        "format": cf.Str(),
        "format_version": cf.Int(),
        "bundle": cf.Str(),
        "hash": cf.Str(),
        "hash_inputs": cf.Table(extra=True),
        "target": cf.Str(),
        "arch": cf.Str(),
        "c_prefix": cf.Str(),
        "library": _FileName(),
        "library_sha256": cf.Str(),
        "source": _FileName(),
        "header": _FileName(),
        "casadi_int": cf.Str(),
        "casadi_int_size": cf.Int(min=4, max=8),
        "casadi_real": cf.Str(),
        "versions": cf.Table(extra=True),
        "flags": cf.ArrayOf(cf.Str()),
        "params": cf.Optional(cf.Table(extra=True)),
        "meta": cf.Table(extra=True),
        "functions": cf.ArrayOf(_FUNCTION, min_len=1, max_len=10_000),
        "signature": cf.Table({"key_id": cf.Str(), "hmac_sha256": cf.Str()}),
    },
    required=(
        "format",
        "format_version",
        "bundle",
        "hash",
        "hash_inputs",
        "arch",
        "c_prefix",
        "library",
        "library_sha256",
        "casadi_int_size",
        "functions",
    ),
)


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
    try:
        cf.validate(manifest, MANIFEST_SCHEMA, source=f"manifest {mpath}")
    except cf.ConfigError as exc:
        raise CodegenError(f"malformed {exc}") from None
    try:  # the bundle contract, before anything is opened
        Manifest.from_json(manifest.get("meta"), source=f"manifest {mpath}")
    except cf.ConfigError as exc:
        raise CodegenError(f"malformed bundle contract: {exc}") from None
    lib_path = mpath.parent / manifest["library"]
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


#: Signature policies of `load`.
TRUST_MODES: tuple[str, ...] = ("auto", "signed", "any")


def _inside(path: Path, root: Path) -> bool:
    try:
        path.resolve().relative_to(root.resolve())
    except (ValueError, OSError):
        return False
    return True


def _verify_trust(lib_path: Path, manifest: Mapping[str, object], trust: str) -> None:
    """Ownership, digests and signature (see `load`); raise `CodegenError` on any failure."""
    folder = lib_path.parent
    cachetrust.check_private(folder, "library folder")
    cachetrust.check_private(lib_path, "library")
    cachetrust.check_private(folder / MANIFEST_NAME, "manifest")
    hash_inputs = manifest.get("hash_inputs")
    if not isinstance(hash_inputs, dict) or composite_hash(hash_inputs) != manifest.get("hash"):
        raise CodegenError(
            f"{lib_path}: manifest hash does not match its hash inputs (edited manifest?)"
        )
    if "functions_sha256" not in hash_inputs:
        raise CodegenError(
            f"{lib_path}: built by an older gnc whose hash does not cover the ports; rebuild it"
        )
    for key, value in cachetrust.manifest_digests(manifest).items():
        if hash_inputs.get(key) != value:
            what = key.removesuffix("_sha256")
            raise CodegenError(
                f"{lib_path}: the manifest's {what} differ from what its bundle hash covers "
                "(edited manifest?); rebuild it"
            )
    try:
        state = cachetrust.verify_signature(manifest)  # raises on a broken local signature
    except CodegenError as exc:
        raise CodegenError(f"{lib_path}: {exc}") from None
    # this user's cache, or any cache root the builder has used (it leaves a marker file)
    in_cache = (
        _inside(lib_path, default_cache_dir())
        or (folder.parent / cachetrust.CACHE_MARKER).is_file()
    )
    if state != "valid" and (trust == "signed" or (trust == "auto" and in_cache)):
        raise CodegenError(
            f"{lib_path}: {state} manifest"
            + (" in this user's cache" if in_cache else "")
            + " (planted or copied library?); rebuild it, or load it with trust='any'"
        )
    if state != "valid":
        _log.info("loading %s library %s (not signed by this user)", state, lib_path)


def verify(
    path: str | Path, *, expected_hash: str | None = None, trust: str = "auto"
) -> tuple[Path, dict]:
    """Every check `load` makes before it opens the library; nothing is executed.

    Returns ``(library path, manifest)``; raises `CodegenError` like `load` (see there for
    ``expected_hash`` and ``trust``). `gnc.codegen.build_driver` uses it before it runs a
    cached driver.
    """
    check_choice("trust", trust, TRUST_MODES)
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
    _verify_trust(lib_path, manifest, trust)
    hash_inputs = manifest["hash_inputs"]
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
    return lib_path, manifest


def load(
    path: str | Path,
    *,
    expected_hash: str | None = None,
    expected_functions: Mapping[str, Mapping[str, object]] | None = None,
    threads: str = "shared",
    trust: str = "auto",
) -> Runtime:
    """Load and validate a compiled gnc library.

    Before the library is opened: its folder, file and manifest must belong to this user (or
    root) and not be writable by group or others; the file's SHA-256 must equal the
    manifest's; the manifest's meta, functions (ports, sparsity, work sizes) and parameters
    must match the digests its bundle hash covers; its signature must be intact (see
    ``trust``). After opening (no function called yet): every port's name and sparsity must
    equal the library's own ``<fn>_name_in/out`` and ``<fn>_sparsity_in/out``, and the work
    sizes its ``<fn>_work``.

    Parameters
    ----------
    path : str or Path
        The library file, its ``manifest.json``, or the build directory.
    expected_hash : str, optional
        Refuse the library unless its bundle hash equals this (full hex or a prefix of >= 12).
    expected_functions : mapping, optional
        ``{function: {port: shape}}``; refuse the library unless each port has that shape.
    threads : {"shared", "exclusive"}
        Thread policy of every function (see `CompiledFunction`).
    trust : {"auto", "signed", "any"}
        ``signed``: require this user's signature. ``auto`` (default): require it inside this
        user's cache (`default_cache_dir`) and in any cache root `gnc.codegen.build` has used
        (marked by a ``.gnc-cache`` file), accept a library signed elsewhere (e.g. built for
        the Pi on another machine) outside it. ``any``: skip the signature (not the other
        checks). A signature made with this user's key that no longer matches is always
        refused.

    Returns
    -------
    Runtime

    Raises
    ------
    CodegenError
        Missing, corrupt, truncated, planted or foreign library; a folder writable by others;
        hash, digest, signature, sparsity or shape mismatch; a library built for another
        architecture or integer width.
    """
    check_choice("threads", threads, THREAD_POLICIES)
    lib_path, manifest = verify(path, expected_hash=expected_hash, trust=trust)
    h = str(manifest["hash"])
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
    try:
        rt = Runtime(lib_path, manifest, lib, threads=threads)
    except cf.ConfigError as exc:
        raise CodegenError(f"malformed bundle contract: {exc}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise CodegenError(
            f"{lib_path}: malformed manifest ({type(exc).__name__}: {exc})"
        ) from None
    _log.info("loaded %s (%s, %d functions)", lib_path, h[:12], len(rt))
    return rt
