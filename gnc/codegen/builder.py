"""Generate C for a bundle, compile it, write the manifest; cached by content hash.

One `casadi.CodeGenerator` pass emits every function of the bundle (header on; SX functions
are first rebuilt with common-subexpression elimination). The hash covers the generated C
source, the parameter fingerprint, the meta data, the casadi and gnc versions and the
compiler, its version, flags and target, so an unchanged bundle is found in the cache (no
compilation) and any change gives a new directory. Builds happen in a temporary directory
beside the cache entry and are renamed into place, so concurrent builds of the same bundle
(a process pool) never see a half-written library.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import shutil
import subprocess
import tempfile
import time
import uuid
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Literal

import casadi as ca

import gnc
from gnc.codegen.bundle import Bundle, describe_function
from gnc.errors import ArgumentError, CodegenError, check_choice
from gnc.rt import cachetrust
from gnc.rt.runtime import (
    MANIFEST_FORMAT,
    MANIFEST_NAME,
    composite_hash,
    default_cache_dir,
    file_sha256,
    machine,
)

__all__ = ["TARGETS", "BuiltLibrary", "Toolchain", "build", "default_cache_dir", "toolchain"]

_log = logging.getLogger(__name__)

Target = Literal["native", "aarch64"]
#: Build targets: ``native`` (this machine) and ``aarch64`` (Raspberry Pi 4/5, 64-bit OS).
TARGETS: tuple[str, ...] = ("native", "aarch64")

_HINT = (
    "run scripts/ensure_cross_toolchain.sh "
    "(installs gcc-aarch64-linux-gnu, libc6-dev-arm64-cross, qemu-user)"
)


@dataclass(frozen=True)
class Toolchain:
    """Compiler of a target: ``cc`` command, ``flags`` of the shared library, ``arch``."""

    target: str
    cc: str
    flags: tuple[str, ...]
    arch: str
    version: str
    triple: str


@lru_cache(maxsize=8)
def _compiler_version(cc: str) -> tuple[str, str]:
    path = shutil.which(cc)
    if path is None:
        raise CodegenError(
            f"compiler {cc!r} not found on PATH" + (f"; {_HINT}" if "aarch64" in cc else "")
        )
    try:
        ver = subprocess.run(
            [cc, "-dumpfullversion", "-dumpversion"], capture_output=True, text=True, check=True
        )
        mach = subprocess.run([cc, "-dumpmachine"], capture_output=True, text=True, check=True)
    except (OSError, subprocess.CalledProcessError) as exc:
        raise CodegenError(f"cannot run {cc}: {exc}") from exc
    return ver.stdout.strip(), mach.stdout.strip()


def toolchain(target: str) -> Toolchain:
    """The `Toolchain` of ``target``; raise `CodegenError` if its compiler is missing."""
    check_choice("target", target, TARGETS)
    # value-preserving speed flags: -fno-semantic-interposition lets gcc inline the generated
    # code's own exported helpers (casadi_sq, casadi_fmax, ...: otherwise a PLT call each) and
    # -fno-math-errno lets it merge sin/cos pairs into sincos and reuse atan2 and sqrt results;
    # neither changes a number (unlike -ffast-math)
    fast = ("-fno-semantic-interposition", "-fno-math-errno")
    if target == "native":
        cc, flags, arch = "gcc", ("-O3", *fast, "-fPIC", "-shared"), machine()
    else:
        cc, flags, arch = (
            "aarch64-linux-gnu-gcc",
            ("-O3", "-mcpu=cortex-a72", *fast, "-fPIC", "-shared"),
            "aarch64",
        )
    version, triple = _compiler_version(cc)
    return Toolchain(target=target, cc=cc, flags=flags, arch=arch, version=version, triple=triple)


@dataclass(frozen=True)
class BuiltLibrary:
    """A compiled bundle in the cache.

    Attributes
    ----------
    path : Path
        The shared library ``libgnc_<name>.so``.
    directory : Path
        Its directory (library, C source, header, ``manifest.json``, test driver source).
    manifest : dict
        The parsed manifest.
    hash : str
        The bundle hash (hex SHA-256).
    """

    path: Path
    directory: Path
    manifest: dict
    hash: str

    @property
    def header(self) -> Path:
        """The generated C header."""
        return self.directory / self.manifest["header"]

    @property
    def source(self) -> Path:
        """The generated C source."""
        return self.directory / self.manifest["source"]


def _sha_text(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _canonical(obj: object) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=repr)


def _prepared(f: ca.Function) -> ca.Function:
    """SX functions rebuilt with common-subexpression elimination; others unchanged."""
    if not f.is_a("SXFunction"):
        return f
    sx = f.sx_in()
    return ca.Function(f.name(), sx, f.call(sx), f.name_in(), f.name_out(), {"cse": True})


def _work_sizes(source: str, name: str) -> dict[str, int]:
    pat = (
        rf"int {name}_work\([^)]*\)\s*\{{\s*if \(sz_arg\) \*sz_arg = (\d+);"
        r"\s*if \(sz_res\) \*sz_res = (\d+);"
        r"\s*if \(sz_iw\) \*sz_iw = (\d+);\s*if \(sz_w\) \*sz_w = (\d+);"
    )
    m = re.search(pat, source)
    if m is None:
        raise CodegenError(
            f"cannot find {name}_work in the generated source (casadi codegen changed?)"
        )
    return dict(
        zip(("sz_arg", "sz_res", "sz_iw", "sz_w"), (int(g) for g in m.groups()), strict=True)
    )


def _symbols(header: str, name: str) -> list[str]:
    return sorted(set(re.findall(rf"\b{name}_([A-Za-z_]+)\s*\(", header)))


def _needs_mem(source: str, name: str, symbols: list[str]) -> bool:
    if any(s in symbols for s in ("alloc_mem", "init_mem", "free_mem")):
        return True
    trivial = re.search(rf"int {name}_checkout\(void\)\s*\{{\s*return 0;\s*\}}", source)
    return trivial is None


def _entry_problem(directory: Path, h: str, source_sha256: str | None = None) -> str | None:
    """Why the cache entry ``directory`` is not a trustworthy build of hash ``h`` (or None).

    Checks, without opening the library: ownership and permissions, the manifest's hash, the
    digests of its meta, functions and parameters against its hash inputs, the library's
    SHA-256, this user's signature over the manifest, and (when given) the cached C source
    against the source just generated from the bundle.
    """
    try:
        for p, what in ((directory, "cache entry"), (directory / MANIFEST_NAME, "manifest")):
            cachetrust.check_private(p, what)
        manifest = json.loads((directory / MANIFEST_NAME).read_text(encoding="utf-8"))
        lib = directory / manifest["library"]
        cachetrust.check_private(lib, "library")
        hash_inputs = manifest["hash_inputs"]
        if manifest.get("hash") != h or composite_hash(hash_inputs) != h:
            return "hash mismatch"
        for key, value in cachetrust.manifest_digests(manifest).items():
            if hash_inputs.get(key) != value:
                return f"manifest {key.removesuffix('_sha256')} edited"
        if file_sha256(lib) != manifest["library_sha256"]:
            return "library checksum mismatch"
        src = directory / manifest["source"]
        if source_sha256 is not None and file_sha256(src) != source_sha256:
            return "cached C source differs from the bundle's"
        if cachetrust.verify_signature(manifest) != "valid":
            return "not signed by this user"
    except CodegenError as exc:
        return str(exc)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        return f"unreadable ({type(exc).__name__})"
    return None


def _valid_entry(directory: Path, h: str, source_sha256: str | None = None) -> dict | None:
    if _entry_problem(directory, h, source_sha256) is not None:
        return None
    return json.loads((directory / MANIFEST_NAME).read_text(encoding="utf-8"))


def _compile(tc: Toolchain, src: Path, out: Path) -> None:
    cmd = [tc.cc, *tc.flags, "-o", str(out), str(src), "-lm"]
    _log.info("compiling %s (%s)", src.name, " ".join(cmd[:-3]))
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise CodegenError(
            f"{tc.cc} failed on {src.name} (exit {res.returncode}):\n{res.stderr[-4000:]}"
        )


def build(
    bundle: Bundle, *, target: Target = "native", cache_dir: str | Path | None = None
) -> BuiltLibrary:
    """Generate, compile and cache the bundle's library (reuse it if unchanged).

    Parameters
    ----------
    bundle : Bundle
    target : {"native", "aarch64"}
        ``native``: ``gcc -O3 -fno-semantic-interposition -fno-math-errno -fPIC -shared``;
        ``aarch64``: ``aarch64-linux-gnu-gcc -O3 -mcpu=cortex-a72`` and the same (Raspberry
        Pi 4/5).
    cache_dir : str or Path, optional
        Default `default_cache_dir` (``$GNC_CACHE_DIR`` or ``~/.cache/gnc``); one directory
        ``<name>-<hash[:16]>`` per build.

    Returns
    -------
    BuiltLibrary

    Raises
    ------
    CodegenError
        Missing compiler, compilation failure.
    """
    if not isinstance(bundle, Bundle):
        raise ArgumentError(f"bundle must be a gnc.codegen.Bundle, got {type(bundle).__name__}")
    tc = toolchain(target)
    root = Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()
    try:
        root.mkdir(parents=True, exist_ok=True, mode=0o755)
    except OSError as exc:
        raise CodegenError(
            f"cannot create the cache folder {root}: {exc.strerror or exc}"
        ) from None
    cachetrust.check_private(root, "cache folder")
    marker = root / cachetrust.CACHE_MARKER
    if not marker.is_file():
        try:
            marker.write_text("gnc build cache: libraries here must be signed by their user\n")
        except OSError as exc:
            raise CodegenError(f"cannot write {marker}: {exc.strerror or exc}") from None
    t0 = time.perf_counter()
    prefix = f"gnc_{bundle.name}"
    tmp = Path(tempfile.mkdtemp(prefix=f".tmp-{bundle.name}-", dir=root))
    os.chmod(tmp, 0o755)  # a shared cache: readable by the other users of the machine
    try:
        funcs = [_prepared(f) for f in bundle.functions]
        cg = ca.CodeGenerator(prefix, {"with_header": True})
        for f in funcs:
            cg.add(f)
        cg.generate(str(tmp) + os.sep)
        c_path, h_path = tmp / f"{prefix}.c", tmp / f"{prefix}.h"
        source = c_path.read_text(encoding="utf-8")
        header = h_path.read_text(encoding="utf-8")
        fingerprint = bundle.params.fingerprint() if bundle.params is not None else None
        entries = []
        for f in funcs:
            entry = describe_function(f)
            symbols = _symbols(header, f.name())
            entry["work"] = _work_sizes(source, f.name())
            entry["symbols"] = symbols
            entry["needs_mem"] = _needs_mem(source, f.name(), symbols)
            entries.append(entry)
        meta = dict(bundle.meta)
        params_entry = (
            None
            if fingerprint is None
            else {"name": bundle.params.name, "fingerprint": fingerprint}  # type: ignore[union-attr]
        )
        digests = cachetrust.manifest_digests(
            {"meta": meta, "functions": entries, "params": params_entry}
        )
        hash_inputs = {
            "bundle": bundle.name,
            "source_sha256": _sha_text(source),
            "header_sha256": _sha_text(header),
            **digests,
            "casadi_version": ca.__version__,
            "gnc_version": gnc.__version__,
            "compiler": tc.cc,
            "compiler_version": tc.version,
            "compiler_triple": tc.triple,
            "flags": list(tc.flags),
            "target": tc.target,
            "arch": tc.arch,
            "manifest_format": MANIFEST_FORMAT[1],
        }
        h = composite_hash(hash_inputs)
        final = root / f"{bundle.name}-{h[:16]}"
        problem = _entry_problem(final, h, hash_inputs["source_sha256"])
        if problem is None:
            cached = json.loads((final / MANIFEST_NAME).read_text(encoding="utf-8"))
            _log.info("cache hit %s (%.3f s)", final, time.perf_counter() - t0)
            return BuiltLibrary(final / cached["library"], final, cached, h)
        if final.exists():
            _log.warning("refusing cache entry %s (%s); rebuilding it", final, problem)
        lib_name = f"lib{prefix}.so"
        _compile(tc, c_path, tmp / lib_name)
        manifest = {
            "format": MANIFEST_FORMAT[0],
            "format_version": MANIFEST_FORMAT[1],
            "bundle": bundle.name,
            "hash": h,
            "hash_inputs": hash_inputs,
            "target": tc.target,
            "arch": tc.arch,
            "c_prefix": prefix,
            "library": lib_name,
            "library_sha256": file_sha256(tmp / lib_name),
            "source": c_path.name,
            "header": h_path.name,
            "casadi_int": "long long",
            "casadi_int_size": 8,
            "casadi_real": "double",
            "versions": {
                "casadi": ca.__version__,
                "gnc": gnc.__version__,
                "compiler": f"{tc.cc} {tc.version}",
            },
            "flags": list(tc.flags),
            "params": params_entry,
            "meta": meta,
            "functions": entries,
        }
        manifest["signature"] = cachetrust.sign_manifest(manifest)
        from gnc.codegen.driver import driver_source  # local: driver imports this module

        (tmp / f"{prefix}_driver.c").write_text(driver_source(manifest), encoding="utf-8")
        (tmp / MANIFEST_NAME).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
        _install(tmp, final, h)
        tmp = None  # type: ignore[assignment]
        problem = _entry_problem(final, h, hash_inputs["source_sha256"])
        if problem is not None:
            raise CodegenError(f"cache entry {final} is invalid right after the build: {problem}")
        manifest = json.loads((final / MANIFEST_NAME).read_text(encoding="utf-8"))
        _log.info("built %s in %.2f s", final / lib_name, time.perf_counter() - t0)
        return BuiltLibrary(final / lib_name, final, manifest, h)
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


def _install(tmp: Path, final: Path, h: str) -> None:
    """Rename the finished build into place; tolerate a concurrent builder of the same hash."""
    try:
        os.rename(tmp, final)
        return
    except OSError:
        pass
    if _valid_entry(final, h) is not None:  # another process won the race
        shutil.rmtree(tmp, ignore_errors=True)
        return
    trash = final.with_name(f".trash-{final.name}-{uuid.uuid4().hex[:8]}")
    try:
        os.rename(final, trash)  # a corrupt leftover: move it aside
    except OSError:
        pass
    try:
        os.rename(tmp, final)
    except OSError as exc:
        if _valid_entry(final, h) is None:
            raise CodegenError(f"cannot install the build into {final}: {exc}") from exc
        shutil.rmtree(tmp, ignore_errors=True)
    shutil.rmtree(trash, ignore_errors=True)
