"""Cost of one compiled control period, by part (issue 15, whole runs): operations and time.

For each vessel (default C/S Voyager; ``--vessel NAME`` or ``--all``), on the 4-corner DP
test (ideal 6 DOF plant, EKF; plant 100 Hz, control 50 Hz):

- the whole period (control tick + its two plant steps + the whole run's glue): the CPU time
  of one whole-run call (`gnc.sim.batch`) divided by the periods actually simulated;
- the dynamic allocator (`gnc.allocation.dynamic`) on the demands of the harness's run,
  closed loop on its own state (the same calls as in the tick): the CPU time per call of a
  compiled serial ``map`` over those calls, and its operations: the SX instruction count of
  each sub-Function (``Function.n_instructions``) and how often each one runs (the Newton
  iterations, the line-search trials), so the operations actually executed per call;
- one plant step (``<vessel>_rk4_step``), timed the same way;
- the rest of the period (controllers, observer, glue) as the difference. The parts are
  timed aside (a map over distinct inputs, its own memory traffic), the period inside the
  whole run: on a loaded machine the parts can add up to more than the period (a negative
  rest), so read the parts' times as upper bounds and the instruction counts as the
  load-independent figure.

The allocator and plant maps are compiled with the bundle's flags (``-O3``), aside, in a
temporary directory. Times are CPU seconds of this process (the machine may be shared), the
best of several repetitions.

Measured on C/S Voyager (a 2-core machine shared with other jobs). Machine level first
(callgrind x86 instruction counts of the allocator map on the run's inputs, a C driver, load
independent): 30,041 x86 instructions a call at 092a5de, of which the Newton steps 43 %, libm
trigonometry 15 % (atan2 7 %, sin/cos 7 %: `gnc.symbolic.ssa`'s ``atan2(sin a, cos a)`` in
the servo and cone helpers, and sin/cos that ``-fmath-errno`` kept from merging), and 17 % in
PLT calls to the generated code's own exported helpers (casadi_copy, casadi_sq, casadi_fmax,
...: interposable in a shared library, so never inlined) and the libm fmin/fmax behind them.
Three cuts, each value-preserving or round-off only: the bundles' flags
``-fno-semantic-interposition -fno-math-errno`` (`gnc.codegen.builder`; bit-identical outputs:
30,041 -> 23,393), angle wrapping by whole turns instead of ``atan2(sin, cos)``
(`gnc.symbolic.wrap_turns`) and the Newton start at the projected unconstrained
optimum ``Proj_C(H^-1 g)`` instead of the last multiplier's dual point (Newton steps a call
3.18 -> 2.80; calls at the cap of four 3,211 -> 2,331 of 6,646): 20,332 x86 instructions,
CPU 7.37 -> 3.91 us a call (best of three in one run, load ~5). SX instructions executed
per call 7,441 -> 6,903 (Newton step 1,571 -> 1,559: on 5 forces the dense solve is cheaper
than the Woodbury one, 437 vs 450 instructions; on the Drillship's 12 the structured solve
takes 1,131 instead of 4,394). In this benchmark's run (load ~4-6, so the timed parts are
inflated and the rest comes out negative): whole period 10.2 us (21.2 us at load ~1
before), allocator 7.9 us (13.3). A plant step: 1,253 SX, 3,760 x86 instructions (37 % libm
sincos and tan: the rotation J(eta) in each RK4 stage), 0.6 us in the C driver, the flags
change nothing there. What remains: ~35 % of the calls still run four Newton steps, most
of them a 2- or 3-cycle between two pieces of an azimuth's set (a cone ray and a rate-box
edge; the optimum at their corner, no globalisation), and the box-disc-cone projection (8
corner candidates, if-else chains on the 2x2 Jacobians) is ~70 % of a step.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_period_cost.py``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import casadi as ca
import numpy as np
from targets import target

from gnc.allocation.config import DynamicConfig
from gnc.allocation.dynamic import STOP_TOL
from gnc.codegen.builder import toolchain
from gnc.models import fleet
from gnc.rt import runtime
from gnc.sim.batch import prepare, whole_run_library
from gnc.sim.loop import run
from gnc.sim.scenario import four_corner
from gnc.sim.verify import build_vessel_library, fleet_vessel_bundle

#: the allocator's sub-Functions (`gnc.allocation.dynamic.dynamic_function`)
PARTS = ("dyn_pinv", "dyn_pre", "dyn_geometry", "dyn_start", "dyn_newton", "dyn_post")


def _cpu_best(fn, repeat: int) -> float:
    """Best CPU seconds (this process) of ``repeat`` calls of ``fn``."""
    best = float("inf")
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        best = min(best, time.process_time() - c0)
    return best


def _compiled_map(f: ca.Function, n: int, tmp: Path) -> ca.Function:
    """``f.map(n)`` (serial) generated to C, compiled with the bundles' native flags and loaded."""
    mapped = f.map(n, "serial")
    name = f"{f.name()}_map{n}"
    ins = mapped.mx_in()
    g = ca.Function(name, ins, mapped.call(ins))
    c = tmp / f"{name}.c"
    gen = ca.CodeGenerator(c.name, {"with_header": False})
    gen.add(g)
    gen.generate(str(tmp) + os.sep)
    so = tmp / f"{name}.so"
    tc = toolchain("native")
    subprocess.run([tc.cc, *tc.flags, "-o", str(so), str(c), "-lm"], check=True)
    return ca.external(name, str(so))


def _per_call(f: ca.Function, cols: list[np.ndarray], tmp: Path, repeat: int) -> float:
    """CPU seconds per call of ``f`` compiled, on the columns ``cols``: the difference of a
    map over all columns and one over the first half, per column (the fixed cost of a call,
    converting the inputs, cancels)."""
    n = cols[0].shape[1]
    half = n // 2
    full = _compiled_map(f, n, tmp)
    part = _compiled_map(f, half, tmp)
    cols_h = [c[:, :half] for c in cols]
    t_full = _cpu_best(lambda: full(*cols), repeat)
    t_half = _cpu_best(lambda: part(*cols_h), repeat)
    return (t_full - t_half) / (n - half)


def _allocator_inputs(rt, alloc: ca.Function, tau: np.ndarray) -> list[np.ndarray]:
    """The allocator's inputs of the tick over the demands ``tau`` (n, 3), closed loop on its
    state (zero tau_dot, internal derivative, all thrusters healthy): columns of each port."""
    f = rt[alloc.name()]
    ns, n_thr = alloc.size1_in(0), alloc.size1_in(4)
    state = np.zeros(ns)
    states = np.zeros((ns, len(tau)))
    for k, t in enumerate(tau):
        states[:, k] = state
        out = f(state=state, tau_cmd=t, tau_dot=np.zeros(3), use_tau_dot=0.0, mask=np.ones(n_thr))
        state = np.asarray(out["state_next"], dtype=float).ravel()
    n = len(tau)
    return [states, tau.T.copy(), np.zeros((3, n)), np.zeros((1, n)), np.ones((n_thr, n))]


def _executed(alloc: ca.Function, cols: list[np.ndarray]) -> tuple[dict, dict, dict]:
    """Instruction count of each sub-Function, how many times each one runs per call (the
    MX driver's short-circuit switches replayed on the sub-Functions) and the histogram of
    the Newton steps run per call."""
    sub = {p: alloc.find_function(p) for p in PARTS}
    ops = {p: int(f.n_instructions()) for p, f in sub.items()}
    runs = dict.fromkeys(PARTS, 0)
    hist: dict[int, int] = {}
    n = cols[0].shape[1]
    for k in range(n):
        ins = [c[:, k] for c in cols]
        runs["dyn_pinv"] += int(not np.all(ins[4] == 1.0))  # else its all-healthy values
        pinv = sub["dyn_pinv"](ins[4])
        vn, mm, _z, _e, _xd, xi, tt, *_rest = sub["dyn_pre"](*ins, *pinv)
        cone = _rest[2:]
        ctx = [vn, xi, mm, tt, sub["dyn_geometry"](xi, *cone), *cone]
        v, _obj = sub["dyn_start"](*ctx)
        for p in ("dyn_pre", "dyn_geometry", "dyn_start", "dyn_post"):
            runs[p] += 1
        steps = 0
        for _ in range(DynamicConfig().newton_iterations):
            steps += 1
            v, _vp, _ob, res = sub["dyn_newton"](v, *ctx)
            if float(res) <= STOP_TOL * (1.0 + float(np.max(np.abs(np.asarray(v))))):
                break
        runs["dyn_newton"] += steps
        hist[steps] = hist.get(steps, 0) + 1
    return ops, {p: r / n for p, r in runs.items()}, dict(sorted(hist.items()))


def vessel_cost(vessel: str, repeat: int = 5) -> dict[str, float]:
    """Per-period figures of one vessel (see the module docstring); times in ns."""
    sc = four_corner(vessel)
    rt = runtime.load(build_vessel_library(vessel, plant_dt=0.01, control_dt=0.02))
    ref = run(sc, rt)
    periods = len(ref.log["t"])
    lib = whole_run_library(sc, batch=1)
    p = prepare(sc, lib)
    whole = lib.rt[lib.record["function"]]
    t_period = _cpu_best(lambda: whole(X0=p.X0, series=p.series), repeat) / periods

    bundle = fleet_vessel_bundle(vessel, 0.01, 0.02, None)
    alloc = bundle[f"{vessel}_3dof_alloc_dynamic"]
    cols = _allocator_inputs(rt, alloc, np.asarray(ref.log["tau_cmd"], dtype=float))
    ops, runs, hist = _executed(alloc, cols)
    plant = bundle[f"{vessel}_rk4_step"]
    x = np.zeros((plant.size1_in(0), periods))
    x[[0, 1, 5, 6, 7, 11]] = np.asarray(ref.log["x"], dtype=float).T
    tau6 = np.zeros((plant.size1_in(1), periods))
    tau6[[0, 1, 5]] = np.asarray(ref.log["tau_ach"], dtype=float).T
    p_cols = [x, tau6, np.zeros((plant.size1_in(2), periods))]
    with tempfile.TemporaryDirectory() as tmp:
        t_alloc = _per_call(alloc, cols, Path(tmp), repeat)
        t_plant = _per_call(plant, p_cols, Path(tmp), repeat)
    executed = sum(ops[k] * runs[k] for k in PARTS)
    return {
        "periods": periods,
        "period_ns": t_period * 1e9,
        "alloc_ns": t_alloc * 1e9,
        "plant_ns": t_plant * 1e9,
        "rest_ns": (t_period - t_alloc - 2 * t_plant) * 1e9,
        "alloc_ops": executed,
        "plant_ops": float(plant.n_instructions()),
        **{f"ops_{k}": float(v) for k, v in ops.items()},
        **{f"runs_{k}": float(v) for k, v in runs.items()},
        "newton_histogram": hist,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vessel", default="voyager")
    ap.add_argument("--all", action="store_true", help="every fleet vessel")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    vessels = fleet.names() if args.all else [args.vessel]
    print("compiled period cost, 4-corner DP test (ideal 6 DOF plant, EKF), one core, CPU time")
    for v in vessels:
        r = vessel_cost(v)
        print(f"  {v} ({r['periods']:.0f} periods):")
        print(f"    whole period        : {r['period_ns']:9.0f} ns")
        print(f"    dynamic allocator   : {r['alloc_ns']:9.0f} ns  "
              f"({r['alloc_ops']:.0f} SX instructions executed per call)")  # fmt: skip
        print(f"    plant step (x2)     : {r['plant_ns']:9.0f} ns  "
              f"({r['plant_ops']:.0f} SX instructions)")  # fmt: skip
        print(f"    rest (tick, glue)   : {r['rest_ns']:9.0f} ns  (period - allocator - 2 steps)")
        parts = ", ".join(f"{k[4:]} {r['ops_' + k]:.0f} x {r['runs_' + k]:.2f}" for k in PARTS)
        print(f"    allocator parts (instructions x runs per call): {parts}")
        hist = ", ".join(f"{k}: {m}" for k, m in r["newton_histogram"].items())
        print(f"    Newton steps per call (steps: calls): {hist}")
        target(f"{v}: compiled period for 5,000x real time", r["period_ns"], "<=", 4000.0, "ns")


if __name__ == "__main__":
    main()
