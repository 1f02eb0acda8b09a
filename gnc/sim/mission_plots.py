"""The errors figure of a mission run: each leg judged by its own kind, shaded per leg.

Rows (time axis shared; every axis shaded per leg, a failed leg in red, judged on the true
state as in `sim.mission_metrics`):

0. the multiplexer mode set each tick (`gnc.rt.modes.Mode`), leg kinds written above;
1. path legs: the true cross-track error ``e_y`` [m] against the active segment, with the
   leg's tolerance where it applies (``settle_s`` after the start and each waypoint switch);
2. velocity legs: ``|(u, v) - (u_d, v_d)|`` [m/s], with the segment's tolerance;
3. DP legs: the true distance to the goal [m], with the leg's position tolerance.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from gnc.rt.modes import Mode
from gnc.sim.mission_metrics import mission_metrics, path_cross_track
from gnc.sim.plot_style import CMD, STYLE, figure_title, log_meta, pyplot
from gnc.sim.plots import _finish, _shade

__all__ = ["mission_figure"]


def _tolerances(log: Mapping[str, Any], legs: list[Mapping[str, Any]], t: np.ndarray) -> dict:
    """Per tick: the path, velocity and DP tolerance of the leg in force (NaN elsewhere)."""
    leg = np.asarray(log["leg"])
    tol = {k: np.full(t.size, np.nan) for k in ("path", "velocity", "dp")}
    wf = np.asarray(log["wp_from"])
    for k, g in enumerate(legs):
        on = leg == k
        if g["kind"] == "dp":
            tol["dp"][on] = g["pos_tol_m"]
        elif g["kind"] == "velocity":
            t0 = t[on][0] if on.any() else 0.0
            tol["velocity"][on & (t >= t0 + g["ramp_s"] + g["settle_s"] - 1e-9)] = g[
                "speed_tol_m_s"
            ]
        else:
            idx = np.flatnonzero(on & np.isfinite(wf[:, 0]))
            if idx.size == 0:
                continue
            new = np.r_[True, np.any(np.diff(wf[idx], axis=0) != 0, axis=1)]
            t_seg = np.maximum.accumulate(np.where(new, t[idx], -np.inf))
            judged = t[idx] >= t_seg + g["settle_s"] - 1e-9
            tol["path"][idx[judged]] = g["cross_track_tol_m"]
    return tol


def mission_figure(log: Mapping[str, Any], meta: Mapping[str, Any] | None = None) -> Any:
    """Errors of a mission run (module docstring).

    Parameters
    ----------
    log : mapping
        A mission log (`sim.loop.run` of a scenario with ``legs``): ``t``, ``x``, ``nu_d``,
        ``goal``, ``leg``, ``mode``, ``wp_from``, ``wp_to``, ``tau_cmd``, ``f``.
    meta : mapping, optional
        The log's meta (default ``log.meta``), with ``scenario["legs"]``.

    Returns
    -------
    matplotlib.figure.Figure
        Four axes sharing the time axis.
    """
    plt = pyplot()
    meta = log_meta(log, meta)
    legs = list((meta.get("scenario") or {}).get("legs") or [])
    t = np.asarray(log["t"], dtype=float)
    x = np.asarray(log["x"], dtype=float)
    m = mission_metrics(log, legs)
    spans = [
        (leg.index, leg.t_start, leg.t_end, leg.passed)
        for leg in m.legs
        if np.isfinite(leg.t_start) and np.isfinite(leg.t_end)
    ]
    tol = _tolerances(log, legs, t)
    wf, wt = np.asarray(log["wp_from"]), np.asarray(log["wp_to"])
    on_path = np.isfinite(wf[:, 0])
    e_y = np.full(t.size, np.nan)
    if on_path.any():
        e_y[on_path] = path_cross_track(x[on_path, :2], wf[on_path], wt[on_path])[0]
    leg = np.asarray(log["leg"])
    kind_at = np.array([legs[int(k)]["kind"] if 0 <= k < len(legs) else "" for k in leg])
    nu_d = np.asarray(log["nu_d"], dtype=float)
    e_vel = np.where(
        kind_at == "velocity", np.hypot(x[:, 3] - nu_d[:, 0], x[:, 4] - nu_d[:, 1]), np.nan
    )
    goal = np.asarray(log["goal"], dtype=float)
    e_goal = np.hypot(x[:, 0] - goal[:, 0], x[:, 1] - goal[:, 1])  # NaN off DP legs
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(4, 1, figsize=(11.5, 9.5), sharex=True, layout="constrained")
        axes = axes.reshape(4, 1)
        for ax in axes.ravel():
            _shade(ax, spans)
        a = axes[0, 0]
        a.step(t, np.asarray(log["mode"]), where="post", color=CMD, label="mode set by the mission")
        a.set_yticks([int(m) for m in Mode], list(Mode.labels()))
        a.set_ylabel("mode")
        for s in m.switches:
            a.axvline(s.t, color="0.4", lw=0.6, ls=":")
        a = axes[1, 0]
        a.plot(t, e_y, color=CMD, label="cross-track error e_y (true, active segment)")
        a.plot(t, tol["path"], "--", color="tab:green", lw=1.0, label="tolerance (+/-, judged)")
        a.plot(t, -tol["path"], "--", color="tab:green", lw=1.0)
        a.axhline(0.0, color="0.3", lw=0.6)
        a.set_ylabel("path legs\ne_y [m]")
        a = axes[2, 0]
        a.plot(t, e_vel, color=CMD, label="|(u, v) - (u_d, v_d)|")
        a.plot(t, tol["velocity"], "--", color="tab:green", lw=1.0, label="speed tolerance")
        a.set_ylabel("velocity legs\nspeed error [m/s]")
        a = axes[3, 0]
        a.plot(t, e_goal, color="tab:purple", label="distance to goal (true)")
        a.plot(t, tol["dp"], "--", color="tab:green", lw=1.0, label="position tolerance")
        a.set_ylabel("DP legs\nerror vs goal [m]")
        for ax in axes[1:, 0]:
            if not np.any(np.isfinite(ax.lines[0].get_ydata())):
                ax.text(0.5, 0.5, "no leg of this kind", transform=ax.transAxes, ha="center")
        labels = {i: f"{legs[i]['kind']}" for i, *_r in spans}
        _finish(axes, [(i, t0, t1, p) for i, t0, t1, p in spans], "leg", plt, t)
        for i, t0, t1, _p in spans:
            axes[0, 0].text(0.5 * (t0 + t1), 0.02, labels[i], ha="center", va="bottom",
                            fontsize=7, transform=axes[0, 0].get_xaxis_transform())  # fmt: skip
        fig.suptitle(figure_title(meta, "mission errors"))
    return fig
