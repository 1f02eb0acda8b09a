"""One runtime interface: the compiled library (`gnc.rt.runtime`), the CasADi reference
(`gnc.codegen.casadi_runtime`) and the one stateful wrapper (`gnc.rt.stateful.Stateful`) give
the same names, output shapes (a port's shape; a 1x1 port is ``(1,)``) and values."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from gnc.bundles import vessel_bundle
from gnc.codegen import casadi_runtime
from gnc.models import fleet
from gnc.rt import runtime
from gnc.rt.stateful import Stateful


@pytest.fixture(scope="module")
def pair(voyager_library):
    """The compiled Voyager vessel bundle and the CasADi runtime of the same bundle."""
    bundle = vessel_bundle(fleet.load("voyager"), plant_dt=0.01, control_dt=0.02)
    return bundle, runtime.load(voyager_library), casadi_runtime(bundle)


def _inputs(info, rng) -> dict[str, np.ndarray]:
    return {name: rng.uniform(-0.5, 0.5, size=shape) for name, shape in info.inputs.items()}


def test_every_function_of_the_bundle_agrees(pair) -> None:
    bundle, rt, crt = pair
    assert list(rt) == list(crt) == list(bundle.function_names)
    assert dict(rt.functions) == dict(crt.functions)  # names and port shapes
    assert rt.manifest == crt.manifest == bundle.manifest
    rng = np.random.default_rng(17)
    n_scalar = 0
    for name in rt:
        info = rt.functions[name]
        f = bundle[name]
        for i, port in enumerate(f.name_out()):  # the shape rule, from CasADi's own sparsity
            r, c = f.size_out(i)
            assert info.outputs[port] == ((r,) if c == 1 else (r, c)), (name, port)
            n_scalar += (r, c) == (1, 1)
        for _ in range(2):
            ins = _inputs(info, rng)
            got = {k: v.copy() for k, v in rt[name](**ins).items()}
            ref = {k: v.copy() for k, v in crt[name].call(*ins.values()).items()}
            assert list(got) == list(ref) == list(info.outputs), name
            for k in got:
                assert got[k].shape == ref[k].shape == info.outputs[k], (name, k)
                np.testing.assert_allclose(
                    got[k], ref[k], rtol=1e-9, atol=1e-9, equal_nan=True, err_msg=f"{name}.{k}"
                )
    assert n_scalar > 10  # scalar ports (nis, accepted, e_y, ...) were covered: shape (1,)


@pytest.mark.parametrize("backend", ["compiled", "casadi", "function"])
def test_stateful_wrapper_gives_one_shape_rule(pair, backend: str) -> None:
    """The ILOS guidance (scalar state and outputs) through each backend: the same state
    sequence and outputs, scalars as shape (1,)."""
    bundle, rt, crt = pair
    name = "voyager_3dof_los"
    fn = {"compiled": rt[name], "casadi": crt[name], "function": bundle[name]}[backend]
    info = rt.functions[name]
    y0 = np.zeros(info.inputs["y_int"])  # [integral, last r_d] (gnc.control.los)
    los = Stateful(fn, "y_int", y0)
    ref = Stateful(rt[name], "y_int", y0)
    rng = np.random.default_rng(5)
    for _ in range(5):
        ins = {k: v for k, v in _inputs(info, rng).items() if k != "y_int"}
        ins["U_d"] = np.array([0.3])
        out, want = los.call(**ins), ref.call(**ins)
        assert set(out) == set(want) == set(info.outputs) - {"y_int_next"}
        for k in out:
            assert out[k].shape == info.outputs[k]
            np.testing.assert_allclose(out[k], want[k], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(los.state, ref.state, rtol=1e-12, atol=1e-12)
    assert out["e_y"].shape == (1,) and los.state.shape == info.inputs["y_int"]


def test_a_bare_function_and_its_runtime_entry_answer_alike() -> None:
    x = ca.SX.sym("x", 2)
    s = ca.SX.sym("s")
    f = ca.Function("toy_if", [s, x], [s + ca.sum1(x), ca.dot(x, x), x @ x.T],
                    ["s", "x"], ["s_next", "q", "xx"])  # fmt: skip
    a, b = Stateful(f, "s", [0.0]), Stateful(casadi_runtime([f])["toy_if"], "s", [0.0])
    ra, rb = a.call(x=[1.0, 2.0]), b.call(x=[1.0, 2.0])
    assert ra["q"].shape == rb["q"].shape == (1,) and ra["xx"].shape == (2, 2)
    assert a.state.tolist() == b.state.tolist() == [3.0]
    assert ra["q"].tolist() == [5.0] and ra["xx"].tolist() == [[1.0, 2.0], [2.0, 4.0]]
