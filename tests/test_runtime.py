"""The runtime without CasADi: a subprocess with casadi blocked runs a 20 s open-loop simulation
through the compiled library; it equals the CasADi trajectory (`gnc.models.simulate`)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from gnc.codegen import Bundle, build
from gnc.models import VesselModel, fleet, rk4, simulate

DT = 0.01
DURATION = 20.0

CHILD = textwrap.dedent(
    """
    import sys
    sys.modules["casadi"] = None  # any 'import casadi' now raises ImportError
    import numpy as np
    from gnc.rt import runtime
    assert "casadi" not in [m for m in sys.modules if sys.modules[m] is not None]
    lib, out, name, n = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
    rt = runtime.load(lib)
    step = rt[name]
    nx = rt.functions[name].inputs["x"][0]
    tau = np.array(rt.manifest.extra["tau"])
    nu_c = np.array(rt.manifest.extra["nu_c"])
    x = np.array(rt.manifest.extra["x0"])
    xs = [x.copy()]
    for _ in range(n):
        x = step(x=x, tau=tau, nu_c=nu_c)["x_next"].copy()
        xs.append(x)
    np.save(out, np.array(xs))
    try:
        import casadi  # noqa: F401
    except ImportError:
        print("casadi blocked")
    """
)


@pytest.mark.parametrize(
    ("dof", "tau", "nu_c"),
    [(3, [2.0, 0.5, 0.3], [0.05, -0.02]), (6, [2.0, 0.5, 0.4, 0.1, 0.2, 0.3], [0.05, -0.02, 0.0])],
)
def test_open_loop_without_casadi_equals_casadi(
    tmp_path_factory: pytest.TempPathFactory, tmp_path: Path, dof: int, tau, nu_c
) -> None:
    model = VesselModel(fleet.load("voyager"), dof=dof)
    step = rk4(model, DT)
    x0 = np.zeros(model.nx)
    x0[model.nx // 2] = 0.2  # initial surge speed [m/s]
    meta = {"dt": DT, "extra": {"tau": tau, "nu_c": nu_c, "x0": x0.tolist()}}
    lib = build(
        Bundle(f"voyager{dof}_ol", [step], params=fleet.load("voyager"), meta=meta),
        cache_dir=tmp_path_factory.getbasetemp() / "codegen_cache",
    )
    n = round(DURATION / DT)
    out = tmp_path / "traj.npy"
    res = subprocess.run(
        [sys.executable, "-c", CHILD, str(lib.path), str(out), step.name(), str(n)],
        capture_output=True, text=True, check=False, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert "casadi blocked" in res.stdout
    got = np.load(out)
    want = simulate(model, tau=tau, duration=DURATION, dt=DT, x0=x0, nu_c=nu_c).x
    assert got.shape == want.shape == (n + 1, model.nx)
    assert np.ptp(want[:, 0]) > 1.0  # the vessel actually moved
    scale = np.max(np.abs(want), axis=0)
    np.testing.assert_array_less(
        np.max(np.abs(got - want), axis=0), 1e-10 * np.maximum(scale, 1e-3)
    )
