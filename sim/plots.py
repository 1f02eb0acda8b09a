"""PNG plots of a closed-loop run, drawn from its log alone.

- ``trajectory.png``: the track in the basin (x-y, basin outline, goals, headings).
- ``errors.png``: DP: position, yaw and velocity errors against time (vs reference and vs
  goal); velocity profiles: ``u``, ``v``, ``r`` against the reference ``nu_d``.
- ``thrusters.png``: allocated thruster forces and azimuth angles against time.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from gnc.angles import wrap_angle

__all__ = ["plot_run"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _trajectory(plt, log: Mapping[str, np.ndarray], meta: dict, path: Path) -> None:
    scen = meta["scenario"]
    basin = scen["basin"]
    x = np.asarray(log["x"])
    eta_d = np.asarray(log["eta_d"]) if "eta_d" in log else None
    fig, (ax, zoom) = plt.subplots(2, 1, figsize=(12, 9), gridspec_kw={"height_ratios": [1, 2]})
    bx = [basin["x_min"], basin["x_min"], basin["x_max"], basin["x_max"], basin["x_min"]]
    by = [basin["y_min"], basin["y_max"], basin["y_max"], basin["y_min"], basin["y_min"]]
    for a in (ax, zoom):
        # Basin long axis (north, x) drawn horizontally; NED: east (y) points down the page.
        a.plot(bx, by, "k-", lw=1.5, label="basin (32 m x 6.4 m)")
        if eta_d is not None:
            a.plot(
                eta_d[:, 0], eta_d[:, 1], "--", color="tab:orange", lw=1, label="reference eta_d"
            )
        a.plot(x[:, 0], x[:, 1], color="tab:blue", lw=1.2, label="vessel")
        a.set_xlabel("north x [m]")
        a.set_ylabel("east y [m]")
        a.set_aspect("equal")
        a.invert_yaxis()
    for k, g in enumerate(scen["goals"]):
        gx, gy, gpsi = g["eta"]
        zoom.add_patch(plt.Circle((gx, gy), g["pos_tol_m"], fill=False, color="tab:green", lw=0.8))
        zoom.annotate(f"{k}", (gx, gy), textcoords="offset points", xytext=(4, 4), fontsize=8)
        zoom.arrow(
            gx, gy, 0.3 * np.cos(gpsi), 0.3 * np.sin(gpsi), head_width=0.06, color="tab:green"
        )
    step = max(1, x.shape[0] // 40)
    zoom.quiver(
        x[::step, 0],
        x[::step, 1],
        np.cos(x[::step, 2]),
        np.sin(x[::step, 2]),
        angles="xy",
        scale=25,
        width=0.003,
        color="tab:blue",
    )
    pad = 0.6
    zoom.set_xlim(x[:, 0].min() - pad, x[:, 0].max() + pad)
    zoom.set_ylim(x[:, 1].max() + pad, x[:, 1].min() - pad)
    ax.set_title(f"{meta.get('vessel_display_name', scen['vessel'])}: {scen['name']} (basin)")
    zoom.set_title(
        "track, goals with position tolerance, headings" if scen["goals"] else "track, headings"
    )
    zoom.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _finish_time_axes(plt, fig, axes, path: Path) -> None:
    """Grid, legends and a time label on stacked time-series axes; save and close."""
    axes[-1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _errors(plt, log: Mapping[str, np.ndarray], path: Path) -> None:
    t = np.asarray(log["t"])
    x = np.asarray(log["x"])
    eta_d = np.asarray(log["eta_d"])
    nu_d = np.asarray(log["nu_d"])
    goal = np.asarray(log["goal"])
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    axes[0].plot(t, np.hypot(*(x[:, :2] - eta_d[:, :2]).T), label="vs reference")
    axes[0].plot(t, np.hypot(*(x[:, :2] - goal[:, :2]).T), alpha=0.6, label="vs goal")
    axes[0].set_ylabel("position error [m]")
    axes[1].plot(t, np.degrees(wrap_angle(x[:, 2] - eta_d[:, 2])), label="vs reference")
    axes[1].plot(t, np.degrees(wrap_angle(x[:, 2] - goal[:, 2])), alpha=0.6, label="vs goal")
    axes[1].set_ylabel("yaw error [deg]")
    axes[2].plot(t, np.hypot(*(x[:, 3:5] - nu_d[:, :2]).T), label="vs reference")
    axes[2].set_ylabel("velocity error [m/s]")
    _finish_time_axes(plt, fig, axes, path)


def _velocity_errors(plt, log: Mapping[str, np.ndarray], path: Path) -> None:
    t = np.asarray(log["t"])
    x = np.asarray(log["x"])
    nu_d = np.asarray(log["nu_d"])
    fig, axes = plt.subplots(3, 1, figsize=(10, 7), sharex=True)
    for i, (label, k) in enumerate(
        (("u [m/s]", 1.0), ("v [m/s]", 1.0), ("r [deg/s]", 180 / np.pi))
    ):
        axes[i].plot(t, k * x[:, 3 + i], label="vessel")
        axes[i].plot(t, k * nu_d[:, i], "--", label="reference nu_d")
        axes[i].set_ylabel(label)
    _finish_time_axes(plt, fig, axes, path)


def _thrusters(plt, log: Mapping[str, np.ndarray], meta: dict, path: Path) -> None:
    t = np.asarray(log["t"])
    f = np.asarray(log["f"])
    labels = meta.get("force_labels") or [f"f{i}" for i in range(f.shape[1])]
    has_angles = "alpha" in log and np.asarray(log["alpha"]).size > 0
    fig, axes = plt.subplots(2 if has_angles else 1, 1, figsize=(10, 6), sharex=True, squeeze=False)
    for i in range(f.shape[1]):
        axes[0, 0].plot(t, f[:, i], label=labels[i])
    axes[0, 0].set_ylabel("force [N]")
    axes[0, 0].legend(fontsize=8, ncol=3)
    axes[0, 0].grid(True)
    if has_angles:
        alpha = np.asarray(log["alpha"])
        names = meta.get("azimuth_names") or [f"azimuth {i}" for i in range(alpha.shape[1])]
        for i in range(alpha.shape[1]):
            axes[1, 0].plot(t, np.degrees(alpha[:, i]), label=names[i])
        axes[1, 0].set_ylabel("azimuth angle [deg]")
        axes[1, 0].legend(fontsize=8)
        axes[1, 0].grid(True)
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_run(log: Mapping[str, np.ndarray], meta: dict, directory: str | Path) -> list[Path]:
    """Write the three PNGs of a run into ``directory``; return their paths."""
    plt = _pyplot()
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = [d / "trajectory.png", d / "errors.png", d / "thrusters.png"]
    _trajectory(plt, log, meta, paths[0])
    (_velocity_errors if meta["scenario"].get("segments") else _errors)(plt, log, paths[1])
    _thrusters(plt, log, meta, paths[2])
    return paths
