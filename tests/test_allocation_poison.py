"""Hostile input to the compiled allocators (issue 18, item 2): no state or input, however
corrupted, makes the compiled dynamic or QP allocator command more than a thruster can give,
and the allocator recovers to the normal solution once sane inputs return.

Calls from poisoned states (NaN, inf, 1e200, 1e30 entries, chained and fresh) with poisoned
inputs (tau_cmd, tau_dot, use_tau_dot, random masks with NaN / inf / out-of-range entries),
every azimuth with a 2 rad/s slew limit: in the default run 10^4 on C/S Voyager (the bundle
library of test_allocation_compiled, built once per session); behind ``slow`` 10^5 across
the fleet. The oracle of the limits is the thruster table; of the recovery NumPy's
minimum-norm solution.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gnc.allocation import (
    DynamicConfig,
    QpConfig,
    bundle_functions,
    configuration_matrix,
    layout_meta,
)
from gnc.allocation.dynamic import dynamic_function
from gnc.allocation.qp import qp_function
from gnc.codegen import Bundle, build
from gnc.models import fleet
from gnc.rt import runtime

VESSELS = ("voyager", "enterprise", "drillship", "saucer")
DT = 0.02
POISON = np.array([np.nan, np.inf, -np.inf, 1e200, -1e200, 1e30, -1e30])
MASK_VALUES = np.array([1.0, 1.0, 1.0, 0.0, 0.5, np.nan, np.inf, -np.inf, -3.0, 7.0, 1e200])
CALLS_PER_FUNCTION = 12_500  # slow: 4 vessels x 2 allocators, 10^5 calls
CALLS_DEFAULT = 5_000  # default run: Voyager, 2 allocators


def _params(name: str):
    base = fleet.load(name)
    th = tuple(
        dataclasses.replace(t, slew_rate_rad_s=2.0) if t.kind == "azimuth" else t
        for t in base.thrusters
    )
    return dataclasses.replace(base, thrusters=th)


@pytest.fixture(scope="module")
def voyager():
    """Voyager's allocation bundle as test_allocation_compiled builds it (one build per
    session), and a dynamic allocator with a faster null space (gamma 0.5) for recovery."""
    p = _params("voyager")
    funcs = bundle_functions(p, dt=DT)
    rt = runtime.load(
        build(Bundle("voyager_alloc", funcs, params=p, meta={"layout": layout_meta(p)})).path
    )
    dyn = dynamic_function(p, DynamicConfig(dt=DT, gamma=0.5))
    rt_dyn = runtime.load(build(Bundle("voyager_alloc_fast_null", (dyn,), params=p)).path)
    return p, rt, funcs, rt_dyn, dyn


def _fleet():
    out = {}
    for name in VESSELS:
        p = _params(name)
        dyn = dynamic_function(
            p, DynamicConfig(dt=DT, gamma=0.5, default_rate_limit_N_s=2.0, zeta=0.05)
        )
        qp = qp_function(p, QpConfig(dt=DT))
        rt = runtime.load(build(Bundle(f"{name}_alloc_poison", (dyn, qp), params=p)).path)
        sizes = {"dynamic": dyn.size1_in(0), "qp": qp.size1_in(0)}
        out[name] = (p, rt, {"dynamic": dyn.name(), "qp": qp.name()}, sizes)
    return out


@pytest.fixture(scope="module")
def compiled():
    return _fleet()


def _excess(p, f: np.ndarray) -> float:
    """Largest excess [N] of f over the thruster limits (off is always allowed)."""
    worst, i = -np.inf, 0
    for t in p.thrusters:
        if t.kind == "fixed":
            lo, hi = min(t.force_min_N, 0.0), max(t.force_max_N, 0.0)
            worst = max(worst, f[i] - hi, lo - f[i])
        elif t.kind == "vectored":
            worst = max(worst, np.abs(f[i : i + 2]).max() - t.force_max_N)
        else:
            worst = max(worst, np.hypot(f[i], f[i + 1]) - t.force_max_N)
        i += t.n_forces
    return float(worst)


def _poison(x: np.ndarray, rng, prob: float) -> np.ndarray:
    x = np.array(x, dtype=float)
    hit = rng.uniform(size=x.shape) < prob
    x[hit] = rng.choice(POISON, size=int(hit.sum()))
    return x


def _call(rt, fname: str, kind: str, state, tau, mask, tau_dot=None, use=0.0):
    if kind == "dynamic":
        td = np.zeros_like(tau) if tau_dot is None else tau_dot
        return rt[fname](
            state=state, tau_cmd=tau, tau_dot=td, use_tau_dot=np.array([use]), mask=mask
        )
    return rt[fname](state=state, tau_cmd=tau, mask=mask)


def _legit_states(rt, fname, kind, ns, n_thr, rng) -> list[np.ndarray]:
    """States a normal run reaches (random steps of feasible and infeasible demands)."""
    state, out = np.zeros(ns), []
    for k in range(300):
        tau = rng.uniform(-1, 1, 3) * (0.5 if k % 40 < 20 else 3.0)
        res = _call(rt, fname, kind, state, tau, np.ones(n_thr))
        state = np.array(res["state_next"], copy=True)
        if k % 10 == 9:
            out.append(state.copy())
    return out


def _fuzz(p, rt, fname: str, kind: str, ns: int, calls: int, seed: int) -> None:
    n_thr = len(p.thrusters)
    rng = np.random.default_rng(seed)
    legit = _legit_states(rt, fname, kind, ns, n_thr, rng)
    worst, bad_state, faults, state = -np.inf, 0, 0, legit[0]
    for k in range(calls):
        if k % 2 == 0:  # a fresh poisoned state; otherwise the chained state_next
            state = _poison(legit[rng.integers(len(legit))], rng, rng.uniform(0.05, 0.6))
        tau = _poison(rng.normal(0.0, 1.0, 3), rng, 0.3)
        tau_dot = _poison(rng.normal(0.0, 5.0, 3), rng, 0.3)
        mask = rng.choice(MASK_VALUES, size=n_thr)
        use = float(rng.choice([0.0, 1.0, np.nan]))
        out = _call(rt, fname, kind, state, tau, mask, tau_dot, use)
        f = np.asarray(out["f"])
        assert np.all(np.isfinite(f)), (k, f)
        worst = max(worst, _excess(p, f))
        nxt = np.array(out["state_next"], copy=True)
        bad_state += not np.all(np.isfinite(nxt))
        alpha = np.asarray(out["alpha"])
        assert np.all(np.abs(alpha) <= np.pi + 1e-12)
        faults += bool(np.asarray(out["fault"]).max() > 0.5)
        state = nxt
    assert worst <= 1e-12, worst
    assert bad_state == 0
    assert faults >= calls // 2  # the poison is seen and reported


@pytest.mark.parametrize("kind", ["dynamic", "qp"])
def test_poisoned_voyager_never_exceeds_a_limit(voyager, kind: str) -> None:
    p, rt, funcs, _, _ = voyager
    fn = funcs[2] if kind == "dynamic" else funcs[1]
    _fuzz(p, rt, fn.name(), kind, fn.size1_in(0), CALLS_DEFAULT, 1 + (kind == "qp"))


@pytest.mark.slow
@pytest.mark.parametrize("name", VESSELS)
@pytest.mark.parametrize("kind", ["dynamic", "qp"])
def test_poisoned_fleet_never_exceeds_a_limit(compiled, name: str, kind: str) -> None:
    p, rt, names, sizes = compiled[name]
    seed = VESSELS.index(name) + 10 * (kind == "qp")
    _fuzz(p, rt, names[kind], kind, sizes[kind], CALLS_PER_FUNCTION, seed)


@pytest.mark.parametrize("kind", ["dynamic", "qp"])
def test_voyager_recovers_once_inputs_are_sane(voyager, kind: str) -> None:
    p, rt, funcs, rt_dyn, dyn = voyager
    if kind == "dynamic":
        _recovery(p, rt_dyn, dyn.name(), kind, dyn.size1_in(0))
    else:
        _recovery(p, rt, funcs[1].name(), kind, funcs[1].size1_in(0))


@pytest.mark.slow
@pytest.mark.parametrize("name", VESSELS)
@pytest.mark.parametrize("kind", ["dynamic", "qp"])
def test_fleet_recovers_once_inputs_are_sane(compiled, name: str, kind: str) -> None:
    p, rt, names, sizes = compiled[name]
    _recovery(p, rt, names[kind], kind, sizes[kind])


def _recovery(p, rt, fname: str, kind: str, ns: int) -> None:
    """Poisoned state, 5 poisoned calls, then a constant feasible demand: the forces
    converge to NumPy's minimum-norm solution (the unique steady state) as from a clean
    start, and the state is no longer reported as reset."""
    n_thr = len(p.thrusters)
    B = configuration_matrix(p)
    rng = np.random.default_rng(17)
    state0 = np.zeros(ns)
    for trial in range(3):
        tau = np.array([0.4, -0.15, 0.03]) * (1.0 if trial % 2 == 0 else -1.0)
        f_mn = np.linalg.pinv(B) @ tau
        assert _excess(p, f_mn) < -0.05
        state = _poison(state0 + rng.normal(0, 0.05, state0.size), rng, 0.7)
        for _ in range(5):
            bad_tau = _poison(rng.normal(0, 1, 3), rng, 0.7)
            out = _call(rt, fname, kind, state, bad_tau, rng.choice(MASK_VALUES, size=n_thr))
            state = np.array(out["state_next"], copy=True)
        for _ in range(2500 if kind == "dynamic" else 400):
            out = _call(rt, fname, kind, state, tau, np.ones(n_thr))
            state = np.array(out["state_next"], copy=True)
            assert _excess(p, np.asarray(out["f"])) <= 1e-12
        np.testing.assert_allclose(np.asarray(out["f"]), f_mn, atol=1e-6)
        assert np.asarray(out["fault"]).max() == 0.0


def test_one_nan_demand_does_not_poison_the_dynamic_allocator(voyager) -> None:
    """The issue's reproducer: one NaN tau_cmd, then 5,000 normal calls. Before: f finite but
    ~120 N in 4,982 of them; now: within the limits at every call, and the same forces as a
    run without the NaN once the demand has settled."""
    p, _, _, rt, dyn = voyager
    dyn_name, n = dyn.name(), dyn.size1_in(0)
    rng = np.random.default_rng(2)
    taus = np.repeat(rng.uniform(-0.6, 0.6, (50, 3)) * [1, 1, 0.2], 100, axis=0)
    taus = np.vstack([taus, np.repeat(taus[-1:], 2500, axis=0)])  # settle: unique steady state
    runs = []
    for poisoned in (False, True):
        state, F = np.zeros(n), []
        for k, tau in enumerate(taus):
            t = np.array([np.nan, 0.0, 0.0]) if (poisoned and k == 10) else tau
            out = _call(rt, dyn_name, "dynamic", state, t, np.ones(3))
            state = np.array(out["state_next"], copy=True)
            F.append(np.asarray(out["f"]).copy())
        runs.append(np.array(F))
    assert max(_excess(p, f) for f in runs[1]) <= 1e-12
    np.testing.assert_allclose(runs[1][-1], runs[0][-1], atol=1e-6)
