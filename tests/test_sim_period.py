"""The harness's fused simulation period against the pieces it is made of.

`sim.loop.run` advances one control period per call of the bundle's
``<tick>_period_<n>dof``. These tests rebuild the same closed loop from the separate
compiled functions -- `gnc.rt.stack.ControlStack` (the hardware loop's stack), the plant RK4
step, the streaming `sim.sensors.Mocap`, a step-by-step Gauss-Markov load -- and require the
same log; and they check each fused tick against its sub-functions called one by one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gnc.allocation.outputs import CommandMapper, azimuth_angle_series
from gnc.rt import runtime
from gnc.rt.reference_guard import attainable_load_box
from gnc.rt.sequencer import GoalSequencer
from gnc.rt.stack import ControlStack
from gnc.sim.loop import run
from gnc.sim.scenario import Disturbance, MocapConfig, VelocitySegment, four_corner
from gnc.sim.sensors import Mocap

IDX6 = [0, 1, 5, 6, 7, 11]


@pytest.fixture(scope="module")
def rt(voyager_library):
    return runtime.load(voyager_library)


def _reference_loop(scenario, rt, n_ticks: int) -> dict[str, np.ndarray]:
    """The closed loop from separate calls: stack tick, k plant steps, streaming mocap.

    Returns the logged channels and the mocap-dropout and EKF-gate counts.
    """
    manifest = rt.manifest
    k = scenario.steps_per_control
    dt = scenario.plant_dt
    seeds = np.random.SeedSequence(scenario.seed).spawn(2)
    rng_load = np.random.default_rng(seeds[0])
    mc = scenario.mocap
    mocap = Mocap(
        [mc.pos_std_m, mc.pos_std_m, mc.yaw_std_rad],
        rng=np.random.default_rng(seeds[1]),
        rate_hz=mc.rate_hz,
        latency_s=mc.latency_s,
        dropout_rate=mc.dropout_prob,
    )
    stack = ControlStack(rt, observer=scenario.observer, mode=scenario.mode)
    x0 = np.asarray(scenario.x0)
    stack.reset(x0[:3], x0[3:])
    plant = rt[f"{scenario.vessel}_rk4_step"]
    B6 = manifest.B6
    d = scenario.disturbance
    phi = math.exp(-dt / d.random_force_tau_s)
    std = np.asarray(d.random_force_std)
    w = np.zeros(3)
    x = np.zeros(12)
    x[IDX6] = x0
    if scenario.mode == "dp":
        g = scenario.goals
        seq = GoalSequencer(
            np.array([a.eta for a in g]),
            [a.pos_tol_m for a in g],
            [a.yaw_tol_rad for a in g],
            [a.hold_s for a in g],
            [a.timeout_s for a in g],
            pos_margin_m=3 * mc.pos_std_m,
            yaw_margin_rad=3 * mc.yaw_std_rad,
        )
    else:
        vref = scenario.velocity_reference(n_ticks)
    log = {name: [] for name in ("x", "x_hat", "f", "tau_cmd", "pose_meas", "alpha")}
    health = scenario.health_mask(n_ticks, list(manifest.layout.names))
    samples = mocap(0.0, x[[0, 1, 5]])
    pose = samples[-1].z if samples else None
    step = 0
    for n in range(n_ticks):
        counts = {"mocap_dropped": mocap.n_dropped, "pose_gated": stack.n_gated}
        x3 = x[IDX6].copy()
        if scenario.mode == "dp":
            ref = {"eta_r": seq.update(n * k * dt, stack.out.x_hat)}
        else:
            ref = {"nu_d": vref[n, :3], "nu_d_dot": vref[n, 3:]}
        stack.set_failed(health[n])
        out = stack.tick(pose=pose, x_true=x3, **ref)
        for name, value in (
            ("x", x3),
            ("x_hat", out.x_hat),
            ("f", out.f),
            ("tau_cmd", out.tau_cmd),
            ("pose_meas", np.full(3, np.nan) if pose is None else pose),
            ("alpha", out.alpha),
        ):
            log[name].append(np.array(value, copy=True))
        # B f summed column by column, as the generated C does (BLAS may fuse or reorder)
        thrust = np.zeros(6)
        for j in range(B6.shape[1]):
            thrust += B6[:, j] * out.f[j]
        pose = None
        for _ in range(k):
            t = step * dt
            w = phi * w + math.sqrt(1 - phi**2) * std * rng_load.standard_normal(3)
            c, s = math.cos(x[5]), math.sin(x[5])
            F = d.force_ned
            tau = thrust.copy()
            tau[[0, 1, 5]] += [c * F[0] + s * F[1] + w[0], -s * F[0] + c * F[1] + w[1], F[2] + w[2]]
            amp, per = d.current_variation
            vc = np.asarray(d.current_ned)
            sp = np.hypot(*vc)
            vc_t = vc + amp * math.sin(2 * math.pi * t / per) * (vc / sp) if amp > 0 else vc
            x = np.array(plant(x=x, tau=tau, nu_c=[vc_t[0], vc_t[1], 0.0])["x_next"])
            step += 1
            got = mocap(step * dt, x[[0, 1, 5]])
            if got:
                pose = got[-1].z
    counts["pose_gated"] = stack.n_gated
    return {name: np.array(v) for name, v in log.items()}, counts


DISTURBED = Disturbance(
    current_ned=(0.02, -0.01),
    current_variation=(0.01, 20.0),
    force_ned=(0.1, -0.05, 0.01),
    random_force_std=(0.2, 0.2, 0.02),
    random_force_tau_s=2.0,
)
MOCAP = MocapConfig(latency_s=0.03, dropout_prob=0.05)


@pytest.mark.parametrize("observer", ["ekf", "passive", "truth"])
def test_period_loop_equals_the_stack_and_plant_calls(rt, observer: str) -> None:
    s = four_corner(
        "voyager",
        observer=observer,
        seed=4,
        max_duration_s=8.0,
        disturbance=DISTURBED,
        mocap=MOCAP,
        thruster_failures=((5.0, "port"),),
    )
    got = run(s, rt).log
    want, counts = _reference_loop(s, rt, len(got["t"]))
    assert np.isnan(want["pose_meas"][:, 0]).sum() > 20  # latency + dropouts exercised
    assert counts["mocap_dropped"] > 0
    for name, count in counts.items():
        assert got.meta[name] == count, name
    for name, a in want.items():
        np.testing.assert_allclose(got[name], a, rtol=0, atol=1e-12, err_msg=name)


def test_velocity_period_loop_equals_the_stack_and_plant_calls(rt) -> None:
    segs = (
        VelocitySegment(nu=(0.15, 0.0, 0.0), duration_s=4.0, ramp_s=1.0, settle_s=1.0),
        VelocitySegment(nu=(0.1, 0.03, 0.05), duration_s=4.0, ramp_s=1.0, settle_s=1.0),
    )
    s = four_corner("voyager", seed=5, disturbance=DISTURBED, mocap=MOCAP).with_(
        name="vel", goals=(), segments=segs, x0=(-2.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    )
    got = run(s, rt).log
    want, _ = _reference_loop(s, rt, len(got["t"]))
    for name, a in want.items():
        np.testing.assert_allclose(got[name], a, rtol=0, atol=1e-12, err_msg=name)


def _random_state(rng, stack: ControlStack) -> None:
    """A plausible, non-trivial tick state (positive definite P for the EKF)."""
    st = stack.state
    st[:] = 0.05 * rng.standard_normal(st.size)
    if stack.observer_kind == "ekf":
        A = rng.standard_normal((6, 6))
        obs = stack.state_part("obs")
        obs[6:42] = (0.01 * (A @ A.T) + 1e-3 * np.eye(6)).ravel(order="F")
        obs[42] = 0.0  # no run of rejected poses (the recovering gate's count)


@pytest.mark.parametrize("mode", ["dp", "velocity", "manual", "path"])
def test_fused_tick_equals_its_sub_functions(rt, mode: str) -> None:
    """EKF update -> DP (reference filter, PID), ILOS and PI-RFF -> mux -> allocation -> EKF
    predict."""
    rng = np.random.default_rng(11)
    stack = ControlStack(rt, observer="ekf", mode=mode)
    p = "voyager_3dof"
    e = rt.manifest.ekf
    code = rt.manifest.modes[mode]
    lo, hi = attainable_load_box(rt.manifest.layout)  # what the stack's envelope accepts
    for _ in range(5):
        _random_state(rng, stack)
        stack.state_part("m_mux")[0] = rng.integers(0, 4)  # sometimes a mode change
        st = {name: stack.state_part(name).copy() for name, _n, _s in stack.tick_layout.state}
        pose = st["obs"][:3] + 0.01 * rng.standard_normal(3)
        ref = {
            "eta_r": rng.standard_normal(3),
            "nu_d": 0.1 * rng.standard_normal(3),
            "nu_d_dot": 0.05 * rng.standard_normal(3),
            "tau_manual": rng.uniform(0.1, 0.9) * rng.uniform(lo, hi),  # inside the load box
            "wp_from": rng.uniform(-3.0, 3.0, 2),  # inside the basin
            "wp_to": rng.uniform(-3.0, 3.0, 2),
            "U_d": 0.2 * rng.random(1),
        }
        out = stack.tick(pose=pose, commands=False, **ref)
        x = st["obs"][:6]
        P = st["obs"][6:42].reshape(6, 6, order="F")
        gate = np.inf if e.gate is None else e.gate
        u = rt[f"{p}_ekf_update_pose"](x=x, P=P, z=pose, R=e.R_pose, gate=gate)
        assert u["accepted"] > 0.5
        x_hat, P_hat = u["x_next"].copy(), u["P_next"].copy()
        rf = rt[f"{p}_ref_filter"](x_d=st["x_d"], eta_r=ref["eta_r"])
        x_d_next = rf["x_d_next"].copy()
        dp = rt[f"{p}_dp_pid"](
            z=st["z_pid"],
            eta=x_hat[:3],
            nu=x_hat[3:],
            eta_d=rf["eta_d"],
            eta_d_dot=rf["eta_d_dot"],
            eta_d_ddot=rf["eta_d_ddot"],
            tau_ach=st["tau_prev"],
        )
        z_pid_next, tau_dp = dp["z_next"].copy(), dp["tau_cmd"].copy()
        los = rt[f"{p}_los"](
            y_int=st["y_int"], eta=x_hat[:3], wp_from=ref["wp_from"], wp_to=ref["wp_to"],
            U_d=ref["U_d"],
        )  # fmt: skip
        path = mode == "path"  # the LOS velocity reference, with a zero derivative
        vel = rt[f"{p}_pi_rff"](
            z=st["z_pi"],
            nu=x_hat[3:],
            nu_d=los["nu_d"].copy() if path else ref["nu_d"],
            nu_d_dot=np.zeros(3) if path else ref["nu_d_dot"],
            tau_ach=st["tau_prev"],
        )
        z_pi_next, tau_vel = vel["z_next"].copy(), vel["tau_cmd"].copy()
        mx = rt[f"{p}_mux"](
            m=st["m_mux"], mode=code, tau_dp=tau_dp, tau_vel=tau_vel, tau_manual=ref["tau_manual"]
        )
        m_next, tau_cmd = mx["m_next"].copy(), mx["tau"].copy()
        a = rt[f"{p}_alloc_dynamic"](
            state=st["z_alloc"],
            tau_cmd=tau_cmd,
            tau_dot=np.zeros(3),
            use_tau_dot=0.0,
            mask=np.ones(stack.n_thrusters),
        )
        pr = rt[f"{p}_ekf_predict"](
            x=x_hat, P=P_hat, tau=a["tau_ach"], nu_c=np.zeros(2), Q=e.Q
        )
        if mode != "dp":  # inactive DP: integrator held, reference follows the estimate
            c, s = np.cos(x_hat[2]), np.sin(x_hat[2])
            R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
            x_d_next = np.concatenate([x_hat[:3], R @ x_hat[3:], np.zeros(3)])
            z_pid_next = st["z_pid"]
        if mode not in ("velocity", "path"):
            z_pi_next = st["z_pi"]
        y_int_next = los["y_int_next"].copy() if path else st["y_int"]
        tol = dict(rtol=0, atol=1e-12)
        np.testing.assert_allclose(out.x_hat, x_hat, **tol)
        np.testing.assert_allclose(out.tau_cmd, tau_cmd, **tol)
        np.testing.assert_allclose(out.f, a["f"], **tol)
        if path:
            np.testing.assert_allclose(out.nu_d, los["nu_d"], **tol)
        for name, want in (
            ("x_d", x_d_next),
            ("z_pid", z_pid_next),
            ("z_pi", z_pi_next),
            ("y_int", y_int_next),
            ("m_mux", m_next),
            ("z_alloc", a["state_next"]),
            ("tau_prev", a["tau_ach"]),
            ("obs", np.concatenate([pr["x_next"], pr["P_next"].ravel(order="F"), [0.0]])),
        ):
            np.testing.assert_allclose(stack.state_part(name), want, err_msg=name, **tol)


def test_mode_change_is_bumpless(rt) -> None:
    """DP hold, then velocity tracking, then DP again: the commanded load has no jump."""
    stack = ControlStack(rt, observer="truth", mode="dp")
    plant = rt["voyager_3dof_rk4_step"]
    B = rt.manifest.layout.B
    x = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    stack.reset(x[:3])
    taus, eta_ds, xs = [], [], []
    for n in range(600):
        if n == 200:
            stack.set_mode("velocity")
        if n == 400:
            stack.set_mode("dp")
        out = stack.tick(x_true=x, eta_r=np.array([0.3, 0.0, 0.0]), nu_d=np.array([0.1, 0, 0]))
        taus.append(out.tau_cmd.copy())
        eta_ds.append(out.eta_d.copy())
        xs.append(x.copy())
        for _ in range(2):
            x = np.array(plant(x=x, tau=B @ out.f, nu_c=np.zeros(2))["x_next"])
    taus = np.array(taus)
    jumps = np.abs(np.diff(taus, axis=0)).max(axis=1)
    # the controllers' own loads differ a lot at the switches; the output moves smoothly
    assert jumps[199] < 0.05 and jumps[399] < 0.05
    assert np.abs(taus[200:400, 0]).max() > 0.2  # velocity tracking actually took over
    # back in DP the reference filter starts from where the vessel is (not from the old goal)
    assert xs[400][0] > xs[199][0] + 0.1  # the vessel moved on under velocity control
    assert np.abs(eta_ds[400][:2] - xs[400][:2]).max() < 0.01


@pytest.mark.parametrize("allow_reverse", [False, True])
def test_azimuth_angle_series_equals_the_command_mapper(rt, allow_reverse: bool) -> None:
    layout = rt.manifest.layout
    rng = np.random.default_rng(3)
    f = rng.standard_normal((400, layout.n_forces))
    f[rng.random(400) < 0.2] = 0.0  # zero forces keep the previous angle
    mapper = CommandMapper(layout, allow_reverse=allow_reverse)
    names = layout.azimuth_names
    want = np.array([[mapper(row)[n]["angle"] for n in names] for row in f])
    got = azimuth_angle_series(f, layout, allow_reverse=allow_reverse)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_reset_starts_the_reference_with_the_vessel(rt) -> None:
    """A moving start (e.g. a re-arm under way): the DP reference moves with the vessel."""
    stack = ControlStack(rt, observer="truth")
    psi, nu = 0.7, np.array([0.2, -0.05, 0.03])
    stack.reset(np.array([1.0, 2.0, psi]), nu)
    c, s = np.cos(psi), np.sin(psi)
    np.testing.assert_allclose(
        stack.state_part("x_d"),
        [1.0, 2.0, psi, c * 0.2 + s * 0.05, s * 0.2 - c * 0.05, 0.03, 0, 0, 0],
    )
    x = np.array([1.0, 2.0, psi, *nu])
    out = stack.tick(x_true=x, eta_r=x[:3])
    np.testing.assert_allclose(out.nu_d, nu, atol=1e-3)  # no velocity error at the start


def test_thruster_failure_mid_run_is_allocated_around(rt) -> None:
    """The tunnel thruster fails at 10 s: zero force from that tick on, and the 4-corner
    test still completes on the two azimuths. The stack-and-plant loop agrees."""
    from gnc.errors import ArgumentError

    s = four_corner("voyager", seed=6, thruster_failures=((10.0, "tunnel"),))
    res = run(s, rt)
    log = res.log
    t, f = log["t"], log["f"]
    after = t >= 10.0 - 1e-9
    assert np.all(f[after, 0] == 0.0) and np.abs(f[~after, 0]).max() > 0.05
    np.testing.assert_array_equal(log["health"][after], [[0.0, 1.0, 1.0]] * int(after.sum()))
    assert res.passed
    from gnc.sim.scenario import Scenario

    assert Scenario.from_dict(log.meta["scenario"]) == s  # the log reproduces the scenario
    with pytest.raises(ArgumentError, match="no thruster 'bow'"):
        s.with_(thruster_failures=((1.0, "bow"),))
    with pytest.raises(ArgumentError, match="outside the run"):
        s.with_(thruster_failures=((-1.0, "tunnel"),))


def test_cli_fail_option(capsys) -> None:
    from gnc.cli import main

    assert main(["verify", "four-corner", "--fail", "tunnel10"]) == 2
    assert "NAME@SECONDS" in capsys.readouterr().err
    assert main(["verify", "four-corner", "--fail", "rudder@3"]) == 2
    assert "no thruster 'rudder'" in capsys.readouterr().err


def test_a_run_repeated_on_one_runtime_is_identical(rt) -> None:
    """The period's input buffers outlive a run; a second run must not see the first."""
    s = four_corner("voyager", seed=8, max_duration_s=6.0, disturbance=DISTURBED)
    a = run(s, rt).log
    run(s.with_(seed=9, x0=(1.0, 1.0, 0.5, 0.1, 0.0, 0.0)), rt)
    for buf in rt["voyager_3dof_tick_ekf_period_6dof"].inputs.values():
        buf[...] = 0.123  # whatever a previous user left in the buffers
    b = run(s, rt).log
    for name in a.data:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
