"""The thrusters figure of a run: commanded against actual thrust and azimuth angle.

Re-exported by `sim.plots`. Ideal-plant logs (no ``f_act`` / ``alpha_act``) show the commanded
values only; basin-plant logs show both. Units: N, deg (radians in the log), s.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from gnc.rt.angles import wrap_angle
from gnc.sim.plot_style import ACT, CMD, SAT, STYLE, figure_title, log_meta, pyplot
from gnc.sim.thruster_series import (
    NEAR_ZERO_FORCE_FRACTION,
    ThrusterSeries,
    masked_angles,
    thruster_layout,
    thruster_series,
)

__all__ = ["thrusters_figure"]

#: ``gid`` of the saturation lines (one per limit), for tests and post-processing.
SATURATION_GID = "saturation"


def _with_wrap_breaks(t: np.ndarray, deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Insert a NaN point where a wrapped angle [deg] jumps across +/-180 (no vertical line)."""
    d = np.abs(np.diff(deg))
    jump = np.flatnonzero(np.nan_to_num(d, nan=0.0) > 180.0) + 1
    return np.insert(t, jump, np.nan), np.insert(deg, jump, np.nan)


def _set_ylim(ax: Any, data: list[np.ndarray], limits: list[float]) -> None:
    vals = np.concatenate([np.ravel(d) for d in data] + [np.asarray(limits, dtype=float)])
    vals = vals[np.isfinite(vals)]
    if vals.size:
        lo, hi = float(vals.min()), float(vals.max())
        pad = 0.08 * max(hi - lo, 1e-3)
        ax.set_ylim(lo - pad, hi + pad)


def _force_panel(ax: Any, t: np.ndarray, s: ThrusterSeries) -> None:
    """Thrust [N]: signed (fixed), magnitude (azimuth) or both components (vectored)."""
    info = s.info
    data: list[np.ndarray] = [np.zeros(1)]
    # The actual force is drawn wide underneath, the commanded one narrow on top of it, so
    # both stay visible where they agree.
    if info.kind == "vectored":
        for c, comp in enumerate(("Fx", "Fy")):
            style = "-" if c == 0 else ":"
            if s.act is not None:
                ax.plot(t, s.act[:, c], style, color=ACT, lw=2.2, label=f"{comp} actual")
                data.append(s.act[:, c])
            ax.plot(t, s.cmd[:, c], style, color=CMD, lw=1.0, label=f"{comp} commanded")
            data.append(s.cmd[:, c])
        ax.set_ylabel(f"{info.name}\nforce Fx, Fy [N]")
    else:
        act = s.thrust_act
        if act is not None:
            ax.plot(t, act, color=ACT, lw=2.2, label="actual (plant)")
            data.append(act)
        ax.plot(t, s.thrust_cmd, color=CMD, lw=1.0, label="commanded")
        data.append(s.thrust_cmd)
        ax.set_ylabel(f"{info.name}\n{'thrust' if info.kind == 'fixed' else '|F|'} [N]")
    hi, lo = info.force_max_N, info.force_min_N
    limits = [hi] if info.kind == "azimuth" else [lo, hi]
    limits = [v for v in limits if v is not None]
    for k, v in enumerate(limits):
        ax.axhline(
            v, color=SAT, ls="--", lw=1.0, gid=SATURATION_GID,
            label="saturation (thruster limit)" if k == 0 else None,
        )  # fmt: skip
    ax.axhline(0.0, color="0.3", lw=0.5)
    _set_ylim(ax, data, limits)


def _angle_panel(ax: Any, t: np.ndarray, s: ThrusterSeries) -> None:
    """Azimuth angle [deg], commanded and actual, masked where the thrust is near zero."""
    info = s.info
    fmax = info.force_max_N
    if s.alpha_act is not None:
        thrust = s.thrust_act if s.thrust_act is not None else s.thrust_cmd
        deg = np.degrees(wrap_angle(masked_angles(s.alpha_act, thrust, fmax)))
        ax.plot(
            *_with_wrap_breaks(t, deg), color=ACT, lw=2.2, label="actual (plant)", gid="alpha_act"
        )
    # With a modelled servo (basin plant) the command is shown as the servo angle that realises
    # it (reversed into the servo range, as the plant does), comparable with the actual angle.
    servo = info.servo_range_rad if s.alpha_act is not None else None
    if s.alpha_cmd is not None:
        deg = np.degrees(wrap_angle(masked_angles(s.alpha_target, s.thrust_cmd, fmax)))
        ax.plot(*_with_wrap_breaks(t, deg), color=CMD, lw=1.0, label="commanded", gid="alpha_cmd")
    if servo is not None:
        note = "servo range (beyond it: opposite angle, thrust reversed)"
        for k, v in enumerate(servo):
            ax.axhline(np.degrees(v), color="0.35", ls=":", lw=1.2, label=note if k == 0 else None)
    ax.set_ylim(-195.0, 195.0)
    ax.set_yticks([-180, -90, 0, 90, 180])
    ax.set_ylabel(f"{info.name}\nangle [deg]")


def _shade_failures(ax: Any, t: np.ndarray, health: np.ndarray | None, j: int) -> bool:
    """Hatch the spans where thruster ``j`` is failed; True if there is one."""
    if health is None or health.ndim != 2 or j >= health.shape[1]:
        return False
    failed = health[:, j] < 0.5
    if not failed.any():
        return False
    edges = np.flatnonzero(np.diff(np.concatenate([[0], failed.astype(int), [0]])))
    for a, b in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(
            t[a], t[min(b, t.size - 1)], facecolor="0.85", edgecolor="0.55", hatch="//",
            lw=0, zorder=0, label="thruster failed",
        )  # fmt: skip
    return True


def _figure_legend(fig: Any, axes: np.ndarray, masked_note: bool) -> None:
    """One legend for the whole figure: every distinct label of the axes."""
    seen: dict[str, Any] = {}
    for ax in axes.ravel():
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    handles, labels = list(seen.values()), list(seen)
    if masked_note:
        handles.append(axes.ravel()[0].plot([], [], " ")[0])
        labels.append(
            f"angles not drawn where |F| < {100 * NEAR_ZERO_FORCE_FRACTION:g} % of the maximum"
        )
    fig.legend(handles, labels, loc="outside lower center", ncol=min(4, len(labels)))


def thrusters_figure(log: Mapping[str, Any], meta: Mapping[str, Any] | None = None) -> Any:
    """Commanded and actual thrust and azimuth angle of every thruster against time.

    One row per thruster. Left: the thrust [N] (signed for a fixed thruster, the magnitude
    ``|(Fx, Fy)|`` for an azimuth, both components for a vectored one), commanded (``f``) and,
    where logged, actual (``f_act``), with dashed saturation lines at the thruster's limits
    (``gid`` `SATURATION_GID`). Right (azimuths): the commanded (``alpha_cmd``, else ``alpha``)
    and the actual (``alpha_act``) angle [deg], NaN (not drawn) where the thrust is below
    `sim.thruster_series.NEAR_ZERO_FORCE_FRACTION` of the thruster's maximum; dotted: the servo
    range. Hatched: spans where the thruster is failed (``health``).

    Parameters
    ----------
    log : mapping
        Channels ``t`` [s], ``f`` (N, n_f) [N]; optionally ``f_act``, ``alpha``,
        ``alpha_cmd``, ``alpha_act`` [rad], ``health``.
    meta : mapping, optional
        The log's meta (default ``log.meta``); the layout and its limits as
        `sim.thruster_series.thruster_layout` finds them.

    Returns
    -------
    matplotlib.figure.Figure
        ``n_thrusters`` rows; two columns (thrust, angle) when the vessel has azimuths.
    """
    plt = pyplot()
    meta = log_meta(log, meta)
    t = np.asarray(log["t"], dtype=float)
    series = thruster_series(log, thruster_layout(meta))
    azimuths = any(s.info.kind == "azimuth" for s in series)
    ncols = 2 if azimuths else 1
    health = np.asarray(log["health"], dtype=float) if "health" in log else None
    with plt.rc_context(STYLE):
        fig, axes = plt.subplots(
            len(series), ncols, figsize=(11.5 if azimuths else 8.0, 1.3 + 1.9 * len(series)),
            sharex=True, squeeze=False, layout="constrained",
        )  # fmt: skip
        for j, s in enumerate(series):
            _force_panel(axes[j, 0], t, s)
            _shade_failures(axes[j, 0], t, health, j)
            if ncols == 1:
                continue
            if s.info.kind == "azimuth":
                _angle_panel(axes[j, 1], t, s)
                _shade_failures(axes[j, 1], t, health, j)
            else:
                axes[j, 1].set_axis_off()
                axes[j, 1].text(
                    0.5, 0.5, f"{s.info.name}: {s.info.kind} thruster, no angle",
                    transform=axes[j, 1].transAxes, ha="center", va="center", color="0.45",
                )  # fmt: skip
        for ax in axes[-1]:
            ax.set_xlabel("t [s]")
        if t.size:
            axes[0, 0].set_xlim(float(t[0]), float(t[-1]))
        _figure_legend(fig, axes, masked_note=azimuths)
        plant = "" if "f_act" in log else " (ideal plant: commanded only)"
        fig.suptitle(figure_title(meta, "thrusters" + plant))
    return fig
