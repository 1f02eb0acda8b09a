"""Real-time factor of the closed loop with the MPC (plant 100 Hz, control and MPC 50 Hz).

The 4-corner DP test on C/S Voyager (EKF, noisy motion capture) in mode ``mpc`` on the
compiled MPC bundle (`gnc.bundles.vessel_bundle` with ``mpc``, variants ``tau`` and
``thruster``, the default `gnc.mpc.MpcConfig` with each variant's default weights,
`gnc.mpc.config.VARIANT_WEIGHTS`: RTI, N = 20), beside the same test on the PID
bundle, measured in this one run on one core; ideal and basin plants. A run includes its set-up,
the log and the metrics. The MPC bundles are built (or found in the cache) first; the build
time is printed, not counted.

Measured on a quiet machine (2026-12-17 13:06 UTC, load 0.8; wall clock, CPU time within
0.1 %): PID 1241x ideal / 975x basin; MPC tau 113.6x / 109.8x (100x: met); MPC thruster
47.3x / 49.1x (the previous session: tau 45.9x / 42.7x, thruster 22.3x / 23.1x). Under load
(12:21, load 1.6-2.0) the same code gave tau 70.9x and thruster 32.6x: compare figures of one
run only. Thruster's 100x leaves 200 us per period for an RTI step of ~0.45 ms (``bench_mpc``;
6.9 interior-point iterations on average): about half of it must go. Against the former
interior-point warm start in one run (CPU time, load 4.6): tau 76.2x -> 99.0x ideal, 80.9x ->
89.4x basin (old weights and warm start -> new); thruster 28.4x -> 35.6x, 25.6x -> 31.4x.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_mpc_closed_loop.py``.
"""

from __future__ import annotations

import dataclasses
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from targets import target

from gnc.mpc import MpcConfig
from gnc.rt import runtime
from gnc.sim.loop import run
from gnc.sim.presets import apply_preset
from gnc.sim.scenario import four_corner
from gnc.sim.verify import build_vessel_library


def real_time_factor(scenario, rt, repeat: int = 2) -> tuple[float, float, float, bool]:
    """Best real-time factor over ``repeat`` runs (wall clock, and CPU time of this process:
    blind to waiting for a core on a shared machine), the simulated duration [s], passed."""
    best, best_cpu, sim_s, passed = 0.0, 0.0, 0.0, False
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        res = run(scenario, rt)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        sim_s, passed = float(res.log["t"][-1]), res.passed
        best, best_cpu = max(best, sim_s / wall), max(best_cpu, sim_s / cpu)
    return best, best_cpu, sim_s, passed


def main() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    full = four_corner("voyager")
    basin = apply_preset(full, "basin")
    b = full.basin
    cfg = MpcConfig(dt=full.control_dt, walls=(b.x_min, b.x_max, b.y_min, b.y_max))
    t0 = time.perf_counter()
    pid = runtime.load(build_vessel_library("voyager", plant_dt=0.01, control_dt=0.02))
    libs = {
        v: runtime.load(
            build_vessel_library(
                "voyager", plant_dt=0.01, control_dt=0.02, mpc=dataclasses.replace(cfg, variant=v)
            )
        )
        for v in ("tau", "thruster")
    }
    print(f"bundles built or found in the cache in {time.perf_counter() - t0:.1f} s")
    print("closed loop, C/S Voyager 4-corner DP test, plant 100 Hz, control 50 Hz, one core")
    rows = [("PID + dynamic allocation", pid)] + [(f"MPC {v}", rt) for v, rt in libs.items()]
    rtf = {}
    for label, rt in rows:
        for plant, sc in (("ideal", full), ("basin", basin)):
            f, f_cpu, sim_s, ok = real_time_factor(sc, rt)
            rtf[label, plant] = f
            print(f"  {label:26s} {plant:5s}: {f:8.1f}x real time, {f_cpu:8.1f}x in CPU time "
                  f"({sim_s:.1f} s simulated, {'PASS' if ok else 'FAIL'})")  # fmt: skip
    ratio = rtf[rows[0][0], "ideal"] / rtf["MPC tau", "ideal"]
    print(f"  ratio PID / MPC tau (ideal): {ratio:.1f}x")
    for v in libs:
        target(f"closed loop 4-corner, MPC {v}, real-time factor", rtf[f"MPC {v}", "ideal"],
               ">=", 100.0, "x")  # fmt: skip
        target(f"closed loop 4-corner basin, MPC {v}, real-time factor",
               rtf[f"MPC {v}", "basin"], ">=", 100.0, "x")  # fmt: skip


if __name__ == "__main__":
    main()
