"""References and manual loads are checked at the entry of the control stack (issue 18,
item 2, first part): a non-finite or out-of-envelope ``eta_r``, ``nu_d``, ``nu_d_dot`` or
``tau_manual`` is rejected with a counted reason and the previous value kept, so the stack
state stays finite and the forces within the thruster limits whatever the caller sends.
"""

from __future__ import annotations

import math
import warnings

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gnc.errors import ArgumentError
from gnc.rt.reference_guard import ReferenceEnvelope, attainable_load_box


@pytest.fixture(scope="module")
def stack_factory(voyager_library):
    from gnc.rt import runtime
    from gnc.rt.stack import ControlStack

    rt = runtime.load(voyager_library)

    def make(mode="dp"):
        s = ControlStack(rt, observer="ekf", mode=mode)
        s.reset(np.zeros(3))
        return s

    return make


def _within_limits(stack, f: np.ndarray, tol: float = 1e-9) -> bool:
    for t in stack.layout.thrusters:
        i, n = t.index, t.n_forces
        fi = f[i : i + n]
        if t.kind == "fixed":
            if not t.force_min_N - tol <= fi[0] <= t.force_max_N + tol:
                return False
        elif t.kind == "azimuth":
            if np.hypot(*fi) > t.force_max_N + tol:
                return False
        elif np.max(np.abs(fi)) > t.force_max_N + tol:
            return False
    return True


def _run(stack, n: int, **ref) -> None:
    pose = np.zeros(3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(n):
            out = stack.tick(pose=pose, **ref)
            assert np.all(np.isfinite(stack.state)) and _within_limits(stack, out.f)


def test_absurd_set_point_for_five_ticks_leaves_the_stack_sound(stack_factory):
    good = np.array([1.0, 0.5, 0.2])
    hit, twin = stack_factory("dp"), stack_factory("dp")
    for s in (hit, twin):
        _run(s, 20, eta_r=good)
    _run(hit, 5, eta_r=np.array([1e200, 0.0, 0.0]))
    _run(twin, 5)  # no new reference: the previous one holds
    assert hit.n_rejected == {"eta_r:envelope": 5} and twin.n_rejected == {}
    for s in (hit, twin):
        _run(s, 200, eta_r=good)  # then a normal one
    assert np.all(np.isfinite(hit.state)) and _within_limits(hit, hit.out.f)
    # rejected means ignored: the run is the one that never saw the absurd set-point
    np.testing.assert_array_equal(hit.state, twin.state)
    np.testing.assert_array_equal(hit.out.f, twin.out.f)


@pytest.mark.parametrize(
    ("mode", "name", "bad", "reason"),
    [
        ("dp", "eta_r", [np.nan, 0.0, 0.0], "non_finite"),
        ("dp", "eta_r", [0.0, 0.0, 1e9], "envelope"),
        ("velocity", "nu_d", [np.inf, 0.0, 0.0], "non_finite"),
        ("velocity", "nu_d", [50.0, 0.0, 0.0], "envelope"),
        ("velocity", "nu_d_dot", [0.0, -1e300, 0.0], "envelope"),
        ("manual", "tau_manual", [np.nan, 0.0, 0.0], "non_finite"),
        ("manual", "tau_manual", [0.0, 0.0, 1e3], "envelope"),
    ],
)
def test_each_reference_is_checked_and_the_previous_value_kept(stack_factory, mode, name, bad,
                                                                reason):  # fmt: skip
    s = stack_factory(mode)
    good = {"eta_r": [0.5, 0.0, 0.0], "nu_d": [0.1, 0.0, 0.0], "nu_d_dot": [0.0, 0.0, 0.0],
            "tau_manual": [0.3, 0.0, 0.05]}[name]  # fmt: skip
    _run(s, 3, **{name: np.array(good)})
    before = s._ref[name].copy()
    _run(s, 4, **{name: np.array(bad)})
    np.testing.assert_array_equal(s._ref[name], before)
    assert s.n_rejected == {f"{name}:{reason}": 4}


def test_a_reference_of_the_wrong_type_is_counted_and_a_wrong_shape_refused(stack_factory):
    s = stack_factory("dp")
    s.tick(pose=np.zeros(3), eta_r=["a", "b", "c"])
    assert s.n_rejected == {"eta_r:type": 1}
    with pytest.raises(ArgumentError, match=r"eta_r must be \(3,\)"):
        s.tick(pose=np.zeros(3), eta_r=np.zeros(4))


_hostile = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(
    max_examples=40,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    values=st.lists(st.tuples(st.sampled_from(["eta_r", "nu_d", "nu_d_dot", "tau_manual"]),
                              st.lists(_hostile, min_size=3, max_size=3)), min_size=1, max_size=8),
    mode=st.sampled_from(["dp", "velocity", "manual"]),
)  # fmt: skip
def test_fuzzed_references_never_corrupt_the_stack(stack_factory, values, mode):
    s = stack_factory(mode)
    pose = np.zeros(3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, v in values:
            out = s.tick(pose=pose, **{name: np.array(v)})
            assert np.all(np.isfinite(s.state)) and _within_limits(s, out.f)
            for ref, buf in s._ref.items():
                assert s.envelope.violation(ref, buf) is None  # only admissible values held
        _run(s, 20)


def test_set_failed_accepts_only_zero_or_one(stack_factory):
    s = stack_factory("dp")
    s.set_failed([1, 0, 1])
    np.testing.assert_array_equal(s.mask, [1, 0, 1])
    for bad in ([1, 0.5, 1], [1, np.nan, 1], [2, 1, 1], [1, -1, 1]):
        with pytest.raises(ArgumentError, match="mask entries must be 0"):
            s.set_failed(bad)
        np.testing.assert_array_equal(s.mask, [1, 0, 1])  # unchanged


# ---- the attainable load box against an optimiser ----------------------------------------
def _random_layout(rng: np.random.Generator) -> dict:
    thrusters, cols, index = [], [], 0
    for k in range(int(rng.integers(1, 5))):
        kind = ["fixed", "azimuth", "vectored"][int(rng.integers(3))]
        lx, ly = rng.uniform(-0.5, 0.5, 2)
        f_max = float(rng.uniform(0.5, 3.0))
        f_min = -f_max if rng.random() < 0.5 else -0.3 * f_max
        if kind == "fixed":
            a = rng.uniform(0, 2 * np.pi)
            d = (math.cos(a), math.sin(a))
            cols.append([d[0], d[1], lx * d[1] - ly * d[0]])
            n = 1
        else:
            cols += [[1.0, 0.0, -ly], [0.0, 1.0, lx]]
            n = 2
        thrusters.append({"name": f"t{k}", "kind": kind, "index": index, "n_forces": n,
                          "force_max_N": f_max, "force_min_N": f_min})  # fmt: skip
        index += n
    return {"B": np.array(cols).T.tolist(), "thrusters": thrusters, "n_forces": index}


@pytest.mark.parametrize("seed", range(6))
def test_attainable_load_box_matches_an_optimiser(seed):
    rng = np.random.default_rng(seed)
    layout = _random_layout(rng)
    B = np.array(layout["B"])
    f = cp.Variable(layout["n_forces"])
    cons = []
    for t in layout["thrusters"]:
        i, n = t["index"], t["n_forces"]
        if t["kind"] == "fixed":
            cons += [f[i] >= t["force_min_N"], f[i] <= t["force_max_N"]]
        elif t["kind"] == "azimuth":
            cons.append(cp.norm(f[i : i + n], 2) <= t["force_max_N"])
        else:
            cons.append(cp.norm(f[i : i + n], "inf") <= t["force_max_N"])
    lo, hi = attainable_load_box(layout)
    for j in range(3):
        top = cp.Problem(cp.Maximize(B[j] @ f), cons)
        top.solve(solver=cp.CLARABEL)
        bottom = cp.Problem(cp.Minimize(B[j] @ f), cons)
        bottom.solve(solver=cp.CLARABEL)
        assert hi[j] == pytest.approx(top.value, abs=1e-6)
        assert lo[j] == pytest.approx(bottom.value, abs=1e-6)


def test_envelope_validation_and_defaults():
    env = ReferenceEnvelope()
    assert env.violation("eta_r", np.array([15.9, -3.1, 3.0])) is None  # inside the basin
    assert env.violation("eta_r", np.array([18.0, 0.0, 0.0])) == "envelope"
    assert env.violation("tau_manual", np.array([1e6, 0, 0])) is None  # no thruster box given
    with pytest.raises(ArgumentError, match="unknown reference"):
        env.violation("eta_d", np.zeros(3))
    with pytest.raises(ArgumentError, match="x_range"):
        ReferenceEnvelope(x_range=(1.0, -1.0))
    with pytest.raises(ArgumentError, match="nu_max"):
        ReferenceEnvelope(nu_max=(1.0, math.nan, 1.0))
