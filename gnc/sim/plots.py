"""Figures of a closed-loop run for reports and papers, drawn from its log alone (PNG, Agg).

One function per figure, each returning a `matplotlib.figure.Figure` (`save_figure` writes it):

- `trajectory_figure`: the track in the basin, north up and east right (NED: ``x`` north on
  the vertical axis, ``y`` east on the horizontal one, equal aspect), basin walls, reference
  path, headings, the goals with their position-tolerance circles (explained in the legend).
- `errors_figure` (DP runs): the error against the reference-filter trajectory ``eta_d`` (the
  reported RMSE) on its own axes, the error against the goal poses with the tolerances, the
  velocity error, and the estimate minus the truth; every axis shaded per leg with the leg's
  pass / fail.
- `velocity_figure` (velocity-profile runs): ``u``, ``v``, ``r`` against ``nu_d``, the judged
  errors against the segment tolerances, the estimate minus the truth; shaded per segment.
- `thrusters_figure`: per thruster the commanded and the actual thrust (signed for a fixed
  thruster, the magnitude for an azimuth, both components for a vectored one) with saturation
  lines at the limits; per azimuth the commanded and the actual angle, not drawn where the
  thrust is below 2 % of the thruster's maximum. Ideal-plant logs (no ``f_act``, ``alpha_act``)
  show the commanded values only.

`plot_run` writes ``trajectory.png``, ``errors.png``, ``thrusters.png`` into a folder.
`ned_axes` and `heading_arrows` draw the north-up convention for other plots of the package.

Units: m, s, N; angles in degrees on the axes (radians in the log).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from gnc.rt.angles import wrap_angle
from gnc.sim.metrics import legs_from_log, velocity_metrics
from gnc.sim.plot_style import (
    CMD,
    STYLE,
    figure_title,
    heading_arrows,
    log_meta,
    ned_axes,
    pyplot,
    save_figure,
)
from gnc.sim.thruster_plots import thrusters_figure

__all__ = [
    "errors_figure",
    "heading_arrows",
    "ned_axes",
    "plot_run",
    "save_figure",
    "thrusters_figure",
    "trajectory_figure",
    "velocity_figure",
]

_SHADE = ("#ececec", "#ffffff")  # alternating leg backgrounds
_FAIL_SHADE = "#f9d6d5"  # background of a failed leg


# --- trajectory ---------------------------------------------------------------------------


def _basin(meta: Mapping[str, Any]) -> dict[str, float]:
    from gnc.sim.scenario import Basin

    b = (meta.get("scenario") or {}).get("basin") or {}
    default = Basin()
    return {k: float(b.get(k, getattr(default, k))) for k in ("x_min", "x_max", "y_min", "y_max")}


def _draw_basin(plt: Any, ax: Any, b: Mapping[str, float], *, label: str | None) -> None:
    ax.add_patch(
        plt.Rectangle(
            (b["y_min"], b["x_min"]),
            b["y_max"] - b["y_min"],
            b["x_max"] - b["x_min"],
            facecolor="#eaf2fb",
            edgecolor="black",
            lw=2.0,
            zorder=0,
            label=label,
        )
    )


def _goal_groups(goals: list[Mapping[str, Any]]) -> list[tuple[tuple[float, float], list[int]]]:
    """Goals at one position share a marker: ``[((north, east), [leg indices]), ...]``."""
    groups: list[tuple[tuple[float, float], list[int]]] = []
    for k, g in enumerate(goals):
        gx, gy = float(g["eta"][0]), float(g["eta"][1])
        for pos, ks in groups:
            if abs(pos[0] - gx) < 1e-6 and abs(pos[1] - gy) < 1e-6:
                ks.append(k)
                break
        else:
            groups.append(((gx, gy), [k]))
    return groups


def _tolerance_label(goals: list[Mapping[str, Any]]) -> str:
    tols = sorted({(g["pos_tol_m"], g["yaw_tol_rad"], g["hold_s"]) for g in goals})
    if len(tols) == 1:
        p, y, h = tols[0]
        return (
            f"goal tolerance circle, radius {p:.2f} m\n"
            f"(leg passes: inside it, |yaw error| <= {np.degrees(y):.1f} deg, held {h:g} s)"
        )
    radii = sorted({float(g["pos_tol_m"]) for g in goals})
    return (
        f"goal tolerance circles (radius = position tolerance of the leg, "
        f"{radii[0]:.2f}-{radii[-1]:.2f} m)"
    )


def _zoom_limits(
    pts_north: np.ndarray, pts_east: np.ndarray, b: Mapping[str, float], pad: float
) -> tuple[tuple[float, float], tuple[float, float]]:
    """North and east limits around the points, widened to show a wall that is close by."""
    n0, n1 = float(np.nanmin(pts_north)) - pad, float(np.nanmax(pts_north)) + pad
    e0, e1 = float(np.nanmin(pts_east)) - pad, float(np.nanmax(pts_east)) + pad
    near = 2.0 * pad + 0.5
    if e0 - b["y_min"] < near:
        e0 = min(e0, b["y_min"] - 0.3)
    if b["y_max"] - e1 < near:
        e1 = max(e1, b["y_max"] + 0.3)
    if n0 - b["x_min"] < near:
        n0 = min(n0, b["x_min"] - 0.3)
    if b["x_max"] - n1 < near:
        n1 = max(n1, b["x_max"] + 0.3)
    return (n0, n1), (e0, e1)


def trajectory_figure(log: Mapping[str, Any], meta: Mapping[str, Any] | None = None) -> Any:
    """The track in the basin, north up and east right.

    Left: the whole basin (walls, track, the zoomed window). Right: the zoom on the track with
    the reference-filter path ``eta_d`` (DP runs), heading arrows along the track, start and end
    marks, and per goal its position-tolerance circle, number and heading.

    Parameters
    ----------
    log : mapping
        Channels ``t`` (N,) [s], ``x`` (N, 6) true state (``x`` north [m], ``y`` east [m],
        ``psi`` [rad], ...); optionally ``eta_d`` (N, 3).
    meta : mapping, optional
        The log's meta (default ``log.meta``): ``scenario`` with ``basin`` and ``goals``.

    Returns
    -------
    matplotlib.figure.Figure
        Axes 0: basin overview; axes 1: zoom. Both plot east on the horizontal axis.
    """
    plt = pyplot()
    meta = log_meta(log, meta)
    scen = meta.get("scenario") or {}
    goals = list(scen.get("goals") or [])
    dp = bool(goals)
    b = _basin(meta)
    t = np.asarray(log["t"], dtype=float)
    x = np.asarray(log["x"], dtype=float)
    eta_d = np.asarray(log["eta_d"], dtype=float) if dp and "eta_d" in log else None
    with plt.rc_context(STYLE):
        fig = plt.figure(figsize=(10.0, 7.2), layout="constrained")
        gs = fig.add_gridspec(1, 2, width_ratios=[1.0, 3.4])
        ov, zoom = fig.add_subplot(gs[0]), fig.add_subplot(gs[1])
        # Overview: the whole basin.
        _draw_basin(plt, ov, b, label=None)
        ov.plot(x[:, 1], x[:, 0], color=CMD, lw=1.0)
        ov.set_xlim(b["y_min"] - 1.0, b["y_max"] + 1.0)
        ov.set_ylim(b["x_min"] - 1.0, b["x_max"] + 1.0)
        ned_axes(ov)
        ov.set_title(
            f"basin {b['x_max'] - b['x_min']:g} m x {b['y_max'] - b['y_min']:g} m", fontsize=9
        )
        # Zoom.
        _draw_basin(plt, zoom, b, label="basin (walls)")
        pts_n, pts_e = [x[:, 0]], [x[:, 1]]
        if eta_d is not None:
            zoom.plot(eta_d[:, 1], eta_d[:, 0], "--", color="0.25", lw=1.0, label="reference eta_d")
            pts_n.append(eta_d[:, 0])
            pts_e.append(eta_d[:, 1])
        zoom.plot(x[:, 1], x[:, 0], color=CMD, lw=1.4, label="vessel (true position)")
        span = max(np.ptp(np.concatenate(pts_n)), np.ptp(np.concatenate(pts_e)), 1.0)
        arrow = 0.06 * span
        step = max(1, t.size // 30)
        heading_arrows(
            zoom,
            x[::step, 0],
            x[::step, 1],
            x[::step, 2],
            length_m=arrow,
            color=CMD,
            width=0.0025,
            alpha=0.7,
            label=f"heading (every {step * (t[1] - t[0]) if t.size > 1 else 0:.1f} s)",
        )
        zoom.plot(x[0, 1], x[0, 0], "o", color="black", ms=6, label="start", zorder=5)
        zoom.plot(x[-1, 1], x[-1, 0], "s", color="black", mfc="white", ms=6, label="end", zorder=5)
        if goals:
            for (gx, gy), ks in _goal_groups(goals):
                for k in ks:
                    zoom.add_patch(
                        plt.Circle(
                            (gy, gx), goals[k]["pos_tol_m"], fill=False, color="tab:green", lw=1.2
                        )
                    )
                tol = max(goals[k]["pos_tol_m"] for k in ks)
                zoom.annotate(
                    ", ".join(str(k) for k in ks),
                    (gy, gx),
                    xytext=(gy + 0.75 * tol, gx + 0.75 * tol),
                    fontsize=9,
                    color="darkgreen",
                    fontweight="bold",
                )
                pts_n.append(np.array([gx - tol, gx + tol]))
                pts_e.append(np.array([gy - tol, gy + tol]))
            g = np.array([gg["eta"] for gg in goals], dtype=float)
            heading_arrows(
                zoom, g[:, 0], g[:, 1], g[:, 2], length_m=1.5 * arrow, color="tab:green",
                width=0.005, label="goal heading",
            )  # fmt: skip
            zoom.plot(
                [], [], "o", ms=12, mfc="none", mec="tab:green", mew=1.2,
                label=_tolerance_label(goals),
            )  # fmt: skip
            zoom.plot([], [], " ", label="numbers: leg index of the goal")
        (n0, n1), (e0, e1) = _zoom_limits(
            np.concatenate(pts_n), np.concatenate(pts_e), b, pad=0.12 * span
        )
        zoom.set_xlim(e0, e1)
        zoom.set_ylim(n0, n1)
        ned_axes(zoom)
        zoom.set_title("track (north up, east right)")
        fig.legend(*zoom.get_legend_handles_labels(), loc="outside lower center", ncol=3)
        ov.add_patch(
            plt.Rectangle(
                (e0, n0), e1 - e0, n1 - n0, fill=False, ls="--", color="0.4", lw=0.8, zorder=4
            )
        )
        fig.suptitle(figure_title(meta, "trajectory"))
    return fig


# --- leg shading --------------------------------------------------------------------------


def _spans(log: Mapping[str, Any], meta: Mapping[str, Any]) -> list[tuple[int, float, float, bool]]:
    """``(index, t_start, t_end, passed)`` per leg (DP, judged on the true pose as in the
    report) or per velocity segment; the sequencer's record when the log lacks the channels."""
    scen = meta.get("scenario") or {}
    if scen.get("segments"):
        legs = velocity_metrics(log, list(scen["segments"])).legs
    elif scen.get("goals") and "leg" in log:
        legs = legs_from_log(log, list(scen["goals"]))
    else:
        return [
            (int(r["index"]), float(r["t_start"]), float(r["t_end"]), bool(r["passed"]))
            for r in meta.get("sequencer_legs") or []
        ]
    return [
        (leg.index, leg.t_start, leg.t_end, leg.passed)
        for leg in legs
        if np.isfinite(leg.t_start) and np.isfinite(leg.t_end)
    ]


def _shade(ax: Any, spans: list[tuple[int, float, float, bool]]) -> None:
    for k, (_i, t0, t1, passed) in enumerate(spans):
        ax.axvspan(t0, t1, color=_SHADE[k % 2] if passed else _FAIL_SHADE, lw=0, zorder=0)


def _label_spans(ax: Any, spans: list[tuple[int, float, float, bool]], what: str) -> None:
    """Leg numbers (and FAIL) above the top axes."""
    import matplotlib.transforms as mtransforms

    trans = mtransforms.blended_transform_factory(ax.transData, ax.transAxes)
    total = max((t1 for _i, _t0, t1, _p in spans), default=1.0) or 1.0
    for i, t0, t1, passed in spans:
        wide = (t1 - t0) / total > 0.06
        text = f"{what} {i}" if wide else f"{i}"
        if not passed:
            text += " FAIL"
        ax.text(
            0.5 * (t0 + t1), 1.02, text, transform=trans, ha="center", va="bottom", fontsize=7,
            color="black" if passed else "darkred", clip_on=False,
        )  # fmt: skip


def _shade_handles(plt: Any, spans: list[tuple[int, float, float, bool]], what: str) -> list:
    from matplotlib.patches import Patch

    handles = [Patch(facecolor=_SHADE[0], edgecolor="0.6", lw=0.5, label=f"{what}s (alternating)")]
    if any(not p for *_r, p in spans):
        handles.append(
            Patch(facecolor=_FAIL_SHADE, edgecolor="0.6", lw=0.5, label=f"failed {what}")
        )
    return handles


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(e)))) if e.size else float("nan")


def _finish(axes: np.ndarray, spans: list, what: str, plt: Any, t: np.ndarray) -> None:
    """Time limits, legends (the leg shading explained in the top-left one), labels."""
    for ax in axes.ravel():
        if t.size:
            ax.set_xlim(float(t[0]), float(t[-1]))
        y0, y1 = ax.get_ylim()
        ax.set_ylim(y0, y1 + 0.3 * (y1 - y0))  # headroom for the legend
        ax.legend(loc="upper right")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    for ax in axes[0]:
        _label_spans(ax, spans, what)
    if spans:
        handles, _labels = axes[0, 0].get_legend_handles_labels()
        axes[0, 0].legend(handles=[*handles, *_shade_handles(plt, spans, what)], loc="upper right")


# --- errors (DP) --------------------------------------------------------------------------


def errors_figure(log: Mapping[str, Any], meta: Mapping[str, Any] | None = None) -> Any:
    """Errors of a DP run, shaded per leg with the leg's pass / fail (true pose).

    Rows (left: position, right: heading):

    0. against the reference-filter trajectory: ``|p - p_d|`` [m] and ``psi - psi_d`` [deg]
       (the reported RMSE, written in the legend);
    1. against the goal pose: distance [m] and heading error [deg], with the leg's tolerance;
    2. velocity against the reference: ``|(u, v) - (u_d, v_d)|`` [m/s] and ``r - r_d`` [deg/s];
    3. estimate minus truth: ``x_hat - x`` north and east [m], and yaw [deg].

    Parameters
    ----------
    log : mapping
        Channels ``t`` [s], ``x`` and ``x_hat`` (N, 6), ``eta_d`` (N, 3), ``nu_d`` (N, 3),
        ``goal`` (N, 3), ``leg`` (N,).
    meta : mapping, optional
        The log's meta (default ``log.meta``), with ``scenario["goals"]``.

    Returns
    -------
    matplotlib.figure.Figure
        A 4 x 2 grid of axes sharing the time axis.
    """
    plt = pyplot()
    meta = log_meta(log, meta)
    goals = list((meta.get("scenario") or {}).get("goals") or [])
    t = np.asarray(log["t"], dtype=float)
    x = np.asarray(log["x"], dtype=float)
    eta_d = np.asarray(log["eta_d"], dtype=float)
    nu_d = np.asarray(log["nu_d"], dtype=float)
    goal = np.asarray(log["goal"], dtype=float)
    spans = _spans(log, meta)
    e_pos = np.hypot(x[:, 0] - eta_d[:, 0], x[:, 1] - eta_d[:, 1])
    e_yaw = np.degrees(wrap_angle(x[:, 2] - eta_d[:, 2]))
    e_vel = np.hypot(x[:, 3] - nu_d[:, 0], x[:, 4] - nu_d[:, 1])
    e_r = np.degrees(x[:, 5] - nu_d[:, 2])
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(4, 2, figsize=(11.5, 9.5), sharex=True, layout="constrained")
        for ax in axes.ravel():
            _shade(ax, spans)
        a = axes[0, 0]
        a.plot(t, e_pos, color=CMD, label=f"|p - p_d|, RMSE {_rms(e_pos):.4f} m")
        a.set_ylabel("position error\nvs reference [m]")
        a.set_ylim(bottom=0.0)
        a = axes[0, 1]
        a.plot(t, e_yaw, color=CMD, label=f"psi - psi_d, RMSE {_rms(e_yaw):.3f} deg")
        a.axhline(0.0, color="0.3", lw=0.6)
        a.set_ylabel("yaw error\nvs reference [deg]")
        # vs goal, with the tolerance of the current leg.
        leg = np.asarray(log["leg"]) if "leg" in log else np.full(t.size, np.nan)
        pos_tol = np.full(t.size, np.nan)
        yaw_tol = np.full(t.size, np.nan)
        for k, g in enumerate(goals):
            pos_tol[leg == k] = g["pos_tol_m"]
            yaw_tol[leg == k] = np.degrees(g["yaw_tol_rad"])
        a = axes[1, 0]
        a.plot(t, np.hypot(x[:, 0] - goal[:, 0], x[:, 1] - goal[:, 1]), color="tab:purple",
               label="distance to goal")  # fmt: skip
        a.plot(t, pos_tol, "--", color="tab:green", lw=1.0, label="position tolerance")
        a.set_ylabel("position error\nvs goal [m]")
        a.set_ylim(bottom=0.0)
        a = axes[1, 1]
        a.plot(t, np.degrees(wrap_angle(x[:, 2] - goal[:, 2])), color="tab:purple",
               label="psi - psi_goal")  # fmt: skip
        a.plot(t, yaw_tol, "--", color="tab:green", lw=1.0, label="yaw tolerance (+/-)")
        a.plot(t, -yaw_tol, "--", color="tab:green", lw=1.0)
        a.set_ylabel("yaw error\nvs goal [deg]")
        a = axes[2, 0]
        a.plot(t, e_vel, color=CMD, label=f"|(u, v) - (u_d, v_d)|, RMSE {_rms(e_vel):.4f} m/s")
        a.set_ylabel("velocity error\nvs reference [m/s]")
        a.set_ylim(bottom=0.0)
        a = axes[2, 1]
        a.plot(t, e_r, color=CMD, label=f"r - r_d, RMSE {_rms(e_r):.3f} deg/s")
        a.axhline(0.0, color="0.3", lw=0.6)
        a.set_ylabel("yaw-rate error\nvs reference [deg/s]")
        _estimate_axes(axes[3, 0], axes[3, 1], log, t, x)
        _finish(axes, spans, "leg", plt, t)
        fig.suptitle(figure_title(meta, "errors"))
    return fig


def _estimate_axes(
    left: Any, right: Any, log: Mapping[str, Any], t: np.ndarray, x: np.ndarray
) -> None:
    """Estimate minus truth: north and east position [m] left, yaw [deg] right."""
    left.set_ylabel("position estimate\n- truth [m]")
    right.set_ylabel("yaw estimate\n- truth [deg]")
    for ax in (left, right):
        ax.axhline(0.0, color="0.3", lw=0.6)
    if "x_hat" not in log:
        for ax in (left, right):
            ax.text(0.5, 0.5, "no estimate in the log", transform=ax.transAxes, ha="center")
        return
    d = np.asarray(log["x_hat"], dtype=float) - x
    left.plot(t, d[:, 0], color="tab:blue", lw=0.7, label=f"north, RMS {_rms(d[:, 0]):.4f} m")
    left.plot(
        t, d[:, 1], color="tab:red", lw=0.7, alpha=0.75, label=f"east, RMS {_rms(d[:, 1]):.4f} m"
    )
    e = np.degrees(wrap_angle(d[:, 2]))
    right.plot(t, e, color="tab:blue", lw=0.7, label=f"psi_hat - psi, RMS {_rms(e):.3f} deg")


# --- velocity-profile runs ----------------------------------------------------------------


def velocity_figure(log: Mapping[str, Any], meta: Mapping[str, Any] | None = None) -> Any:
    """Tracking of a velocity-profile run, shaded per segment with its pass / fail.

    Left column: ``u`` [m/s], ``v`` [m/s], ``r`` [deg/s] against the reference ``nu_d``.
    Right column: the judged errors ``|(u, v) - (u_d, v_d)|`` [m/s] and ``r - r_d`` [deg/s]
    with the segment tolerances, and the velocity estimate minus the truth [m/s].

    Parameters
    ----------
    log : mapping
        Channels ``t`` [s], ``x`` (N, 6), ``nu_d`` (N, 3); optionally ``x_hat`` (N, 6).
    meta : mapping, optional
        The log's meta (default ``log.meta``), with ``scenario["segments"]``.

    Returns
    -------
    matplotlib.figure.Figure
        A 3 x 2 grid of axes sharing the time axis.
    """
    plt = pyplot()
    meta = log_meta(log, meta)
    segments = list((meta.get("scenario") or {}).get("segments") or [])
    t = np.asarray(log["t"], dtype=float)
    x = np.asarray(log["x"], dtype=float)
    nu_d = np.asarray(log["nu_d"], dtype=float)
    spans = _spans(log, meta)
    v_tol = np.full(t.size, np.nan)
    r_tol = np.full(t.size, np.nan)
    for (_i, t0, t1, _p), seg in zip(spans, segments, strict=False):
        judged = (t >= t0 + seg["ramp_s"] + seg["settle_s"] - 1e-9) & (t <= t1 + 1e-9)
        v_tol[judged] = seg["speed_tol_m_s"]
        r_tol[judged] = np.degrees(seg["yaw_rate_tol_rad_s"])
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(3, 2, figsize=(11.5, 7.5), sharex=True, layout="constrained")
        for ax in axes.ravel():
            _shade(ax, spans)
        for i, (label, k) in enumerate(
            (("surge u [m/s]", 1.0), ("sway v [m/s]", 1.0), ("yaw rate r [deg/s]", 180 / np.pi))
        ):
            axes[i, 0].plot(t, k * x[:, 3 + i], color=CMD, label="vessel (true)")
            axes[i, 0].plot(t, k * nu_d[:, i], "--", color="0.2", lw=1.0, label="reference nu_d")
            axes[i, 0].set_ylabel(label)
        e_v = np.hypot(x[:, 3] - nu_d[:, 0], x[:, 4] - nu_d[:, 1])
        e_r = np.degrees(x[:, 5] - nu_d[:, 2])
        a = axes[0, 1]
        a.plot(t, e_v, color=CMD, label=f"|(u, v) - (u_d, v_d)|, RMSE {_rms(e_v):.4f} m/s")
        a.plot(t, v_tol, "--", color="tab:green", lw=1.0, label="tolerance (judged part)")
        a.set_ylabel("speed error [m/s]")
        a.set_ylim(bottom=0.0)
        a = axes[1, 1]
        a.plot(t, e_r, color=CMD, label=f"r - r_d, RMSE {_rms(e_r):.3f} deg/s")
        a.plot(t, r_tol, "--", color="tab:green", lw=1.0, label="tolerance (judged part)")
        a.plot(t, -r_tol, "--", color="tab:green", lw=1.0)
        a.set_ylabel("yaw-rate error [deg/s]")
        a = axes[2, 1]
        if "x_hat" in log:
            d = np.asarray(log["x_hat"], dtype=float) - x
            a.plot(t, d[:, 3], color="tab:blue", label=f"u_hat - u, RMS {_rms(d[:, 3]):.4f} m/s")
            a.plot(t, d[:, 4], color="tab:red", label=f"v_hat - v, RMS {_rms(d[:, 4]):.4f} m/s")
        a.axhline(0.0, color="0.3", lw=0.6)
        a.set_ylabel("velocity estimate\n- truth [m/s]")
        _finish(axes, spans, "segment", plt, t)
        fig.suptitle(figure_title(meta, "velocity tracking"))
    return fig


# --- all figures of a run -----------------------------------------------------------------


def plot_run(
    log: Mapping[str, Any], meta: Mapping[str, Any] | None, directory: str | Path
) -> list[Path]:
    """Write ``trajectory.png``, ``errors.png`` and ``thrusters.png`` of a run.

    Parameters
    ----------
    log : mapping
        A run log (`gnc.rt.runlog.RunLog` or a mapping of its channels).
    meta : mapping or None
        The log's meta (``None``: ``log.meta``).
    directory : str or Path
        Output folder (created).

    Returns
    -------
    list of Path
        The three PNGs, in the order above.
    """
    meta = log_meta(log, meta)
    d = Path(directory)
    velocity = bool((meta.get("scenario") or {}).get("segments"))
    errors = velocity_figure if velocity else errors_figure
    if (meta.get("scenario") or {}).get("legs"):  # a mission: each leg judged by its kind
        from gnc.sim.mission_plots import mission_figure as errors
    return [
        save_figure(trajectory_figure(log, meta), d / "trajectory.png"),
        save_figure(errors(log, meta), d / "errors.png"),
        save_figure(thrusters_figure(log, meta), d / "thrusters.png"),
    ]
