"""Real-time factor of the whole closed loop (plant 100 Hz, control 50 Hz) on one core.

The 4-corner DP test on C/S Voyager (EKF, noisy motion capture), run through the compiled
runtime and through the CasADi Functions of the same bundle; prints both real-time factors
(simulated seconds per wall-clock second) and their ratio, measured in this one run, and the
real-time factor of the PI-RFF velocity-profile test through the runtime. A run includes its
set-up (noise and disturbance draws), the log and the metrics.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_closed_loop.py``.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from targets import target

from gnc.bundles import vessel_bundle
from gnc.codegen import build, casadi_runtime
from gnc.models import fleet
from gnc.rt import runtime
from gnc.sim import loop as sim_loop
from gnc.sim.presets import apply_preset
from gnc.sim.scenario import four_corner, velocity_profile


def real_time_factor(
    scenario, rt, repeat: int = 3, clock=time.perf_counter
) -> tuple[float, float]:
    """Best real-time factor over ``repeat`` runs, and the simulated duration [s].

    ``clock``: wall clock (default) or ``time.process_time`` (CPU time of this process, the
    figure that other processes on a shared machine do not inflate).
    """
    best = 0.0
    sim_s = 0.0
    for _ in range(repeat):
        t0 = clock()
        res = sim_loop.run(scenario, rt)
        wall = clock() - t0
        sim_s = float(res.log["t"][-1])
        best = max(best, sim_s / wall)
    return best, sim_s


def main() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    bundle = vessel_bundle(fleet.load("voyager"))
    rt = runtime.load(build(bundle).path)
    crt = casadi_runtime(bundle)
    full = four_corner("voyager")
    short = four_corner("voyager", max_duration_s=20.0)
    rtf_c, sim_c = real_time_factor(full, rt)
    cpu_c, _ = real_time_factor(full, rt, clock=time.process_time)
    rtf_s, sim_s = real_time_factor(short, crt, repeat=1)
    rtf_v, sim_v = real_time_factor(velocity_profile("voyager"), rt)
    rtf_b, sim_b = real_time_factor(apply_preset(full, "basin"), rt)
    cpu_b, _ = real_time_factor(apply_preset(full, "basin"), rt, clock=time.process_time)
    print("closed loop, C/S Voyager 4-corner DP test, plant 100 Hz, control 50 Hz, one core")
    print(f"  compiled runtime : {rtf_c:9.1f}x real time ({sim_c:.1f} s simulated, best of 3)")
    print(f"  CasADi Functions : {rtf_s:9.1f}x real time ({sim_s:.1f} s simulated)")
    print(f"  compiled, CPU    : {cpu_c:9.1f}x simulated s per CPU s of this process")
    print(f"  ratio            : {rtf_c / rtf_s:9.1f}x")
    print(f"  velocity profile : {rtf_v:9.1f}x real time ({sim_v:.1f} s simulated, runtime)")
    print(f"  basin plant      : {rtf_b:9.1f}x real time ({sim_b:.1f} s simulated, runtime)")
    print(f"  basin plant, CPU : {cpu_b:9.1f}x simulated s per CPU s of this process")
    target("closed loop 4-corner, runtime, real-time factor", rtf_c, ">=", 1000.0, "x")
    target("closed loop 4-corner, basin plant, real-time factor", rtf_b, ">=", 1000.0, "x")


if __name__ == "__main__":
    main()
