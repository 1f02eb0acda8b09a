"""Whole runs in one compiled call (`gnc.sim.batch`) against the per-period Python harness.

The 4-corner DP test on C/S Voyager (ideal 6 DOF plant, EKF, noisy motion capture; plant
100 Hz, control 50 Hz), measured in this one run on one core:

- the Python harness (`gnc.sim.loop.run`, one compiled period call per control period);
- one whole run (`run_whole`: inputs drawn, one compiled call, log and metrics), and the
  compiled call alone;
- a batch of runs (seeds 0..B-1) in one ``map`` call: vessel-steps per second, a
  vessel-step counted as one control period actually simulated (the control tick and its
  two plant steps; the idle tail after the last leg is not counted), and plant steps per
  second beside it;
- the same batch with CasADi's "thread" map on every core of the machine, per core.

Also printed: the generated C size and the gcc time of the whole-run library, CPU-time
figures beside the wall-clock ones (the machine may be shared), and the peak memory.

What bounds the targets: the whole run leaves no Python in the loop, so what is left is the
compiled period itself (C/S Voyager, EKF: ~18 us of CPU a period; of its ~35,000 scalar
operations, counted with both branches of each switch, ~28,000 are the dynamic allocator's);
5,000x real time needs <= 4 us a period, 2 M vessel-steps/s 0.5 us.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_whole_run.py``.
"""

from __future__ import annotations

import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from targets import target

from gnc.rt import runtime
from gnc.sim.batch import prepare, run_whole, run_whole_batch, whole_run_library
from gnc.sim.loop import run
from gnc.sim.scenario import four_corner
from gnc.sim.verify import build_vessel_library

BATCH = 8


#: CPU seconds (this process) of the best repetition of each timed call, by label.
CPU: dict[str, float] = {}


def _best(fn, repeat: int = 3, label: str = "") -> tuple[float, object]:
    """Best wall-clock seconds of ``repeat`` calls and the last result; the CPU seconds of
    the best call go to ``CPU[label]`` (the machine is shared: CPU time shows the work)."""
    best, out = float("inf"), None
    for _ in range(repeat):
        c0, t0 = time.process_time(), time.perf_counter()
        out = fn()
        wall = time.perf_counter() - t0
        if wall < best:
            best, CPU[label] = wall, time.process_time() - c0
    return best, out


def _c_size_and_gcc(lib) -> tuple[int, float]:
    """Generated C size [bytes] and the seconds gcc takes on it (compiled again, aside)."""
    import subprocess
    import tempfile

    m = lib.rt.manifest_json
    src = lib.rt.directory / m["source"]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        cmd = ["gcc", *m["flags"], "-o", os.path.join(tmp, "x.so"), str(src), "-lm"]
        subprocess.run(cmd, check=True)
        return src.stat().st_size, time.perf_counter() - t0


def main() -> None:
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else [0]
    sc = four_corner("voyager")
    rt = runtime.load(build_vessel_library("voyager", plant_dt=0.01, control_dt=0.02))
    t0 = time.perf_counter()
    lib = whole_run_library(sc, batch=BATCH)
    t_lib = time.perf_counter() - t0
    lib_t = whole_run_library(sc, batch=BATCH, parallel="thread")
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {cores[0]})
    k = sc.steps_per_control

    wall_h, ref = _best(lambda: run(sc, rt), label="harness")
    sim_s = float(ref.log["t"][-1])
    wall_w, (res,) = _best(lambda: run_whole(sc, batch=BATCH), label="whole")
    assert np.array_equal(res.log["x"], ref.log["x"]), "whole run differs from the harness"
    p = prepare(sc, lib)
    single = lib.rt[lib.record["function"]]
    wall_c, _ = _best(lambda: single(X0=p.X0, series=p.series), label="call")

    scenarios = [sc.with_(seed=s) for s in range(BATCH)]
    wall_b, batch = _best(lambda: run_whole_batch(scenarios, batch=BATCH), 2, "batch")
    periods = sum(len(r.log["t"]) for r in batch)
    pp = [prepare(s, lib) for s in scenarios]
    X0 = np.stack([q.X0 for q in pp], axis=1)
    series = np.concatenate([q.series for q in pp], axis=1)
    mapped = lib.rt[lib.record["batch_function"]]
    wall_m, _ = _best(lambda: mapped(X0=X0, series=series), 2, "map")

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, set(cores))
    mapped_t = lib_t.rt[lib_t.record["batch_function"]]
    ref_out = np.array(mapped(X0=X0, series=series)["out"])
    wall_t, out_t = _best(lambda: mapped_t(X0=X0, series=series), repeat=2)
    assert np.array_equal(np.array(out_t["out"]), ref_out), "thread map differs from serial"

    c_size, t_gcc = _c_size_and_gcc(lib)
    rtf_h, rtf_w, rtf_c = sim_s / wall_h, sim_s / wall_w, sim_s / wall_c
    steps_b = periods / wall_b
    steps_m = periods / wall_m
    steps_t = periods / wall_t / len(cores)
    print(
        "whole runs, C/S Voyager 4-corner DP test (ideal plant, EKF), plant 100 Hz, control 50 Hz"
    )
    print(f"  run length            : {len(ref.log['t'])} periods ({sim_s:.1f} s simulated), "
          f"library {lib.n_ticks} periods")  # fmt: skip
    print(f"  Python harness        : {rtf_h:9.1f}x real time (one core, best of 3)")
    print(f"  whole run, end to end : {rtf_w:9.1f}x real time ({rtf_w / rtf_h:.1f}x the harness)")
    us = wall_c * 1e6 / len(ref.log["t"])
    print(f"  whole run, call only  : {rtf_c:9.1f}x real time ({us:.1f} us/period)")
    print(f"  batch of {BATCH}, end to end: {steps_b / 1e3:9.1f} k vessel-steps/s "
          f"({steps_b * k / 1e3:.1f} k plant steps/s), one core")  # fmt: skip
    print(f"  batch of {BATCH}, call only : {steps_m / 1e3:9.1f} k vessel-steps/s, one core")
    print(f"  thread map, {len(cores)} cores : {steps_t / 1e3:9.1f} k vessel-steps/s per core")
    print(f"  harness               : {len(ref.log['t']) / wall_h / 1e3:9.1f} k vessel-steps/s")
    print(f"  generated C           : {c_size / 1e6:.2f} MB, gcc {t_gcc:.1f} s "
          f"(library found or built in {t_lib:.1f} s)")  # fmt: skip
    print("  CPU seconds of the same calls (this process; the machine is shared):")
    cpu = {k: v for k, v in CPU.items() if k}
    print(f"    harness {sim_s / cpu['harness']:.1f}x, whole run {sim_s / cpu['whole']:.1f}x, "
          f"call only {sim_s / cpu['call']:.1f}x real time; batch "
          f"{periods / cpu['batch'] / 1e3:.1f} k, map call {periods / cpu['map'] / 1e3:.1f} k "
          "vessel-steps/s")  # fmt: skip
    import resource

    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    mb = series.nbytes / 1e6
    print(f"  peak memory           : {rss:.0f} MB (batch of {BATCH}: inputs {mb:.0f} MB)")
    target("whole 4-corner run, real-time factor (end to end, one core)", rtf_w, ">=", 5000.0, "x")
    target("batched whole runs, vessel-steps per second per core", steps_b, ">=", 2e6)


if __name__ == "__main__":
    main()
