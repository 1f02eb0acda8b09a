"""Wave loads per step on CSAD for N = 10, 100, 500 components: compiled vs MCSimPython.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_waveloads.py``. The same
JONSWAP sea (Hs 3 cm, Tp 1 s, cos-2s spreading s = 5, seeded) for every column; one step is
the first-order load plus mean and slowly varying drift (Newman) at one time and pose.

- (a) ``csad_wave_load`` compiled, C loop (`gnc.codegen.bench_with_driver`, best chunk);
- (b) the same library called from Python through `gnc.rt.runtime` (named ports);
- (c) the NumPy twin `WaveLoadModel.evaluate`;
- (d) MCSimPython 0.1.6 ``WaveLoad.first_order_loads + second_order_loads`` (its default
  settings), N = 10 and 100 only: its set-up holds the QTF tensor ``6 x 360 x N x N``
  (4.3 GB at N = 500), and its second-order load costs O(N^2) per step.

Needs the test extra (MCSimPython); prints ``TARGET`` lines (`benchmarks/targets.py`).
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
import timeit

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from targets import target

from gnc.codegen import Bundle, bench_with_driver, build
from gnc.hydro.csad import csad_files, load_csad
from gnc.hydro.loads import wave_load_model
from gnc.hydro.seastate import SeaState, realise_sea
from gnc.rt import runtime

SIZES = (10, 100, 500)
MCSIM_MAX_BYTES = 0.3e9  # MCSimPython's QTF tensor 6 x 360 x N x N: 0.17 GB at N = 100


def per_call(fn, n: int, repeat: int = 5) -> float:
    """Best-of-``repeat`` seconds per call of ``fn``."""
    return min(timeit.repeat(fn, number=n, repeat=repeat)) / n


def mcsim_step(waves, n: int):
    """MCSimPython's WaveLoad step on the same components, or None (not installed, or N too
    large for its QTF tensor)."""
    try:
        from MCSimPython.waves.wave_loads import WaveLoad
    except ImportError:
        return None
    if 6 * 360 * n * n * 8 > MCSIM_MAX_BYTES:
        return None
    vessel_json, _ = csad_files()
    # its elevation is cos(w t - k x - eps): eps = -phi
    args = (waves.amplitude, waves.omega, -waves.phase, waves.direction, str(vessel_json))
    with contextlib.redirect_stdout(io.StringIO()):
        wl = WaveLoad(*args)
    eta = np.array([0.1, -0.2, 0.0, 0.0, 0.0, 0.3])
    return lambda: wl.first_order_loads(1.0, eta) + wl.second_order_loads(1.0, eta[5])


def main() -> None:
    db = load_csad()
    rows = []
    with tempfile.TemporaryDirectory(prefix="gnc-bench-waves-") as tmp:
        for n in SIZES:
            waves = realise_sea(SeaState(Hs=0.03, Tp=1.0, spreading=5.0, n_components=n, seed=7))
            model = wave_load_model(db, waves)
            f = model.function(f"csad_wave_load_{n}")
            lib = build(Bundle(f"csad_waves_{n}", (f,)), cache_dir=tmp)
            rt = runtime.load(lib.path)
            g = rt[f.name()]
            t = np.array([1.0])
            eta = np.array([0.1, -0.2, 0.0, 0.0, 0.0, 0.3])
            err = np.abs(g(t=t, eta=eta)["tau_wave"] - model.evaluate(1.0, eta)["tau_wave"]).max()
            t_c = bench_with_driver(lib.directory, f.name(), {"t": t, "eta": eta},
                                    n=max(2000, 2_000_000 // n)).best
            t_b = per_call(lambda g=g, t=t, eta=eta: g(t=t, eta=eta), max(200, 200_000 // n))
            t_n = per_call(lambda model=model, eta=eta: model.evaluate(1.0, eta),
                           max(20, 20_000 // n))
            step = mcsim_step(waves, n)
            t_m = per_call(step, max(5, 2000 // n), repeat=3) if step else float("nan")
            rows.append((n, t_c, t_b, t_n, t_m, err))
    us = 1e6
    print("CSAD wave load per step (first order + mean + slowly varying drift), best of repeats")
    print(f"{'N':>5} {'(a) C loop':>12} {'(b) runtime':>12} {'(c) NumPy':>12} "
          f"{'(d) MCSimPython':>16} {'(d)/(b)':>8}  |compiled - NumPy|")
    for n, t_c, t_b, t_n, t_m, err in rows:
        note = "" if np.isfinite(t_m) else "  (d) not run: its QTF tensor needs 4.3 GB"
        print(f"{n:5d} {t_c * us:10.2f}us {t_b * us:10.2f}us {t_n * us:10.2f}us "
              f"{t_m * us:14.2f}us {t_m / t_b:8.1f}  {err:.1e}{note}")
    by_n = {r[0]: r for r in rows}
    # closed loop 20x faster than real time: 1 ms per 0.02 s period in all; two wave-load
    # calls (one per plant step) within half of it
    target("wave load N=500 compiled (C loop)", by_n[500][1] * us, "<", 250.0, "us")
    for n in (10, 100):
        if np.isfinite(by_n[n][4]):
            target(f"wave load N={n} MCSimPython / compiled (runtime)",
                   by_n[n][4] / by_n[n][2], ">=", 10.0, "x")


if __name__ == "__main__":
    main()
