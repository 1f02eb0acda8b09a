"""The run figures (`sim.plots`): built from synthetic logs (with and without the basin plant's
channels) and from a short real closed-loop run; checked on their artists.

The synthetic logs are made here with known properties (a constant 0.01 m reference error, a
leg that fails on heading, forces that vanish over a window), so every expected value below
comes from the construction, not from the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gnc.models import fleet
from gnc.rt.angles import wrap_angle
from gnc.sim import plots
from gnc.sim.metrics import compute_metrics, legs_from_log
from gnc.sim.thruster_plots import SATURATION_GID
from gnc.sim.thruster_series import (
    NEAR_ZERO_FORCE_FRACTION,
    azimuth_motion,
    masked_angles,
    servo_target,
    thruster_layout,
)

BASIN = {"x_min": -16.0, "x_max": 16.0, "y_min": -3.2, "y_max": 3.2}
GOALS = [
    {"eta": (0.0, 0.0, 0.0), "pos_tol_m": 0.25, "yaw_tol_rad": 0.1, "hold_s": 1.0, "timeout_s": 5},
    {"eta": (2.0, 1.0, 0.0), "pos_tol_m": 0.25, "yaw_tol_rad": 0.1, "hold_s": 1.0, "timeout_s": 40},
    {"eta": (2.0, 1.0, 1.5), "pos_tol_m": 0.3, "yaw_tol_rad": 0.1, "hold_s": 1.0, "timeout_s": 40},
]
DT = 0.02
#: Leg boundaries of the synthetic DP log [s]: leg 0 on [0, 1), 1 on [1, 30), 2 on [30, 59).
LEG_START = (0.0, 1.0, 30.0, 59.0)
#: Window with zero port-azimuth force [s].
ZERO_WINDOW = (10.0, 12.0)
REF_OFFSET_M = 0.01


def _lag(u: np.ndarray, tau_s: float) -> np.ndarray:
    """Discrete first-order lag (forward Euler), sample by sample."""
    y = np.zeros_like(u)
    a = DT / tau_s
    for n in range(1, u.shape[0]):
        y[n] = y[n - 1] + a * (u[n - 1] - y[n - 1])
    return y


def _slew(alpha: np.ndarray, rate: float) -> np.ndarray:
    y = np.zeros_like(alpha)
    for n in range(1, alpha.shape[0]):
        y[n] = y[n - 1] + np.clip(wrap_angle(alpha[n] - y[n - 1]), -rate * DT, rate * DT)
    return wrap_angle(y)


def _voyager_forces(t: np.ndarray) -> np.ndarray:
    """Voyager layout [tunnel, port_Fx, port_Fy, starboard_Fx, starboard_Fy] [N]."""
    f = np.zeros((t.size, 5))
    f[:, 0] = 1.2 * np.sin(0.3 * t)  # beyond the +/-1 N limits at its peaks
    mag = 0.5 * (1.0 + np.sin(0.5 * t))  # touches zero every 4 pi s
    mag[(t >= ZERO_WINDOW[0]) & (t < ZERO_WINDOW[1])] = 0.0
    th = 0.1 * t
    f[:, 1], f[:, 2] = mag * np.cos(th), mag * np.sin(th)
    f[:, 3], f[:, 4] = 0.3 * np.cos(-0.5), 0.3 * np.sin(-0.5)
    return f


def _dp_log(*, basin: bool) -> tuple[dict, dict]:
    t = np.arange(0.0, 60.0 + DT / 2, DT)
    n = t.size
    leg = np.searchsorted(np.array(LEG_START[1:]), t, side="right").astype(float)
    goal = np.array([GOALS[min(int(k), 2)]["eta"] for k in leg], dtype=float)
    x = np.zeros((n, 6))
    # Leg 1: a smooth transit to goal 1 over 20 s; leg 2: the heading stops 0.5 rad short.
    s = np.clip((t - 1.0) / 20.0, 0.0, 1.0)
    blend = 0.5 - 0.5 * np.cos(np.pi * s)
    x[:, 0], x[:, 1] = 2.0 * blend, 1.0 * blend
    x[:, 2] = np.where(t >= 30.0, 1.0 * np.clip((t - 30.0) / 10.0, 0.0, 1.0), 0.0)
    x[:, 3] = np.gradient(x[:, 0], DT)
    x[:, 5] = np.gradient(x[:, 2], DT)
    eta_d = x[:, :3].copy()
    eta_d[:, 0] += REF_OFFSET_M  # a constant 0.01 m reference error, north
    nu_d = x[:, 3:].copy()
    rng = np.random.default_rng(1)
    x_hat = x + rng.normal(0.0, 1e-3, size=x.shape)
    f = _voyager_forces(t)
    alpha = np.column_stack([np.arctan2(f[:, 2], f[:, 1]), np.arctan2(f[:, 4], f[:, 3])])
    arrays = {
        "t": t, "x": x, "x_hat": x_hat, "eta_d": eta_d, "nu_d": nu_d, "goal": goal,
        "leg": leg, "f": f, "alpha": alpha, "health": np.ones((n, 3)),
    }  # fmt: skip
    if basin:
        f_act = np.clip(f, -1.0, 1.0)
        f_act = _lag(f_act, 0.3)
        arrays["f_act"] = f_act
        arrays["alpha_cmd"] = alpha
        arrays["alpha_act"] = np.column_stack([_slew(alpha[:, j], 1.0) for j in range(2)])
        health = np.ones((n, 3))
        health[(t >= 40.0) & (t < 45.0), 0] = 0.0  # the tunnel fails for 5 s
        arrays["health"] = health
    scenario = {
        "name": "synthetic", "vessel": "voyager", "goals": GOALS, "segments": [],
        "basin": BASIN, "observer": "ekf",
        "plant": {"kind": "basin"} if basin else {"kind": "ideal"},
    }  # fmt: skip
    meta = {
        "scenario": scenario,
        "vessel_display_name": "C/S Voyager",
        "force_labels": ["tunnel", "port_Fx", "port_Fy", "starboard_Fx", "starboard_Fy"],
        "thruster_names": ["tunnel", "port", "starboard"],
        "azimuth_names": ["port", "starboard"],
    }
    return arrays, meta


@pytest.fixture(params=[False, True], ids=["ideal", "basin"])
def dp_log(request: pytest.FixtureRequest) -> tuple[dict, dict]:
    return _dp_log(basin=request.param)


def _line(ax, label: str):
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert found, f"no line {label!r} in {[ln.get_label() for ln in ax.get_lines()]}"
    return found[0]


def _visible_axes(fig) -> list:
    return [ax for ax in fig.axes if ax.axison]


def _assert_units_on_axes(fig) -> None:
    """Every visible axes has a y label with a unit; the bottom row an x label with one."""
    for ax in _visible_axes(fig):
        assert "[" in ax.get_ylabel() and "]" in ax.get_ylabel(), ax.get_ylabel()
        if ax.get_xlabel():
            assert "[" in ax.get_xlabel(), ax.get_xlabel()
    assert any(ax.get_xlabel() for ax in _visible_axes(fig))


# --- trajectory ---------------------------------------------------------------------------


def _check_trajectory(fig, x: np.ndarray, goals: list[dict]) -> None:
    overview, zoom = fig.axes[0], fig.axes[1]
    for ax in (overview, zoom):
        assert ax.get_xlabel() == "east y [m]"
        assert ax.get_ylabel() == "north x [m]"
        assert ax.get_aspect() == 1.0
        walls = [
            p for p in ax.patches if type(p).__name__ == "Rectangle" and p.get_linewidth() >= 2
        ]
        assert walls, "basin walls not drawn"
        w = walls[0]
        assert w.get_xy() == (BASIN["y_min"], BASIN["x_min"])  # east on the horizontal axis
        assert w.get_width() == pytest.approx(BASIN["y_max"] - BASIN["y_min"])
        assert w.get_height() == pytest.approx(BASIN["x_max"] - BASIN["x_min"])
    track = _line(zoom, "vessel (true position)")
    np.testing.assert_array_equal(track.get_xdata(), x[:, 1])  # east
    np.testing.assert_array_equal(track.get_ydata(), x[:, 0])  # north
    circles = [p for p in zoom.patches if type(p).__name__ == "Circle"]
    assert len(circles) == len(goals)
    want = sorted((g["eta"][1], g["eta"][0], g["pos_tol_m"]) for g in goals)
    got = sorted((*c.center, c.get_radius()) for c in circles)
    np.testing.assert_allclose(got, want)
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "tolerance" in legend and "basin" in legend


def test_trajectory_is_north_up_east_right(dp_log) -> None:
    arrays, meta = dp_log
    fig = plots.trajectory_figure(arrays, meta)
    _check_trajectory(fig, arrays["x"], GOALS)
    # Mixed tolerances: the legend says so instead of naming one radius.
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "position tolerance of the leg" in legend
    plots.pyplot().close(fig)


def test_heading_arrows_point_along_the_heading() -> None:
    plt = plots.pyplot()
    fig, ax = plt.subplots()
    q = plots.heading_arrows(ax, [0.0, 0.0], [0.0, 0.0], [0.0, math.pi / 2], length_m=1.0)
    # Heading 0 points north (up: +v), heading 90 deg points east (right: +u).
    np.testing.assert_allclose(q.U, [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(q.V, [1.0, 0.0], atol=1e-12)
    plt.close(fig)


def test_simulate_command_plots_north_up(tmp_path, monkeypatch) -> None:
    """`gnc simulate --plot` draws with the same convention (east horizontal, north up)."""
    from matplotlib.figure import Figure

    from gnc.cli.simulate import plot_trajectory

    captured = []
    monkeypatch.setattr(Figure, "savefig", lambda self, *a, **k: captured.append(self))
    t = np.linspace(0.0, 5.0, 6)
    x = np.zeros((6, 6))
    x[:, 0] = np.linspace(0.0, 1.0, 6)  # north
    x[:, 1] = np.linspace(0.0, -2.0, 6)  # east
    plot_trajectory(tmp_path / "p.png", t, x, 3, "test")
    ax = captured[0].axes[0]
    assert ax.get_xlabel() == "east y [m]" and ax.get_ylabel() == "north x [m]"
    np.testing.assert_array_equal(ax.get_lines()[0].get_xdata(), x[:, 1])
    np.testing.assert_array_equal(ax.get_lines()[0].get_ydata(), x[:, 0])


# --- errors -------------------------------------------------------------------------------


def test_errors_reference_on_its_own_axis_with_legs(dp_log) -> None:
    arrays, meta = dp_log
    fig = plots.errors_figure(arrays, meta)
    _assert_units_on_axes(fig)
    axes = np.array(fig.axes).reshape(4, 2)
    ref = axes[0, 0].get_lines()[0]
    np.testing.assert_allclose(ref.get_ydata(), REF_OFFSET_M, rtol=1e-12)
    # Its own scale: the 0.01 m error is not squashed under the metres of the vs-goal error.
    assert axes[0, 0].get_ylim()[1] < 0.05
    assert axes[1, 0].get_ylim()[1] > 1.0
    m = compute_metrics(arrays, GOALS)
    assert f"RMSE {m.vs_reference.position_rmse_m:.4f} m" in ref.get_label()
    assert m.vs_reference.position_rmse_m == pytest.approx(REF_OFFSET_M)
    # Leg shading: one span per leg, the failed leg (2: heading 0.5 rad short) tinted and named.
    legs = legs_from_log(arrays, GOALS)
    assert [leg.passed for leg in legs] == [True, True, False]
    spans = [p for p in axes[0, 0].patches if type(p).__name__ == "Rectangle"]
    assert len(spans) == len(legs)
    failed = [p for p in spans if p.get_facecolor()[:3] != spans[0].get_facecolor()[:3]]
    failed = [p for p in failed if p.get_facecolor()[0] > 0.95 and p.get_facecolor()[1] < 0.9]
    assert len(failed) == 1
    x0, x1 = failed[0].get_x(), failed[0].get_x() + failed[0].get_width()
    assert (x0, x1) == pytest.approx((legs[2].t_start, legs[2].t_end))
    assert any("FAIL" in t.get_text() for t in axes[0, 0].texts)
    # Estimate minus truth, north, on its own axes.
    est = axes[3, 0].get_lines()[1]  # [0] is the zero line
    np.testing.assert_allclose(est.get_ydata(), arrays["x_hat"][:, 0] - arrays["x"][:, 0])
    plots.pyplot().close(fig)


# --- thrusters ----------------------------------------------------------------------------


def _saturation_levels(ax) -> list[float]:
    return sorted(
        float(ln.get_ydata()[0]) for ln in ax.get_lines() if ln.get_gid() == SATURATION_GID
    )


def test_thrusters_saturation_lines_at_the_fleet_limits(dp_log) -> None:
    arrays, meta = dp_log
    fig = plots.thrusters_figure(arrays, meta)
    _assert_units_on_axes(fig)
    axes = np.array(fig.axes).reshape(3, 2)
    params = fleet.load("voyager")
    by_name = {t.name: t for t in params.thrusters}
    assert _saturation_levels(axes[0, 0]) == pytest.approx(
        [by_name["tunnel"].force_min_N, by_name["tunnel"].force_max_N]
    )
    for j, name in ((1, "port"), (2, "starboard")):
        assert _saturation_levels(axes[j, 0]) == pytest.approx([by_name[name].force_max_N])
    actual = [ln for ln in axes[1, 0].get_lines() if ln.get_label() == "actual (plant)"]
    if "f_act" in arrays:
        np.testing.assert_allclose(
            actual[0].get_ydata(), np.hypot(arrays["f_act"][:, 1], arrays["f_act"][:, 2])
        )
    else:
        assert actual == []  # ideal plant: commanded only
    plots.pyplot().close(fig)


def test_thruster_limits_from_the_meta_override_the_fleet(dp_log) -> None:
    arrays, meta = dp_log
    meta = {**meta, "thruster_limits": {"tunnel": (-0.4, 0.7), "port": {"force_max_N": 0.8}}}
    fig = plots.thrusters_figure(arrays, meta)
    axes = np.array(fig.axes).reshape(3, 2)
    assert _saturation_levels(axes[0, 0]) == pytest.approx([-0.4, 0.7])
    assert _saturation_levels(axes[1, 0]) == pytest.approx([0.8])
    plots.pyplot().close(fig)


def test_azimuth_angles_are_masked_where_the_force_is_near_zero(dp_log) -> None:
    arrays, meta = dp_log
    fig = plots.thrusters_figure(arrays, meta)
    ax = np.array(fig.axes).reshape(3, 2)[1, 1]  # port azimuth angle
    t, f = arrays["t"], arrays["f"]
    mag = np.hypot(f[:, 1], f[:, 2])
    threshold = NEAR_ZERO_FORCE_FRACTION * fleet.load("voyager").thrusters[1].force_max_N
    for gid, thrust, alpha in (
        ("alpha_cmd", mag, arrays.get("alpha_cmd", arrays["alpha"])[:, 0]),
        ("alpha_act", None, arrays.get("alpha_act", np.zeros((t.size, 2)))[:, 0]),
    ):
        lines = [ln for ln in ax.get_lines() if ln.get_gid() == gid]
        if gid == "alpha_act" and "alpha_act" not in arrays:
            assert lines == []
            continue
        if thrust is None:
            thrust = np.hypot(arrays["f_act"][:, 1], arrays["f_act"][:, 2])
        xd, yd = np.asarray(lines[0].get_xdata()), np.asarray(lines[0].get_ydata())
        keep = np.isfinite(xd)  # drop the NaN points that break the line at +/-180 deg
        np.testing.assert_allclose(xd[keep], t)
        y = yd[keep]
        small = thrust < threshold
        assert small[(t >= ZERO_WINDOW[0]) & (t < ZERO_WINDOW[1])].all()
        assert np.isnan(y[small]).all()
        want = np.degrees(wrap_angle(alpha[~small]))
        if gid == "alpha_cmd" and "alpha_act" in arrays:
            # Basin plant: the command as the servo angle that realises it within Voyager's
            # +/-90 deg servo range (the opposite angle, thrust reversed, beyond it).
            assert fleet.load("voyager").thrusters[1].actuator.servo_range_rad == pytest.approx(
                (-np.pi / 2, np.pi / 2)
            )
            want = np.where(np.abs(want) > 90.0, want - np.sign(want) * 180.0, want)
        np.testing.assert_allclose(y[~small], want, atol=1e-9)
    plots.pyplot().close(fig)


def test_vectored_thrusters_single_column() -> None:
    """Enterprise (tunnel + two Voith-Schneider): components with box limits, no angles."""
    t = np.arange(0.0, 10.0, DT)
    f = np.column_stack([np.sin(t), *(0.5 * np.cos(k * t) for k in range(1, 5))])
    arrays = {"t": t, "f": f}
    labels = ["tunnel", "vsp_port_Fx", "vsp_port_Fy", "vsp_starboard_Fx", "vsp_starboard_Fy"]
    meta = {"scenario": {"name": "s", "vessel": "enterprise"}, "force_labels": labels}
    fig = plots.thrusters_figure(arrays, meta)
    assert len(fig.axes) == 3
    vsp = fleet.load("enterprise").thrusters[1]
    assert _saturation_levels(fig.axes[1]) == pytest.approx([vsp.force_min_N, vsp.force_max_N])
    np.testing.assert_array_equal(_line(fig.axes[1], "Fy commanded").get_ydata(), f[:, 2])
    plots.pyplot().close(fig)


def test_layout_from_labels_when_the_vessel_is_unknown() -> None:
    meta = {
        "scenario": {"vessel": "not_in_the_fleet"},
        "force_labels": ["bow", "a_Fx", "a_Fy", "v_Fx", "v_Fy"],
        "azimuth_names": ["a"],
    }
    layout = thruster_layout(meta)
    assert [(t.name, t.kind, t.index, t.force_max_N) for t in layout] == [
        ("bow", "fixed", 0, None),
        ("a", "azimuth", 1, None),
        ("v", "vectored", 3, None),
    ]


# --- thruster series helpers --------------------------------------------------------------


def test_masked_angles_threshold_and_series_maximum() -> None:
    a = np.array([1.0, 2.0, 3.0, 4.0])
    thrust = np.array([0.5, 0.019, 0.02, -0.5])
    np.testing.assert_array_equal(masked_angles(a, thrust, 1.0), [1.0, np.nan, 3.0, 4.0])
    # Unknown maximum: 2 % of the largest |thrust| (0.5 -> 0.01).
    np.testing.assert_array_equal(masked_angles(a, thrust, None), a)


def test_servo_target_reverses_into_the_range() -> None:
    deg = np.array([0.0, 89.0, 91.0, 179.0, -100.0, -180.0])
    got = np.degrees(servo_target(np.radians(deg), (-np.pi / 2, np.pi / 2)))
    np.testing.assert_allclose(got, [0.0, 89.0, -89.0, -1.0, 80.0, 0.0], atol=1e-9)
    # An asymmetric range clips what even the reversed angle cannot reach.
    got = np.degrees(servo_target(np.radians([100.0]), (-np.radians(30.0), np.radians(60.0))))
    np.testing.assert_allclose(got, [-30.0], atol=1e-9)
    np.testing.assert_allclose(servo_target(np.array([4.0]), None), [4.0 - 2 * np.pi])


def test_azimuth_motion_closed_form() -> None:
    # A constant-rate sweep of 0.5 rad/s for 10 s at 50 Hz, crossing +/-pi twice.
    t = np.arange(0.0, 10.0 + 1e-9, 0.02)
    m = azimuth_motion(wrap_angle(2.5 + 0.5 * t), 0.02, jump_deg=0.5)
    assert m.travel_deg == pytest.approx(np.degrees(5.0))
    assert m.max_step_deg == pytest.approx(np.degrees(0.01))
    assert m.max_rate_deg_s == pytest.approx(np.degrees(0.5))
    assert m.n_jumps == t.size - 1  # every 0.57 deg step exceeds 0.5 deg


def test_actuator_table_counts_jumps_and_lag() -> None:
    from gnc.sim.report import actuator_table

    arrays, meta = _dp_log(basin=True)
    lines = actuator_table(arrays, meta).splitlines()
    tunnel = lines[2].split()
    assert tunnel[0] == "tunnel"
    # The tunnel command (1.2 sin 0.3t) is at or beyond its 1 N limit for this share of time.
    want = 100.0 * np.mean(np.abs(arrays["f"][:, 0]) >= 1.0 - 1e-3)
    assert float(tunnel[2]) == pytest.approx(want, abs=0.05)
    port_cmd, port_act = lines[3].split(), lines[4].split()
    assert port_cmd[0] == "port" and port_cmd[-4] == "cmd" and port_act[0] == "act"
    # The actual angle is slew-limited to 1 rad/s: at most 1.146 deg per 0.02 s sample.
    assert float(port_act[2]) <= np.degrees(1.0 * DT) + 0.005  # printed to 0.01 deg
    assert int(port_act[3]) == 0
    assert int(port_cmd[-1]) >= 2  # the commanded angle jumps into and out of the zero window
    assert float(port_act[1]) <= float(port_cmd[-3])
    ideal, ideal_meta = _dp_log(basin=False)
    assert actuator_table(ideal, ideal_meta).splitlines()[3].split()[3] == "-"  # no f_act


# --- velocity runs and the PNGs -----------------------------------------------------------


def _velocity_log() -> tuple[dict, dict]:
    seg = {"ramp_s": 2.0, "settle_s": 3.0, "speed_tol_m_s": 0.02, "yaw_rate_tol_rad_s": 0.02}
    segments = [{"nu": (0.2, 0.0, 0.0), "duration_s": 10.0, **seg},
                {"nu": (0.0, 0.0, 0.1), "duration_s": 10.0, **seg}]  # fmt: skip
    t = np.arange(0.0, 20.0 + DT / 2, DT)
    nu_d = np.zeros((t.size, 3))
    nu_d[t < 10.0, 0] = 0.2
    nu_d[t >= 10.0, 2] = 0.1
    x = np.zeros((t.size, 6))
    x[:, 3:] = nu_d + 0.005
    x[t >= 15.0, 5] += 0.05  # segment 1 fails its yaw-rate tolerance
    x[:, 0] = np.cumsum(x[:, 3]) * DT
    arrays = {
        "t": t, "x": x, "x_hat": x + 1e-3, "nu_d": nu_d, "f": np.full((t.size, 5), 0.1),
        "leg": np.where(t < 10.0, 0.0, 1.0),
    }  # fmt: skip
    meta = {
        "scenario": {"name": "v", "vessel": "voyager", "goals": [], "segments": segments,
                     "basin": BASIN},
        "force_labels": ["tunnel", "port_Fx", "port_Fy", "starboard_Fx", "starboard_Fy"],
        "azimuth_names": ["port", "starboard"],
    }  # fmt: skip
    return arrays, meta


def test_velocity_figure_shades_segments() -> None:
    arrays, meta = _velocity_log()
    fig = plots.velocity_figure(arrays, meta)
    _assert_units_on_axes(fig)
    axes = np.array(fig.axes).reshape(3, 2)
    assert [t.get_text() for t in axes[0, 0].texts] == ["segment 0", "segment 1 FAIL"]
    np.testing.assert_array_equal(
        _line(axes[0, 0], "reference nu_d").get_ydata(), 0.2 * (arrays["t"] < 10.0)
    )
    plots.pyplot().close(fig)


def test_plot_run_writes_three_pngs(tmp_path) -> None:
    arrays, meta = _dp_log(basin=True)
    paths = plots.plot_run(arrays, meta, tmp_path / "dp")
    v_arrays, v_meta = _velocity_log()
    paths += plots.plot_run(v_arrays, v_meta, tmp_path / "velocity")
    assert [p.name for p in paths] == ["trajectory.png", "errors.png", "thrusters.png"] * 2
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_save_figure_refuses_other_formats(tmp_path) -> None:
    from gnc.errors import ArgumentError

    fig = plots.pyplot().figure()
    with pytest.raises(ArgumentError, match="PNG"):
        plots.save_figure(fig, tmp_path / "x.pdf")
    plots.pyplot().close(fig)


# --- a short real run ---------------------------------------------------------------------


@pytest.fixture(scope="module")
def real_log(voyager_library):
    from gnc.rt import runtime
    from gnc.sim.loop import run
    from gnc.sim.scenario import four_corner

    rt = runtime.load(voyager_library)
    return run(four_corner("voyager", max_duration_s=12.0), rt).log


def test_figures_from_a_real_run(real_log, tmp_path) -> None:
    log = real_log
    x = np.asarray(log["x"])
    goals = list(log.meta["scenario"]["goals"])
    fig = plots.trajectory_figure(log)
    _check_trajectory(fig, x, goals)
    legend = " ".join(t.get_text() for t in fig.legends[0].get_texts())
    assert "radius 0.25 m" in legend  # one tolerance for every goal of the 4-corner test
    plots.pyplot().close(fig)
    fig = plots.errors_figure(log)
    _assert_units_on_axes(fig)
    e = np.hypot(*(x[:, :2] - np.asarray(log["eta_d"])[:, :2]).T)
    np.testing.assert_allclose(fig.axes[0].get_lines()[0].get_ydata(), e)
    plots.pyplot().close(fig)
    fig = plots.thrusters_figure(log)
    _assert_units_on_axes(fig)
    axes = np.array(fig.axes).reshape(3, 2)
    assert _saturation_levels(axes[1, 0]) == pytest.approx([1.0])
    f = np.asarray(log["f"])
    small = np.hypot(f[:, 1], f[:, 2]) < NEAR_ZERO_FORCE_FRACTION * 1.0
    line = next(ln for ln in axes[1, 1].get_lines() if ln.get_gid() == "alpha_cmd")
    xd, yd = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    y = yd[np.isfinite(xd)]
    assert np.isnan(y[small]).all() and np.isfinite(y[~small]).all()
    plots.pyplot().close(fig)
    paths = plots.plot_run(log, None, tmp_path)
    assert all(p.stat().st_size > 10_000 for p in paths)
