"""Dynamic (CLF filter + exact discrete CBF) allocation, and against skadipy's reference filter."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest

from gnc.allocation import DynamicAllocator, DynamicConfig, configuration_matrix
from gnc.errors import ArgumentError
from gnc.models import fleet

LAYOUTS = ("voyager", "enterprise", "drillship")
RATE = 0.5  # N/s, as in the skadipy reference run


def _with_rates(p, rate=RATE):
    return dataclasses.replace(
        p, thrusters=tuple(dataclasses.replace(t, rate_limit_N_s=rate) for t in p.thrusters)
    )


def _limit_excess(p, f) -> float:
    worst, i = -np.inf, 0
    for t in p.thrusters:
        if t.kind == "fixed":
            worst = max(worst, f[i] - t.force_max_N, t.force_min_N - f[i])
        elif t.kind == "vectored":
            worst = max(worst, np.abs(f[i : i + 2]).max() - t.force_max_N)
        else:
            worst = max(worst, np.hypot(f[i], f[i + 1]) - t.force_max_N)
        i += t.n_forces
    return float(worst)


def _run(alloc, taus, masks=None):
    F, T = [], []
    for k, tau in enumerate(taus):
        out = alloc(tau, mask=None if masks is None else masks[k])
        F.append(out["f"])
        T.append(out["tau_ach"])
    return np.array(F), np.array(T)


# ----------------------------------------------------------------------------- own checks


@pytest.mark.parametrize("name", LAYOUTS)
def test_converges_to_min_norm_and_exact(name: str) -> None:
    p = fleet.load(name)
    B = configuration_matrix(p)
    tau = np.array([0.6, -0.15, 0.08])
    f_mn = np.linalg.pinv(B) @ tau  # independent: numpy min-norm solution (inside the limits)
    assert _limit_excess(p, f_mn) < -0.1
    alloc = DynamicAllocator(p, DynamicConfig(dt=0.02, gamma=0.5))
    F, _ = _run(alloc, [tau] * 2500)
    np.testing.assert_allclose(F[-1], f_mn, atol=1e-6)
    np.testing.assert_allclose(B @ F[-1], tau, atol=1e-9)


@pytest.mark.parametrize("name", LAYOUTS)
def test_limits_and_rates_every_sample_steps_ramps_spirals(name: str) -> None:
    p = _with_rates(fleet.load(name))
    dt = 0.02
    alloc = DynamicAllocator(p, DynamicConfig(dt=dt))
    t = np.arange(1500) * dt
    steps = np.where((t // 5) % 2 == 0, 1.0, -1.0)[:, None] * np.array([2.5, 1.5, 0.6])
    ramps = np.column_stack([0.2 * t, -0.1 * t, 0.02 * t]) % 3.0
    spiral = np.column_stack([0.1 * t * np.cos(t), 0.1 * t * np.sin(t), 0.3 * np.sin(0.5 * t)])
    taus = np.where((t < 10)[:, None], steps, np.where((t < 20)[:, None], ramps, spiral))
    F, T = _run(alloc, taus)
    assert np.all(np.isfinite(F))
    assert max(_limit_excess(p, f) for f in F) <= 1e-9
    dF = np.abs(np.diff(np.vstack([np.zeros(F.shape[1]), F]), axis=0))
    assert dF.max() <= RATE * dt * (1 + 1e-9)
    np.testing.assert_allclose(T, F @ configuration_matrix(p).T, atol=1e-12)


@pytest.mark.parametrize("name", (*LAYOUTS, "saucer"))
def test_failed_thruster_and_infeasible_demand(name: str) -> None:
    p = fleet.load(name)
    B = configuration_matrix(p)
    rng = np.random.default_rng(0)
    alloc = DynamicAllocator(p, DynamicConfig(dt=0.02, gamma=0.5))
    k_fail = int(rng.integers(len(p.thrusters)))
    mask = np.ones(len(p.thrusters))
    mask[k_fail] = 0.0
    sl = slice(sum(t.n_forces for t in p.thrusters[:k_fail]), None)
    n_k = p.thrusters[k_fail].n_forces
    tau = np.array([0.3, 0.1, 0.03])
    _run(alloc, [tau] * 200)
    F, T = _run(alloc, [tau] * 1500, [mask] * 1500)
    assert np.all(F[:, sl][:, :n_k] == 0.0)  # from the sample the mask arrives
    np.testing.assert_allclose(T[-1], tau, atol=1e-6)  # allocated around the failure
    # infeasible demand: finite, within limits, error reported
    out = None
    for _ in range(300):
        out = alloc(np.array([20.0, -15.0, 5.0]), mask=mask)
    assert np.all(np.isfinite(out["f"])) and _limit_excess(p, out["f"]) <= 1e-9
    np.testing.assert_allclose(out["tau_err"], [20.0, -15.0, 5.0] - B @ out["f"], atol=1e-12)


def test_clean_start_and_given_tau_dot() -> None:
    p = _with_rates(fleet.load("voyager"))
    alloc = DynamicAllocator(p, DynamicConfig(dt=0.02))
    out = alloc(np.zeros(3))
    assert np.all(out["f"] == 0.0) and np.all(np.isfinite(alloc.state))
    alloc.reset()
    out = alloc(np.array([1.0, 0.2, 0.1]), tau_dot=np.zeros(3))
    assert np.abs(out["f"]).max() <= RATE * 0.02 * (1 + 1e-12)


def test_admissible_ranges_checked() -> None:
    p = fleet.load("voyager")
    with pytest.raises(ArgumentError, match="rho"):
        DynamicConfig(dt=0.2, rho=0.1)
    with pytest.raises(ArgumentError, match="mu"):
        DynamicConfig(dt=0.05, mu=30.0, rho=0.1)
    with pytest.raises(ArgumentError):
        DynamicConfig(gamma=-1.0)
    with pytest.raises(ArgumentError, match="2 zeta"):
        DynamicAllocator(_with_rates(p, 5.0), DynamicConfig(dt=0.02, zeta=0.01))


# ----------------------------------------------------------------------------- skadipy


def _skadipy_voyager(dt: float):
    import pyquaternion as quat
    import shapely.geometry as geom
    import skadipy.allocator.reference_filters as rf
    import skadipy.safety
    import skadipy.toolbox
    from skadipy import actuator, allocator

    ea = {"rate_limit": RATE, "saturation_limit": 1.0}
    acts = [
        actuator.Fixed(
            position=geom.Point(0.3875, 0.0, 0.0),
            orientation=quat.Quaternion(axis=[0, 0, 1], angle=np.pi / 2),
            extra_attributes=dict(ea),
        ),
        actuator.Azimuth(position=geom.Point(-0.4574, -0.055, 0.0), extra_attributes=dict(ea)),
        actuator.Azimuth(position=geom.Point(-0.4547, 0.055, 0.0), extra_attributes=dict(ea)),
    ]
    dofs = [
        allocator.ForceTorqueComponent.X,
        allocator.ForceTorqueComponent.Y,
        allocator.ForceTorqueComponent.N,
    ]
    al = rf.MinimumMagnitude(
        actuators=acts,
        force_torque_components=dofs,
        gamma=0.1,
        mu=0.5,
        rho=0.1,
        zeta=0.01,
        time_step=dt,
        control_barrier_function=skadipy.safety.ControlBarrierFunctionType.ABSOLUTE,
        derivative=skadipy.toolbox.derivative.ExponentialSmoothing(r=0.1),
    )
    al.compute_configuration_matrix()  # its constructor leaves the pseudo-inverse unset
    return al


def _skadipy_step(al, tau3):
    tau = np.zeros((6, 1))
    tau[[0, 1, 5], 0] = tau3
    xi, _ = al.allocate(tau)
    return np.asarray(xi, dtype=float).ravel()


def _voyager_as_skadipy():
    """The layout of the skadipy reference run (starboard azimuth at x = -0.4547 m)."""
    p = _with_rates(fleet.load("voyager"))
    th = list(p.thrusters)
    th[2] = dataclasses.replace(th[2], position=np.array([-0.4547, 0.055, 0.0]))
    return dataclasses.replace(p, thrusters=tuple(th))


def _ours(dt):
    return DynamicAllocator(
        _voyager_as_skadipy(),
        DynamicConfig(dt=dt, gamma=0.1, mu=0.5, rho=0.1, zeta=0.01, tau_priority=(1, 1e3, 1e3)),
    )


def test_same_steady_state_as_skadipy() -> None:
    dt, n = 0.02, 8000
    tau = np.array([1.0, 0.0, 0.1])
    al, ours = _skadipy_voyager(dt), _ours(dt)
    for _ in range(n):
        f_s = _skadipy_step(al, tau)
        f_o = ours(tau)["f"]
    np.testing.assert_allclose(f_o, f_s, atol=1e-6)


def test_skadipy_flaws_absent() -> None:
    dt = 0.01
    al, ours = _skadipy_voyager(dt), _ours(dt)
    # 1) first sample: skadipy's smoother returns tau itself, i.e. a tau/dt derivative spike
    tau = np.array([1.0, 0.0, 0.0])
    f_s, f_o = _skadipy_step(al, tau), ours(tau)["f"]
    assert np.abs(f_s).max() > 10 * RATE * dt
    assert np.abs(f_o).max() <= RATE * dt * (1 + 1e-12)
    # 2) rate limit bypassed by the feed-forward on a step
    al, ours = _skadipy_voyager(dt), _ours(dt)
    Fs, Fo = [], []
    for k in range(600):
        tau = np.array([0.0 if k < 100 else 1.0, 0.0, 0.0])
        Fs.append(_skadipy_step(al, tau))
        Fo.append(ours(tau)["f"])
    rate_s = np.abs(np.diff(Fs, axis=0)).max() / dt
    rate_o = np.abs(np.diff(Fo, axis=0)).max() / dt
    assert rate_s > 2 * RATE and rate_o <= RATE * (1 + 1e-9)
    # 3) yaw moment under saturation (surge 3 N infeasible, yaw 0.1 N m)
    B = configuration_matrix(_voyager_as_skadipy())
    for _ in range(3000):
        tau = np.array([3.0, 0.0, 0.1])
        f_s = _skadipy_step(al, tau)
        f_o = ours(tau)["f"]
    N_s, N_o = (B @ f_s)[2], (B @ f_o)[2]
    assert N_s < 0.9 * 0.1  # skadipy loses > 10 % of the yaw moment
    assert abs(N_o - 0.1) < 1e-3  # kept (priority weights)
    assert _limit_excess(_voyager_as_skadipy(), f_o) <= 1e-9


def test_against_skadipy_reference_run(shared_data) -> None:
    with open(shared_data / "skadipy" / "voyager_minimum_magnitude_run2.csv", newline="") as fh:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    t = np.array([r["t"] for r in rows])
    cmd = np.array([[r["tau_cmd_X"], r["tau_cmd_Y"], r["tau_cmd_N"]] for r in rows])
    f_ref = np.array(
        [[r[c] for c in ("f_tunnel", "f_port_x", "f_port_y", "f_stbd_x", "f_stbd_y")] for r in rows]
    )
    dt = 0.01
    ours = _ours(dt)
    F = np.array([ours(c)["f"] for c in cmd])
    p = _voyager_as_skadipy()
    B = configuration_matrix(p)
    # limits: skadipy's azimuth forces stay within 1 N too, but its rate exceeds 0.5 N/s
    assert max(_limit_excess(p, f) for f in F) <= 1e-9
    assert np.abs(np.diff(f_ref, axis=0)).max() / dt > 2 * RATE
    assert np.abs(np.diff(F, axis=0)).max() / dt <= RATE * (1 + 1e-9)
    # steady states before each command change: same demand met, forces close
    for t_ss in (19.99, 39.99):
        k = int(np.argmin(np.abs(t - t_ss)))
        np.testing.assert_allclose(B @ F[k], cmd[k], atol=1e-6)
        np.testing.assert_allclose(B @ f_ref[k], cmd[k], atol=2e-3)
        np.testing.assert_allclose(F[k], f_ref[k], atol=2e-2)
    # saturated end: both near 2 N of surge; ours keeps the yaw moment, skadipy loses it
    tau_end, tau_ref = B @ F[-1], B @ f_ref[-1]
    assert abs(tau_end[2] - 0.1) < 1e-3 and tau_ref[2] < 0.09
    assert tau_end[0] > 1.95
