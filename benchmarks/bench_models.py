"""Time per 6 DOF RK4 step: our CasADi Function called from Python vs shoeboxpy's ``step``.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_models.py``. Prints the
per-step times measured in this one run and their ratio.
"""

from __future__ import annotations

import os
import timeit

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from shoeboxpy.model6dof import Shoebox

from gnc.models import VesselModel, fleet, rk4


def per_call(fn, n: int, repeat: int = 5) -> float:
    """Best-of-``repeat`` seconds per call of ``fn``."""
    return min(timeit.repeat(fn, number=n, repeat=repeat)) / n


def main() -> None:
    p = fleet.load("voyager")
    step = rk4(VesselModel(p, dof=6), 0.01)
    x = np.zeros(12)
    tau = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 0.2])
    nu_c = np.zeros(3)
    t_ours = per_call(lambda: step(x, tau, nu_c), 2000)
    peer = Shoebox(L=p.L, B=p.B, T=p.T)
    t_peer = per_call(lambda: peer.step(tau=tau, dt=0.01), 2000)
    print("6 DOF Voyager RK4 step, called from Python (best of 5)")
    print(f"  gnc CasADi Function (NumPy args): {t_ours * 1e6:8.2f} us")
    print(f"  shoeboxpy Shoebox.step          : {t_peer * 1e6:8.2f} us")
    print(f"  ratio shoeboxpy / gnc           : {t_peer / t_ours:8.2f}x")
    print("  (the compiled runtime path is measured by benchmarks/bench_codegen.py)")


if __name__ == "__main__":
    main()
