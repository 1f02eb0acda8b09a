"""Missions: the fused tick's path mode, mixed-leg scenarios, their sequencer and metrics.

Oracles: the bundle's own sub-functions called one by one (ILOS, PI-RFF, multiplexer) for the
tick's path mode; the LOS kinematics for the cross-track bound; the multiplexer's blend for
the switch bound; hand-built cases for the sequencer's waypoint switching.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gnc.design import default_gains
from gnc.models import fleet
from gnc.rt import runtime
from gnc.rt.modes import Mode
from gnc.rt.stack import ControlStack
from gnc.sim.loop import run
from gnc.sim.mission import MissionSequencer
from gnc.sim.mission_metrics import path_cross_track
from gnc.sim.presets import apply_preset
from gnc.sim.scenario import Basin, Goal, MocapConfig, PathLeg, Scenario, VelocitySegment

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "scenarios"
TOL = dict(rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def rt(voyager_library):
    return runtime.load(voyager_library)


# ------------------------------------------------------------------ the tick's path mode
def _tick_args(rng, rt, tick, mode_code: float) -> dict:
    lay = rt.manifest.ticks[tick.name]
    args = {}
    for name, size, _src in lay.state:
        args[name] = 0.05 * rng.standard_normal(int(size))
    args["m_mux"][0] = rng.integers(0, 4)
    args["x_true"] = np.array([1.0, -0.5, 0.3, 0.15, 0.02, 0.05]) + 0.1 * rng.standard_normal(6)
    args["pose"] = np.zeros(3)
    args["pose_valid"] = np.zeros(1)
    args["mask"] = np.ones(len(rt.manifest.layout.thrusters))
    args["mode"] = np.array([mode_code])
    args["eta_r"] = rng.standard_normal(3)
    args["nu_d"] = 0.1 * rng.standard_normal(3)
    args["nu_d_dot"] = 0.05 * rng.standard_normal(3)
    args["tau_manual"] = 0.3 * rng.standard_normal(3)
    args["wp_from"] = rng.uniform(-3, 3, 2)
    args["wp_to"] = rng.uniform(-3, 3, 2)
    args["U_d"] = rng.uniform(0.05, 0.3, 1)
    return args


@pytest.mark.parametrize("mode", ["path", "velocity", "dp", "manual"])
def test_tick_path_mode_equals_ilos_then_pi_rff(rt, mode: str) -> None:
    """Truth observer: ILOS on x_true -> PI-RFF(nu_d_LOS, 0) -> mux; e_y, psi_d, y_int."""
    rng = np.random.default_rng(7)
    tick = rt["voyager_3dof_tick_truth"]
    p = "voyager_3dof"
    for _ in range(6):
        a = _tick_args(rng, rt, tick, float(Mode.parse(mode)))
        out = {k: np.array(v, copy=True) for k, v in tick(**a).items()}
        x = a["x_true"]
        los = rt[f"{p}_los"](
            y_int=a["y_int"], eta=x[:3], wp_from=a["wp_from"], wp_to=a["wp_to"], U_d=a["U_d"]
        )
        los = {k: np.array(v, copy=True) for k, v in los.items()}
        path = mode == "path"
        pi = rt[f"{p}_pi_rff"](
            z=a["z_pi"],
            nu=x[3:],
            nu_d=los["nu_d"] if path else a["nu_d"],
            nu_d_dot=np.zeros(3) if path else a["nu_d_dot"],
            tau_ach=a["tau_prev"],
        )
        pi = {k: np.array(v, copy=True) for k, v in pi.items()}
        if mode in ("path", "velocity"):
            # the multiplexer gets the PI-RFF load (DP and manual ones checked elsewhere)
            mx = rt[f"{p}_mux"](
                m=a["m_mux"], mode=a["mode"], tau_dp=np.zeros(3), tau_vel=pi["tau_cmd"],
                tau_manual=a["tau_manual"],
            )  # fmt: skip
            np.testing.assert_allclose(out["tau_cmd"], mx["tau"], **TOL)
            np.testing.assert_allclose(out["z_pi_next"], pi["z_next"], **TOL)
            np.testing.assert_allclose(out["nu_ref"], los["nu_d"] if path else a["nu_d"], **TOL)
        else:
            np.testing.assert_allclose(out["z_pi_next"], a["z_pi"], **TOL)  # held
        if path:
            np.testing.assert_allclose(out["y_int_next"], los["y_int_next"], **TOL)
            np.testing.assert_allclose(out["e_y"], los["e_y"], **TOL)
            np.testing.assert_allclose(out["psi_d"], los["psi_d"], **TOL)
        else:  # the LOS integral is held and its outputs are zero off path mode
            np.testing.assert_allclose(out["y_int_next"], a["y_int"], **TOL)
            assert out["e_y"][0] == 0.0 and out["psi_d"][0] == 0.0


def test_control_stack_follows_a_line_in_path_mode(rt) -> None:
    """The hardware loop's stack: path references by name, the vessel converges onto the line.

    From 0.8 m to starboard of the line, ILOS overshoots (its integral winds up while the
    cross-track error is large: sigma = 0.1) and then settles; after 150 s (more than ten LOS
    time constants Delta / U ~ 12 s) the vessel is on the line at the commanded speed.
    """
    stack = ControlStack(rt, observer="truth", mode="path")
    plant = rt["voyager_3dof_rk4_step"]
    B = rt.manifest.layout.B
    x = np.array([-15.0, 0.8, 0.0, 0.0, 0.0, 0.0])
    stack.reset(x[:3])
    ref = {"wp_from": np.array([-15.0, 0.0]), "wp_to": np.array([15.0, 0.0]), "U_d": [0.2]}
    ys = []
    for n in range(150 * 50):
        out = stack.tick(x_true=x, commands=False, **(ref if n == 0 else {}))
        for _ in range(2):
            x = np.array(plant(x=x, tau=B @ out.f, nu_c=np.zeros(2))["x_next"])
        ys.append(x[1])
    assert min(ys) > -0.25 and abs(x[1]) < 0.005
    assert abs(x[3] - 0.2) < 0.002 and abs(x[2]) < 0.005
    assert stack.n_rejected == {}
    stack.tick(x_true=x, wp_to=np.array([40.0, 0.0]))  # outside the basin: rejected, kept
    assert stack.n_rejected == {"wp_to:envelope": 1}


# ------------------------------------------------------------------ a mission of all kinds
R_ACC = 0.6


def _mixed(**kwargs) -> Scenario:
    legs = (
        Goal(eta=(-10.0, -1.5, 0.0), hold_s=2.0),
        VelocitySegment(nu=(0.2, 0.0, 0.0), duration_s=20.0, ramp_s=3.0, settle_s=3.0),
        PathLeg(
            waypoints=((-6.0, -1.5), (3.0, -1.5), (3.0, 1.5), (-4.0, 1.5)),
            speed_m_s=0.2,
            acceptance_radius_m=R_ACC,
            timeout_s=120.0,
        ),
        Goal(eta=(-4.0, 1.5, math.pi)),
    )
    opts = {
        "observer": "truth",
        "mocap": MocapConfig(pos_std_m=0.0, yaw_std_rad=0.0),
        "x0": (-10.0, -1.5, 0.0, 0.0, 0.0, 0.0),
        **kwargs,
    }
    return Scenario(name="mixed", vessel="voyager", legs=legs, **opts)


@pytest.fixture(scope="module")
def mixed_run(rt):
    return run(_mixed(), rt)


def test_mission_of_three_kinds_passes_and_logs_its_modes(mixed_run) -> None:
    r, log = mixed_run, mixed_run.log
    assert r.passed, [leg.passed for leg in r.metrics.legs]
    assert r.metrics.kinds == ("dp", "velocity", "path", "dp")
    modes = [Mode.parse(k) for k in ("dp", "velocity", "path", "dp")]
    leg = log["leg"].astype(int)
    for k, code in enumerate(modes):  # the mode channel follows the leg kinds
        assert np.all(log["mode"][leg == k] == code)
    assert [(s.mode_from, s.mode_to) for s in r.metrics.switches] == [
        ("dp", "velocity"),
        ("velocity", "path"),
        ("path", "dp"),
    ]
    kinds = [m["kind"] for m in log.meta["mission_legs"]]
    assert kinds == ["dp", "velocity", "path", "dp"] and all(
        m["passed"] for m in log.meta["mission_legs"]
    )
    # path references only on the path leg, DP goals only on DP legs
    assert np.all(np.isfinite(log["wp_from"][leg == 2])) and np.all(np.isnan(log["U_d"][leg != 2]))
    assert np.all(np.isnan(log["goal"][(leg == 1) | (leg == 2)]))


def test_mode_switches_are_bumpless(mixed_run) -> None:
    """Each switch: no per-tick change of tau_cmd above 0.05 N (N m) within the 2 s blend
    window, although the load moves by far more than that over the window where the two
    controllers' loads differ (the multiplexer spreads the transfer over its blend time)."""
    log = mixed_run.log
    t, tau, mode = log["t"], log["tau_cmd"], log["mode"]
    step = np.abs(np.diff(tau, axis=0)).max(axis=1)
    switch_ticks = np.flatnonzero(np.diff(mode) != 0) + 1
    assert switch_ticks.size == 3
    spread = []
    for n in switch_ticks:
        w = slice(n - 1, n + round(2.0 / (t[1] - t[0])))
        assert step[w].max() < 0.05, (t[n], step[w].max())
        spread.append(np.abs(tau[w.stop] - tau[n - 1]).max() / step[w].max())
    assert max(spread) > 10.0  # at least one switch moved the load a lot, smoothly
    for s in mixed_run.metrics.switches:  # the metric the report prints agrees
        assert s.tau_jump < 0.05


def test_path_leg_cross_track_within_the_los_bound(mixed_run) -> None:
    """True cross-track error of the path leg against the active segment.

    Started on the first segment (heading along it, no disturbance, true state fed back),
    ILOS keeps ``|e_y|`` below 2 cm. After a waypoint switch ``|e_y| <= R`` (the vessel
    turns from abeam of a point ``R`` before the corner) and LOS kinematics
    ``e_y' = -U e_y / sqrt(Delta^2 + e_y^2)`` shrink it at least as ``exp(-U t / sqrt(Delta^2
    + R^2))``: after the leg's settle time it must be within ``R`` times that factor.
    """
    log = mixed_run.log
    leg = log["leg"].astype(int)
    on = np.flatnonzero((leg == 2) & np.isfinite(log["wp_from"][:, 0]))
    wf, wt = log["wp_from"][on], log["wp_to"][on]
    e_y = path_cross_track(log["x"][on, :2], wf, wt)[0]
    seg = np.cumsum(np.r_[0, np.any(np.diff(wf, axis=0) != 0, axis=1)])
    assert seg.max() == 2  # three segments flown
    assert np.abs(e_y[seg == 0]).max() < 0.02
    p = fleet.load("voyager")
    delta = default_gains(p, controller_rate_hz=50.0).los.lookahead
    pl = _mixed().legs[2]
    bound = R_ACC * math.exp(-pl.speed_m_s * pl.settle_s / math.hypot(delta, R_ACC))
    t = log["t"][on]
    for k in (1, 2):
        tk, ek = t[seg == k], e_y[seg == k]
        assert abs(ek[0]) == pytest.approx(R_ACC, abs=0.05)  # the switch geometry
        late = tk >= tk[0] + pl.settle_s
        if late.any():
            assert np.abs(ek[late]).max() <= bound, (k, np.abs(ek[late]).max(), bound)
    m = mixed_run.metrics.legs[2]
    assert m.passed and m.cross_track_max_m <= bound and m.time_to_last_s is not None


def test_legacy_scenarios_have_no_mission_channels(rt) -> None:
    from gnc.sim.scenario import four_corner

    s = four_corner("voyager", max_duration_s=2.0)
    assert "legs" not in s.to_dict() and not s.is_mission
    log = run(s, rt).log
    assert "mode" not in log and "wp_from" not in log and "mission_legs" not in log.meta
    assert np.all(log["e_y"] == 0.0)  # DP mode: the LOS outputs are zero


# ------------------------------------------------------------------ the example files
@pytest.mark.parametrize("name", ["transit_then_dp", "path_lap"])
def test_example_missions_pass_on_the_basin_plant(rt, name: str) -> None:
    s = apply_preset(Scenario.from_toml(EXAMPLES / f"{name}.toml"), "basin")
    r = run(s, rt)
    assert r.passed, [(leg.index, leg.passed) for leg in r.metrics.legs]
    assert len(r.metrics.switches) == 1


# ------------------------------------------------------------------ the sequencer
def test_sequencer_switches_waypoints_abeam_and_hands_over_at_once() -> None:
    leg = PathLeg(waypoints=((0.0, 0.0), (10.0, 0.0), (10.0, 3.0)), acceptance_radius_m=1.0)
    seq = MissionSequencer(
        (leg, Goal(eta=(10.0, 3.0, 1.5))), (0, 0, 0, 0, 0, 0), control_dt=0.02, basin=Basin()
    )
    x = np.zeros(6)
    seq.update(0.0, x)
    assert seq.mode == "path" and seq.reset_integral and seq.U_d[0] == 0.0  # ramp from rest
    np.testing.assert_array_equal(seq.wp_to, [10.0, 0.0])
    seq.update(0.02, np.array([8.9, 2.0, 0, 0, 0, 0]))  # along 8.9 < 10 - 1: same segment
    assert seq.segment == 0 and not seq.reset_integral
    seq.update(0.04, np.array([9.0, 1.0, 0, 0, 0, 0]))  # abeam of 1 m before the corner
    assert seq.segment == 1 and seq.reset_integral
    np.testing.assert_array_equal(seq.wp_from, [10.0, 0.0])
    seq.update(60.0, np.array([9.5, 2.0, 0, 0, 0, 0]))  # end of the last segment: DP at once
    assert seq.mode == "dp" and seq.leg == 1
    np.testing.assert_array_equal(seq.eta_r, [10.0, 3.0, 1.5])
    assert seq.results[0].passed and seq.results[0].t_end == 60.0


def test_sequencer_path_timeout_and_velocity_ramp_from_the_plan() -> None:
    legs = (
        PathLeg(waypoints=((0.0, 0.0), (10.0, 0.0)), speed_m_s=0.25, timeout_s=5.0),
        VelocitySegment(nu=(0.1, 0.0, 0.0), duration_s=10.0, ramp_s=4.0, settle_s=1.0),
    )
    seq = MissionSequencer(legs, (0, 0, 0, 0, 0, 0), control_dt=0.02, basin=Basin())
    seq.update(0.0, np.zeros(6))
    seq.update(5.0, np.zeros(6))  # timed out, never near the end
    assert not seq.results[0].passed and seq.mode == "velocity"
    # the velocity leg starts from the path leg's planned speed (0.25 m/s) and ramps down
    np.testing.assert_allclose(seq.nu_d, [0.25, 0.0, 0.0])
    seq.update(7.0, np.zeros(6))  # half-way through the 4 s ramp: the smoothstep's midpoint
    np.testing.assert_allclose(seq.nu_d, [0.175, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(seq.nu_d_dot[0], -0.15 * 30 / 16 / 4.0, atol=1e-12)
    seq.update(15.0, np.zeros(6))
    assert seq.done and seq.results[1].passed


def test_a_mission_log_plots(mixed_run, tmp_path: Path) -> None:
    from gnc.sim.mission_plots import mission_figure
    from gnc.sim.plots import plot_run

    paths = plot_run(mixed_run.log, None, tmp_path)
    assert [p.name for p in paths] == ["trajectory.png", "errors.png", "thrusters.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
    fig = mission_figure(mixed_run.log)
    assert fig.axes[0].get_ylabel() == "mode" and len(fig.axes) == 4
