"""Time per 6 DOF Voyager RK4 step (dt = 0.01 s) of:

(a) the CasADi Function called from Python with NumPy arguments,
(b) the compiled library through `gnc.rt.runtime` from Python (by name; and positional),
(c) a C loop of 1e6 steps over the generated function (the generated test driver),
(d) shoeboxpy's ``Shoebox.step`` on the same box (L, B, T of Voyager),
plus (e) the batched entry point (``Function.map``) per vessel. Prints the ratios and the
targets: (c) < 0.5 us; (b) >= 50x faster than (d) and >= 10x faster than (a).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_codegen.py [--cache-dir DIR]``
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from collections.abc import Callable

import numpy as np
from shoeboxpy.model6dof import Shoebox
from targets import target

from gnc.codegen import Bundle, batched, bench_with_driver, build
from gnc.models import VesselModel, fleet, rk4
from gnc.rt import runtime

DT = 0.01
N_BATCH = 64


def per_call(fn: Callable[[], object], n: int, repeats: int = 5) -> float:
    """Best-of-``repeats`` seconds per call over ``n`` calls."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--cache-dir", default=None, help="build cache (default: a temporary directory)"
    )
    args = ap.parse_args()
    if os.environ.get("OPENBLAS_NUM_THREADS") != "1":
        print("warning: set OPENBLAS_NUM_THREADS=1 (small linear algebra slows ~100x otherwise)")
    p = fleet.load("voyager")
    step = rk4(VesselModel(p, dof=6), DT)
    bundle = Bundle("bench_voyager6", [step, batched(step, N_BATCH)], params=p)
    with tempfile.TemporaryDirectory(prefix="gnc-bench-") as tmp:
        lib = build(bundle, cache_dir=args.cache_dir or tmp)
        rt = runtime.load(lib.path)
        f = rt[step.name()]
        fmap = rt[f"{step.name()}_map{N_BATCH}"]
        rng = np.random.default_rng(0)
        x = np.concatenate([np.zeros(6), rng.uniform(-0.1, 0.1, 6)])
        tau = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 0.2])
        nu_c = np.array([0.05, -0.02, 0.0])
        X, T, C = (
            np.tile(x[:, None], N_BATCH),
            np.tile(tau[:, None], N_BATCH),
            np.tile(nu_c[:, None], N_BATCH),
        )

        t_a = per_call(lambda: step(x, tau, nu_c), 2_000)
        t_b = per_call(lambda: f(x=x, tau=tau, nu_c=nu_c), 100_000)
        t_b_pos = per_call(lambda: f.call(x, tau, nu_c), 100_000)
        timing = bench_with_driver(
            lib.directory, step.name(), {"x": x, "tau": tau, "nu_c": nu_c}, n=1_000_000
        )
        t_c, t_c_mean = timing.best, timing.mean
        t_d = np.inf
        for _ in range(5):  # fresh box per repeat: 10 s episodes from the same state
            box = Shoebox(L=p.L, B=p.B, T=p.T, eta0=x[:6].copy(), nu0=x[6:].copy())
            t_d = min(t_d, per_call(lambda box=box: box.step(tau=tau, dt=DT), 1_000, repeats=1))
        t_e = per_call(lambda: fmap(x=X, tau=T, nu_c=C), 5_000) / N_BATCH
        # sanity: the compiled step equals CasADi on this input
        err = np.max(
            np.abs(f(x=x, tau=tau, nu_c=nu_c)["x_next"] - np.array(step(x, tau, nu_c)).ravel())
        )

    us = 1e6
    print(f"6 DOF Voyager RK4 step (dt = {DT} s), time per step; |compiled - casadi| = {err:.1e}")
    print(f"  (a) casadi Function, NumPy args     {t_a * us:10.3f} us")
    print(f"  (b) gnc.rt.runtime from Python (names) {t_b * us:10.3f} us")
    print(f"      gnc.rt.runtime positional .call()  {t_b_pos * us:10.3f} us")
    print(
        f"  (c) C loop, 1e6 steps (best chunk)  {t_c * us:10.3f} us   (mean {t_c_mean * us:.3f} us)"
    )
    print(f"  (d) shoeboxpy Shoebox.step          {t_d * us:10.3f} us")
    print(f"  (e) batched map({N_BATCH}) via runtime   {t_e * us:10.3f} us per vessel")
    print("ratios:")
    target("codegen (a)/(b) speed-up", t_a / t_b, ">=", 10.0, "x")
    target("codegen (d)/(b) speed-up", t_d / t_b, ">=", 50.0, "x")
    print(f"  (b)/(c) = {t_b / t_c:8.1f}   (Python call overhead)")
    target("codegen (c) call time", t_c * us, "<", 0.5, "us")


if __name__ == "__main__":
    main()
