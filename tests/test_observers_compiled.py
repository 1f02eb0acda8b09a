"""Compiled observer Functions equal their CasADi Functions; the wrappers run on both."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.codegen import Bundle, build, casadi_runtime
from gnc.models import VesselModel, fleet
from gnc.observers import Ekf, bundle_functions, ekf_functions, load_ekf_noise, passive_observer
from gnc.observers.filters import PassiveObserver
from gnc.rt import runtime

P = fleet.load("voyager")
DT = 0.02


@pytest.fixture(scope="module")
def libs(tmp_path_factory):
    fs = ekf_functions(VesselModel(P, dof=3), dt=DT)
    fb = ekf_functions(VesselModel(P, dof=3), dt=DT, bias=True)
    funcs = fs.functions + fb.functions + [passive_observer(P, dt=DT)]
    bundle = Bundle("voyager_obs_test", funcs, params=P)
    lib = build(bundle, cache_dir=tmp_path_factory.getbasetemp() / "obs_cache")
    rt = runtime.load(lib.path)
    yield bundle, rt, casadi_runtime(bundle)
    rt.close()


def _random_inputs(f, rng):
    args = {}
    for i in range(f.n_in()):
        name, (r, c) = f.name_in(i), f.size_in(i)
        if name in ("P", "Q", "R"):
            A = rng.normal(size=(r, r))
            args[name] = A @ A.T + r * np.eye(r) if name != "R" else 1e-4 * (A @ A.T + np.eye(r))
        elif name == "gate":
            args[name] = rng.choice([np.inf, 1e-3, 50.0])
        elif name == "valid":
            args[name] = float(rng.integers(0, 2))
        else:
            args[name] = rng.normal(0, 0.3, r * c).reshape(r) if c == 1 else rng.normal(size=(r, c))
    return args


def test_compiled_equals_casadi_on_random_inputs(libs):
    bundle, rt, _ = libs
    rng = np.random.default_rng(0)
    for f in bundle.functions:
        for _ in range(20):
            args = _random_inputs(f, rng)
            want = f.call(args)
            got = rt[f.name()](**args)
            for k, v in want.items():
                w = np.array(v)
                g = np.asarray(got[k]).reshape(w.shape)
                np.testing.assert_allclose(g, w, rtol=1e-11, atol=1e-12, err_msg=f"{f.name()}:{k}")


def _run_ekf(rt, n=200):
    noise = load_ekf_noise(P, dof=3, dt=DT)
    ekf = Ekf(
        rt,
        prefix="voyager_3dof",
        dt=DT,
        x0=np.zeros(6),
        P0=np.eye(6) * 1e-2,
        Q=noise.Q,
        R_pose=noise.R_pose,
        R_imu=noise.R_imu,
        R_velocity=noise.R_velocity,
    )
    rng = np.random.default_rng(1)
    for k in range(n):
        ekf.predict([0.3, 0.1, 0.01])
        ekf.update_pose(rng.normal(0, 0.002, 3) + np.array([0.001 * k, 0, 0]))
        if k % 5 == 0:
            ekf.update_imu(rng.normal(0, 0.01, 3), [0.3, 0.1, 0.01])
            ekf.update_velocity(rng.normal(0, 0.01, 3))
    return ekf


def test_ekf_wrapper_same_on_compiled_and_casadi_runtime(libs):
    _, rt, crt = libs
    a, b = _run_ekf(rt), _run_ekf(crt)
    np.testing.assert_allclose(a.x_hat, b.x_hat, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.P, b.P, rtol=1e-9, atol=1e-15)


def test_passive_wrapper_same_on_compiled_and_casadi_runtime(libs):
    _, rt, crt = libs
    outs = []
    for r in (rt, crt):
        po = PassiveObserver(r, prefix="voyager_3dof")
        for k in range(200):
            o = po.step([0.01 * np.sin(0.1 * k), 0.0, 0.02], [0.2, 0.0, 0.0])
        outs.append((po.state, o))
    np.testing.assert_allclose(outs[0][0], outs[1][0], rtol=1e-9, atol=1e-14)


def test_bundle_functions_names():
    names = [f.name() for f in bundle_functions(P, dt=DT, updates=("pose", "imu"))]
    assert names == [
        "voyager_3dof_ekf_predict",
        "voyager_3dof_ekf_update_pose",
        "voyager_3dof_ekf_update_imu",
        "voyager_3dof_ekf_update_pose_recover",
        "voyager_3dof_passive_observer",
    ]
