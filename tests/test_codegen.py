"""Code generation: compiled functions equal the CasADi Functions; bundle validation; batching."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from gnc.codegen import Bundle, batched, build, casadi_runtime
from gnc.errors import ArgumentError, CodegenError, DimensionError
from gnc.models import VesselModel, dynamics_jacobian, fleet, rk4, step_jacobian
from gnc.rt import runtime
from gnc.rt.manifest import Manifest

N_SAMPLES = 1000
RTOL = 1e-12


def vessel_functions(dof: int) -> list[ca.Function]:
    model = VesselModel(fleet.load("voyager"), dof=dof)
    step = rk4(model, 0.01)
    return [step, step_jacobian(step), dynamics_jacobian(model), model.dynamics]


def toy_functions() -> list[ca.Function]:
    """A matrix output, a sparse output, a matrix input, a sparse input and a qrqp QP."""
    x = ca.SX.sym("x", 3)
    A = ca.SX.sym("A", 2, 3)
    S = ca.SX.sym("S", ca.Sparsity.lower(3))
    toy = ca.Function(
        "toy_mix",
        [x, A, S],
        [
            A @ x,
            ca.sparsify(ca.diag(x * x)) + ca.DM(ca.Sparsity.diag(3), 0),
            ca.mtimes(S, x),
            A.T @ A + S,
        ],
        ["x", "A", "S"],
        ["Ax", "Dsq", "Sx", "AtA_S"],
    )
    # sparse (diagonal) output with structural zeros: a plain dense build would not test it
    assert not toy.sparsity_out(1).is_dense() and not toy.sparsity_in(2).is_dense()
    g = ca.MX.sym("g", 2)
    solver = ca.conic(
        "qp", "qrqp", {"h": ca.Sparsity.dense(2, 2), "a": ca.Sparsity.dense(1, 2)},
        {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False},
    )  # fmt: skip
    sol = solver(
        h=ca.DM([[2.0, 0.5], [0.5, 1.0]]),
        g=g,
        a=ca.DM([[1.0, 1.0]]),
        lba=-1.0,
        uba=1.0,
        lbx=-0.8,
        ubx=0.8,
    )
    qp = ca.Function("toy_qp", [g], [sol["x"], sol["cost"]], ["g"], ["u", "cost"])
    return [toy, qp]


def random_inputs(f: ca.Function, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """``{port: (n, *shape)}`` uniform in [-1, 1] (angles stay far from pitch = 90 deg)."""
    out = {}
    for i, name in enumerate(f.name_in()):
        r, c = f.size_in(i)
        shape = (r,) if c == 1 else (r, c)
        out[name] = rng.uniform(-1.0, 1.0, size=(n, *shape))
    return out


def casadi_reference(f: ca.Function, inputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Evaluate ``f`` with CasADi directly (densified DM outputs), one sample at a time."""
    n = next(iter(inputs.values())).shape[0]
    res: dict[str, list[np.ndarray]] = {name: [] for name in f.name_out()}
    for k in range(n):
        args = []
        for i, name in enumerate(f.name_in()):
            v = inputs[name][k]
            dm = ca.DM(v if v.ndim == 2 else v[:, None])
            args.append(ca.project(dm, f.sparsity_in(i)))
        for name, dm in zip(f.name_out(), f.call(args), strict=True):
            res[name].append(np.array(ca.densify(dm)).reshape(f.size_out(name)))
    return {
        k: np.squeeze(np.array(v), axis=-1) if v[0].shape[1] == 1 else np.array(v)
        for k, v in res.items()
    }


def assert_rel_close(got: np.ndarray, want: np.ndarray, tol: float, what: str) -> None:
    scale = np.maximum(np.max(np.abs(want.reshape(want.shape[0], -1)), axis=1), 1e-300)
    err = np.max(np.abs((got - want).reshape(want.shape[0], -1)), axis=1) / scale
    assert np.all(err <= tol), f"{what}: max relative error {err.max():.3e} > {tol}"


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory):
    return tmp_path_factory.getbasetemp() / "codegen_cache"


@pytest.fixture(scope="module")
def built(cache):
    bundles = {
        "v3": Bundle(
            "voyager3",
            vessel_functions(3),
            params=fleet.load("voyager"),
            meta={"dt": 0.01, "dof": 3},
        ),
        "v6": Bundle(
            "voyager6",
            vessel_functions(6),
            params=fleet.load("voyager"),
            meta={"dt": 0.01, "dof": 6},
        ),
        "toy": Bundle("toy", toy_functions()),
    }
    return {k: (b, build(b, cache_dir=cache)) for k, b in bundles.items()}


@pytest.mark.parametrize("key", ["v3", "v6", "toy"])
def test_parity_every_function(built, key: str) -> None:
    bundle, lib = built[key]
    rt = runtime.load(lib.path, expected_hash=lib.hash)
    rng = np.random.default_rng(7)
    for f in bundle.functions:
        inputs = random_inputs(f, N_SAMPLES, rng)
        want = casadi_reference(f, inputs)
        fn = rt[f.name()]
        got = {k: np.empty_like(v) for k, v in want.items()}
        for i in range(N_SAMPLES):
            out = fn(**{k: v[i] for k, v in inputs.items()})
            for k in got:
                got[k][i] = out[k]
        for k in want:
            assert_rel_close(got[k], want[k], RTOL, f"{f.name()}.{k}")


def test_casadi_runtime_matches_compiled(built) -> None:
    bundle, lib = built["toy"]
    rt, crt = runtime.load(lib.path), casadi_runtime(bundle)
    assert dict(rt.functions) == dict(crt.functions)
    assert rt.manifest == crt.manifest == Manifest()
    rng = np.random.default_rng(3)
    for name in bundle.function_names:
        inputs = {k: v[0] for k, v in random_inputs(bundle[name], 1, rng).items()}
        a, b = rt[name](**inputs), getattr(crt, name)(**inputs)
        assert set(a) == set(b)
        for k in a:
            assert a[k].shape == b[k].shape and a[k].flags.c_contiguous
            np.testing.assert_allclose(a[k], b[k], rtol=1e-12, atol=1e-14)


def test_outputs_are_reused_row_major_buffers(built) -> None:
    _, lib = built["toy"]
    f = runtime.load(lib.path).toy_mix
    A = np.arange(6.0).reshape(2, 3)
    S = np.tril(np.ones((3, 3)))
    out1 = f(x=np.array([1.0, 2.0, 3.0]), A=A, S=S)
    ata = out1["AtA_S"]
    np.testing.assert_array_equal(ata, A.T @ A + S)  # independent oracle: NumPy
    np.testing.assert_array_equal(out1["Dsq"], np.diag([1.0, 4.0, 9.0]))
    out2 = f(x=[0.0, 0.0, 1.0], A=np.zeros((2, 3)), S=np.zeros((3, 3)))
    assert out2["AtA_S"] is ata and not ata.any()  # same buffer, overwritten
    np.testing.assert_array_equal(out2["Dsq"], np.diag([0.0, 0.0, 1.0]))
    # entries outside a sparse input's pattern are ignored (lower-triangular S)
    out3 = f(x=[1.0, 1.0, 1.0], A=np.zeros((2, 3)), S=np.triu(np.ones((3, 3))))
    np.testing.assert_array_equal(out3["Sx"], [1.0, 1.0, 1.0])


def test_qp_solution_is_correct(built) -> None:
    """The compiled qrqp QP against the KKT conditions of its closed-form solution."""
    _, lib = built["toy"]
    qp = runtime.load(lib.path)["toy_qp"]
    assert lib.manifest["functions"][1]["work"]["sz_w"] > 0  # solver work vector
    H = np.array([[2.0, 0.5], [0.5, 1.0]])
    g = np.array([0.3, -0.2])
    u = qp(g=g)["u"].copy()
    np.testing.assert_allclose(
        u, np.linalg.solve(H, -g), atol=1e-9
    )  # interior: unconstrained optimum


def test_input_errors_name_port_and_shapes(built) -> None:
    _, lib = built["v3"]
    rt = runtime.load(lib.path)
    step = rt.voyager_3dof_rk4_step
    x, tau, nu_c = np.zeros(6), np.zeros(3), np.zeros(2)
    with pytest.raises(DimensionError, match=r"input x must be \(6,\), got \(12,\)"):
        step(x=np.zeros(12), tau=tau, nu_c=nu_c)
    with pytest.raises(ArgumentError, match="missing input.*nu_c"):
        step(x=x, tau=tau)
    with pytest.raises(ArgumentError, match="unknown input.*tua.*did you mean tau"):
        step(x=x, tua=tau, nu_c=nu_c)
    with pytest.raises(ArgumentError, match="no function 'voyager_3dof_rk4'.*did you mean"):
        rt["voyager_3dof_rk4"]
    with pytest.raises(AttributeError):
        _ = rt.not_a_function
    out = step(x=x[:, None], tau=list(tau), nu_c=nu_c)  # (n, 1) and lists are accepted
    assert out["x_next"].shape == (6,)
    assert step.call(x, tau, nu_c)["x_next"] is out["x_next"]


def test_batched_map_parity(cache) -> None:
    step = vessel_functions(3)[0]
    n = 8
    fmap = batched(step, n)
    assert fmap.name() == "voyager_3dof_rk4_step_map8" and fmap.name_in() == step.name_in()
    lib = build(Bundle("voyager3_batch", [step, fmap]), cache_dir=cache)
    rt = runtime.load(lib.path)
    assert rt.functions["voyager_3dof_rk4_step_map8"].inputs["x"] == (6, n)
    rng = np.random.default_rng(11)
    X, T, C = rng.uniform(-1, 1, (6, n)), rng.uniform(-1, 1, (3, n)), rng.uniform(-1, 1, (2, n))
    got = rt["voyager_3dof_rk4_step_map8"](x=X, tau=T, nu_c=C)["x_next"].copy()
    for k in range(n):  # oracle: the un-batched CasADi Function, column by column
        want = np.array(step(X[:, k], T[:, k], C[:, k])).ravel()
        np.testing.assert_allclose(got[:, k], want, rtol=1e-13, atol=1e-15)


def test_bundle_validation() -> None:
    f = vessel_functions(3)[0]
    with pytest.raises(ArgumentError, match="duplicate function name 'voyager_3dof_rk4_step'"):
        Bundle("b", [f, f])
    x = ca.SX.sym("x")
    with pytest.raises(ArgumentError, match="port name must be an ASCII identifier"):
        Bundle("b", [ca.Function("g", [x], [x], ["\u03c8"], ["y"])])  # psi, non-ASCII
    with pytest.raises(ArgumentError, match="Bundle name must be an ASCII identifier"):
        Bundle("b\u00e9", [f])
    with pytest.raises(ArgumentError, match="Bundle name must be an ASCII identifier"):
        Bundle("my bundle", [f])
    with pytest.raises(ArgumentError, match="port name"):
        Bundle("b", [ca.Function("g", [x], [x], ["x-1"], ["y"])])
    with pytest.raises(ArgumentError, match="JSON-serialisable"):
        Bundle("b", [f], meta={"gain": np.float64(1.0), "bad": object()})
    with pytest.raises(ArgumentError, match="at least one function"):
        Bundle("b", [])
    b = Bundle("b", [f], meta={"dt": 0.01})
    with pytest.raises(AttributeError):
        b.name = "c"  # type: ignore[misc]
    with pytest.raises(ArgumentError, match="no function"):
        b["nope"]


def test_manifest_describes_ports_and_build(built) -> None:
    _, lib = built["toy"]
    m = lib.manifest
    assert m["target"] == "native" and m["arch"] == runtime.machine()
    assert m["hash"] == lib.hash and lib.directory.name.endswith(lib.hash[:16])
    assert m["library_sha256"] == runtime.file_sha256(lib.path)
    assert m["versions"]["casadi"] == ca.__version__ and m["casadi_int_size"] == 8
    toy = m["functions"][0]
    assert [p["name"] for p in toy["inputs"]] == ["x", "A", "S"]
    dsq = next(p for p in toy["outputs"] if p["name"] == "Dsq")
    assert (
        dsq["dense"] is False
        and dsq["nnz"] == 3
        and dsq["colind"] == [0, 1, 2, 3]
        and dsq["row"] == [0, 1, 2]
    )
    assert {"checkout", "release", "incref", "decref", "work"} <= set(toy["symbols"])
    assert lib.header.is_file() and lib.source.is_file()
    with pytest.raises(ArgumentError, match="target must be one of 'native', 'aarch64'"):
        build(built["toy"][0], target="arm")  # type: ignore[arg-type]
    with pytest.raises(CodegenError, match="does not exist"):
        runtime.load(lib.directory / "nope")
