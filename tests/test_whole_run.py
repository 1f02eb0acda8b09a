"""Whole runs in one compiled call (gnc.whole_run, gnc.sim.batch) against the Python harness.

Oracles: the NumPy goal sequencer (`gnc.rt.sequencer.GoalSequencer`) and angle wrap for the
symbolic ones; the per-period harness (`gnc.sim.loop.run`, the same compiled period called
from Python) for whole runs: same scenario and seed, every log channel within 1e-12, the
same metrics and verdict.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from gnc.errors import ArgumentError
from gnc.rt import runtime
from gnc.rt.angles import wrap_angle
from gnc.rt.sequencer import GoalSequencer
from gnc.sim.batch import run_whole, whole_run_library
from gnc.sim.loop import run
from gnc.sim.presets import apply_preset
from gnc.sim.scenario import four_corner
from gnc.whole_run import GOAL_FIELDS, goal_sequencer_function, py_wrap_angle

TOL = 1e-12


def test_symbolic_wrap_is_bit_identical_to_wrap_angle():
    a = ca.MX.sym("a")
    f = ca.Function("w", [a], [py_wrap_angle(a)])
    rng = np.random.default_rng(3)
    values = [0.0, -0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 2 * math.pi, 1e-300]
    values += list(rng.uniform(-40, 40, 300)) + list(rng.normal(0, 1e-3, 50) + math.pi)
    for v in values:
        assert float(f(v)) == wrap_angle(float(v)), v


def test_symbolic_sequencer_follows_goal_sequencer():
    """Random estimate walks: the symbolic update picks the same legs, goals and results."""
    rng = np.random.default_rng(7)
    G = 8
    f = goal_sequencer_function(G)
    for trial in range(4):
        n = int(rng.integers(1, 6))
        poses = rng.uniform(-1, 1, (n, 3))
        tol, ytol = rng.uniform(0.1, 0.3, n), rng.uniform(0.05, 0.2, n)
        hold, timeout = rng.uniform(0.0, 0.3, n), rng.uniform(0.5, 2.0, n)
        ref = GoalSequencer(poses, tol, ytol, hold, timeout, pos_margin_m=0.02)
        goals = np.zeros((len(GOAL_FIELDS), G))
        goals[:3, :n] = poses.T
        goals[3:, :n] = [ref.pos_inside, ref.yaw_inside, ref.hold, ref.timeout]
        seq = np.zeros(4)
        eta = poses[0] + rng.normal(0, 0.1, 3)
        ended = []
        for i in range(400):
            t = i * 2 * 0.01
            target = ref.goal
            eta = eta + 0.2 * (target - eta) + rng.normal(0, 0.02, 3)
            leg_before = ref.leg
            goal_ref = ref.update(t, eta)
            seq_n, goal, held, done = (np.asarray(v).ravel() for v in f(seq, t, eta, goals, n))
            assert int(seq_n[0]) == ref.leg, (trial, i)
            assert np.array_equal(goal, goal_ref)
            assert bool(done[0]) == (leg_before >= n)
            if ref.leg > leg_before:
                ended.append((t, bool(held[0])))
            seq = seq_n
        assert ended == [(r.t_end, r.passed) for r in ref.results]
        assert ref.done, "the walk should finish every leg"


def _assert_same_run(ref, got):
    a, b = ref.log, got.log
    assert set(a.data) == set(b.data)
    for key in a.data:
        x, y = np.asarray(a[key], float), np.asarray(b[key], float)
        assert x.shape == y.shape, key
        assert np.array_equal(np.isnan(x), np.isnan(y)), key
        both = ~np.isnan(x)
        assert np.max(np.abs(x[both] - y[both]), initial=0.0) <= TOL, key
    assert ref.metrics == got.metrics
    assert ref.passed == got.passed
    for key in ("sequencer_legs", "mocap_dropped", "pose_gated", "scenario"):
        assert a.meta[key] == b.meta[key], key


def test_whole_run_equals_harness_ideal_plant(voyager_library):
    """4-corner, ideal 6 DOF plant, EKF: seeds 0 and 1 in one batched call, seed 0 alone."""
    sc = four_corner("voyager")
    rt = runtime.load(voyager_library)
    whole = run_whole(sc, seeds=[0, 1], batch=2)
    (alone,) = run_whole(sc, batch=2)
    for seed, got in zip((0, 1), whole, strict=True):
        _assert_same_run(run(sc.with_(seed=seed), rt), got)
    _assert_same_run(whole[0], alone)
    path = whole_run_library(sc, batch=2).rt.path  # the library just used, loaded from its file
    (loaded,) = run_whole(sc, batch=2, library=path)
    _assert_same_run(whole[0], loaded)
    with pytest.raises(ArgumentError, match="n_ticks is 18001, not 1001"):
        run_whole(sc.with_(max_duration_s=20.0), batch=2, library=path)
    assert whole[0].log["x"].shape != whole[1].log["x"].shape or not np.array_equal(
        whole[0].log["x"], whole[1].log["x"]
    ), "two seeds gave the same run"


@pytest.mark.slow
def test_whole_run_equals_harness_basin_plant(_session_codegen_cache):
    """4-corner on the basin preset (random loads, varying current, 100 Hz mocap with
    latency and dropouts, actuator dynamics) with a thruster failure."""
    from gnc.sim.verify import build_vessel_library

    sc = apply_preset(four_corner("voyager"), "basin")
    sc = sc.with_(thruster_failures=((40.0, "tunnel"),))
    rt = runtime.load(build_vessel_library("voyager", plant_dt=0.01, control_dt=0.02))
    (got,) = run_whole(sc, batch=2)
    assert got.log.meta["mocap_dropped"] > 0
    _assert_same_run(run(sc, rt), got)


@pytest.mark.slow
def test_whole_run_equals_harness_passive_observer_3dof(voyager_library):
    """The passive observer on the 3 DOF ideal plant, with a constant load and a current."""
    from gnc.sim.scenario import Disturbance

    sc = four_corner("voyager", timeout_s=30.0).with_(
        observer="passive",
        plant_dof=3,
        seed=5,
        disturbance=Disturbance(force_ned=(0.2, -0.1, 0.0), current_ned=(0.02, 0.01)),
    )
    (got,) = run_whole(sc, batch=1)
    _assert_same_run(run(sc, runtime.load(voyager_library)), got)


def test_unsupported_scenarios_are_refused():
    hifi = four_corner("voyager").with_(plant={"kind": "hifi"})
    with pytest.raises(ArgumentError, match="hifi"):
        run_whole(hifi)


def test_fold_code_grows_with_log_of_the_length(tmp_path):
    """The generated C of a 10,000-period run is about that of a 100-period run (no unroll)."""
    from gnc.bundles import vessel_bundle
    from gnc.models import fleet
    from gnc.whole_run import whole_run_function

    b = vessel_bundle(fleet.load("voyager"))
    tl = b.manifest.ticks["voyager_3dof_tick_truth"]
    period = b[tl.period["3"]]
    sizes = []
    for n in (100, 10_000):
        f, _lay = whole_run_function(
            period, [(p.name, p.size) for p in tl.ref], n_ticks=n, steps=2, history=4,
            n_goals_max=8,
        )  # fmt: skip
        cg = ca.CodeGenerator(f"w{n}.c")
        cg.add(f)
        cg.generate(str(tmp_path) + "/")
        sizes.append((tmp_path / f"w{n}.c").stat().st_size)
    assert sizes[1] < 1.1 * sizes[0], sizes
