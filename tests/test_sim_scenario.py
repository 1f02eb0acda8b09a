"""Scenario validation (fails before the run) and the goal sequencer."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gnc.errors import ArgumentError, ParameterError
from gnc.rt.sequencer import GoalSequencer
from gnc.sim.scenario import Goal, MocapConfig, Scenario, four_corner, four_corner_distinct_headings


def test_four_corner_matches_the_lab_sequence() -> None:
    s = four_corner("voyager")
    poses = [g.eta for g in s.goals]
    assert poses[0] == (-1.5, -1.5, 0.0) and poses[1] == (1.5, -1.5, 0.0)
    assert poses[3] == pytest.approx((1.5, 1.5, math.radians(45)))
    assert all(g.pos_tol_m == 0.25 and g.yaw_tol_rad == 0.1 and g.hold_s == 1.0 for g in s.goals)
    headings = [g.eta[2] for g in four_corner_distinct_headings().goals[:4]]
    assert len(set(headings)) == 4


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"vessel": "titanic"}, "unknown vessel 'titanic'; the fleet has: drillship"),
        ({"max_duration_s": -5.0}, "max_duration_s must be positive"),
        (
            {"goals": (Goal(eta=(0, 0, 0)), Goal(eta=(20.0, 0.0, 0.0)))},
            "goal 1 at (20.0, 0.0) m lies outside the basin",
        ),
        ({"control_rate_hz": 30.0}, "control_rate_hz = 30.0 Hz must divide the plant rate 100 Hz"),
        (
            {"mocap": MocapConfig(rate_hz=40.0)},
            "mocap.rate_hz = 40.0 Hz must divide the plant rate",
        ),
        ({"observer": "kalman"}, "observer must be one of 'ekf', 'passive', 'truth', got 'kalman'"),
    ],
)
def test_bad_scenarios_fail_before_the_run(change: dict, message: str) -> None:
    with pytest.raises(ArgumentError, match=message.replace("(", r"\(").replace(")", r"\)")):
        four_corner("voyager").with_(**change)


def test_bad_goal_tolerances() -> None:
    with pytest.raises(ArgumentError, match="pos_tol_m must be positive, got 0.0"):
        Goal(eta=(0, 0, 0), pos_tol_m=0.0)
    with pytest.raises(ArgumentError, match="yaw_tol_rad must be positive"):
        Goal(eta=(0, 0, 0), yaw_tol_rad=-0.1)


def test_scenario_round_trips_through_dict_and_toml(tmp_path) -> None:
    s = four_corner("voyager", seed=3)
    assert Scenario.from_dict(s.to_dict()) == s
    f = tmp_path / "s.toml"
    f.write_text(
        'name = "square"\nvessel = "voyager"\ncontrol_rate_hz = 50.0\n'
        "[[goals]]\neta = [0.0, 0.0, 0.0]\n[[goals]]\neta = [1.0, 0.0, 1.57]\npos_tol_m = 0.1\n"
    )
    s2 = Scenario.from_toml(f)
    assert s2.goals[1].pos_tol_m == 0.1 and s2.steps_per_control == 2
    f.write_text('name = "x"\nvessel = "voyager"\ncolour = "red"\n[[goals]]\neta = [0, 0, 0]\n')
    with pytest.raises(ArgumentError, match=f"scenario file {f}: unknown key colour; allowed"):
        Scenario.from_toml(f)
    f.write_bytes(b'name = "\xff"\n')
    with pytest.raises(ParameterError, match="UTF-8"):
        Scenario.from_toml(f)
    with pytest.raises(ArgumentError, match="latency_s must be a finite number"):
        MocapConfig(latency_s=float("nan"))


def test_sequencer_holds_then_advances_and_times_out() -> None:
    seq = GoalSequencer(np.array([[0, 0, 0], [1, 0, 0]]), 0.25, 0.1, 1.0, 5.0)
    dt = 0.1
    t = 0.0
    for _ in range(10):  # inside for 0.9 s: not yet
        seq.update(t, np.array([0.1, 0.0, 0.05]))
        t += dt
    assert seq.leg == 0
    seq.update(t, np.array([0.1, 0.0, 0.05]))
    assert seq.leg == 1 and seq.results[0].passed
    while not seq.done:  # never reaches the second goal: times out after 5 s
        seq.update(t, np.array([0.0, 0.0, 0.0]))
        t += dt
    assert not seq.results[1].passed
    assert seq.results[1].t_end - seq.results[1].t_start == pytest.approx(5.0, abs=dt)


def test_sequencer_wraps_yaw() -> None:
    seq = GoalSequencer(np.array([[0, 0, math.pi]]), 0.25, 0.1, 0.0, 5.0)
    seq.update(0.0, np.array([0.0, 0.0, -math.pi + 0.05]))
    assert seq.done and seq.results[0].passed


def test_sequencer_margin_shrinks_the_tolerance() -> None:
    strict = GoalSequencer(np.array([[0, 0, 0]]), 0.25, 0.1, 0.0, 5.0, pos_margin_m=0.01)
    strict.update(0.0, np.array([0.245, 0.0, 0.0]))
    assert not strict.done
    strict.update(0.1, np.array([0.235, 0.0, 0.0]))
    assert strict.done
    with pytest.raises(ArgumentError, match="margins must be non-negative and below"):
        GoalSequencer(np.array([[0, 0, 0]]), 0.25, 0.1, 0.0, 5.0, pos_margin_m=0.3)
