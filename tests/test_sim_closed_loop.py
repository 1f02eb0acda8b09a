"""The closed-loop harness: the 4-corner DP test through the compiled bundle."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.rt import runtime
from gnc.rt.runlog import RunLog
from gnc.sim.loop import run
from gnc.sim.metrics import compute_metrics
from gnc.sim.report import metrics_table
from gnc.sim.scenario import Disturbance, four_corner, four_corner_distinct_headings
from gnc.sim.verify import build_vessel_library, run_many


@pytest.fixture(scope="module")
def voyager_rt(voyager_library):
    return runtime.load(voyager_library)


def test_four_corner_voyager_with_ekf_and_noisy_mocap_passes(voyager_rt, tmp_path) -> None:
    res = run(four_corner("voyager", observer="ekf", seed=1), voyager_rt)
    m = res.metrics
    assert [leg.passed for leg in m.legs] == [True] * 6
    # Both error references are computed; the published figures are the tracking errors.
    assert m.vs_reference.position_rmse_m < m.vs_goal.position_rmse_m
    assert m.vs_reference.position_rmse_m < 0.062  # published simulation figure
    assert m.vs_reference.yaw_rmse_deg < 1.0
    table = metrics_table(m, vessel="voyager")
    assert "vs reference" in table and "paper sim" in table
    assert "published figures are tracking errors against the reference-filter trajectory" in table
    # The log alone reproduces the metrics (saved, loaded, recomputed).
    res.log.save(tmp_path / "log")
    log = RunLog.load(tmp_path / "log")
    again = compute_metrics(log, log.meta["scenario"]["goals"])
    assert again == m
    assert log.meta["bundle_hash"] == voyager_rt.hash
    assert log.units["tau_cmd"] == "N, N, N m"
    # The sequencer (on the estimate) and the log's recomputation (on the truth) agree.
    assert [leg["passed"] for leg in log.meta["sequencer_legs"]] == [leg.passed for leg in m.legs]


def test_distinct_headings_and_current(voyager_rt) -> None:
    """A distinct heading at every corner, and a constant current of 0.03 m/s."""
    s = four_corner_distinct_headings("voyager", disturbance=Disturbance(current_ned=(0.02, 0.02)))
    res = run(s, voyager_rt)
    assert res.passed
    assert res.metrics.vs_reference.position_rmse_m < 0.05


def test_compiled_and_casadi_runs_agree(voyager_rt) -> None:
    """The same closed loop through the CasADi Functions and through the compiled library."""
    from gnc.bundles import vessel_bundle
    from gnc.codegen import casadi_runtime
    from gnc.models import fleet

    s = four_corner("voyager", seed=2, max_duration_s=12.0)
    compiled = run(s, voyager_rt).log
    symbolic = run(s, casadi_runtime(vessel_bundle(fleet.load("voyager")))).log
    assert len(compiled) == len(symbolic) == 601
    for name in ("x", "x_hat", "eta_d", "tau_cmd", "tau_ach", "f"):
        a, b = compiled[name], symbolic[name]
        assert np.abs(a - b).max() <= 1e-9 * max(1.0, np.abs(b).max()), name


def test_seeded_runs_in_a_process_pool(voyager_library) -> None:
    scenarios = [four_corner("voyager", seed=k, max_duration_s=10.0) for k in range(2)]
    results = run_many(scenarios, jobs=2)
    assert len(results) == 2
    a, b = (r.log["x_hat"] for r in results)
    assert not np.array_equal(a, b)  # different noise realisations
    again = run_many(scenarios[:1], jobs=1)[0].log["x_hat"]
    assert np.array_equal(again, a)  # a seed reproduces its run


@pytest.mark.slow
@pytest.mark.parametrize("vessel", ["enterprise", "drillship", "saucer"])
def test_every_fleet_vessel_completes_the_test(vessel: str) -> None:
    """Gains designed by gnc.design for each vessel; EKF and noisy motion capture."""
    lib = build_vessel_library(vessel, plant_dt=0.01, control_dt=0.02)
    res = run(four_corner(vessel), runtime.load(lib))
    assert [leg.passed for leg in res.metrics.legs] == [True] * 6


def test_stack_rejects_nan_pose_and_observes_alone(voyager_rt) -> None:
    from gnc.observers.filters import MeasurementWarning
    from gnc.rt.stack import ControlStack

    stack = ControlStack(voyager_rt, observer="ekf")
    stack.reset(np.zeros(3))
    with pytest.warns(MeasurementWarning, match="rejected \\(1 so far\\)"):
        out = stack.tick(eta_r=np.zeros(3), pose=np.array([np.nan, 0.0, 0.0]))
    assert stack.n_invalid == 1 and not out.pose_accepted
    assert np.all(np.isfinite(out.x_hat)) and np.all(np.isfinite(out.f))
    # Observer alone: the estimate follows a displaced pose, the controller is not run.
    z_pid = stack.state_part("z_pid").copy()
    for _ in range(100):
        x_hat = stack.observe(np.array([0.05, -0.02, 0.01]), tau_applied=np.zeros(3))
    assert np.allclose(x_hat[:3], [0.05, -0.02, 0.01], atol=5e-3)
    assert np.array_equal(stack.state_part("z_pid"), z_pid)
    # A 1 m jump is gated.
    stack.observe(np.array([1.05, -0.02, 0.01]))
    assert stack.n_gated == 1 and abs(stack.out.x_hat[0] - 0.05) < 5e-3
