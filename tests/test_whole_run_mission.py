"""Whole runs of missions and velocity profiles (gnc.whole_run_mission, gnc.sim.batch).

Oracles: the NumPy mission sequencer (`gnc.sim.mission.MissionSequencer`) for the symbolic
update, tick by tick on random missions and estimate walks; the per-period harness
(`gnc.sim.loop.run`, the same compiled period driven from Python) for whole runs: same
scenario and seed, every log channel within 1e-12, the same per-leg results, metrics and
verdicts.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_whole_run import _assert_same_run

from gnc.rt import runtime
from gnc.rt.whole_run_layout import MSTATE, REF_NAMES, leg_rows
from gnc.sim.batch import _leg_table, run_whole
from gnc.sim.loop import mission_sequencer, mode_codes, run
from gnc.sim.scenario import Goal, PathLeg, Scenario, VelocitySegment
from gnc.whole_run_mission import mission_update_function

X0 = (-12.0, -2.0, 0.0, 0.0, 0.0, 0.0)


def _random_legs(rng: np.random.Generator) -> tuple:
    legs = []
    for _ in range(int(rng.integers(2, 5))):
        kind = rng.choice(["dp", "velocity", "path"])
        if kind == "dp":
            eta = (rng.uniform(-12, -6), rng.uniform(-2, 2), rng.uniform(-3, 3))
            legs.append(Goal(eta=eta, hold_s=float(rng.choice([0.0, 0.1])),
                             timeout_s=float(rng.uniform(0.3, 1.5))))  # fmt: skip
        elif kind == "velocity":
            legs.append(VelocitySegment(
                nu=(float(rng.uniform(0, 0.1)), 0.0, float(rng.uniform(-0.05, 0.05))),
                duration_s=float(rng.uniform(0.2, 1.0)), ramp_s=float(rng.choice([0.0, 0.3])),
                settle_s=0.0,
            ))  # fmt: skip
        else:
            n = int(rng.integers(2, 5))
            wp = tuple((float(rng.uniform(-12, -6)), float(rng.uniform(-2, 2))) for _ in range(n))
            legs.append(PathLeg(waypoints=wp, acceptance_radius_m=float(rng.uniform(0.3, 1.0)),
                                timeout_s=float(rng.uniform(0.5, 2.0)), ramp_s=0.5))  # fmt: skip
    return tuple(legs)


def test_symbolic_mission_update_follows_mission_sequencer():
    """Random missions and estimate walks: the symbolic update takes the same legs, modes,
    references, segments and integral resets, tick by tick, as `MissionSequencer`."""
    rng = np.random.default_rng(11)
    L, W = 4, 6
    f = mission_update_function(L, W)
    codes = mode_codes("pid")
    handovers = resets = 0
    for trial in range(6):
        try:
            sc = Scenario(name="r", vessel="voyager", x0=X0, legs=_random_legs(rng))
        except Exception:  # a velocity leg dead-reckoned out of the basin: draw again
            continue
        ref = mission_sequencer(sc)
        table = _leg_table(sc, leg_rows(W), L, W)
        m = np.zeros(len(MSTATE) + L)
        refs = np.concatenate([[0.0], X0[:3], X0[3:], np.zeros(8)])
        eta = np.array(X0[:3]) + rng.normal(0, 0.05, 3)
        for i in range(300):
            t = i * 0.02
            target = ref.eta_r[:2] if ref.mode == "dp" else ref.wp_to
            eta[:2] += 0.05 * (target - eta[:2]) + rng.normal(0, 0.05, 2)
            eta[2] += rng.normal(0, 0.05)
            x_hat = np.concatenate([eta, np.zeros(3)])
            leg_before = ref.leg
            ref.update(t, x_hat)
            out = f(m, refs, t, x_hat, table, len(sc.legs))
            m_n, refs_n, done = (np.asarray(v).ravel() for v in out)
            assert bool(done[0]) == (leg_before >= len(sc.legs)), (trial, i)
            assert m_n[0] == ref.leg, (trial, i)
            want = {"mode": [codes[ref.mode]], "eta_r": ref.eta_r, "nu_d": ref.nu_d,
                    "nu_d_dot": ref.nu_d_dot, "wp_from": ref.wp_from, "wp_to": ref.wp_to,
                    "U_d": ref.U_d}  # fmt: skip
            off = 0
            for name, n in REF_NAMES:
                assert np.array_equal(refs_n[off : off + n], want[name]), (trial, i, name)
                off += n
            assert bool(m_n[MSTATE.index("reset")]) == ref.reset_integral, (trial, i)
            if ref.reset_integral:
                assert m_n[MSTATE.index("segment")] == ref.segment, (trial, i)
                resets += 1
            handovers += ref.leg - leg_before > 1
            m, refs = m_n, refs_n
            if ref.done:
                break
        passed = m[len(MSTATE) : len(MSTATE) + len(ref.results)] > 0.5
        assert list(passed) == [r.passed for r in ref.results], trial
    assert resets > 0 and handovers > 0, "the draws should switch segments and hand over twice"


def _mission() -> Scenario:
    """A start already at its first goal (held at once: the hand-over to the transit in the
    first tick), a transit, a path leg with a waypoint switch, DP at its end."""
    legs = (
        Goal(eta=X0[:3], hold_s=0.0, timeout_s=5.0),
        VelocitySegment(nu=(0.2, 0.0, 0.0), duration_s=6.0, ramp_s=2.0, settle_s=1.0),
        PathLeg(
            waypoints=((-10.5, -2.0), (-8.5, -2.0), (-8.5, -1.0)),
            acceptance_radius_m=0.5,
            timeout_s=30.0,
            settle_s=2.0,
        ),
        Goal(eta=(-8.5, -1.0, 1.5707963267948966), hold_s=1.0, timeout_s=6.0),
    )
    return Scenario(name="mission", vessel="voyager", x0=X0, legs=legs)


def _assert_same_mission(ref, got):
    _assert_same_run(ref, got)
    assert ref.log.meta["mission_legs"] == got.log.meta["mission_legs"]


def test_mission_whole_run_equals_harness(voyager_library):
    """DP, velocity and path legs, two seeds in one batched call, against the harness."""
    sc = _mission()
    rt = runtime.load(voyager_library)
    whole = run_whole(sc, seeds=[0, 1], batch=2)
    for seed, got in zip((0, 1), whole, strict=True):
        ref = run(sc.with_(seed=seed), rt)
        _assert_same_mission(ref, got)
    legs = whole[0].log.meta["mission_legs"]
    assert [leg["kind"] for leg in legs[:3]] == ["dp", "velocity", "path"]
    assert legs[0]["t_end"] == 0.0 and legs[1]["t_start"] == 0.0  # handed over in tick 0
    assert len(set(whole[0].log["mode"].tolist())) == 3  # dp, velocity and path modes ran


def test_velocity_profile_whole_run_equals_harness(voyager_library):
    segments = (
        VelocitySegment(nu=(0.1, 0.0, 0.0), duration_s=4.0, ramp_s=1.0, settle_s=1.0),
        VelocitySegment(nu=(0.1, 0.0, 0.05), duration_s=4.0, ramp_s=0.0, settle_s=1.0),
    )
    sc = Scenario(name="profile", vessel="voyager", x0=X0, segments=segments, seed=3)
    (got,) = run_whole(sc, batch=1)
    _assert_same_run(run(sc, runtime.load(voyager_library)), got)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["transit_then_dp", "path_lap"])
def test_example_missions_whole_run_equal_harness(voyager_library, name):
    """The shipped example missions, whole, against the harness."""
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "scenarios" / f"{name}.toml"
    sc = Scenario.from_toml(path)
    (got,) = run_whole(sc, batch=1)
    _assert_same_mission(run(sc, runtime.load(voyager_library)), got)


@pytest.mark.slow
def test_campaign_on_a_mission_runs_whole(voyager_library, tmp_path):
    """A campaign over a mission base scenario, executor ``whole``: the harness's rows."""
    import dataclasses
    from pathlib import Path

    from gnc.campaign.runner import run_campaign
    from gnc.campaign.spec import CampaignSpec
    from gnc.campaign.store import CampaignStore

    base = Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "transit_then_dp.toml"
    path = tmp_path / "mission.toml"
    path.write_text(
        f'name = "mission"\nscenario = "{base}"\nmethod = "lhs"\nsamples = 2\nseed = 3\n'
        "keep_worst = 0\n[fixed]\nmax_duration_s = 50.0\n[parameters]\n"
        '"mocap.latency_s" = { distribution = "choice", values = [0.0, 0.04] }\n'
        '"legs[1].hold_s" = { distribution = "uniform", low = 1.0, high = 3.0 }\n'
        '[[requirements]]\nname = "saturation_2s"\nformula = "always(once[0:2](sat < 0.99))"\n'
    )
    rows = {}
    for executor in ("harness", "whole"):
        spec = dataclasses.replace(CampaignSpec.from_toml(path), executor=executor)
        run_campaign(spec, tmp_path / executor, jobs=1, library=voyager_library)
        rows[executor] = {r["run_id"]: r for r in CampaignStore(tmp_path / executor).rows()}
    assert len(rows["harness"]) == 2
    for run_id, r in rows["harness"].items():
        w = rows["whole"][run_id]
        assert (w["executor"], r["executor"]) == ("whole", "harness")
        assert r["metric.legs_total"] == 3.0
        for key, v in r.items():
            if key.startswith(("metric.", "rob.", "pass.")):
                assert w[key] == pytest.approx(v, rel=0, abs=1e-12, nan_ok=True), key
