"""``gnc simulate``: open-loop simulation under a constant load, written to CSV (and a plot)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from gnc.cli._args import (
    add_budget_argument,
    atomic_write,
    check_budget,
    out_path,
    positive_float,
)
from gnc.errors import ArgumentError
from gnc.models import fleet

__all__ = ["current_ned", "parse_floats", "register", "write_csv"]


def parse_floats(name: str, text: str, n: int | tuple[int, ...]) -> np.ndarray:
    """Parse ``"1,0.5,0.2"`` into finite floats, checking the count (``n`` one or several)."""
    try:
        values = np.array([float(v) for v in text.split(",")], dtype=float)
    except ValueError as exc:
        raise ArgumentError(f"{name} must be comma-separated numbers, got {text!r}") from exc
    if not np.all(np.isfinite(values)):
        raise ArgumentError(f"{name} must be finite numbers, got {text!r}")
    allowed = (n,) if isinstance(n, int) else n
    if values.size not in allowed:
        raise ArgumentError(
            f"{name} needs {' or '.join(map(str, allowed))} values, got {values.size} in {text!r}"
        )
    return values


def current_ned(speed: float, direction_deg: float, dof: int) -> np.ndarray:
    """NED current velocity [m/s] from a speed and the direction it flows to [deg from north]."""
    beta = np.radians(direction_deg)
    v = np.array([speed * np.cos(beta), speed * np.sin(beta)])
    return v if dof == 3 else np.append(v, 0.0)


def write_csv(path: Path, t: np.ndarray, x: np.ndarray, names: tuple[str, ...]) -> None:
    """Write ``t`` and the states with a header (SI units, radians), atomically."""
    atomic_write(
        path,
        lambda fh: np.savetxt(
            fh, np.column_stack([t, x]), delimiter=",", header=",".join(("t", *names)), comments=""
        ),
        what="CSV file",
    )


def plot_trajectory(path: Path, t: np.ndarray, x: np.ndarray, dof: int, title: str) -> None:
    """Plot the x-y track (north up, east right) and the velocities; write a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = dof
    ipsi = 2 if dof == 3 else 5
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.5))
    from gnc.sim.plot_style import heading_arrows, ned_axes  # the package's north-up convention

    ax1.plot(x[:, 1], x[:, 0], label="track")
    step = max(1, len(t) // 12)
    span = max(float(np.ptp(x[:, 0])), float(np.ptp(x[:, 1])), 0.5)
    heading_arrows(
        ax1, x[::step, 0], x[::step, 1], x[::step, ipsi], length_m=0.08 * span, width=0.004,
        label="heading",
    )  # fmt: skip
    ned_axes(ax1)
    ax1.set_aspect("equal", adjustable="datalim")
    ax1.legend()
    ax1.set_title(title)
    labels = (
        ("u [m/s]", "v [m/s]", "r [rad/s]")
        if dof == 3
        else ("u [m/s]", "v [m/s]", "w [m/s]", "p [rad/s]", "q [rad/s]", "r [rad/s]")
    )
    for i, lab in enumerate(labels):
        ax2.plot(t, x[:, n + i], label=lab)
    ax2.set_xlabel("t [s]")
    ax2.legend()
    ax2.grid(True)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``simulate`` sub-command."""
    p = sub.add_parser("simulate", help="open-loop simulation with a constant load")
    p.add_argument("--vessel", default="voyager")
    p.add_argument("--dof", type=int, choices=(3, 6), default=6)
    p.add_argument("--tau", required=True, help="X,Y,Z,K,M,N (6 DOF) or X,Y,N (3 DOF) [N, N m]")
    p.add_argument("--duration", type=positive_float, required=True, help="[s]")
    p.add_argument("--dt", type=positive_float, default=0.01, help="[s]")
    p.add_argument(
        "--current",
        help="SPEED,DIRECTION_DEG: current speed [m/s] flowing towards DIRECTION (deg from north)",
    )
    p.add_argument("--x0", help="initial state, comma-separated (eta then nu)")
    p.add_argument("--out", required=True, type=out_path, help="CSV file")
    p.add_argument("--plot", type=out_path, help="PNG file")
    add_budget_argument(p)
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from gnc.models import VesselModel, simulate  # CasADi (design extra): imported on use

    params = fleet.load(args.vessel)
    model = VesselModel(params, dof=args.dof)
    tau = parse_floats("--tau", args.tau, model.ntau)
    nu_c = None
    if args.current:
        speed, direction = parse_floats("--current", args.current, 2)
        nu_c = current_ned(speed, direction, args.dof)
    x0 = parse_floats("--x0", args.x0, model.nx) if args.x0 else None
    n = math.floor(args.duration / args.dt) + 2
    # the trajectory, its CSV copy and the integrator's per-step arrays: ~4 copies of (n, nx+1)
    check_budget(
        args, f"simulate: {n:.4g} samples of {model.nx} states", 4.0 * 8.0 * n * (model.nx + 1)
    )
    traj = simulate(model, tau=tau, duration=args.duration, dt=args.dt, x0=x0, nu_c=nu_c)
    write_csv(args.out, traj.t, traj.x, traj.state_names)
    print(f"wrote {args.out} ({len(traj.t)} samples, {model.nx} states)")
    if args.plot:
        plot_trajectory(
            args.plot, traj.t, traj.x, args.dof, f"{params.display_name}: tau = {tau.tolist()}"
        )
        print(f"wrote {args.plot}")
    return 0
