"""MPC benchmark: the compiled RTI step (N = 20, 50 Hz) of both variants, cold start, do-mpc.

Run as ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_mpc.py``. In one run, on
C/S Voyager with the bundle's configuration (`gnc.mpc.MpcConfig` defaults, basin walls and
speed limits on):

- the warm RTI step of ``voyager_3dof_mpc_tau`` and ``_thruster`` compiled (`gnc.codegen`), ms
  per call through `gnc.rt.runtime` along a closed loop on the OCP's own RK4 model (a 1 m /
  0.5 m / 0.5 rad step: the warm starts the tick feeds), median and 95th percentile (the tail
  is the process waiting for a core on a loaded machine), the CPU time per call on the same
  inputs, and the interior-point iterations per step; the C driver loop's best on one of those
  inputs (wall clock over chunks of calls, so on a loaded machine it counts the waits: at a
  load of 9 on 2 cores ``perf stat`` gave 0.85 ms task-clock per call against 3.4 ms wall);
- the same for C/S Drillship's variant ``thruster`` (six azimuths, the largest layout; no
  target: the Riccati factor grows with the cube of the stage size, 6 + 12 states and 12
  decisions);
- the cold start: a call with the zero warm start (median of fresh starts) and the first call
  after loading the library;
- do-mpc (ipopt, do-mpc's solver) on the same OCP without the soft constraints (do-mpc's slack
  penalty is linear): ms per ``make_step`` warm-started by do-mpc, beside the compiled RTI step
  and the compiled converged SQP on that OCP, and the ratios;
- the solver chain alternatives on the same OCP (the reason for RTI): CasADi's ``sqpmethod``
  with ``qrqp`` and ``fatrop`` (plugins, in-process), ms per solve.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import time
import warnings

import casadi as ca
import numpy as np
from targets import target

from gnc.codegen import Bundle, bench_with_driver, build
from gnc.models import VesselModel, fleet, rk4
from gnc.mpc import MpcConfig, build_ocp
from gnc.mpc.dompc import dompc_controller
from gnc.mpc.solver import mpc_function
from gnc.rt import runtime

VESSEL = "voyager"
WALLS = (-4.0, 4.0, -4.0, 4.0)
SPEED = (0.5, 0.3, 0.5)
GOAL = np.array([1.0, 0.5, 0.5])
STEPS = 400


def _compiled(cfg: MpcConfig, tag: str, *, diagnostics: bool = False, vessel: str = VESSEL):
    F = mpc_function(vessel, cfg, diagnostics=diagnostics)
    t0 = time.perf_counter()
    lib = build(Bundle(f"bench_mpc_{vessel}_{tag}", [F]))
    build_s = time.perf_counter() - t0
    return F, lib, build_s


def _loop(
    G, F, cfg: MpcConfig, steps: int, vessel: str = VESSEL
) -> tuple[np.ndarray, np.ndarray, list[dict]]:
    """Closed loop on the OCP's RK4 model: ms per call, QP iterations, the inputs."""
    step = rk4(VesselModel(fleet.load(vessel), dof=3), cfg.dt)
    N = cfg.N
    x = np.zeros(6)
    w = np.zeros(F.size1_in("w"))
    up = np.zeros(F.size1_in("u_prev"))
    mask = np.ones(F.size1_in("mask"))
    eta, nu = np.tile(GOAL, N + 1), np.zeros(3 * (N + 1))
    times, iters, inputs = [], [], []
    for _ in range(steps):
        kw = {"x0": x, "eta_ref": eta, "nu_ref": nu, "u_prev": up, "w": w, "mask": mask}
        kw.update({n: np.zeros(F.size1_in(n)) for n in F.name_in()[6:]})  # the load d: none
        inputs.append({k: np.array(v) for k, v in kw.items()})
        t0 = time.perf_counter()
        out = G(**kw)
        times.append(time.perf_counter() - t0)
        iters.append(float(np.ravel(out["qp_iters"])[0]) if "qp_iters" in out else np.nan)
        w = np.asarray(out["w_next"]).ravel()
        tau = np.asarray(out["tau"]).ravel()
        thr = cfg.variant == "thruster"
        up = np.concatenate([np.ravel(out["f"]), np.ravel(out["alpha"])]) if thr else tau
        x = np.array(step(x, tau, np.zeros(2))).ravel()
    return np.array(times) * 1e3, np.array(iters), inputs


def _rti(variant: str, goal_ms: float | None, vessel: str = VESSEL) -> dict:
    cfg = MpcConfig(variant=variant, walls=WALLS, speed_max=SPEED)
    F, lib, build_s = _compiled(cfg, f"{variant}_diag", diagnostics=True, vessel=vessel)
    t0 = time.perf_counter()
    G = runtime.load(lib.path)[F.name()]
    kw0 = _loop(G, F, cfg, 1, vessel)[2][0]
    first = time.perf_counter()
    G(**kw0)
    first_ms = (time.perf_counter() - first) * 1e3
    load_ms = (first - t0) * 1e3
    ms, iters, inputs = _loop(G, F, cfg, STEPS, vessel)
    warm = ms[1:]
    cold = []
    for kw in inputs[:: STEPS // 20]:
        kw = dict(kw, w=np.zeros_like(kw["w"]))
        t = time.perf_counter()
        G(**kw)
        cold.append((time.perf_counter() - t) * 1e3)
    cpu0 = time.process_time()
    for kw in inputs:  # the same calls again: CPU time, blind to waiting for a core
        G(**kw)
    cpu_ms = (time.process_time() - cpu0) / len(inputs) * 1e3
    try:
        drv = bench_with_driver(lib.directory, F.name(), inputs[STEPS // 2], n=400).best * 1e3
    except Exception as exc:  # the driver loop is an extra figure, never the target
        print(f"driver bench unavailable: {exc}")
        drv = np.nan
    print(
        f"{F.name()}: warm RTI step median {np.median(warm):.3f} ms, p95 "
        f"{np.percentile(warm, 95):.3f} ms, max {warm.max():.3f} ms; QP iterations mean "
        f"{np.nanmean(iters):.1f} max {np.nanmax(iters):.0f}; CPU time per call {cpu_ms:.3f} ms; "
        f"C driver loop best {drv:.3f} ms (wall clock of 40-call chunks: waits for a core count); "
        f"cold start (w = 0) median {np.median(cold):.3f} ms; first call after load "
        f"{first_ms:.3f} ms (load {load_ms:.1f} ms); build {build_s:.1f} s"
    )
    if goal_ms is not None:
        target(f"MPC {variant} warm RTI step N=20 compiled (median)", float(np.median(warm)),
               "<=", goal_ms, "ms")  # fmt: skip
    return {"warm_ms": float(np.median(warm)), "cold_ms": float(np.median(cold))}


def _peer(variant: str) -> None:
    """do-mpc on the OCP without soft constraints, beside the compiled RTI and converged SQP."""
    cfg_rti = MpcConfig(variant=variant)
    cfg_sqp = MpcConfig(variant=variant, solver="sqp", max_iter=30, tol=1e-6, qp_tol=1e-10)
    F_rti, lib_rti, _ = _compiled(cfg_rti, f"{variant}_plain")
    F_sqp, lib_sqp, _ = _compiled(cfg_sqp, f"{variant}_plain_sqp")
    G_rti = runtime.load(lib_rti.path)[F_rti.name()]
    G_sqp = runtime.load(lib_sqp.path)[F_sqp.name()]
    ms_rti, _, _ = _loop(G_rti, F_rti, cfg_rti, 100)
    ms_sqp, _, _ = _loop(G_sqp, F_sqp, cfg_sqp, 100)
    ocp = build_ocp(VESSEL, cfg_rti)
    N = cfg_rti.N
    mask = np.ones(F_rti.size1_in("mask"))
    u_lo, u_hi = (np.array(v).ravel() for v in ocp.limits(mask))
    p = np.array(ocp.parameters(np.zeros(6), np.tile(GOAL, N + 1), np.zeros(3 * (N + 1)),
                                np.zeros(F_rti.size1_in("u_prev")), mask,
                                np.zeros(3))).ravel()  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mpc = dompc_controller(ocp, p[6 : 6 + 3 * (N + 1)], np.zeros(3 * (N + 1)),
                               u_lo=u_lo, u_hi=u_hi, tol=1e-8)  # fmt: skip
        step = rk4(VesselModel(fleet.load(VESSEL), dof=3), cfg_rti.dt)
        xa = np.concatenate([np.zeros(6), p[6 + 6 * (N + 1) : 6 + 6 * (N + 1) + ocp.m]])
        mpc.x0 = xa
        mpc.u0 = xa[6:]
        mpc.set_initial_guess()
        times = []
        for _ in range(60):
            t0 = time.perf_counter()
            u = np.asarray(mpc.make_step(xa)).ravel()
            times.append((time.perf_counter() - t0) * 1e3)
            tau = np.array(ocp.outputs(u, mask)[0]).ravel()
            xa = np.concatenate([np.array(step(xa[:6], tau, np.zeros(2))).ravel(), u])
    dm = float(np.median(times[1:]))
    r, s = float(np.median(ms_rti[1:])), float(np.median(ms_sqp[1:]))
    print(
        f"do-mpc {variant} (same OCP without soft constraints, ipopt, warm): {dm:.2f} ms per "
        f"make_step; compiled RTI {r:.3f} ms (ratio do-mpc / RTI {dm / r:.1f}), compiled "
        f"converged SQP {s:.3f} ms (ratio {dm / s:.2f})"
    )


def _alternatives() -> None:
    """sqpmethod + qrqp and fatrop on the deployed tau OCP (in-process plugins), per solve."""
    cfg = MpcConfig(variant="tau", walls=WALLS, speed_max=SPEED)
    ocp = build_ocp(VESSEL, cfg)
    nlp, bounds = ocp.nlp()
    N = cfg.N
    x0 = np.array([0.3, -0.2, 0.4, 0.05, 0.0, 0.01])
    p = ocp.parameters(x0, np.tile(GOAL, N + 1), np.zeros(3 * (N + 1)), np.zeros(3), np.ones(3),
                       np.zeros(3))
    lbx, ubx, lbg, ubg = bounds(p)
    w0 = np.tile(np.concatenate([x0, np.zeros(ocp.m + ocp.ns)]), N + 1)
    quiet = {"print_time": False}
    equality = [True] * (6 * N) + [False] * (ocp.nc * (N + 1))  # dynamics, then the rows
    solvers = {
        "sqpmethod+qrqp": ("sqpmethod", {**quiet, "qpsol": "qrqp", "print_header": False,
                           "print_iteration": False, "print_status": False, "error_on_fail": False,
                           "qpsol_options": {"print_iter": False, "print_header": False,
                                             "print_info": False, "error_on_fail": False}}),
        "fatrop": ("fatrop", {**quiet, "structure_detection": "auto", "equality": equality,
                   "fatrop": {"print_level": 0}, "error_on_fail": False}),
        "ipopt": ("ipopt", {**quiet, "ipopt": {"print_level": 0, "sb": "yes"}}),
    }  # fmt: skip
    for label, (plugin, opts) in solvers.items():
        if not ca.has_nlpsol(plugin):
            print(f"{label}: not in this CasADi")
            continue
        try:
            with _native_output_counted(label):
                S = ca.nlpsol(f"bench_{plugin}", plugin, nlp, opts)
                t0 = time.perf_counter()
                S(x0=w0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
                ms = (time.perf_counter() - t0) * 1e3
            print(f"{label} (in-process plugin, cold, converged): {ms:.1f} ms per solve")
        except Exception as exc:
            print(f"{label}: failed ({str(exc).splitlines()[-1][:120]})")


@contextlib.contextmanager
def _native_output_counted(label: str):
    """Send the plugins' own C++ output (fatrop prints one warning per structure row it
    rejects) to a file and print one line counting it, so the targets stay readable."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            sink.seek(0)
            lines = sink.read().decode(errors="replace").splitlines()
            if lines:
                print(f"{label}: {len(lines)} lines of solver output suppressed, first: "
                      f"{lines[0][:160]}")  # fmt: skip


def main() -> None:
    a = _rti("tau", 1.0)
    b = _rti("thruster", 3.0)
    print(f"cold start: tau {a['cold_ms']:.3f} ms, thruster {b['cold_ms']:.3f} ms (w = 0)")
    # the largest layout of the fleet (six azimuths: 12 decisions per stage), no target
    _rti("thruster", None, vessel="drillship")
    _peer("tau")
    _peer("thruster")
    _alternatives()


if __name__ == "__main__":
    main()
