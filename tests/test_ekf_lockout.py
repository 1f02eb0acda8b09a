"""The EKF's recovering pose gate (issue 18, item 4): it must not lock itself out.

A lock-out (the definition used throughout): valid poses rejected without a break for 5 s or
more, or an estimate more than 0.5 m from the true position at the end of the run.

Layers: the generated ``update_pose_recover`` against the formulas of `gnc.observers.ekf`
(counter, inflation, re-initialisation), the stack's observer-only path against the fused
tick, a genuine 5 m motion-capture step through the stack and the compiled plant, and
30-minute closed-loop DP runs on the compiled vessel bundle (a few seeds here, the 20-seed
sweep over noise mismatches behind ``slow``). The pre-fix code (plain gate, commit 5ced068)
locks out on the same runs: 1, 1 and 7 of the 20 seeds at 1, 1.5 and 2x noise (rejection runs
up to 47, 47 and 228 s, estimates up to 2.8, 2.8 and 6.8 m off); seeds 0, 1 and 6 at 2x, the
default-run check, rejected every pose for 50, 29 and 228 s. With the recovering gate: 0 of
60, the longest rejection run 5 poses (1.4 s with dropouts), estimates within 0.1 m. The
default run checks seeds 1 and 6 at 2x.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gnc.models import VesselModel, fleet
from gnc.observers.ekf import RECOVERY, GateRecovery, ekf_functions, nis_gate
from gnc.tick import OBSERVER_STATE_SIZE

P = fleet.load("voyager")
DT = 0.02
R = np.diag([0.002, 0.002, 0.0035]) ** 2
GATE = nis_gate(0.9999, 3)

#: Lock-out thresholds (module docstring).
LOCK_REJECT_S = 5.0
LOCK_END_ERROR_M = 0.5


@pytest.fixture(scope="module")
def fs():
    return ekf_functions(VesselModel(P, dof=3), dt=DT)


def _P_steady() -> np.ndarray:
    A = np.array([[1.0, 0.2, 0.0, 0.5, 0.1, 0.0]] * 6) * 1e-3
    return np.diag([1e-3, 1e-3, 2e-3, 8e-3, 6e-3, 1e-2]) ** 2 + 0.1 * A @ A.T


def _call(f, **kw) -> dict:
    out = f.call({k: np.asarray(v, dtype=float) for k, v in kw.items()})
    return {k: (np.array(v).reshape(()) if v.numel() == 1 else np.array(v)) for k, v in out.items()}


def test_accepted_pose_is_the_plain_update_and_clears_the_count(fs) -> None:
    x = np.array([0.1, -0.2, 0.3, 0.05, 0.0, 0.01])
    Pm = _P_steady()
    z = x[:3] + np.array([0.001, -0.002, 0.001])
    plain = _call(fs.update_pose, x=x, P=Pm, z=z, R=R, gate=GATE)
    rec = _call(fs.update_pose_recover, x=x, P=Pm, c=7.0, z=z, R=R, gate=GATE)
    assert float(plain["accepted"]) == 1.0 and float(rec["accepted"]) == 1.0
    np.testing.assert_allclose(rec["x_next"], plain["x_next"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(rec["P_next"], plain["P_next"], rtol=0, atol=1e-18)
    assert float(rec["c_next"]) == 0.0 and float(rec["reinit"]) == 0.0


def test_rejection_run_counts_inflates_then_reinitialises(fs) -> None:
    """The sequence of the module docstring, step by step, on a 5 m outlier."""
    rec = RECOVERY
    x = np.array([1.0, 2.0, 2 * math.pi + 0.1, 0.05, -0.02, 0.01])  # heading unwrapped
    Pm = _P_steady()
    z = np.array([1.0, 7.0, 0.12])
    c, P_k = 0.0, Pm.copy()
    for k in range(1, rec.n_reinit):
        out = _call(fs.update_pose_recover, x=x, P=P_k, c=c, z=z, R=R, gate=GATE)
        assert float(out["accepted"]) == 0.0 and float(out["reinit"]) == 0.0, k
        assert float(out["c_next"]) == k
        np.testing.assert_array_equal(out["x_next"].ravel(), x)
        inflated = rec.n_inflate <= k < rec.n_inflate + rec.max_inflations
        want = (rec.inflation if inflated else 1.0) * P_k
        np.testing.assert_allclose(out["P_next"], want, rtol=1e-14, atol=0)
        c, P_k = float(out["c_next"]), out["P_next"]
    np.testing.assert_allclose(P_k, rec.inflation**rec.max_inflations * Pm, rtol=1e-13)
    out = _call(fs.update_pose_recover, x=x, P=P_k, c=c, z=z, R=R, gate=GATE)
    assert float(out["accepted"]) == 1.0 and float(out["reinit"]) == 1.0
    assert float(out["c_next"]) == 0.0
    x_re = out["x_next"].ravel()
    np.testing.assert_allclose(x_re[:2], z[:2], rtol=0, atol=1e-15)
    assert x_re[2] == pytest.approx(2 * math.pi + 0.12, abs=1e-12)  # continuous heading
    np.testing.assert_array_equal(x_re[3:], x[3:])  # velocity kept
    P_re = out["P_next"]
    want = np.zeros((6, 6))
    want[:3, :3] = R
    want[3:, 3:] = P_k[3:, 3:] + np.eye(3) * rec.velocity_std[0] ** 2
    np.testing.assert_allclose(P_re, want, rtol=1e-14, atol=1e-20)


def test_inflation_recovers_a_marginal_drift_with_a_kalman_update(fs) -> None:
    """A drift a few times the gate's radius is accepted after inflation, not re-initialised."""
    Pm = _P_steady()
    x = np.zeros(6)
    S = Pm[:3, :3] + R
    z = np.linalg.cholesky(S) @ np.ones(3) * math.sqrt(GATE)  # NIS = 3 x the gate
    c, P_k, n = 0.0, Pm, 0
    while True:
        out = _call(fs.update_pose_recover, x=x, P=P_k, c=c, z=z, R=R, gate=GATE)
        n += 1
        if float(out["accepted"]) > 0.5:
            break
        c, P_k = float(out["c_next"]), out["P_next"]
    assert float(out["reinit"]) == 0.0 and RECOVERY.n_inflate < n < RECOVERY.n_reinit
    # the accepted step is the Kalman update on the inflated covariance
    plain = _call(fs.update_pose, x=x, P=P_k, z=z, R=R, gate=np.inf)
    np.testing.assert_allclose(out["x_next"], plain["x_next"], rtol=0, atol=1e-15)


def test_ekf_wrapper_recovers_through_the_same_function(fs) -> None:
    """`Ekf(recover=True)`: rejected for ``n_reinit - 1`` poses, then re-initialised; the plain
    gate (``recover=False``) never takes the offset pose."""
    from gnc.codegen import casadi_runtime
    from gnc.observers import Ekf, load_ekf_noise

    noise = load_ekf_noise(P, dof=3, dt=DT)
    kw = dict(prefix="voyager_3dof", dt=DT, x0=np.zeros(6), P0=_P_steady(), Q=noise.Q)
    rt = casadi_runtime(fs.functions)
    ekfs = [Ekf(rt, R_pose=R, recover=flag, **kw) for flag in (True, False)]
    rng = np.random.default_rng(0)
    for ekf in ekfs:
        ok = []
        for _ in range(150):
            ekf.predict(np.zeros(3))
            ok.append(ekf.update_pose(np.array([0.0, 5.0, 0.0]) + rng.normal(0.0, 0.002, 3)))
        ekf.ok = np.array(ok)
    rec, plain = ekfs
    assert int(np.argmax(rec.ok)) == RECOVERY.n_reinit - 1 and rec.ok[RECOVERY.n_reinit - 1 :].all()
    assert rec.n_reinit == 1 and rec.rejected_streak == 0 and abs(rec.x_hat[1] - 5.0) < 0.01
    assert not plain.ok.any() and plain.rejected_streak == 150 and abs(plain.x_hat[1]) < 0.01


@pytest.mark.parametrize("c", [-3.0, float("nan"), 1e9])
def test_corrupted_count_is_bounded(fs, c: float) -> None:
    """A negative or NaN count restarts at 0; a huge one is capped (re-initialises)."""
    x, Pm = np.zeros(6), _P_steady()
    out = _call(fs.update_pose_recover, x=x, P=Pm, c=c, z=[5.0, 0.0, 0.0], R=R, gate=GATE)
    if c > 0:
        assert float(out["reinit"]) == 1.0 and float(out["c_next"]) == 0.0
    else:
        assert float(out["reinit"]) == 0.0 and float(out["c_next"]) == 1.0
    assert np.all(np.isfinite(out["x_next"])) and np.all(np.isfinite(out["P_next"]))


def test_recovery_tuning_is_validated() -> None:
    from gnc.errors import ArgumentError

    with pytest.raises(ArgumentError, match="n_reinit must be an integer >"):
        GateRecovery(n_inflate=5, inflation=2.0, max_inflations=4, n_reinit=8, velocity_std=(0.1,))
    with pytest.raises(ArgumentError, match="inflation must be"):
        GateRecovery(n_inflate=5, inflation=1.0, max_inflations=4, n_reinit=80, velocity_std=(0,))


def test_state_layout_carries_the_count(voyager_library) -> None:
    from gnc.rt import runtime
    from gnc.rt.stack import ControlStack

    rt = runtime.load(voyager_library)
    stack = ControlStack(rt, observer="ekf")
    assert OBSERVER_STATE_SIZE["ekf"] == 43 == stack.state_part("obs").size
    layout = {name: size for name, size, _src in stack.tick_layout.state}
    assert layout["obs"] == 43


def _step_run(rt, *, n_ticks: int, step_at: int):
    """DP hold at the origin on the compiled 3 DOF plant; from tick ``step_at`` on the mocap
    reads 5 m further east (a genuine, persistent glitch). Returns per-tick records."""
    from gnc.rt.stack import ControlStack

    stack = ControlStack(rt, observer="ekf")
    plant = rt["voyager_3dof_rk4_step"]
    B = rt.manifest.layout.B
    x = np.zeros(6)
    stack.reset(x[:3])
    rec = {"accepted": [], "streak": [], "x": [], "x_hat": []}
    for n in range(n_ticks):
        pose = x[:3] + (np.array([0.0, 5.0, 0.0]) if n >= step_at else 0.0)
        out = stack.tick(pose=pose, eta_r=np.zeros(3), commands=False)
        f = out.f
        rec["accepted"].append(out.pose_accepted)
        rec["streak"].append(stack.rejected_streak)
        rec["x_hat"].append(out.x_hat.copy())
        for _ in range(2):
            x = np.array(plant(x=x, tau=B @ f, nu_c=np.zeros(2))["x_next"]).ravel()
        rec["x"].append(x.copy())
    return {k: np.array(v) for k, v in rec.items()}


def test_genuine_5m_step_is_accepted_after_the_bound(voyager_library) -> None:
    """Time to accept: exactly ``n_reinit`` samples (2 s at 50 Hz), long after the hardware
    watchdog's 10-pose rejection threshold; then the estimate jumps by 5 m and DP drives the
    vessel (here 5 m the wrong way, as the glitch says): the reason the watchdog trips first."""
    from gnc.rt import runtime

    rt = runtime.load(voyager_library)
    r = _step_run(rt, n_ticks=1500, step_at=50)
    acc = r["accepted"][50:]
    first = int(np.argmax(acc))
    assert not acc[:first].any() and first == RECOVERY.n_reinit - 1
    assert first * DT == pytest.approx(1.98)
    assert r["streak"][50 + 9] == 10  # the watchdog's max_rejected_poses is reached first
    assert abs(r["x_hat"][50 + first, 1] - 5.0) < 0.01  # re-initialised on the glitch
    assert np.all(r["accepted"][50 + first :])  # then it tracks the (glitched) pose
    assert r["x"][-1, 1] < -3.0  # and the real vessel is driven about 5 m west


@pytest.mark.parametrize("observer", ["ekf", "passive"])
def test_observe_runs_the_ticks_observer(voyager_library, observer) -> None:
    """`ControlStack.observe` with the tick's load gives the tick's observer state, rejection
    count and re-initialisation included. The EKF predicts with this tick's achieved load,
    the passive observer steps with the previous tick's (the tick's ``tau_prev``)."""
    from gnc.rt import runtime
    from gnc.rt.stack import ControlStack

    rt = runtime.load(voyager_library)
    a, b = ControlStack(rt, observer=observer), ControlStack(rt, observer=observer)
    rng = np.random.default_rng(3)
    tau_prev = np.zeros(3)
    for n in range(300):
        pose = None if n % 7 == 3 else rng.normal(0.0, 0.002, 3)
        if pose is not None and n >= 100:
            pose = pose + np.array([0.0, 5.0, 0.0])
        out = a.tick(pose=pose, eta_r=np.array([0.3, 0.0, 0.0]), commands=False)
        b.observe(pose, tau_applied=out.tau_ach.copy() if observer == "ekf" else tau_prev)
        tau_prev = out.tau_ach.copy()
        assert b.out.pose_accepted == out.pose_accepted, n
        np.testing.assert_allclose(
            b.state_part("obs"), a.state_part("obs"), rtol=0, atol=1e-12, err_msg=str(n)
        )
        np.testing.assert_allclose(b.out.x_hat, out.x_hat, rtol=0, atol=1e-12, err_msg=str(n))
    if observer == "ekf":
        assert a.n_gated == b.n_gated >= RECOVERY.n_reinit - 1
        assert abs(b.out.x_hat[1] - 5.0) < 0.05  # both re-initialised on the 5 m offset
    else:
        assert abs(b.out.x_hat[1] - 5.0) < 0.5  # the passive observer follows the offset


# --- closed-loop DP holds on the compiled bundle ---------------------------------------------


def hold_scenario(seed: int, mismatch: float, *, duration_s: float = 1800.0, dropout=0.1):
    """30-minute DP hold at the origin; mocap noise ``mismatch`` times the filter's R.

    Motion capture: bursts of dropouts start at 10 % of the samples (mean 0.2 s each, about
    half the samples lost); a slowly varying current and a Gauss-Markov load (0.3 N, 0.03 N m,
    5 s) the filter does not model.
    """
    from gnc.sim.scenario import Disturbance, Goal, MocapConfig, Scenario

    sd = np.sqrt(np.diag(R))
    return Scenario(
        name=f"hold_{seed}_{mismatch}",
        vessel="voyager",
        goals=(Goal(eta=(0.0, 0.0, 0.0), hold_s=duration_s - 1.0, timeout_s=duration_s),),
        mocap=MocapConfig(
            pos_std_m=mismatch * sd[0], yaw_std_rad=mismatch * sd[2], dropout_prob=dropout
        ),
        disturbance=Disturbance(
            current_ned=(0.02, 0.01), random_force_std=(0.3, 0.3, 0.03), random_force_tau_s=5.0
        ),
        seed=seed,
        max_duration_s=duration_s,
    )


def lockout(log) -> tuple[bool, float, float]:
    """``(locked out, longest run of rejected poses [s], final position error [m])``."""
    acc, t = log["pose_accepted"], log["t"]
    valid = ~np.isnan(log["pose_meas"][:, 0])
    longest, start = 0.0, None
    for i in np.flatnonzero(valid):
        if acc[i] < 0.5:
            start = t[i] if start is None else start
            longest = max(longest, float(t[i] - start))
        else:
            start = None
    err = float(np.hypot(*(log["x"][-1, :2] - log["x_hat"][-1, :2])))
    return longest >= LOCK_REJECT_S or err > LOCK_END_ERROR_M, longest, err


def _sweep(rt, seeds, mismatch) -> list[tuple[int, bool, float, float]]:
    from gnc.sim.loop import run

    out = []
    for seed in seeds:
        locked, longest, err = lockout(run(hold_scenario(seed, mismatch), rt).log)
        out.append((seed, locked, longest, err))
    return out


def test_no_lockout_on_runs_that_locked_out_before(voyager_library) -> None:
    from gnc.rt import runtime

    res = _sweep(runtime.load(voyager_library), (1, 6), 2.0)
    assert [r for r in res if r[1]] == [], res
    assert max(r[2] for r in res) < 3.0  # rejection runs end within the re-init bound


@pytest.mark.slow
@pytest.mark.parametrize("mismatch", [1.0, 1.5, 2.0])
def test_no_lockout_20_seeds(voyager_library, mismatch: float) -> None:
    from gnc.rt import runtime

    res = _sweep(runtime.load(voyager_library), range(20), mismatch)
    assert [r for r in res if r[1]] == [], res
