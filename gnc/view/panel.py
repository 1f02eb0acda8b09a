"""The metrics panel of the live view: a run's metrics (`gnc.sim.metrics`) as rows of text.

A simulation or HIL log with its scenario gets `gnc.sim.metrics.scenario_metrics` (the numbers
``gnc verify`` prints, beside the testbed paper's 4-corner figures for C/S Voyager); a hardware
log without the true state gets the errors of the logged (measured) pose to its goal, said so
in the panel's note.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from gnc.rt.runlog import RunLog
from gnc.sim.metrics import ErrorMetrics, RunMetrics, VelocityRunMetrics, scenario_metrics
from gnc.sim.report import PUBLISHED_VOYAGER

__all__ = ["metric_panel", "panel_from_log"]

#: (label, ErrorMetrics field, format) of the DP rows.
_DP_ROWS = (
    ("position RMSE [m]", "position_rmse_m", "{:.4f}"),
    ("yaw RMSE [deg]", "yaw_rmse_deg", "{:.3f}"),
    ("velocity RMSE [m/s]", "velocity_rmse_m_s", "{:.4f}"),
    ("max position error [m]", "position_max_m", "{:.4f}"),
    ("max yaw error [deg]", "yaw_max_deg", "{:.3f}"),
)


def metric_panel(metrics: Any, *, vessel: str = "") -> dict[str, Any]:
    """The panel of a metrics object of `gnc.sim.metrics` / `gnc.sim.mission_metrics`.

    Returns
    -------
    dict
        ``{"header": [str], "rows": [[str]], "legs": [{"index", "label", "passed"}],
        "passed": bool, "note": str}`` (JSON-serialisable).
    """
    if isinstance(metrics, RunMetrics):
        pub = PUBLISHED_VOYAGER if vessel == "voyager" else None
        header = ["metric", "vs reference", "vs goal"] + (
            ["paper sim", "paper basin"] if pub else []
        )
        rows = []
        for label, key, fmt in _DP_ROWS:
            row = [
                label,
                fmt.format(getattr(metrics.vs_reference, key)),
                fmt.format(getattr(metrics.vs_goal, key)),
            ]
            if pub:
                row += [_fmt(fmt, pub["simulation"].get(key)), _fmt(fmt, pub["basin"].get(key))]
            rows.append(row)
        rows.append(["thrust impulse [N s]", f"{metrics.thrust_impulse_N_s:.2f}", ""])
        rows.append(["duration [s]", f"{metrics.duration_s:.2f}", ""])
        legs = [
            {
                "index": leg.index,
                "label": f"({leg.goal[0]:+.2f}, {leg.goal[1]:+.2f}) m, "
                f"{np.degrees(leg.goal[2]):+.0f} deg",
                "settle_s": leg.settling_time_s,
                "passed": bool(leg.passed),
            }
            for leg in metrics.legs
        ]
        note = "errors of the true pose; the paper's figures are against the reference"
    elif isinstance(metrics, VelocityRunMetrics):
        header = ["metric (vs nu_d)", "value"]
        rows = [
            ["speed RMSE [m/s]", f"{metrics.speed_rmse_m_s:.4f}"],
            ["max speed error [m/s]", f"{metrics.speed_max_m_s:.4f}"],
            ["yaw-rate RMSE [deg/s]", f"{metrics.yaw_rate_rmse_deg_s:.3f}"],
            ["thrust impulse [N s]", f"{metrics.thrust_impulse_N_s:.2f}"],
            ["duration [s]", f"{metrics.duration_s:.2f}"],
        ]
        legs = [
            {
                "index": s.index,
                "label": f"nu ({s.nu[0]:+.2f}, {s.nu[1]:+.2f}) m/s",
                "settle_s": s.settling_time_s,
                "passed": bool(s.passed),
            }
            for s in metrics.legs
        ]
        note = "velocity tracking of the true state"
    else:  # a mission (gnc.sim.mission_metrics.MissionMetrics)
        header = ["metric", "value"]
        rows = [
            ["legs passed", f"{sum(leg.passed for leg in metrics.legs)} / {len(metrics.legs)}"],
            ["mode switches", str(len(metrics.switches))],
            ["thrust impulse [N s]", f"{metrics.thrust_impulse_N_s:.2f}"],
            ["duration [s]", f"{metrics.duration_s:.2f}"],
        ]
        legs = [
            {"index": leg.index, "label": kind, "settle_s": None, "passed": bool(leg.passed)}
            for leg, kind in zip(metrics.legs, metrics.kinds, strict=False)
        ]
        note = "mission legs (DP, velocity, path)"
    return {
        "header": header,
        "rows": rows,
        "legs": legs,
        "passed": bool(metrics.passed),
        "note": note,
    }


def _fmt(fmt: str, v: float | None) -> str:
    return "" if v is None else fmt.format(v)


def _measured_panel(rows: np.ndarray, columns: tuple[str, ...]) -> dict[str, Any] | None:
    """Errors of the logged pose to its goal (hardware logs without the true state)."""
    c = {name: i for i, name in enumerate(columns)}
    e_pos, e_yaw = rows[:, c["e_pos"]], rows[:, c["e_yaw"]]
    ok = np.isfinite(e_pos) & np.isfinite(e_yaw)
    if not ok.any():
        return None
    m = ErrorMetrics(
        position_rmse_m=float(np.sqrt(np.mean(e_pos[ok] ** 2))),
        yaw_rmse_deg=float(np.sqrt(np.mean(e_yaw[ok] ** 2))),
        velocity_rmse_m_s=float("nan"),
        position_iae_m_s=float("nan"),
        yaw_iae_deg_s=float("nan"),
        position_max_m=float(np.max(e_pos[ok])),
        yaw_max_deg=float(np.max(np.abs(e_yaw[ok]))),
        velocity_max_m_s=float("nan"),
    )
    keep = ("position_rmse_m", "yaw_rmse_deg", "position_max_m", "yaw_max_deg")
    out = [[label, fmt.format(getattr(m, key))] for label, key, fmt in _DP_ROWS if key in keep]
    t = rows[:, c["t"]]
    out.append(["duration [s]", f"{t[-1] - t[0]:.2f}"])
    return {
        "header": ["metric (measured pose)", "vs goal"],
        "rows": out,
        "legs": [],
        "passed": None,
        "note": "errors of the measured pose (no true state in this log)",
    }


def panel_from_log(
    log: RunLog, rows: np.ndarray, columns: tuple[str, ...], vessel: str
) -> dict[str, Any] | None:
    """The panel of a loaded run log (``rows``: its frame rows, `gnc.view.scene.frame_rows`)."""
    scenario = log.meta.get("scenario")
    needed = {"t", "x", "f"}
    if isinstance(scenario, Mapping) and needed <= set(log.channels) and len(log):
        try:
            return metric_panel(scenario_metrics(log, scenario), vessel=vessel)
        except (KeyError, ValueError, IndexError):
            pass  # a log without every channel its scenario's metrics read: measured below
    return _measured_panel(rows, columns) if len(log) else None
