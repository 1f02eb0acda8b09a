"""Text tables of run metrics, beside the testbed paper's published 4-corner figures."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from gnc.sim.metrics import ErrorMetrics, RunMetrics, VelocityRunMetrics
from gnc.sim.thruster_series import azimuth_motion, thruster_layout, thruster_series

__all__ = [
    "PUBLISHED_VOYAGER",
    "actuator_table",
    "legs_table",
    "metrics_table",
    "segments_table",
    "summary_table",
    "velocity_table",
]

#: Published 4-corner DP results for C/S Voyager (Gezer et al., testbed paper).
PUBLISHED_VOYAGER = {
    "simulation": {"position_rmse_m": 0.062, "yaw_rmse_deg": 0.439, "velocity_rmse_m_s": 0.031},
    "basin": {"position_rmse_m": 0.180, "yaw_rmse_deg": 4.295, "velocity_rmse_m_s": 0.036},
}

_ROWS = (
    ("position RMSE [m]", "position_rmse_m", "{:.4f}"),
    ("yaw RMSE [deg]", "yaw_rmse_deg", "{:.3f}"),
    ("velocity RMSE [m/s]", "velocity_rmse_m_s", "{:.4f}"),
    ("position IAE [m s]", "position_iae_m_s", "{:.3f}"),
    ("yaw IAE [deg s]", "yaw_iae_deg_s", "{:.2f}"),
    ("max position error [m]", "position_max_m", "{:.4f}"),
    ("max yaw error [deg]", "yaw_max_deg", "{:.3f}"),
    ("max velocity error [m/s]", "velocity_max_m_s", "{:.4f}"),
)


def metrics_table(m: RunMetrics, *, vessel: str) -> str:
    """Error metrics against the reference trajectory and against the goals, with the paper's."""
    pub = PUBLISHED_VOYAGER if vessel == "voyager" else None
    head = f"{'metric':<26}{'vs reference':>14}{'vs goal':>12}"
    if pub:
        head += f"{'paper sim':>12}{'paper basin':>13}"
    lines = [head, "-" * len(head)]
    for label, key, fmt in _ROWS:
        ref, goal = fmt.format(getattr(m.vs_reference, key)), fmt.format(getattr(m.vs_goal, key))
        row = f"{label:<26}{ref:>14}{goal:>12}"
        if pub:
            ps = pub["simulation"].get(key)
            pb = pub["basin"].get(key)
            ps = "" if ps is None else fmt.format(ps)
            pb = "" if pb is None else fmt.format(pb)
            row += f"{ps:>12}{pb:>13}"
        lines.append(row)
    lines.append(f"{'thrust impulse [N s]':<26}{m.thrust_impulse_N_s:>14.2f}")
    lines.append(f"{'mean total thrust [N]':<26}{m.mean_total_thrust_N:>14.3f}")
    lines.append(f"{'duration [s]':<26}{m.duration_s:>14.2f}")
    if pub:
        lines.append(
            "The published figures are tracking errors against the reference-filter trajectory\n"
            "(the 'vs reference' column); 'vs goal' measures the distance to the corner poses,\n"
            "which is dominated by the planned transit between corners."
        )
    return "\n".join(lines)


def legs_table(m: RunMetrics) -> str:
    """One line per leg: goal, times, settling time, pass/fail (on the true pose)."""
    lines = [
        f"{'leg':>3}  {'goal x, y [m], psi [deg]':<28}{'start [s]':>10}{'end [s]':>9}"
        f"{'settle [s]':>11}  result"
    ]
    for leg in m.legs:
        gx, gy, gpsi = leg.goal
        settle = "-" if leg.settling_time_s is None else f"{leg.settling_time_s:.2f}"
        lines.append(
            f"{leg.index:>3}  {f'{gx:+.2f}, {gy:+.2f}, {np.degrees(gpsi):+.1f}':<28}"
            f"{leg.t_start:>10.2f}{leg.t_end:>9.2f}{settle:>11}  {'PASS' if leg.passed else 'FAIL'}"
        )
    return "\n".join(lines)


def _field(e: ErrorMetrics | VelocityRunMetrics, key: str) -> float:
    return float(getattr(e, key))


#: Rows of the seeded-run summary of velocity-profile runs.
_VELOCITY_ROWS = (
    ("speed RMSE [m/s]", "speed_rmse_m_s", "{:.4f}"),
    ("max speed error [m/s]", "speed_max_m_s", "{:.4f}"),
    ("yaw-rate RMSE [deg/s]", "yaw_rate_rmse_deg_s", "{:.3f}"),
    ("max yaw-rate error [deg/s]", "yaw_rate_max_deg_s", "{:.3f}"),
)


def summary_table(runs: Sequence[RunMetrics | VelocityRunMetrics]) -> str:
    """Mean and worst of each metric over seeded runs (DP: vs reference), and the pass count."""
    velocity = isinstance(runs[0], VelocityRunMetrics)
    rows = _VELOCITY_ROWS if velocity else _ROWS
    title = "metric (vs nu_d)" if velocity else "metric (vs reference)"
    lines = [f"{title:<28}{'mean':>12}{'worst':>12}", "-" * 52]
    for label, key, fmt in rows:
        v = np.array([_field(r if velocity else r.vs_reference, key) for r in runs])
        lines.append(f"{label:<28}{fmt.format(v.mean()):>12}{fmt.format(v.max()):>12}")
    n_pass = sum(r.passed for r in runs)
    lines.append(f"runs passed: {n_pass} / {len(runs)}")
    return "\n".join(lines)


def velocity_table(m: VelocityRunMetrics) -> str:
    """Tracking errors of a velocity-profile run (true velocity against ``nu_d``)."""
    rows = (
        ("speed RMSE [m/s]", f"{m.speed_rmse_m_s:.4f}"),
        ("max speed error [m/s]", f"{m.speed_max_m_s:.4f}"),
        ("speed IAE [m]", f"{m.speed_iae_m:.3f}"),
        ("yaw-rate RMSE [deg/s]", f"{m.yaw_rate_rmse_deg_s:.3f}"),
        ("max yaw-rate error [deg/s]", f"{m.yaw_rate_max_deg_s:.3f}"),
        ("thrust impulse [N s]", f"{m.thrust_impulse_N_s:.2f}"),
        ("mean total thrust [N]", f"{m.mean_total_thrust_N:.3f}"),
        ("duration [s]", f"{m.duration_s:.2f}"),
    )
    head = f"{'metric (vs nu_d)':<28}{'value':>12}"
    return "\n".join([head, "-" * len(head), *(f"{a:<28}{b:>12}" for a, b in rows)])


def segments_table(m: VelocityRunMetrics) -> str:
    """One line per velocity segment: target, span, settling time, judged errors, pass/fail."""
    lines = [
        f"{'seg':>3}  {'nu u, v [m/s], r [deg/s]':<26}{'start [s]':>10}{'end [s]':>9}"
        f"{'settle [s]':>11}{'max dv [m/s]':>13}{'max dr [deg/s]':>15}  result"
    ]
    for leg in m.legs:
        u, v, r = leg.nu
        settle = "-" if leg.settling_time_s is None else f"{leg.settling_time_s:.2f}"
        lines.append(
            f"{leg.index:>3}  {f'{u:+.3f}, {v:+.3f}, {np.degrees(r):+.2f}':<26}"
            f"{leg.t_start:>10.2f}{leg.t_end:>9.2f}{settle:>11}{leg.speed_max_m_s:>13.4f}"
            f"{np.degrees(leg.yaw_rate_max_rad_s):>15.3f}  {'PASS' if leg.passed else 'FAIL'}"
        )
    return "\n".join(lines)


def _saturated_fraction(thrust: np.ndarray, lo: float | None, hi: float | None) -> float:
    """Share of samples at or beyond a limit (0.1 % tolerance of the limit)."""
    if thrust.size == 0 or (lo is None and hi is None):
        return float("nan")
    at = np.zeros(thrust.shape, dtype=bool)
    if hi is not None:
        at |= thrust >= hi - 1e-3 * abs(hi)
    if lo is not None:
        at |= thrust <= lo + 1e-3 * abs(lo)
    return float(np.mean(at))


def actuator_table(
    log: Mapping[str, Any], meta: Mapping[str, Any] | None = None, *, jump_deg: float = 10.0
) -> str:
    """Per thruster: time at saturation, commanded-vs-actual error, azimuth travel and jumps.

    Columns: the share of samples whose commanded thrust is at a limit [%] (fixed: either
    limit; azimuth: the magnitude at ``force_max_N``; vectored: a component at a limit), the
    RMS of ``f - f_act`` over the thruster's components [N] (basin-plant logs; ``-``
    otherwise), and for azimuths, per logged angle (``cmd``: ``alpha_cmd`` or ``alpha``, as
    the servo target where the log has ``alpha_act``, `ThrusterSeries.alpha_target`; ``act``:
    ``alpha_act``), the total travel [deg], the largest change between two samples
    [deg] and the count of changes larger than ``jump_deg`` (`sim.thruster_series.azimuth_motion`).

    Parameters
    ----------
    log : mapping
        A run log: ``t`` [s], ``f`` [N]; optionally ``f_act``, ``alpha*`` [rad].
    meta : mapping, optional
        The log's meta (default ``log.meta``).
    jump_deg : float
        Threshold of a jump [deg].

    Returns
    -------
    str
    """
    meta = log.meta if meta is None else meta  # type: ignore[attr-defined]
    t = np.asarray(log["t"], dtype=float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    head = (
        f"{'thruster':<16}{'kind':<9}{'at limit [%]':>13}{'|f - f_act| RMS [N]':>21}"
        f"{'angle':>7}{'travel [deg]':>14}{'max step [deg]':>16}{f'jumps > {jump_deg:g} deg':>17}"
    )
    lines = [head, "-" * len(head)]
    for s in thruster_series(log, thruster_layout(meta)):
        info = s.info
        if info.kind == "vectored":
            sat = max(
                _saturated_fraction(s.cmd[:, c], info.force_min_N, info.force_max_N)
                for c in range(2)
            )
        else:
            lo = None if info.kind == "azimuth" else info.force_min_N
            sat = _saturated_fraction(s.thrust_cmd, lo, info.force_max_N)
        err = "-" if s.act is None else f"{float(np.sqrt(np.mean((s.cmd - s.act) ** 2))):.4f}"
        sat_txt = "-" if not np.isfinite(sat) else f"{100.0 * sat:.1f}"
        row = f"{info.name:<16}{info.kind:<9}{sat_txt:>13}{err:>21}"
        pairs = (("cmd", s.alpha_target), ("act", s.alpha_act))
        angles = [(k, a) for k, a in pairs if a is not None]
        if not angles:
            lines.append(row)
            continue
        for i, (k, a) in enumerate(angles):
            m = azimuth_motion(a, dt, jump_deg=jump_deg)
            prefix = row if i == 0 else " " * len(row)
            lines.append(
                f"{prefix}{k:>7}{m.travel_deg:>14.1f}{m.max_step_deg:>16.2f}{m.n_jumps:>17d}"
            )
    return "\n".join(lines)
