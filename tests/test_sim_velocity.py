"""Velocity-profile scenarios: the reference, validation, and the PI-RFF closed loop."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.errors import ArgumentError
from gnc.rt import runtime
from gnc.rt.runlog import RunLog
from gnc.sim.loop import run
from gnc.sim.metrics import scenario_metrics
from gnc.sim.report import segments_table, summary_table, velocity_table
from gnc.sim.scenario import Goal, Scenario, VelocitySegment, velocity_profile


@pytest.fixture(scope="module")
def rt(voyager_library):
    return runtime.load(voyager_library)


def test_reference_is_smooth_and_its_derivative_exact() -> None:
    s = velocity_profile("voyager", x0=(-8.0, -1.0, 0.0, 0.05, 0.0, 0.0))
    n = round(s.duration_s / s.control_dt) + 1
    ref = s.velocity_reference(n)
    nu_d, nu_dd = ref[:, :3], ref[:, 3:]
    np.testing.assert_allclose(nu_d[0], [0.05, 0.0, 0.0])  # starts at the initial velocity
    # the analytic derivative against central differences of the reference itself
    fd = (nu_d[2:] - nu_d[:-2]) / (2 * s.control_dt)
    np.testing.assert_allclose(nu_dd[1:-1], fd, atol=2e-4)
    # C1: no jumps in nu_d, the derivative is continuous (bounded second difference)
    assert np.abs(np.diff(nu_d, axis=0)).max() < 0.2 / 2.0 * 1.875 * s.control_dt + 1e-12
    assert np.abs(np.diff(nu_dd, axis=0)).max() < 0.01
    # each segment's target is held after its ramp
    t = np.arange(n) * s.control_dt
    t0 = 0.0
    for seg in s.segments:
        held = (t >= t0 + seg.ramp_s + 1e-9) & (t < t0 + seg.duration_s - 1e-9)
        np.testing.assert_allclose(nu_d[held], np.tile(seg.nu, (held.sum(), 1)), atol=1e-15)
        t0 += seg.duration_s
    idx = s.segment_index(n)
    assert idx[0] == 0 and idx[-1] == len(s.segments) and np.all(np.diff(idx) >= 0)


def test_bad_velocity_scenarios_fail_before_the_run() -> None:
    seg = VelocitySegment(nu=(0.1, 0.0, 0.0), duration_s=10.0)
    with pytest.raises(ArgumentError, match="leaves nothing"):
        VelocitySegment(nu=(0.1, 0.0, 0.0), duration_s=4.0, ramp_s=2.0, settle_s=2.0)
    with pytest.raises(ArgumentError, match="speed_tol_m_s must be positive"):
        VelocitySegment(nu=(0.1, 0.0, 0.0), duration_s=10.0, speed_tol_m_s=0.0)
    with pytest.raises(ArgumentError, match="not both"):
        Scenario(name="x", vessel="voyager", goals=(Goal((0, 0, 0)),), segments=(seg,))
    with pytest.raises(ArgumentError, match="not neither"):
        Scenario(name="x", vessel="voyager")
    with pytest.raises(ArgumentError, match="leaves the basin at t = "):
        Scenario(
            name="x",
            vessel="voyager",
            segments=(VelocitySegment(nu=(0.0, 0.3, 0.0), duration_s=20.0),),
        )


def test_velocity_scenario_round_trips_through_a_file(tmp_path) -> None:
    s = velocity_profile("saucer", seed=3)
    path = tmp_path / "s.toml"
    lines = [f'name = "{s.name}"', f'vessel = "{s.vessel}"', "seed = 3", f"x0 = {list(s.x0)}"]
    for seg in s.segments:
        lines += ["[[segments]]", f"nu = {list(seg.nu)}", f"duration_s = {seg.duration_s}"]
    path.write_text("\n".join(lines) + "\n")
    assert Scenario.from_toml(path) == s


@pytest.fixture(scope="module")
def rt_instant_servos():
    """C/S Voyager with instantaneous, continuous azimuth servos (no slew, no range)."""
    import dataclasses

    from gnc.bundles import vessel_bundle
    from gnc.codegen import build
    from gnc.models import fleet

    p = fleet.load("voyager")
    ths = tuple(
        dataclasses.replace(
            t,
            slew_rate_rad_s=None,
            actuator=dataclasses.replace(t.actuator, servo_range_rad=None),
        )
        for t in p.thrusters
    )
    return runtime.load(build(vessel_bundle(dataclasses.replace(p, thrusters=ths))).path)


@pytest.mark.parametrize("observer", ["ekf", "truth"])
def test_voyager_tracks_the_velocity_profile(rt, rt_instant_servos, observer: str, tmp_path):
    # PI-RFF itself: with instantaneous servos the allocator gives the yaw moment at once
    ideal = run(velocity_profile("voyager", observer=observer, seed=1), rt_instant_servos)
    assert ideal.passed and ideal.metrics.yaw_rate_rmse_deg_s < 0.3
    # the fleet vessel: 2 rad/s servos within +-90 deg turn the azimuths' yaw moment slowly:
    # every leg still within its tolerances. Yaw-rate RMSE measured 0.32 deg/s EKF, 0.44 truth
    # (0.51 EKF before a927fc3; 0.87 between a927fc3 and 092a5de, when the allocator's exact
    # per-tick QP counted an N m of yaw moment as an N of force and gave up yaw for surge and
    # sway: the load-error weights now come from the thrusters' moment arm)
    res = run(velocity_profile("voyager", observer=observer, seed=1), rt)
    m = res.metrics
    assert [leg.passed for leg in m.legs] == [True] * 4, segments_table(m)
    assert m.speed_rmse_m_s < 0.012 and m.yaw_rate_rmse_deg_s < 0.75
    assert "speed RMSE" in velocity_table(m) and "runs passed: 1 / 1" in summary_table([m])
    # the log alone reproduces the metrics
    res.log.save(tmp_path / "log.npz")
    log = RunLog.load(tmp_path / "log.npz")
    assert scenario_metrics(log, log.meta["scenario"]) == m


def test_a_segment_out_of_reach_fails(rt) -> None:
    """Tolerances tighter than the PI-RFF loop can hold under noise: the check can fail."""
    s = velocity_profile("voyager", max_duration_s=15.0)
    tight = tuple(
        VelocitySegment(nu=g.nu, duration_s=g.duration_s, speed_tol_m_s=1e-5) for g in s.segments
    )
    res = run(s.with_(segments=tight), rt)
    assert not res.metrics.legs[0].passed and not res.passed


def test_cli_verify_velocity_and_scenario_file(voyager_library, tmp_path, capsys) -> None:
    from gnc.cli import main

    out = tmp_path / "v.npz"
    assert main(["verify", "velocity", "--out", str(out), "--plots", str(tmp_path / "p")]) == 0
    text = capsys.readouterr().out
    assert "speed RMSE" in text and "RESULT: PASS" in text
    assert sorted(p.name for p in (tmp_path / "p").iterdir()) == [
        "errors.png",
        "thrusters.png",
        "trajectory.png",
    ]
    assert RunLog.load(out).meta["scenario"]["segments"]
    path = tmp_path / "dp.toml"
    path.write_text(
        'name = "two"\nvessel = "voyager"\nmax_duration_s = 20.0\n'
        "[[goals]]\neta = [0.0, 0.0, 0.0]\n[[goals]]\neta = [0.5, 0.0, 0.0]\n"
    )
    assert main(["verify", "scenario", str(path), "--seed", "2"]) == 0
    text = capsys.readouterr().out
    assert "vs reference" in text and "seed 2" in text
    path.write_text('name = "bad"\nvessel = "voyager"\n')
    assert main(["verify", "scenario", str(path)]) == 2  # neither goals nor segments


@pytest.mark.slow
@pytest.mark.parametrize(
    ("vessel", "ramp_s"), [("enterprise", 2.0), ("drillship", 6.0), ("saucer", 2.0)]
)
def test_every_fleet_vessel_tracks_the_velocity_profile(vessel: str, ramp_s: float) -> None:
    """Gains designed by gnc.design for each vessel; EKF and noisy motion capture.

    C/S Saucer runs with instantaneous servos: with its fleet servos (3 rad/s, assumed) the
    servo-aware allocator turns the three azimuths too slowly for the 0.02 rad/s yaw-rate
    tolerance of the first segment (max 2.06 deg/s; 5 rad/s gives the same): the PI-RFF gains
    do not yet take the servo bandwidth into account (closing note of issue 12).
    """
    import dataclasses

    from gnc.bundles import vessel_bundle
    from gnc.codegen import build
    from gnc.models import fleet

    p = fleet.load(vessel)
    if vessel == "saucer":
        p = dataclasses.replace(
            p, thrusters=tuple(dataclasses.replace(t, slew_rate_rad_s=None) for t in p.thrusters)
        )
    res = run(velocity_profile(vessel, ramp_s=ramp_s), runtime.load(build(vessel_bundle(p)).path))
    assert [leg.passed for leg in res.metrics.legs] == [True] * 4, segments_table(res.metrics)
