"""Dynamic (CLF/CBF) allocator with azimuth slew-rate limits and forbidden sectors.

Checked at every sample under steps, ramps and spirals: the angle change per step, the
forbidden sectors, the force and rate limits; the same run without these limits violates
them (the checks are not vacuous); for constant feasible demands reachable within the allowed
angles the steady state is the minimum-norm solution (NumPy's pseudo-inverse).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gnc.allocation import DynamicAllocator, DynamicConfig, configuration_matrix
from gnc.models import fleet

SECTORS = ((2.0, 2.8), (-2.0, -1.2))  # (start, end) [rad], counter-clockwise
SLEW, RATE, DT = 2.0, 0.5, 0.02  # rad/s, N/s, s
AZ = (slice(1, 3), slice(3, 5))  # voyager: tunnel, port, starboard
LAYOUTS = {
    "slew+sectors": (SLEW, SECTORS),
    "slew": (SLEW, ()),
    "sectors": (None, SECTORS),
    "none": (None, ()),
}


def _params(layout: str):
    slew, sectors = LAYOUTS[layout]
    base = fleet.load("voyager")
    th = tuple(
        dataclasses.replace(
            t,
            rate_limit_N_s=RATE,
            slew_rate_rad_s=slew,
            forbidden_sectors_rad=sectors,
            actuator=dataclasses.replace(t.actuator, servo_range_rad=None),  # continuous
        )
        if t.kind == "azimuth"
        else dataclasses.replace(t, rate_limit_N_s=RATE)
        for t in base.thrusters
    )
    return dataclasses.replace(base, thrusters=th)


def _forbidden(a: float, tol: float = 1e-9) -> bool:
    """a strictly inside a forbidden sector (by more than tol [rad])."""
    return any(tol < np.mod(a - s, 2 * np.pi) < np.mod(e - s, 2 * np.pi) - tol for s, e in SECTORS)


def _on_sector_edge(a: float, tol: float = 1e-6) -> bool:
    return any(abs(np.angle(np.exp(1j * (a - b)))) < tol for s, e in SECTORS for b in (s, e))


def _demands() -> np.ndarray:
    """10 s of steps, 10 s of ramps, 10 s of a growing spiral (as the limits test of
    test_allocation_dynamic), feasible and infeasible."""
    t = np.arange(1500) * DT
    steps = np.where((t // 5) % 2 == 0, 1.0, -1.0)[:, None] * np.array([2.5, 1.5, 0.6])
    ramps = np.column_stack([0.2 * t, -0.1 * t, 0.02 * t]) % 3.0
    spiral = np.column_stack([0.1 * t * np.cos(t), 0.1 * t * np.sin(t), 0.3 * np.sin(0.5 * t)])
    return np.where((t < 10)[:, None], steps, np.where((t < 20)[:, None], ramps, spiral))


def _run(layout: str) -> dict:
    """Worst excesses over the run: slew [rad], sector (count), limits [N], rate [N]."""
    p = _params(layout)
    alloc = DynamicAllocator(p, DynamicConfig(dt=DT))
    prev = alloc.f
    res = {"slew": -np.inf, "moved": 0.0, "forbidden": 0, "edge": 0, "limit": -np.inf}
    res["rate"] = -np.inf
    for tau in _demands():
        f = alloc(tau)["f"]
        assert np.all(np.isfinite(f))
        res["rate"] = max(res["rate"], np.abs(f - prev).max() - RATE * DT)
        t0 = p.thrusters[0]
        res["limit"] = max(res["limit"], f[0] - t0.force_max_N, t0.force_min_N - f[0])
        for sl in AZ:
            F0, F1 = prev[sl], f[sl]
            res["limit"] = max(res["limit"], np.hypot(*F1) - 1.0)
            if np.hypot(*F1) > 1e-9:
                a = np.arctan2(F1[1], F1[0])
                res["forbidden"] += _forbidden(a)
                res["edge"] += np.hypot(*F1) > 1e-3 and _on_sector_edge(a)
                if np.hypot(*F0) > 1e-9:
                    d = abs(np.angle(complex(*F1) / complex(*F0)))
                    res["slew"] = max(res["slew"], d - SLEW * DT)
                    res["moved"] = max(res["moved"], d)
        prev = f
    return res


@pytest.mark.parametrize("layout", ["slew+sectors", "slew", "sectors"])
def test_slew_sectors_and_limits_hold_at_every_sample(layout: str) -> None:
    res = _run(layout)
    slew, sectors = LAYOUTS[layout]
    assert res["limit"] <= 1e-9
    assert res["rate"] <= RATE * DT * 1e-9
    if slew is not None:
        assert res["slew"] <= 1e-9
        assert res["moved"] >= 0.99 * SLEW * DT  # the slew limit is active
    if sectors:
        assert res["forbidden"] == 0
        assert res["edge"] >= 10  # forces pushed onto the sector edges


def test_without_the_limits_the_same_run_violates_them() -> None:
    res = _run("none")
    assert res["moved"] > 2 * SLEW * DT
    assert res["forbidden"] > 50
    assert res["limit"] <= 1e-9 and res["rate"] <= RATE * DT * 1e-9


@pytest.mark.parametrize("layout", ["slew+sectors", "sectors"])
def test_steady_state_is_the_min_norm_solution(layout: str) -> None:
    """Constant demands in turn: azimuth angles -0.26, -1.03 (a slewed rotation in one convex
    piece) and 1.1 rad (across the boundary at 0.4 rad between the two pieces of the free arc
    (-1.2, 2.0)); each steady state equals NumPy's minimum-norm solution."""
    p = _params(layout)
    B = configuration_matrix(p)
    alloc = DynamicAllocator(p, DynamicConfig(dt=DT, gamma=0.5))
    for tau in ([0.6, -0.15, 0.08], [0.2, -0.6, 0.05], [0.1, 0.5, 0.0]):
        tau = np.array(tau)
        f_mn = np.linalg.pinv(B) @ tau
        for sl in AZ:  # reachable: inside the limits and the allowed angles
            assert np.hypot(*f_mn[sl]) < 0.9 and not _forbidden(
                np.arctan2(f_mn[sl][1], f_mn[sl][0])
            )
        for _ in range(2500):
            f = alloc(tau)["f"]
        np.testing.assert_allclose(f, f_mn, atol=1e-6)
        np.testing.assert_allclose(B @ f, tau, atol=1e-9)


def test_forbidden_previous_force_gives_zero_then_recovers() -> None:
    """A servo angle and force set into a forbidden sector (from outside: the filter never puts
    them there) give zero force on the next sample; the servo then turns out of the sector at
    zero force, by at most slew dt per sample, and the azimuth thrusts again outside it."""
    p = _params("slew+sectors")
    alloc = DynamicAllocator(p, DynamicConfig(dt=DT))
    a = -1.6  # in the middle of (-2.0, -1.2), 0.4 rad from the allowed angles > slew dt
    alloc.state[1:3] = 0.01 * np.array([np.cos(a), np.sin(a)])  # within one rate step of 0
    alloc.state[-2] = a  # port's servo angle (state ends with alpha: port, starboard)
    tau = np.array([0.3, -0.2, 0.02])
    out = alloc(tau)
    np.testing.assert_array_equal(out["f"][1:3], 0.0)
    prev = out["alpha"][0]
    assert abs(prev - a) <= SLEW * DT * (1 + 1e-12)
    for _ in range(200):
        out = alloc(tau)
        f, alpha = out["f"], out["alpha"][0]
        assert abs(np.angle(np.exp(1j * (alpha - prev)))) <= SLEW * DT * (1 + 1e-12)
        assert np.hypot(*f[1:3]) <= 1e-9 or not _forbidden(np.arctan2(f[2], f[1]))
        prev = alpha
    assert np.hypot(*f[1:3]) > 1e-3 and not _forbidden(prev)


def test_compiled_equals_casadi_with_slew_and_sectors(tmp_path) -> None:
    from gnc.allocation.dynamic import dynamic_function
    from gnc.codegen import Bundle, build
    from gnc.rt import runtime

    p = _params("slew+sectors")
    fn = dynamic_function(p, DynamicConfig(dt=DT))
    lib = build(Bundle("voyager_dyn_sectors", (fn,), params=p), cache_dir=tmp_path)
    rt = runtime.load(lib.path)
    state_c = state_r = np.zeros(fn.size1_in(0))
    args = {"tau_dot": np.zeros(3), "use_tau_dot": np.zeros(1), "mask": np.ones(3)}
    for tau in _demands()[::10]:
        ref = fn(state=state_c, tau_cmd=tau, **args)
        out = rt[fn.name()](state=state_r, tau_cmd=tau, **args)
        np.testing.assert_allclose(out["f"], np.asarray(ref["f"]).ravel(), atol=1e-9)
        state_c, state_r = ref["state_next"], np.array(out["state_next"], copy=True)
