"""Verification metrics, recomputed from a run log alone.

DP runs (goals). Errors are taken two ways: against the reference-filter trajectory
(``eta_d``, ``nu_d``: what the controller was asked to track) and against the goal poses (what
the test asks for; the velocity reference is then zero). Position error is the horizontal
distance [m], yaw error the wrapped heading difference [deg], velocity error the norm of the
body-frame linear velocity error ``(u, v)`` [m/s].

Velocity-profile runs (segments): the true body velocity against the reference ``nu_d``;
linear velocity error ``|(u, v) - (u_d, v_d)|`` [m/s] and yaw-rate error [deg/s]; a segment
passes when both stay within its tolerances once its ramp and settle time are over.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from gnc.rt.angles import wrap_angle

__all__ = [
    "ErrorMetrics",
    "LegMetrics",
    "RunMetrics",
    "SegmentMetrics",
    "VelocityRunMetrics",
    "compute_metrics",
    "legs_from_log",
    "scenario_metrics",
    "velocity_metrics",
]


@dataclass(frozen=True)
class ErrorMetrics:
    """RMSE, IAE and maximum of the position [m], yaw [deg] and velocity [m/s] errors."""

    position_rmse_m: float
    yaw_rmse_deg: float
    velocity_rmse_m_s: float
    position_iae_m_s: float
    yaw_iae_deg_s: float
    position_max_m: float
    yaw_max_deg: float
    velocity_max_m_s: float


@dataclass(frozen=True)
class LegMetrics:
    """One leg: goal, duration [s], settling time [s] (None if never settled), pass flag."""

    index: int
    goal: tuple[float, float, float]
    t_start: float
    t_end: float
    settling_time_s: float | None
    passed: bool


class AllLegsPass:
    """``passed``: a run passes when it has legs and every leg passed (mixin of the metrics)."""

    legs: tuple

    @property
    def passed(self) -> bool:
        """True if every leg passed."""
        return bool(self.legs) and all(leg.passed for leg in self.legs)


@dataclass(frozen=True)
class RunMetrics(AllLegsPass):
    """Everything `compute_metrics` derives from a log."""

    vs_reference: ErrorMetrics
    vs_goal: ErrorMetrics
    legs: tuple[LegMetrics, ...]
    thrust_impulse_N_s: float
    mean_total_thrust_N: float
    duration_s: float


def _sample_widths(t: np.ndarray) -> np.ndarray:
    """Time [s] each log sample stands for (the last one: the previous step), for IAE sums."""
    return np.diff(t, append=t[-1] + (t[-1] - t[-2] if t.size > 1 else 0.0))


def _errors(
    t: np.ndarray, e_pos: np.ndarray, e_yaw_deg: np.ndarray, e_vel: np.ndarray
) -> ErrorMetrics:
    dt = _sample_widths(t)

    def rms(e: np.ndarray) -> float:
        return float(np.sqrt(np.mean(e**2)))

    return ErrorMetrics(
        position_rmse_m=rms(e_pos),
        yaw_rmse_deg=rms(e_yaw_deg),
        velocity_rmse_m_s=rms(e_vel),
        position_iae_m_s=float(np.sum(np.abs(e_pos) * dt)),
        yaw_iae_deg_s=float(np.sum(np.abs(e_yaw_deg) * dt)),
        position_max_m=float(np.max(np.abs(e_pos))),
        yaw_max_deg=float(np.max(np.abs(e_yaw_deg))),
        velocity_max_m_s=float(np.max(np.abs(e_vel))),
    )


def legs_from_log(log: Mapping[str, np.ndarray], goals: list[dict]) -> tuple[LegMetrics, ...]:
    """Recompute each leg's settling time and pass flag on the TRUE pose.

    A leg passed if, before its timeout, the true pose stayed within both tolerances for the
    hold time. Settling time: from the leg's start to the moment after which the pose stays
    within the tolerances until the leg ends.
    """
    t = np.asarray(log["t"])
    x = np.asarray(log["x"])
    leg = np.asarray(log["leg"]).astype(int)
    out = []
    for k, g in enumerate(goals):
        idx = np.flatnonzero(leg == k)
        eta_g = np.asarray(g["eta"], dtype=float)
        if idx.size and idx[-1] + 1 < t.size:
            # The sample at which the next leg starts is the one the leg was judged on.
            idx = np.append(idx, idx[-1] + 1)
        if idx.size == 0:
            out.append(LegMetrics(k, tuple(eta_g), np.nan, np.nan, None, False))
            continue
        tk = t[idx]
        e_pos = np.hypot(x[idx, 0] - eta_g[0], x[idx, 1] - eta_g[1])
        e_yaw = np.abs(wrap_angle(x[idx, 2] - eta_g[2]))
        inside = (e_pos <= g["pos_tol_m"]) & (e_yaw <= g["yaw_tol_rad"])
        # Longest run of consecutive inside samples, and the last entry time.
        passed = False
        run_start = None
        for i, ok in enumerate(inside):
            if not ok:
                run_start = None
                continue
            if run_start is None:
                run_start = tk[i]
            if tk[i] - run_start >= g["hold_s"] - 1e-9 and tk[i] - tk[0] <= g["timeout_s"] + 1e-9:
                passed = True
                break
        outside = np.flatnonzero(~inside)
        if inside[-1]:
            settle = tk[outside[-1] + 1] - tk[0] if outside.size else 0.0
        else:
            settle = None
        out.append(LegMetrics(k, tuple(eta_g), float(tk[0]), float(tk[-1]), settle, passed))
    return tuple(out)


def compute_metrics(log: Mapping[str, np.ndarray], goals: list[dict]) -> RunMetrics:
    """All metrics of a run from its log channels.

    Parameters
    ----------
    log : mapping
        Channels ``t`` (N,), ``x`` (N, 6) true 3 DOF state, ``eta_d`` (N, 3), ``nu_d`` (N, 3),
        ``goal`` (N, 3), ``leg`` (N,), ``f`` (N, n_f) allocated forces [N].
    goals : list of dict
        The scenario's goals (``Scenario.to_dict()["goals"]``).
    """
    t = np.asarray(log["t"])
    x = np.asarray(log["x"])
    eta_d = np.asarray(log["eta_d"])
    nu_d = np.asarray(log["nu_d"])
    goal = np.asarray(log["goal"])
    f = np.asarray(log["f"])
    vs_ref = _errors(
        t,
        np.hypot(x[:, 0] - eta_d[:, 0], x[:, 1] - eta_d[:, 1]),
        np.degrees(wrap_angle(x[:, 2] - eta_d[:, 2])),
        np.hypot(x[:, 3] - nu_d[:, 0], x[:, 4] - nu_d[:, 1]),
    )
    vs_goal = _errors(
        t,
        np.hypot(x[:, 0] - goal[:, 0], x[:, 1] - goal[:, 1]),
        np.degrees(wrap_angle(x[:, 2] - goal[:, 2])),
        np.hypot(x[:, 3], x[:, 4]),
    )
    impulse, mean_thrust = _thrust(t, f)
    return RunMetrics(
        vs_reference=vs_ref,
        vs_goal=vs_goal,
        legs=legs_from_log(log, goals),
        thrust_impulse_N_s=impulse,
        mean_total_thrust_N=mean_thrust,
        duration_s=float(t[-1] - t[0]) if t.size else 0.0,
    )


@dataclass(frozen=True)
class SegmentMetrics:
    """One velocity segment: target, span [s], settling time [s] (None: not settled at its
    end), the largest errors over its judged part (after ramp and settle) and the pass flag."""

    index: int
    nu: tuple[float, float, float]
    t_start: float
    t_end: float
    settling_time_s: float | None
    speed_max_m_s: float
    yaw_rate_max_rad_s: float
    passed: bool


@dataclass(frozen=True)
class VelocityRunMetrics(AllLegsPass):
    """Everything `velocity_metrics` derives from the log of a velocity-profile run."""

    speed_rmse_m_s: float
    yaw_rate_rmse_deg_s: float
    speed_iae_m: float
    speed_max_m_s: float
    yaw_rate_max_deg_s: float
    legs: tuple[SegmentMetrics, ...]
    thrust_impulse_N_s: float
    mean_total_thrust_N: float
    duration_s: float


def _thrust(t: np.ndarray, f: np.ndarray) -> tuple[float, float]:
    dt = np.diff(t).mean() if t.size > 1 else 0.0
    total = np.abs(f).sum(axis=1)
    return float(total.sum() * dt), float(total.mean())


def velocity_metrics(log: Mapping[str, np.ndarray], segments: list[dict]) -> VelocityRunMetrics:
    """Metrics of a velocity-profile run from its log channels.

    Parameters
    ----------
    log : mapping
        Channels ``t`` (N,), ``x`` (N, 6) true 3 DOF state, ``nu_d`` (N, 3) reference body
        velocity, ``f`` (N, n_f) allocated forces [N].
    segments : list of dict
        The scenario's segments (``Scenario.to_dict()["segments"]``).
    """
    t = np.asarray(log["t"])
    x = np.asarray(log["x"])
    nu_d = np.asarray(log["nu_d"])
    e_speed = np.hypot(x[:, 3] - nu_d[:, 0], x[:, 4] - nu_d[:, 1])
    e_r = x[:, 5] - nu_d[:, 2]
    dt = _sample_widths(t)
    legs = []
    t0 = float(t[0]) if t.size else 0.0
    for k, seg in enumerate(segments):
        t1 = t0 + float(seg["duration_s"])
        span = (t >= t0 - 1e-9) & (t <= t1 + 1e-9)
        judged = span & (t >= t0 + seg["ramp_s"] + seg["settle_s"] - 1e-9)
        inside = (e_speed <= seg["speed_tol_m_s"]) & (np.abs(e_r) <= seg["yaw_rate_tol_rad_s"])
        idx = np.flatnonzero(span)
        complete = idx.size > 0 and t[idx[-1]] >= t1 - 1e-9
        if np.any(judged):
            v_max = float(e_speed[judged].max())
            r_max = float(np.abs(e_r[judged]).max())
        else:
            v_max = r_max = float("nan")
        settle = None
        if idx.size and inside[idx[-1]]:
            out = idx[~inside[idx]]
            settle = float(t[out[-1] + 1] - t0) if out.size else 0.0
        passed = bool(complete and np.any(judged) and np.all(inside[judged]))
        legs.append(SegmentMetrics(k, tuple(seg["nu"]), t0, t1, settle, v_max, r_max, passed))
        t0 = t1
    impulse, mean_thrust = _thrust(t, np.asarray(log["f"]))
    return VelocityRunMetrics(
        speed_rmse_m_s=float(np.sqrt(np.mean(e_speed**2))),
        yaw_rate_rmse_deg_s=float(np.degrees(np.sqrt(np.mean(e_r**2)))),
        speed_iae_m=float(np.sum(e_speed * dt)),
        speed_max_m_s=float(e_speed.max()),
        yaw_rate_max_deg_s=float(np.degrees(np.abs(e_r).max())),
        legs=tuple(legs),
        thrust_impulse_N_s=impulse,
        mean_total_thrust_N=mean_thrust,
        duration_s=float(t[-1] - t[0]) if t.size else 0.0,
    )


def scenario_metrics(log: Mapping[str, np.ndarray], scenario: Mapping[str, object]):
    """`compute_metrics` (DP goals), `velocity_metrics` (segments) or
    `sim.mission_metrics.mission_metrics` (mission legs) for a scenario dict
    (``Scenario.to_dict()``, as stored in every log's meta)."""
    if scenario.get("legs"):
        from gnc.sim.mission_metrics import mission_metrics  # it imports this module

        return mission_metrics(log, list(scenario["legs"]))  # type: ignore[arg-type]
    if scenario.get("segments"):
        return velocity_metrics(log, list(scenario["segments"]))  # type: ignore[arg-type]
    return compute_metrics(log, list(scenario["goals"]))  # type: ignore[arg-type]
