"""`gnc.rt.stepping`: a run stepped through C pointers into the caller's rows, with state fed
back in alternating buffers, gives the numbers of writing the buffers and calling
``evaluate`` by hand (bit for bit on the compiled library; the CasADi runtime's copy stepper
as CasADi computes them), and refuses what would let C write outside an array."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from gnc.codegen import Bundle, build, casadi_runtime
from gnc.errors import ArgumentError, CodegenError, DimensionError
from gnc.rt import runtime
from gnc.rt.stepping import CopyStepper, PointerStepper, stepper

N = 7  # steps: odd, so the last state lies in the odd buffer


def _toy() -> ca.Function:
    """A nonlinear state update with a per-step input, a constant and a logged row."""
    x, u, c = ca.SX.sym("x", 3), ca.SX.sym("u", 2), ca.SX.sym("c")
    x_next = ca.vertcat(x[0] + 0.1 * ca.sin(x[1]) + u[0], x[1] * c - u[1], x[2] + x[0] * x[1])
    y = ca.vertcat(x_next, ca.cos(x[0]) * u[1])
    return ca.Function("toy_step", [x, u, c], [x_next, y, ca.sum1(x)],
                       ["x", "u", "c"], ["x_next", "y", "z"])  # fmt: skip


@pytest.fixture(scope="module")
def toy(tmp_path_factory: pytest.TempPathFactory):
    f = _toy()
    lib = build(Bundle("toy_stepping", [f]), cache_dir=tmp_path_factory.mktemp("stepping"))
    rt = runtime.load(lib.path)
    yield f, rt
    rt.close()


def _by_hand(fn, u_rows: np.ndarray, x0: np.ndarray, c: float) -> tuple[np.ndarray, np.ndarray]:
    """The reference: write the function's own buffers, evaluate, copy the outputs out."""
    ins, out = fn.inputs, fn.outputs
    ins["x"][:], ins["c"][:] = x0, c
    ys = np.empty((N, 4))
    for n in range(N):
        ins["u"][:] = u_rows[n]
        fn.evaluate()
        ys[n] = out["y"]
        ins["x"][:] = out["x_next"]
    return ys, ins["x"].copy()


def _stepped(fn, u_rows: np.ndarray, x0: np.ndarray, c: float):
    ys = np.full((N, 4), np.nan)
    with stepper(fn, rows={"u": u_rows, "y": ys}, feedback={"x_next": "x"}) as st:
        st.current_at("x", 0)[:] = x0
        st.inputs["c"][:] = c
        for n in range(N):
            st.step(n)
        x_last = st.current_at("x", N).copy()
        z = st.outputs["z"].copy()
    return st, ys, x_last, z


def test_pointer_stepper_equals_the_buffers_by_hand_bit_for_bit(toy) -> None:
    _f, rt = toy
    fn = rt["toy_step"]
    rng = np.random.default_rng(3)
    u_rows, x0 = rng.uniform(-0.5, 0.5, (N, 2)), np.array([0.3, -0.2, 0.1])
    st, ys, x_last, z = _stepped(fn, u_rows, x0, 0.9)
    assert isinstance(st, PointerStepper)
    own = {k: v.copy() for k, v in fn.inputs.items()}
    assert all(not v.any() for v in own.values())  # the function's own buffers untouched
    want_y, want_x = _by_hand(fn, u_rows, x0, 0.9)
    assert ys.tobytes() == want_y.tobytes()
    assert x_last.tobytes() == want_x.tobytes()
    # the last step's unbound output: sum of the state step N - 1 read
    assert z[0] == pytest.approx(float(np.sum(want_y[N - 2, :3])), rel=1e-15)
    # an independent reference: CasADi's own evaluation of the function
    x = x0.copy()
    for n in range(N):
        xn, y, _ = (np.asarray(v).ravel() for v in _f(x, u_rows[n], 0.9))
        np.testing.assert_allclose(ys[n], y, rtol=1e-14, atol=1e-15)
        x = xn
    np.testing.assert_allclose(x_last, x, rtol=1e-14, atol=1e-15)


def test_copy_stepper_on_the_casadi_runtime_gives_the_same_run(toy) -> None:
    f, rt = toy
    rng = np.random.default_rng(4)
    u_rows, x0 = rng.uniform(-0.5, 0.5, (N, 2)), np.array([-0.1, 0.4, 0.0])
    st_c, ys_c, x_c, _ = _stepped(casadi_runtime([f])["toy_step"], u_rows, x0, 1.1)
    st_p, ys_p, x_p, _ = _stepped(rt["toy_step"], u_rows, x0, 1.1)
    assert isinstance(st_c, CopyStepper) and isinstance(st_p, PointerStepper)
    np.testing.assert_allclose(ys_c, ys_p, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(x_c, x_p, rtol=1e-14, atol=1e-15)


def test_stepper_refuses_rows_c_could_overrun(toy) -> None:
    _f, rt = toy
    fn = rt["toy_step"]
    u, y = np.zeros((N, 2)), np.zeros((N, 4))
    with pytest.raises(DimensionError, match=r"rows\['u'\] must be \(n, 2\)"):
        stepper(fn, rows={"u": np.zeros((N, 3))})
    with pytest.raises(ArgumentError, match="C-contiguous"):
        stepper(fn, rows={"u": np.zeros((N, 4))[:, ::2]})
    with pytest.raises(ArgumentError, match="float64"):
        stepper(fn, rows={"u": np.zeros((N, 2), dtype=np.float32)})
    with pytest.raises(ArgumentError, match="writeable"):
        ro = y.copy()
        ro.setflags(write=False)
        stepper(fn, rows={"y": ro})
    with pytest.raises(ArgumentError, match="has no port 'w'"):
        stepper(fn, rows={"w": u})
    with pytest.raises(DimensionError, match="sizes differ"):
        stepper(fn, feedback={"y": "x"})
    with pytest.raises(ArgumentError, match="both fed back and bound"):
        stepper(fn, rows={"x": np.zeros((N, 3))}, feedback={"x_next": "x"})
    st = stepper(fn, rows={"u": u, "y": y}, feedback={"x_next": "x"})
    assert st.n_steps == N
    with pytest.raises(ArgumentError, match="outside the bound rows"):
        st.step(N)
    with pytest.raises(ArgumentError, match="outside the bound rows"):
        st.step(-1)
    with pytest.raises(ArgumentError, match="not a fed-back input"):
        st.current_at("u", 0)
    st.step(0)
    st.close()
    with pytest.raises(CodegenError, match="closed"):
        st.step(1)


def test_closing_the_runtime_closes_its_steppers(toy, tmp_path_factory) -> None:
    f, _rt = toy
    lib = build(Bundle("toy_stepping", [f]), cache_dir=tmp_path_factory.mktemp("stepping2"))
    rt = runtime.load(lib.path)
    st = stepper(rt["toy_step"], rows={"u": np.zeros((N, 2))}, feedback={"x_next": "x"})
    st.step(0)
    rt.close()
    with pytest.raises(CodegenError, match="closed"):
        st.step(1)
