"""The control bundle: names and ports, and compiled C equal to the CasADi Functions."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.codegen import Bundle, build
from gnc.control import DpPid, RefFilter, bundle_functions
from gnc.design import default_gains
from gnc.errors import ArgumentError
from gnc.models import fleet
from gnc.rt import runtime

PORTS = {
    "ref_filter": (["x_d", "eta_r"], ["x_d_next", "eta_d", "eta_d_dot", "eta_d_ddot"]),
    "dp_pid": (
        ["z", "eta", "nu", "eta_d", "eta_d_dot", "eta_d_ddot", "tau_ach"],
        ["z_next", "tau_cmd"],
    ),
    "pi_rff": (["z", "nu", "nu_d", "nu_d_dot", "tau_ach"], ["z_next", "tau_cmd"]),
    "los": (
        ["y_int", "eta", "wp_from", "wp_to", "U_d"],
        ["y_int_next", "psi_d", "nu_d", "e_y", "s"],
    ),
    "mux": (["m", "mode", "tau_dp", "tau_vel", "tau_manual"], ["m_next", "tau"]),
}


@pytest.mark.parametrize("name", fleet.names())
def test_bundle_names_and_ports(name):
    fns = bundle_functions(fleet.load(name))
    assert [f.name() for f in fns] == [f"{name}_3dof_{role}" for role in PORTS]
    for f, (ins, outs) in zip(fns, PORTS.values(), strict=True):
        assert f.name_in() == ins and f.name_out() == outs
        assert not f.has_free()


def test_bundle_rejects_mismatched_gains():
    p = fleet.load("voyager")
    with pytest.raises(ArgumentError, match="not 'saucer'"):
        bundle_functions(fleet.load("saucer"), gains=default_gains(p))
    with pytest.raises(ArgumentError, match="does not match"):
        bundle_functions(p, gains=default_gains(p, controller_rate_hz=20.0), dt=0.02)


def _random_inputs(f, rng):
    args = {}
    for i, n in enumerate(f.name_in()):
        v = rng.normal(size=f.size1_in(i))
        if n == "mode":
            v = np.array([float(rng.integers(0, 3))])
        if n == "m":
            v[0] = float(rng.integers(0, 3))
        args[n] = v
    return args


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    p = fleet.load("voyager")
    fns = bundle_functions(p)
    lib = build(Bundle("voyager_control", fns, params=p), cache_dir=tmp_path_factory.mktemp("c"))
    return fns, runtime.load(lib.path)


def test_compiled_equals_casadi(compiled):
    fns, rt = compiled
    rng = np.random.default_rng(7)
    for f in fns:
        for _ in range(20):
            args = _random_inputs(f, rng)
            want = f(**args)
            got = rt[f.name()](**args)
            for k in f.name_out():
                np.testing.assert_allclose(
                    np.ravel(got[k]), np.ravel(np.array(want[k])), rtol=1e-12, atol=1e-12
                )


def test_wrappers_run_on_compiled(compiled):
    """The same wrapper objects drive the compiled library and give the same trajectory."""
    fns, rt = compiled
    rf_ca, pid_ca = fns[0], fns[1]
    rf_c = rt["voyager_3dof_ref_filter"]
    pid_c = rt["voyager_3dof_dp_pid"]
    a, b = RefFilter(rf_ca, [0, 0, 0]), RefFilter(rf_c, [0, 0, 0])
    pa, pb = DpPid(pid_ca), DpPid(pid_c)
    eta, nu = np.array([0.1, -0.2, 0.3]), np.array([0.01, 0.0, -0.02])
    for _ in range(50):
        ra, rb = a.step([3.0, 0.0, 1.0]), b.step([3.0, 0.0, 1.0])
        ta = pa.step(eta, nu, ra["eta_d"], ra["eta_d_dot"], ra["eta_d_ddot"])
        tb = pb.step(eta, nu, rb["eta_d"], rb["eta_d_dot"], rb["eta_d_ddot"])
        np.testing.assert_allclose(tb, ta, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(b.state, a.state, rtol=1e-12, atol=1e-13)
