"""Cache trust (issue 18 item 6): planted libraries, edited manifests, shared cache folders.

Each reproducer of the issue is tried as an attacker would: by editing the files beside the
library so that every checksum the old loader read still matched. The oracle is the function's
output (2 sin x from the genuine bundle; 3 sin x from the planted one).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gnc.codegen import Bundle, build
from gnc.errors import CodegenError
from gnc.rt import cachetrust, runtime

X = np.array([0.1, -0.7, 1.3])


def tiny(k: float, meta: dict | None = None) -> Bundle:
    x = ca.SX.sym("x", 3)
    f = ca.Function("tiny_f", [x], [k * ca.sin(x)], ["x"], ["y"])
    thrusters = [{"name": "t", "max_force_N": 1.0}]
    return Bundle("tiny", [f], meta=meta or {"extra": {"thrusters": thrusters}})


def _manifest(d: Path) -> dict:
    return json.loads((d / runtime.MANIFEST_NAME).read_text(encoding="utf-8"))


def _write(d: Path, m: dict) -> None:
    (d / runtime.MANIFEST_NAME).write_text(json.dumps(m), encoding="utf-8")


@pytest.fixture(scope="module")
def evil_library(tmp_path_factory) -> Path:
    """A planted library: same symbols and ports, but 3 sin x (never opened here)."""
    return build(tiny(3.0), cache_dir=tmp_path_factory.mktemp("evil")).path


def _plant(root: Path, evil_lib: Path, *, strip: bool) -> Path:
    """Replace the genuine entry's library and fix the manifest's checksum (drop signature)."""
    good = build(tiny(2.0), cache_dir=root)
    tmp = good.path.with_name("planted.tmp")
    shutil.copyfile(evil_lib, tmp)
    os.replace(tmp, good.path)  # a new file (never overwrite a mapped library in place)
    m = _manifest(good.directory)
    m["library_sha256"] = runtime.file_sha256(good.path)
    if strip:
        m.pop("signature")
    _write(good.directory, m)
    return good.directory


@pytest.mark.parametrize("strip_signature", [False, True], ids=["kept-signature", "stripped"])
def test_planted_library_with_updated_checksum_is_refused(
    evil_library: Path, tmp_path: Path, strip_signature: bool
) -> None:
    root = tmp_path / "cache"
    entry = _plant(root, evil_library, strip=strip_signature)
    with pytest.raises(CodegenError, match="signature|not signed|unsigned"):
        runtime.load(entry)
    # the builder refuses the planted entry too, rebuilds it, and runs the genuine code
    again = build(tiny(2.0), cache_dir=root)
    y = runtime.load(again.path).tiny_f(x=X)["y"]
    np.testing.assert_allclose(y, 2.0 * np.sin(X), rtol=1e-12)


def test_edited_port_size_is_refused(tmp_path: Path) -> None:
    lib = build(tiny(2.0), cache_dir=tmp_path)
    d = lib.directory
    m = _manifest(d)
    m["functions"][0]["inputs"][0]["size"] = [300, 1]
    m["functions"][0]["inputs"][0]["shape"] = [300]
    m["functions"][0]["inputs"][0]["nnz"] = 300
    _write(d, m)
    with pytest.raises(CodegenError, match="functions differ"):
        runtime.load(d)
    # the attacker also recomputes every digest and the hash, and drops the signature:
    # the library's own sparsity functions still say 3x1
    m["hash_inputs"].update(cachetrust.manifest_digests(m))
    m["hash"] = runtime.composite_hash(m["hash_inputs"])
    m.pop("signature")
    _write(d, m)
    with pytest.raises(CodegenError, match=r"x is 3x1 \(nnz 3\) in the library but 300x1"):
        runtime.load(d, trust="any")


def test_edited_thruster_limits_are_refused(tmp_path: Path) -> None:
    lib = build(tiny(2.0), cache_dir=tmp_path)
    m = _manifest(lib.directory)
    m["meta"]["extra"]["thrusters"][0]["max_force_N"] = 100.0
    _write(lib.directory, m)
    with pytest.raises(CodegenError, match="meta differ"):
        runtime.load(lib.directory)
    m["hash_inputs"].update(cachetrust.manifest_digests(m))
    m["hash"] = runtime.composite_hash(m["hash_inputs"])
    _write(lib.directory, m)  # consistent, but the signature no longer matches
    with pytest.raises(CodegenError, match="signature does not match"):
        runtime.load(lib.directory)
    # the builder computes the hash from the bundle: the edited entry is not used
    again = build(tiny(2.0), cache_dir=tmp_path)
    assert runtime.load(again.path).manifest.extra["thrusters"][0]["max_force_N"] == 1.0


def test_shared_or_foreign_cache_folders_are_refused(tmp_path: Path) -> None:
    root = tmp_path / "shared"
    root.mkdir()
    os.chmod(root, 0o777)
    with pytest.raises(CodegenError, match="writable by group or others"):
        build(tiny(2.0), cache_dir=root)
    os.chmod(root, 0o755)
    lib = build(tiny(2.0), cache_dir=root)
    os.chmod(lib.directory, 0o775)
    with pytest.raises(CodegenError, match="library folder .* writable by group"):
        runtime.load(lib.path)
    os.chmod(lib.directory, 0o755)
    os.chmod(lib.path, 0o666)
    with pytest.raises(CodegenError, match="library .* writable by group"):
        runtime.load(lib.path)
    os.chmod(lib.path, 0o755)
    assert runtime.load(lib.path).tiny_f(x=X)["y"].shape == (3,)
    if os.geteuid() == 0:  # only root can give a folder to another user
        os.chown(lib.directory, 12345, 12345)
        with pytest.raises(CodegenError, match="owned by uid 12345"):
            runtime.load(lib.path)


def test_exported_library_signed_elsewhere_loads_outside_the_cache(tmp_path: Path) -> None:
    lib = build(tiny(2.0), cache_dir=tmp_path / "c")
    out = tmp_path / "pi"
    shutil.copytree(lib.directory, out)
    m = _manifest(out)
    m["signature"] = {"key_id": "0" * 16, "hmac_sha256": "f" * 64}  # another machine's key
    _write(out, m)
    assert runtime.load(out).tiny_f(x=X)["y"][0] == pytest.approx(2.0 * np.sin(0.1))
    with pytest.raises(CodegenError, match="foreign manifest"):
        runtime.load(out, trust="signed")
    # the same folder back in a cache root (marked by the builder) needs this user's signature
    planted = lib.directory.parent / "tiny-0123456789abcdef"
    shutil.copytree(out, planted)
    assert (lib.directory.parent / cachetrust.CACHE_MARKER).is_file()
    with pytest.raises(CodegenError, match="foreign manifest in this user's cache"):
        runtime.load(planted)


def test_driver_runs_only_a_trusted_library_and_executable(tmp_path: Path) -> None:
    from gnc.codegen import build_driver

    lib = build(tiny(2.0), cache_dir=tmp_path)
    exe = build_driver(lib.directory)
    os.chmod(exe, 0o777)  # anyone could have replaced it
    with pytest.raises(CodegenError, match="driver .* writable by group or others"):
        build_driver(lib.directory)
    os.chmod(exe, 0o755)
    m = _manifest(lib.directory)
    m["meta"]["extra"]["thrusters"][0]["max_force_N"] = 5.0
    _write(lib.directory, m)
    with pytest.raises(CodegenError, match="meta differ"):
        build_driver(lib.directory)
