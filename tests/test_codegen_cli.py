"""``gnc codegen`` exports a loadable library with header, manifest and a linking note whose C
example compiles and runs against the library."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np

from gnc.cli import main
from gnc.models import VesselModel, fleet, rk4
from gnc.rt import runtime


def test_codegen_cli_exports_library(tmp_path: Path, capsys) -> None:
    out = tmp_path / "export"
    args = ["codegen", "--vessel", "voyager", "--target", "native", "--out", str(out)]
    args += [
        "--contents",
        "model",
        "--dof",
        "3",
        "--dt",
        "0.02",
        "--cache-dir",
        str(tmp_path / "c"),
    ]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "built libgnc_voyager_3dof.so for native" in printed
    assert "voyager_3dof_rk4_step(x(6,), tau(3,), nu_c(2,)) -> x_next(6,)" in printed
    for name in ("libgnc_voyager_3dof.so", "gnc_voyager_3dof.h", "manifest.json", "README.md"):
        assert (out / name).is_file(), name
    rt = runtime.load(out, expected_functions={"voyager_3dof_rk4_step_jac": {"F": (6, 6)}})
    m = rt.manifest
    assert m.dt == 0.02 and m.dof == 3 and m.vessel == "voyager" and m.state_names[0] == "x"
    step = rk4(VesselModel(fleet.load("voyager"), dof=3), 0.02)
    x, tau, nu_c = np.array([0.0, 0.0, 0.1, 0.3, 0.0, 0.05]), np.array([1.0, 0.2, 0.1]), np.zeros(2)
    np.testing.assert_allclose(
        rt.voyager_3dof_rk4_step(x=x, tau=tau, nu_c=nu_c)["x_next"],
        np.array(step(x, tau, nu_c)).ravel(),
        rtol=1e-13,
    )
    # the note's C example compiles against the exported library and runs (status 0)
    note = (out / "README.md").read_text(encoding="utf-8")
    code = re.search(r"```c\n(.*?)```", note, re.S).group(1)
    (out / "main.c").write_text(code, encoding="utf-8")
    cmd = ["gcc", "-O2", "main.c", "-I.", "-L.", "-lgnc_voyager_3dof", "-Wl,-rpath,$ORIGIN", "-lm"]
    subprocess.run([*cmd, "-o", "main"], cwd=out, check=True, capture_output=True)
    assert subprocess.run([str(out / "main")], check=False).returncode == 0
    assert "CMakeLists.txt" in note and 'extern "C"' in note
