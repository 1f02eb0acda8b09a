"""Azimuth servo travel and jumps per tick of the allocators on the Voyager 4-corner demand.

Records the ``tau_cmd`` series of one closed-loop 4-corner run (the current bundle), then
replays it open loop through the dynamic allocator (the bundle's options) and the QP
allocator, each with the azimuths' slew limit removed and set to ``--slew`` [rad/s]. Prints
per azimuth the travel [deg] of the commanded angle (the allocator's ``alpha`` output; the
angle a `CommandMapper` derives from the force in brackets; with a servo range that angle
ignores the reversal), the count of jumps > 10 deg per
tick (both azimuths), the largest jump [deg] and the RMS generalised-force error.

Run: ``.venv/bin/python benchmarks/servo_travel.py [--slew 2.0] [--servo-range 90]
[--demand out/demand.npz]``
(not a ``bench_*`` file: ``make bench`` does not run it).
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from gnc.allocation import DynamicAllocator, DynamicConfig, QpAllocator, QpConfig, layout_meta
from gnc.allocation.outputs import azimuth_angle_series
from gnc.models import fleet


def _demand(path: Path | None) -> np.ndarray:
    if path is not None and path.exists():
        return np.load(path)["tau_cmd"]
    from gnc.bundles import vessel_bundle
    from gnc.codegen import build
    from gnc.rt import runtime
    from gnc.sim.loop import run
    from gnc.sim.scenario import four_corner

    rt = runtime.load(build(vessel_bundle(fleet.load("voyager"))).path)
    tau = np.asarray(run(four_corner("voyager"), rt).log["tau_cmd"])
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, tau_cmd=tau)
    return tau


def _stats(a: np.ndarray) -> tuple[list[float], int, float]:
    da = np.abs(np.angle(np.exp(1j * np.diff(np.vstack([np.zeros(a.shape[1]), a]), axis=0))))
    travel = np.degrees(da.sum(axis=0)).round(0).tolist()
    return travel, int((da > np.radians(10.0)).sum()), float(np.degrees(da.max()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slew", type=float, default=2.0, help="slew rate [rad/s]; 0: none")
    ap.add_argument("--demand", type=Path, default=None, help="cache of the tau_cmd series")
    ap.add_argument(
        "--servo-range",
        type=float,
        default=None,
        help="servo range +-R [deg] with thrust reversal (default: continuous rotation)",
    )
    args = ap.parse_args()
    tau = _demand(args.demand)
    base = fleet.load("voyager")
    slew = args.slew if args.slew > 0 else None
    r = None if args.servo_range is None else float(np.radians(args.servo_range))
    rng = None if r is None else (-r, r)
    th = tuple(
        dataclasses.replace(
            t,
            slew_rate_rad_s=slew,
            actuator=dataclasses.replace(t.actuator, servo_range_rad=rng),
        )
        if t.kind == "azimuth"
        else t
        for t in base.thrusters
    )
    p = dataclasses.replace(base, thrusters=th)
    B = np.asarray(layout_meta(p)["B"])
    dyn = DynamicAllocator(p, DynamicConfig(dt=0.02, default_rate_limit_N_s=2.0, zeta=0.05))
    print(f"{len(tau)} ticks of 0.02 s, slew {slew} rad/s, servo range {rng}")
    for name, alloc in (("dynamic", dyn), ("qp", QpAllocator(p, QpConfig(dt=0.02)))):
        F, A = [], []
        for t in tau:
            out = alloc(t)
            F.append(out["f"])
            A.append(out["alpha"])
        F, A = np.array(F), np.array(A)
        travel, jumps, worst = _stats(A)
        m_travel, m_jumps, m_worst = _stats(azimuth_angle_series(F, layout_meta(p)))
        rms = np.sqrt(np.mean((F @ B.T - tau) ** 2, axis=0)).round(4).tolist()
        print(
            f"{name:8s} travel {travel} deg ({m_travel}), jumps > 10 deg {jumps} ({m_jumps}), "
            f"max jump {worst:.2f} deg ({m_worst:.2f}), tau error RMS {rms}"
        )


if __name__ == "__main__":
    main()
