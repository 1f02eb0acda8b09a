"""The closed loop: plant -> sensors -> observer -> controller -> allocation -> plant.

Everything that runs on the vessel runs here through `gnc.stack.ControlStack` on a runtime of
the vessel bundle (compiled, or the CasADi Functions for comparison); the plant is the
bundle's RK4 step of the 6 DOF (or 3 DOF) model, fed the load of the allocated thruster forces
plus the scenario's disturbances. The run is logged as named arrays with units
(`gnc.runlog.RunLog`), together with the scenario and the bundle's manifest hash, so its
metrics can be recomputed from the log alone.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import numpy as np

from gnc.errors import ArgumentError
from gnc.runlog import RunLog
from gnc.sequencer import GoalSequencer
from gnc.stack import ControlStack
from sim.metrics import RunMetrics, compute_metrics
from sim.scenario import Disturbance, Scenario
from sim.sensors import Mocap

__all__ = ["RunResult", "run"]

_log = logging.getLogger(__name__)

#: Indices of the 3 DOF state inside the 6 DOF one (x, y, psi, u, v, r).
_IDX6 = np.array([0, 1, 5, 6, 7, 11])


@dataclass(frozen=True)
class RunResult:
    """A finished run: its log (with meta) and the metrics computed from it."""

    log: RunLog
    metrics: RunMetrics

    @property
    def passed(self) -> bool:
        """Every leg passed."""
        return self.metrics.passed


class _Environment:
    """Current and external loads of a scenario, NED and body frame."""

    def __init__(self, d: Disturbance, rng: np.random.Generator, plant_dt: float) -> None:
        self.d = d
        self.rng = rng
        self.vc = np.asarray(d.current_ned, dtype=float)
        speed = float(np.hypot(*self.vc))
        self.vc_dir = self.vc / speed if speed > 0 else np.array([1.0, 0.0])
        self.amp, self.period = d.current_variation
        self.F_ned = np.asarray(d.force_ned, dtype=float)
        self.std = np.asarray(d.random_force_std, dtype=float)
        self.phi = float(np.exp(-plant_dt / d.random_force_tau_s))
        self.w = np.zeros(3)

    def current(self, t: float) -> np.ndarray:
        """NED current (V_N, V_E) [m/s] at time ``t``."""
        if self.amp == 0.0:
            return self.vc
        return self.vc + self.amp * np.sin(2 * np.pi * t / self.period) * self.vc_dir

    @property
    def has_load(self) -> bool:
        """True if the scenario applies an external load (constant or random)."""
        return bool(np.any(self.F_ned != 0) or np.any(self.std > 0))

    def body_load(self, psi: float) -> np.ndarray:
        """External body load [X, Y, N]; advances the random load by one plant step."""
        c, s = np.cos(psi), np.sin(psi)
        tau = np.array(
            [
                c * self.F_ned[0] + s * self.F_ned[1],
                -s * self.F_ned[0] + c * self.F_ned[1],
                self.F_ned[2],
            ]
        )
        if np.any(self.std > 0):
            self.w = self.phi * self.w + np.sqrt(
                1 - self.phi**2
            ) * self.std * self.rng.standard_normal(3)
            tau = tau + self.w
        return tau


def _channels(n_f: int, n_az: int) -> dict[str, tuple[tuple[int, ...], str]]:
    return {
        "t": ((), "s"),
        "x": ((6,), "m, m, rad, m/s, m/s, rad/s (true x, y, psi, u, v, r)"),
        "x_hat": ((6,), "m, m, rad, m/s, m/s, rad/s (estimate)"),
        "eta_d": ((3,), "m, m, rad (reference filter)"),
        "nu_d": ((3,), "m/s, m/s, rad/s (reference, body)"),
        "goal": ((3,), "m, m, rad"),
        "leg": ((), "-"),
        "pose_meas": ((3,), "m, m, rad (NaN: no sample)"),
        "tau_cmd": ((3,), "N, N, N m"),
        "tau_ach": ((3,), "N, N, N m"),
        "f": ((n_f,), "N"),
        "alpha": ((n_az,), "rad"),
    }


def run(scenario: Scenario, rt: Any, *, progress: bool = False) -> RunResult:
    """Run one scenario on a runtime of the vessel bundle.

    Parameters
    ----------
    scenario : Scenario
    rt : runtime
        ``gnc.runtime.load(...)`` of `gnc.bundles.vessel_bundle` (or ``casadi_runtime``);
        its ``meta["control_dt"]`` and ``plant_dt`` must match the scenario's rates.
    progress : bool
        Show a progress bar (simulated seconds).

    Returns
    -------
    RunResult
    """
    meta = rt.meta
    if meta.get("vessel") != scenario.vessel:
        raise ArgumentError(
            f"the runtime is for {meta.get('vessel')!r}, the scenario for {scenario.vessel!r}"
        )
    for key, want in (("plant_dt", scenario.plant_dt), ("control_dt", scenario.control_dt)):
        if abs(float(meta[key]) - want) > 1e-12:
            raise ArgumentError(f"bundle {key} = {meta[key]} s but the scenario needs {want} s")
    seeds = np.random.SeedSequence(scenario.seed).spawn(2)
    env = _Environment(scenario.disturbance, np.random.default_rng(seeds[0]), scenario.plant_dt)
    mc = scenario.mocap
    mocap = Mocap(
        [mc.pos_std_m, mc.pos_std_m, mc.yaw_std_rad],
        rng=np.random.default_rng(seeds[1]),
        rate_hz=mc.rate_hz,
        latency_s=mc.latency_s,
        dropout_rate=mc.dropout_prob,
    )
    stack = ControlStack(rt, observer=scenario.observer)
    x0 = np.asarray(scenario.x0, dtype=float)
    stack.reset(x0[:3], x0[3:])
    six = scenario.plant_dof == 6
    if six:
        plant = rt[f"{scenario.vessel}_rk4_step"]
        x = np.zeros(12)
        x[_IDX6] = x0
        B_plant = np.asarray(meta["B6"], dtype=float)
    else:
        plant = rt[f"{scenario.vessel}_3dof_rk4_step"]
        x = x0.copy()
        B_plant = np.asarray(meta["layout"]["B"], dtype=float)
    goals = scenario.goals
    seq = GoalSequencer(
        np.array([g.eta for g in goals]),
        [g.pos_tol_m for g in goals],
        [g.yaw_tol_rad for g in goals],
        [g.hold_s for g in goals],
        [g.timeout_s for g in goals],
        # The sequencer decides on the estimate; a 3-sigma margin of the motion-capture noise
        # makes its decision hold for the true pose too (none for the 'truth' observer).
        pos_margin_m=0.0 if scenario.observer == "truth" else 3.0 * mc.pos_std_m,
        yaw_margin_rad=0.0 if scenario.observer == "truth" else 3.0 * mc.yaw_std_rad,
    )
    n_ticks = round(scenario.duration_s / scenario.control_dt) + 1
    chans = _channels(stack.n_f, len(stack.azimuth_names))
    buf = {k: np.full((n_ticks, *shape), np.nan) for k, (shape, _unit) in chans.items()}
    k_sub = scenario.steps_per_control
    loaded = env.has_load
    pose_index = [0, 1, 5] if six else [0, 1, 2]
    tau_plant = np.zeros(6 if six else 3)
    nu_c = np.zeros(3 if six else 2)
    first = mocap(0.0, x[pose_index])
    pose = first[-1].z if first else None
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n_ticks, unit="tick", desc=scenario.name, leave=False)
    n = 0
    t = 0.0
    step_count = 0
    for n in range(n_ticks):
        t = step_count * scenario.plant_dt
        x3 = x[_IDX6] if six else x
        goal = seq.update(t, stack.out.x_hat)
        out = stack.tick(eta_r=goal, pose=pose, x_true=x3)
        buf["t"][n] = t
        buf["x"][n] = x3
        buf["x_hat"][n] = out.x_hat
        buf["eta_d"][n] = out.eta_d
        buf["nu_d"][n] = out.nu_d
        buf["goal"][n] = goal
        buf["leg"][n] = min(seq.leg, len(goals) - 1) if not seq.done else len(goals)
        buf["pose_meas"][n] = np.nan if pose is None else pose
        buf["tau_cmd"][n] = out.tau_cmd
        buf["tau_ach"][n] = out.tau_ach
        buf["f"][n] = out.f
        buf["alpha"][n] = out.alpha
        if bar is not None:
            bar.update(1)
        if seq.done:
            break
        thrust = B_plant @ out.f
        pose = None
        for _ in range(k_sub):
            if six:
                tau_plant[:] = thrust
                if loaded:
                    tau_plant[[0, 1, 5]] += env.body_load(x[5])
            else:
                tau_plant[:] = thrust + env.body_load(x[2]) if loaded else thrust
            nu_c[:2] = env.current(t)
            x[:] = plant.call(x, tau_plant, nu_c)["x_next"]
            step_count += 1
            t = step_count * scenario.plant_dt
            samples = mocap(t, x[pose_index])
            if samples:
                pose = samples[-1].z
        if not np.all(np.isfinite(x)):
            raise ArgumentError(f"the plant state became non-finite at t = {t:.2f} s")
    if bar is not None:
        bar.close()
    n_used = n + 1
    arrays = {k: v[:n_used] for k, v in buf.items()}
    # The final 'leg' sample marks completion; metrics use legs 0..n-1 only.
    meta_out = {
        "scenario": scenario.to_dict(),
        "bundle_hash": getattr(rt, "hash", None),
        "vessel_display_name": meta.get("display_name", scenario.vessel),
        "force_labels": list(meta["layout"]["labels"]),
        "azimuth_names": stack.azimuth_names,
        "sequencer_legs": [
            {"index": r.index, "t_start": r.t_start, "t_end": r.t_end, "passed": r.passed}
            for r in seq.results
        ],
        "pose_gated": stack.n_gated,
        "pose_invalid": stack.n_invalid,
        "mocap_dropped": mocap.n_dropped,
    }
    log = RunLog.from_arrays(arrays, {k: u for k, (_s, u) in chans.items()}, meta=meta_out)
    metrics = compute_metrics(log, scenario.to_dict()["goals"])
    _log.info("%s: %d ticks, passed=%s", scenario.name, n_used, metrics.passed)
    return RunResult(log=log, metrics=metrics)
