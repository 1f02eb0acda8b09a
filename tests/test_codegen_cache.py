"""Build cache (content hash, rebuild on change, concurrent builders) and library refusal."""

from __future__ import annotations

import dataclasses
import json
import shutil
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gnc.codegen import Bundle, build
from gnc.errors import CodegenError
from gnc.models import VesselModel, fleet, rk4, step_jacobian
from gnc.rt import runtime
from gnc.rt.manifest import Manifest


def voyager_bundle(params=None, meta=None) -> Bundle:
    p = params or fleet.load("voyager")
    step = rk4(VesselModel(p, dof=3), 0.01)
    return Bundle("voyager3c", [step, step_jacobian(step)], params=p, meta=meta or {"dt": 0.01})


def toy_bundle(k: float = 2.0) -> Bundle:
    x = ca.SX.sym("x", 3)
    return Bundle("tiny", [ca.Function("tiny_f", [x], [k * ca.sin(x)], ["x"], ["y"])])


def test_second_build_is_cached_and_changes_rebuild(tmp_path: Path) -> None:
    b = voyager_bundle()
    t0 = time.perf_counter()
    first = build(b, cache_dir=tmp_path)
    t_first = time.perf_counter() - t0
    mtime = first.path.stat().st_mtime_ns
    t0 = time.perf_counter()
    second = build(voyager_bundle(), cache_dir=tmp_path)  # a fresh, equal bundle
    t_second = time.perf_counter() - t0
    assert second.hash == first.hash and second.path == first.path
    assert second.path.stat().st_mtime_ns == mtime  # not rebuilt
    assert t_second < 0.5 * t_first, f"cached build {t_second:.3f} s vs first {t_first:.3f} s"
    # a parameter change gives a new hash and a new library
    p = fleet.load("voyager")
    heavier = dataclasses.replace(p, D=p.D * 1.5)
    third = build(voyager_bundle(heavier), cache_dir=tmp_path)
    assert third.hash != first.hash and third.directory != first.directory and third.path.is_file()
    # meta enters the hash too; the library then differs only by its manifest
    fourth = build(voyager_bundle(meta={"dt": 0.01, "extra": {"note": "x"}}), cache_dir=tmp_path)
    assert fourth.hash not in (first.hash, third.hash)
    assert runtime.load(fourth.path).manifest == Manifest(dt=0.01, extra={"note": "x"})
    # same functions, different parameter record (fingerprint alone) -> different hash
    other = Bundle("voyager3c", list(b.functions), params=fleet.load("enterprise"), meta=b.meta)
    assert build(other, cache_dir=tmp_path).hash != first.hash
    assert not list(tmp_path.glob(".tmp-*"))  # no temporary directories left behind


def test_cached_build_costs_under_a_tenth_of_the_first(tmp_path: Path) -> None:
    """The issue's figure, on a bundle whose compilation dominates (6 DOF step + Jacobian);
    the small 3 DOF bundle above compiles in ~0.3 s, too close to the cost of hashing its
    generated source to show the ratio on a loaded machine."""

    def bundle() -> Bundle:
        step = rk4(VesselModel(fleet.load("voyager"), dof=6), 0.01)
        return Bundle("voyager6c", [step, step_jacobian(step)], params=fleet.load("voyager"))

    t0 = time.perf_counter()
    first = build(bundle(), cache_dir=tmp_path)
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    second = build(bundle(), cache_dir=tmp_path)
    t_second = time.perf_counter() - t0
    assert second.path == first.path
    assert t_second < 0.1 * t_first, f"cached build {t_second:.3f} s vs first {t_first:.3f} s"


def test_cache_dir_from_environment(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("GNC_CACHE_DIR", str(tmp_path / "env_cache"))
    lib = build(toy_bundle())
    assert lib.directory.parent == tmp_path / "env_cache"


def _build_in_child(cache_dir: str) -> tuple[str, str]:
    lib = build(toy_bundle(3.0), cache_dir=cache_dir)
    rt = runtime.load(lib.path)
    y = rt.tiny_f(x=np.array([0.1, 0.2, 0.3]))["y"]
    return lib.hash, json.dumps(y.tolist())


def test_concurrent_builds_of_the_same_bundle(tmp_path: Path) -> None:
    with ProcessPoolExecutor(max_workers=2, mp_context=get_context("spawn")) as pool:
        results = list(pool.map(_build_in_child, [str(tmp_path)] * 2))
    assert results[0] == results[1]
    np.testing.assert_allclose(json.loads(results[0][1]), 3.0 * np.sin([0.1, 0.2, 0.3]), rtol=1e-15)
    assert len([d for d in tmp_path.iterdir() if d.name.startswith("tiny-")]) == 1
    assert not list(tmp_path.glob(".tmp-*"))


@pytest.fixture
def lib_copy(tmp_path: Path):
    """A private copy of a built library directory (so it can be damaged)."""
    lib = build(toy_bundle(), cache_dir=tmp_path / "cache")
    dst = tmp_path / "copy"
    shutil.copytree(lib.directory, dst)
    return lib, dst


def test_refuses_truncated_library(lib_copy) -> None:
    lib, d = lib_copy
    data = (d / lib.path.name).read_bytes()
    (d / lib.path.name).write_bytes(data[: len(data) // 2])
    with pytest.raises(CodegenError, match="truncated, corrupt or foreign"):
        runtime.load(d / lib.path.name)
    runtime.load(lib.path)  # the intact original still loads


def test_refuses_foreign_library(lib_copy, tmp_path: Path) -> None:
    lib, d = lib_copy
    other = build(toy_bundle(5.0), cache_dir=tmp_path / "cache")
    assert other.hash != lib.hash
    shutil.copy(other.path, d / lib.path.name)  # same file name, other content
    with pytest.raises(CodegenError, match="does not match its manifest"):
        runtime.load(d)


def test_refuses_missing_or_corrupt(lib_copy) -> None:
    lib, d = lib_copy
    (d / "manifest.json").write_text("{not json", encoding="utf-8")
    with pytest.raises(CodegenError, match="corrupt manifest"):
        runtime.load(d)
    shutil.copy(lib.directory / "manifest.json", d / "manifest.json")
    (d / lib.path.name).unlink()
    with pytest.raises(CodegenError, match="missing"):
        runtime.load(d / "manifest.json")
    (d / "manifest.json").unlink()
    with pytest.raises(CodegenError, match="no manifest.json"):
        runtime.load(d)


def test_refuses_hash_and_shape_mismatch(lib_copy) -> None:
    lib, _ = lib_copy
    with pytest.raises(CodegenError, match="not the expected"):
        runtime.load(lib.path, expected_hash="0" * 64)
    runtime.load(
        lib.path, expected_hash=lib.hash[:16], expected_functions={"tiny_f": {"x": (3,), "y": 3}}
    )
    with pytest.raises(CodegenError, match=r"port x is \(3,\) in the library, expected \(6,\)"):
        runtime.load(lib.path, expected_functions={"tiny_f": {"x": (6,)}})
    with pytest.raises(CodegenError, match="no function voyager_rk4_step"):
        runtime.load(lib.path, expected_functions={"voyager_rk4_step": {}})
    with pytest.raises(CodegenError, match="no port nu_c"):
        runtime.load(lib.path, expected_functions={"tiny_f": {"nu_c": (2,)}})


def test_refuses_edited_manifest_and_other_architecture(lib_copy) -> None:
    _, d = lib_copy
    m = json.loads((d / "manifest.json").read_text(encoding="utf-8"))
    m["hash_inputs"]["target"] = "aarch64"  # edited without updating the hash
    (d / "manifest.json").write_text(json.dumps(m), encoding="utf-8")
    with pytest.raises(CodegenError, match="hash does not match"):
        runtime.load(d)
    m["arch"] = m["hash_inputs"]["arch"] = "riscv64"  # consistent manifest, other architecture
    m["hash"] = runtime.composite_hash(m["hash_inputs"])
    m.pop("signature")  # as if built and signed on another machine
    (d / "manifest.json").write_text(json.dumps(m), encoding="utf-8")
    with pytest.raises(
        CodegenError, match=rf"built for riscv64 .*this machine is {runtime.machine()}"
    ):
        runtime.load(d)


def test_closed_function_refuses_calls(lib_copy) -> None:
    lib, _ = lib_copy
    rt = runtime.load(lib.path)
    f = rt.tiny_f
    f(x=np.ones(3))
    rt.close()
    with pytest.raises(CodegenError, match="closed"):
        f(x=np.ones(3))


def test_missing_cross_compiler_fails_with_a_hint(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from gnc.codegen import builder as build_module

    build_module._compiler_version.cache_clear()
    monkeypatch.setenv("PATH", str(tmp_path))  # no compiler on PATH
    try:
        with pytest.raises(
            CodegenError, match="aarch64-linux-gnu-gcc.*not found.*ensure_cross_toolchain.sh"
        ):
            build(toy_bundle(), target="aarch64", cache_dir=tmp_path / "c")
    finally:
        build_module._compiler_version.cache_clear()


def test_driver_is_cached_by_its_source(tmp_path: Path) -> None:
    """A library directory from an older driver template (stale .c, stale executable) gets
    the current driver, never the stale one."""
    from gnc.codegen import bench_with_driver, build_driver, driver_source

    lib = build(toy_bundle(3.0), cache_dir=tmp_path)
    d = lib.directory
    prefix = lib.manifest["c_prefix"]
    stale = d / f"{prefix}_driver"  # the old, unversioned name: prints a foreign format
    stale.write_text("#!/bin/sh\necho ns_per_call 1\n")
    stale.chmod(0o755)
    (d / f"{prefix}_driver.c").write_text("/* an older template */\n")
    exe = build_driver(d)
    assert exe != stale and exe.is_file()
    assert (d / f"{prefix}_driver.c").read_text() == driver_source(lib.manifest)
    assert build_driver(d) == exe  # cached
    timing = bench_with_driver(d, "tiny_f", {"x": np.ones(3)}, n=1000)
    assert 0 < timing.best <= timing.mean * 1.5
