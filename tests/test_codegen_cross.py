"""The aarch64 (Raspberry Pi 4/5) build, run here under qemu-aarch64 through the generated C test
driver, equals the native build to 1e-12 relative. These tests FAIL (never skip) when the cross
toolchain or qemu is missing: run scripts/ensure_cross_toolchain.sh."""

from __future__ import annotations

import numpy as np
import pytest
from test_codegen import assert_rel_close, random_inputs, toy_functions, vessel_functions

from gnc.codegen import Bundle, build, evaluate_with_driver
from gnc.errors import CodegenError
from gnc.models import fleet
from gnc.rt import runtime

pytestmark = pytest.mark.cross

N_SAMPLES = 1000


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory):
    return tmp_path_factory.getbasetemp() / "codegen_cache"


def bundles() -> dict[str, Bundle]:
    p = fleet.load("voyager")
    return {
        "v3": Bundle("voyager3", vessel_functions(3), params=p, meta={"dt": 0.01, "dof": 3}),
        "v6": Bundle("voyager6", vessel_functions(6), params=p, meta={"dt": 0.01, "dof": 6}),
        "toy": Bundle("toy", toy_functions()),
    }


@pytest.mark.parametrize("key", ["v3", "v6", "toy"])
def test_aarch64_under_qemu_equals_native(cache, key: str) -> None:
    bundle = bundles()[key]
    native = build(bundle, target="native", cache_dir=cache)
    arm = build(bundle, target="aarch64", cache_dir=cache)
    assert arm.hash != native.hash and arm.manifest["arch"] == "aarch64"
    assert arm.manifest["flags"] == [
        "-O3", "-mcpu=cortex-a72", "-fno-semantic-interposition", "-fno-math-errno", "-fPIC",
        "-shared",
    ]  # fmt: skip
    rng = np.random.default_rng(5)
    inputs = {f.name(): random_inputs(f, N_SAMPLES, rng) for f in bundle.functions}
    got_arm = evaluate_with_driver(arm.directory, inputs)  # qemu-aarch64
    got_nat = evaluate_with_driver(native.directory, inputs)  # the same driver, native
    rt = runtime.load(native.path)
    for f in bundle.functions:
        for port in f.name_out():
            assert_rel_close(
                got_arm[f.name()][port], got_nat[f.name()][port], 1e-12, f"{f.name()}.{port}"
            )
        # the native driver agrees exactly with the Python runtime on the same library
        fn = rt[f.name()]
        for i in (0, N_SAMPLES - 1):
            out = fn(**{k: v[i] for k, v in inputs[f.name()].items()})
            for port in f.name_out():
                np.testing.assert_array_equal(out[port], got_nat[f.name()][port][i])


def test_runtime_refuses_aarch64_library_here(cache) -> None:
    arm = build(bundles()["toy"], target="aarch64", cache_dir=cache)
    if runtime.machine() == "aarch64":  # pragma: no cover - on the Pi itself it must load
        runtime.load(arm.path)
        return
    with pytest.raises(CodegenError, match=r"built for aarch64 \(ELF aarch64"):
        runtime.load(arm.path)


def test_cli_aarch64_export_and_note_example_under_qemu(tmp_path, cache, capsys) -> None:
    import re
    import subprocess

    from gnc.cli import main
    from gnc.codegen.driver import QEMU_LD_PREFIX

    out = tmp_path / "pi"
    args = ["codegen", "--vessel", "voyager", "--target", "aarch64", "--out", str(out)]
    assert main([*args, "--contents", "model", "--cache-dir", str(cache)]) == 0
    assert "for aarch64 (aarch64)" in capsys.readouterr().out
    note = (out / "README.md").read_text(encoding="utf-8")
    (out / "main.c").write_text(re.search(r"```c\n(.*?)```", note, re.S).group(1), encoding="utf-8")
    cc = ["aarch64-linux-gnu-gcc", "-O2", "main.c", "-I.", "-L.", "-lgnc_voyager_3dof"]
    subprocess.run([*cc, "-Wl,-rpath,$ORIGIN", "-lm", "-o", "main"], cwd=out, check=True)
    env = {"QEMU_LD_PREFIX": QEMU_LD_PREFIX, "PATH": "/usr/bin:/bin"}
    assert subprocess.run(["qemu-aarch64", str(out / "main")], env=env, check=False).returncode == 0
