"""Trust in compiled libraries: who may have written them, and a signature only the builder makes.

Standard library only (the run-time side imports it). Three checks, used by
`gnc.rt.runtime.load` and by the cache look-up of `gnc.codegen.build`:

1. **Ownership and permissions** (`check_private`): a library's folder, the library and its
   manifest must be owned by the current user (or root) and not writable by group or others;
   the cache root likewise. Another user of the machine can then neither plant nor edit an
   entry.
2. **Digests** (`manifest_digests`): the bundle hash covers the SHA-256 of the manifest's
   ``meta`` (thruster limits, gains, ``dt``), of its ``functions`` (port names, sizes,
   sparsity, work sizes) and of the parameter fingerprint; the loader recomputes them from the
   manifest it read, so an edited port size or limit no longer matches the hash.
3. **Signature** (`sign_manifest`, `verify_signature`): the builder signs the whole manifest,
   including the library's SHA-256, with HMAC-SHA256 under a per-user secret key
   (``$GNC_KEY_FILE`` or ``~/.config/gnc/bundle.key``, mode 0600, created on first build).
   A planted library with a recomputed checksum in its manifest cannot carry a valid
   signature without that key.

A library built on another machine (e.g. for the Pi) is signed with that machine's key; it
loads outside the cache with a logged notice, or can be pinned with ``expected_hash``.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import logging
import os
import stat
import tempfile
from collections.abc import Mapping
from pathlib import Path

from gnc.errors import CodegenError

__all__ = [
    "CACHE_MARKER",
    "KEY_ENV",
    "canonical_sha256",
    "check_private",
    "key_path",
    "manifest_digests",
    "sign_manifest",
    "signing_key",
    "verify_signature",
]

_log = logging.getLogger(__name__)

#: File that `gnc.codegen.build` writes into every cache root it uses: a library whose folder
#: sits in a marked root must carry this user's signature.
CACHE_MARKER = ".gnc-cache"
#: Environment variable naming the signing-key file.
KEY_ENV = "GNC_KEY_FILE"
_KEY_BYTES = 32


def canonical_sha256(obj: object) -> str:
    """SHA-256 of the canonical JSON of ``obj`` (sorted keys, no spaces, no NaN)."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False, default=repr)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def manifest_digests(manifest: Mapping[str, object]) -> dict[str, str | None]:
    """The digests of the manifest's ``meta``, ``functions`` and parameter fingerprint.

    These are the values the bundle hash covers (``hash_inputs`` keys ``meta_sha256``,
    ``functions_sha256``, ``params_sha256``).
    """
    params = manifest.get("params")
    fingerprint = params.get("fingerprint") if isinstance(params, Mapping) else None
    return {
        "meta_sha256": canonical_sha256(manifest.get("meta") or {}),
        "functions_sha256": canonical_sha256(manifest.get("functions")),
        "params_sha256": None if fingerprint is None else canonical_sha256(fingerprint),
    }


def check_private(path: Path, what: str) -> None:
    """Raise `CodegenError` unless ``path`` is owned by this user (or root) and not writable
    by group or others.

    Parameters
    ----------
    path : Path
        A file or folder.
    what : str
        What it is, for the message (``"cache folder"``).
    """
    try:
        st = path.stat()
    except OSError as exc:
        raise CodegenError(f"cannot check {what} {path}: {exc.strerror or exc}") from None
    uid = os.geteuid()
    if st.st_uid not in (uid, 0):
        raise CodegenError(
            f"refusing {what} {path}: owned by uid {st.st_uid}, not by this user ({uid})"
        )
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise CodegenError(
            f"refusing {what} {path}: writable by group or others "
            f"(mode {stat.S_IMODE(st.st_mode):o}); chmod go-w it"
        )


def key_path() -> Path:
    """The signing-key file: ``$GNC_KEY_FILE`` or ``~/.config/gnc/bundle.key``."""
    env = os.environ.get(KEY_ENV)
    return Path(env).expanduser() if env else Path.home() / ".config" / "gnc" / "bundle.key"


def _read_key(path: Path) -> bytes:
    st = path.stat()
    if st.st_uid != os.geteuid() or st.st_mode & 0o077:
        raise CodegenError(
            f"refusing signing key {path}: it must be owned by this user with mode 600 "
            f"(is uid {st.st_uid}, mode {stat.S_IMODE(st.st_mode):o})"
        )
    key = path.read_bytes()
    if len(key) != _KEY_BYTES:
        raise CodegenError(f"signing key {path} is corrupt ({len(key)} bytes); delete it")
    return key


def signing_key(*, create: bool) -> bytes | None:
    """This user's secret signing key; created (atomically, mode 0600) when ``create``.

    Returns ``None`` when the key does not exist and ``create`` is false.
    """
    path = key_path()
    if path.is_file():
        return _read_key(path)
    if not create:
        return None
    try:
        path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        fd, tmp = tempfile.mkstemp(prefix=".key-", dir=path.parent)
        try:
            os.fchmod(fd, 0o600)
            os.write(fd, os.urandom(_KEY_BYTES))
            os.close(fd)
            try:
                os.link(tmp, path)  # atomic, fails if another process created it first
            except FileExistsError:
                pass
        finally:
            os.unlink(tmp)
    except OSError as exc:
        raise CodegenError(f"cannot create the signing key {path}: {exc.strerror or exc}") from None
    return _read_key(path)


def _key_id(key: bytes) -> str:
    return hashlib.sha256(b"gnc-key-id:" + key).hexdigest()[:16]


def _mac(key: bytes, manifest: Mapping[str, object]) -> str:
    body = {k: v for k, v in manifest.items() if k != "signature"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hmac.new(key, text.encode("utf-8"), hashlib.sha256).hexdigest()


def sign_manifest(manifest: Mapping[str, object]) -> dict[str, str]:
    """The ``signature`` entry of a manifest: key id and HMAC-SHA256 of everything else."""
    key = signing_key(create=True)
    if key is None:  # pragma: no cover - create=True always returns a key or raises
        raise CodegenError(f"no signing key at {key_path()}")
    return {"key_id": _key_id(key), "hmac_sha256": _mac(key, manifest)}


def verify_signature(manifest: Mapping[str, object]) -> str:
    """Check the manifest's signature against this user's key.

    Returns
    -------
    str
        ``"valid"`` (signed here, intact), ``"foreign"`` (signed with another key, e.g. on
        the build machine of a Pi library) or ``"unsigned"``.

    Raises
    ------
    CodegenError
        Signed with this user's key but altered since (edited manifest or planted library).
    """
    sig = manifest.get("signature")
    if not isinstance(sig, Mapping):
        return "unsigned"
    key = signing_key(create=False)
    if key is None or sig.get("key_id") != _key_id(key):
        return "foreign"
    if not hmac.compare_digest(str(sig.get("hmac_sha256", "")), _mac(key, manifest)):
        raise CodegenError(
            "manifest signature does not match its content: edited manifest or planted "
            "library; rebuild it"
        )
    return "valid"
