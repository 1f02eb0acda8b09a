"""Observer benchmark: EKF consistency and accuracy vs a constant-velocity filter, passive
observer wave attenuation, and time per compiled predict / update call.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_observers.py``. Prints the
numbers measured in this one run (the library is cached in ``.gnc_cache/``).
"""

from __future__ import annotations

import os
import timeit
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
from scipy.signal import welch
from scipy.stats import chi2

from gnc.codegen import Bundle, bench_with_driver, build
from gnc.models import VesselModel, fleet, rk4
from gnc.models.waves import fit_wave_model, jonswap, realise
from gnc.observers import ekf_functions, load_ekf_noise, passive_gains, passive_observer
from gnc.observers.baseline import cv_filter
from gnc.observers.consistency import monte_carlo_3dof
from gnc.rt import runtime

DT = 0.02
CACHE = Path(__file__).resolve().parents[1] / ".gnc_cache"


def per_call(fn, n: int, repeat: int = 5) -> float:
    """Best-of-``repeat`` seconds per call."""
    return min(timeit.repeat(fn, number=n, repeat=repeat)) / n


def ekf_accuracy(p, q_scale: float = 1.0) -> None:
    mc = monte_carlo_3dof(p, runs=50, steps=1000, dt=DT, seed=1, q_scale=q_scale)
    runs = mc.nees.shape[0]
    lo, hi = chi2.ppf([0.025, 0.975], runs * 6) / runs
    an = mc.nees.mean(axis=0)
    print(f"EKF 3 DOF Voyager, mocap 50 Hz, {runs} runs x {mc.nees.shape[1]} steps, Q x {q_scale}")
    print(
        f"  ANEES {an.mean():.3f} (95 % bounds per step [{lo:.3f}, {hi:.3f}]), "
        f"steps inside {np.mean((an > lo) & (an < hi)):.1%}"
    )
    k0 = 100
    rm = np.sqrt(np.mean((mc.x_hat[:, k0:, 3:] - mc.x_true[:, k0:, 3:]) ** 2, axis=(0, 1)))
    best, qbest = np.full(3, np.inf), np.zeros(3)
    for q in (0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0):
        _, nu = cv_filter(
            mc.z, dt=DT, q_a=np.full(3, q), R=mc.R_pose, x0=np.zeros((runs, 6)), P0=mc.P0
        )
        r = np.sqrt(np.mean((nu[:, k0:] - mc.x_true[:, k0:, 3:]) ** 2, axis=(0, 1)))
        qbest = np.where(r < best, q, qbest)
        best = np.minimum(best, r)
    print("  velocity RMSE [u, v, r]   model EKF:", np.array2string(rm, precision=5))
    print(
        "                 best CV EKF (q_a per DOF", qbest, "):", np.array2string(best, precision=5)
    )
    print(
        "  factor CV / model:",
        np.array2string(best / rm, precision=2),
        f" (norm of u, v: {np.linalg.norm(best[:2]) / np.linalg.norm(rm[:2]):.2f})",
    )


def passive_attenuation(p) -> None:
    N = int(300 / DT)
    t = np.arange(N) * DT
    tau = np.stack(
        [
            0.5 * np.sin(2 * np.pi * t / 60),
            0.5 * np.cos(2 * np.pi * t / 45),
            0.05 * np.sin(2 * np.pi * t / 50),
        ],
        axis=1,
    )
    X = np.array(rk4(VesselModel(p, dof=3), DT).mapaccum(N)(np.zeros(6), tau.T, np.zeros((2, N)))).T
    eta = np.vstack([np.zeros(3), X[:-1, :3]])
    w = np.linspace(0.1, 30, 3000)
    fit = fit_wave_model(w, jonswap(w, 0.04, 1.0))
    po = passive_observer(
        p, dt=DT, gains=passive_gains(p, omega_0=fit.omega_0, lambda_=fit.lambda_)
    )
    rng = np.random.default_rng(2)
    seas = [
        realise(lambda w: jonswap(w, 0.04, 1.0), omega_min=2, omega_max=25, n=400, rng=rng)
        for _ in range(3)
    ]
    eta_w = np.stack(
        [seas[0].elevation(t), seas[1].elevation(t), seas[2].elevation(t) * np.radians(2) / 0.01], 1
    )
    y = eta + eta_w
    xs = np.array(
        po.mapaccum(N)(np.zeros(15), y.T, tau.T, np.ones((1, N)), np.full((1, N), fit.omega_0))[0]
    ).T
    k0 = int(50 / DT)
    print(
        f"Passive observer, JONSWAP Hs 0.04 m Tp 1 s (fit omega_0 {fit.omega_0:.3f} rad/s, "
        f"lambda {fit.lambda_:.3f})"
    )
    for i, name in enumerate(("x", "y", "psi")):
        f, Py = welch(y[k0:, i], fs=1 / DT, nperseg=2048)
        _, Pe = welch(xs[k0:, 6 + i], fs=1 / DT, nperseg=2048)
        _, Pl = welch(eta[k0:, i], fs=1 / DT, nperseg=2048)
        wf, lf = (f > 0.5) & (f < 2.5), f < 0.05
        print(
            f"  {name:>3}: WF power {10 * np.log10(Pe[wf].sum() / Py[wf].sum()):6.1f} dB, "
            f"LF gain {10 * np.log10(Pe[lf].sum() / Pl[lf].sum()):+5.2f} dB"
        )


def timing(p) -> None:
    fs = ekf_functions(VesselModel(p, dof=3), dt=DT)
    fb = ekf_functions(VesselModel(p, dof=3), dt=DT, bias=True)
    f6 = ekf_functions(VesselModel(p, dof=6), dt=DT)
    po = passive_observer(p, dt=DT)
    funcs = [fs.predict, fs.update_pose, fb.predict, fb.update_pose, f6.predict, f6.update_pose, po]
    lib = build(Bundle("voyager_obs_bench", funcs, params=p), cache_dir=CACHE)
    rt = runtime.load(lib.path)
    print("Time per call (compiled, gcc -O3): Python runtime call | C loop (driver)")
    for dof, f in ((3, fs), (3, fb), (6, f6)):
        n = f.n
        noise = load_ekf_noise(p, dof=dof, dt=DT, bias=f.nb > 0)
        pin = dict(
            x=np.zeros(n),
            P=np.eye(n) * 1e-2,
            tau=np.zeros(dof),
            nu_c=np.zeros(2 if dof == 3 else 3),
            Q=noise.Q,
        )
        uin = dict(
            x=np.zeros(n),
            P=np.eye(n) * 1e-2,
            z=np.zeros(dof),
            R=noise.R_pose,
            gate=np.array([20.0]),
        )
        for fn, args in ((f.predict, pin), (f.update_pose, uin)):
            cf = rt[fn.name()]
            t_py = per_call(lambda cf=cf, args=args: cf(**args), 2000)
            t_c = bench_with_driver(lib.directory, fn.name(), args, n=20000).best
            t_ca = per_call(lambda fn=fn, args=args: fn.call(args), 500)
            print(
                f"  {fn.name():40s} {t_py * 1e6:7.2f} us | {t_c * 1e6:7.2f} us"
                f"   (CasADi VM {t_ca * 1e6:7.1f} us)"
            )
    xo = dict(
        x=np.zeros(15),
        y=np.zeros(3),
        tau=np.zeros(3),
        valid=np.array([1.0]),
        omega_wave=np.array([2 * np.pi]),
    )
    cf = rt[po.name()]
    print(
        f"  {po.name():40s} {per_call(lambda: cf(**xo), 2000) * 1e6:7.2f} us | "
        f"{bench_with_driver(lib.directory, po.name(), xo, n=20000).best * 1e6:7.2f} us"
    )
    rt.close()


def main() -> None:
    p = fleet.load("voyager")
    ekf_accuracy(p)  # data-file Q: unmodelled force 0.3 N/sqrt(s)
    ekf_accuracy(p, q_scale=0.01)  # a better-known load: unmodelled force 0.03 N/sqrt(s)
    passive_attenuation(p)
    timing(p)


if __name__ == "__main__":
    main()
