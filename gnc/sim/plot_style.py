"""What every figure of the package shares: the Agg backend, the style, titles, PNG output and
the north-up convention of top views (NED: north ``x`` up, east ``y`` right, equal aspect)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from gnc.errors import ArgumentError

__all__ = ["DPI", "STYLE", "figure_title", "heading_arrows", "ned_axes", "pyplot", "save_figure"]

#: Resolution of the written PNGs [dots per inch].
DPI = 150

#: Matplotlib rc settings of every figure (``plt.rc_context(STYLE)``).
STYLE = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "legend.fontsize": 8,
    "legend.framealpha": 0.9,
    "axes.grid": True,
    "grid.alpha": 0.35,
    "grid.linewidth": 0.6,
    "lines.linewidth": 1.1,
}

CMD = "tab:blue"  # commanded / vessel
ACT = "tab:orange"  # actual (plant)
SAT = "tab:red"  # saturation limits


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def log_meta(log: Mapping[str, Any], meta: Mapping[str, Any] | None) -> Mapping[str, Any]:
    """``meta`` if given, else the log's own ``meta``."""
    if meta is not None:
        return meta
    got = getattr(log, "meta", None)
    if got is None:
        raise ArgumentError("the log carries no meta: pass meta=... (scenario, force_labels)")
    return got


def figure_title(meta: Mapping[str, Any], what: str) -> str:
    """``"<vessel>: <scenario>, observer <o>, plant <p> - <what>"`` from a log's meta."""
    scen = meta.get("scenario") or {}
    name = meta.get("vessel_display_name") or scen.get("vessel", "")
    parts = [f"{name}: {scen.get('name', 'run')}"]
    if scen.get("observer"):
        parts.append(f"observer {scen['observer']}")
    plant = scen.get("plant")
    if plant:
        kind = plant if isinstance(plant, str) else plant.get("kind", plant.get("name", "?"))
        parts.append(f"plant {kind}")
    return f"{', '.join(parts)} - {what}"


def save_figure(fig: Any, path: str | Path) -> Path:
    """Write ``fig`` as a PNG (parent folders created) and close it; return the path.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or Path
        Output file; its suffix must be ``.png``.

    Returns
    -------
    Path
    """
    p = Path(path)
    if p.suffix.lower() != ".png":
        raise ArgumentError(f"figures are written as PNG, got {p.name!r}")
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=DPI)
    pyplot().close(fig)
    return p


def ned_axes(ax: Any) -> None:
    """Label ``ax`` as a NED top view: east ``y`` [m] to the right, north ``x`` [m] up, equal
    aspect. Draw on it with ``ax.plot(y_east, x_north)``."""
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("north x [m]")
    ax.set_aspect("equal", adjustable="box")


def heading_arrows(
    ax: Any,
    north: np.ndarray,
    east: np.ndarray,
    psi: np.ndarray,
    *,
    length_m: float,
    **kwargs: Any,
) -> Any:
    """Arrows along the heading on a north-up axes (`ned_axes`).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    north, east : array_like, shape (n,)
        Arrow tails [m].
    psi : array_like, shape (n,)
        Heading [rad], from north towards east.
    length_m : float
        Arrow length in data units [m].
    **kwargs
        Passed to ``ax.quiver``.

    Returns
    -------
    matplotlib.quiver.Quiver
    """
    psi = np.asarray(psi, dtype=float)
    return ax.quiver(
        np.asarray(east, dtype=float),
        np.asarray(north, dtype=float),
        np.sin(psi),
        np.cos(psi),
        angles="xy",
        scale_units="xy",
        scale=1.0 / length_m,
        pivot="tail",
        **kwargs,
    )
