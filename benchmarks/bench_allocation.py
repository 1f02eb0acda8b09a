"""Allocation benchmark: µs per call of the compiled allocators vs skadipy and cvxpy + clarabel.

Run as ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_allocation.py``. Prints, in
one run, the µs per call of each compiled allocator (C Voyager 3 DOF bundle) through
`gnc.rt.runtime` (called by keyword, and with its inputs written in place before ``evaluate()``,
the form of the simulation and hardware loops) and in the C driver loop, of skadipy's
MinimumMagnitude reference filter, and of
the same QP (same polygon) in cvxpy + clarabel (a parametrised problem, re-solved), and the
ratios against the targets (dynamic >= 20x faster than skadipy, QP >= 100x faster than cvxpy).
"""

from __future__ import annotations

import dataclasses
import time

import cvxpy as cp
import numpy as np
from targets import target

from gnc.allocation import CommandMapper, bundle_functions, configuration_matrix, layout_meta
from gnc.allocation.config import QpConfig
from gnc.allocation.qp import polygon_normals, qp_problem_data
from gnc.codegen import Bundle, bench_with_driver, build
from gnc.models import fleet
from gnc.rt import runtime


def _per_call(fn, n: int) -> float:
    fn()
    best = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def _skadipy(dt: float):
    import pyquaternion as quat
    import shapely.geometry as geom
    import skadipy.allocator.reference_filters as rf
    import skadipy.safety
    import skadipy.toolbox
    from skadipy import actuator, allocator

    ea = {"rate_limit": 0.5, "saturation_limit": 1.0}
    acts = [
        actuator.Fixed(
            position=geom.Point(0.3875, 0.0, 0.0),
            orientation=quat.Quaternion(axis=[0, 0, 1], angle=np.pi / 2),
            extra_attributes=dict(ea),
        ),
        actuator.Azimuth(position=geom.Point(-0.4574, -0.055, 0.0), extra_attributes=dict(ea)),
        actuator.Azimuth(position=geom.Point(-0.4574, 0.055, 0.0), extra_attributes=dict(ea)),
    ]
    F = allocator.ForceTorqueComponent
    al = rf.MinimumMagnitude(
        actuators=acts,
        force_torque_components=[F.X, F.Y, F.N],
        gamma=0.1,
        mu=0.5,
        rho=0.1,
        zeta=0.01,
        time_step=dt,
        control_barrier_function=skadipy.safety.ControlBarrierFunctionType.ABSOLUTE,
        derivative=skadipy.toolbox.derivative.ExponentialSmoothing(r=0.1),
    )
    al.compute_configuration_matrix()
    return al


def _cvxpy_problem(p, cfg: QpConfig):
    d = qp_problem_data(p, cfg)
    normals, _ = polygon_normals(cfg.n_polygon)
    ap = np.cos(np.pi / cfg.n_polygon)
    nt, nf = d["B"].shape
    tau = cp.Parameter(nt)
    f, s = cp.Variable(nf), cp.Variable(nt)
    cons, i = [d["B"] @ f - s == tau], 0
    for t in p.thrusters:
        fi = f[i : i + t.n_forces]
        if t.kind == "fixed":
            cons += [fi >= t.force_min_N, fi <= t.force_max_N]
        elif t.kind == "vectored":
            cons += [cp.abs(fi) <= t.force_max_N]
        else:
            cons += [normals @ fi <= t.force_max_N * ap]
        i += t.n_forces
    obj = 0.5 * cp.sum(cp.multiply(d["w_f"], cp.square(f))) + d["q1"] @ cp.abs(s)
    obj += 0.5 * cp.sum(cp.multiply(d["q2"], cp.square(s)))
    return cp.Problem(cp.Minimize(obj), cons), tau


def _without_servo_limits(p):
    """The layout without azimuth slew and servo range: the problem cvxpy and skadipy solve
    (neither has an angle cone), so that the ratios compare one problem."""
    ths = tuple(
        dataclasses.replace(
            t, slew_rate_rad_s=None, actuator=dataclasses.replace(t.actuator, servo_range_rad=None)
        )
        for t in p.thrusters
    )
    return dataclasses.replace(p, thrusters=ths)


def _servo_limited_times(dt: float) -> dict[str, float]:
    """Per-call time [us] of the fleet Voyager's allocators (slew cones and servo range)."""
    p = fleet.load("voyager")
    funcs = bundle_functions(p, dt=dt)
    rt = runtime.load(build(Bundle("voyager_alloc", funcs, params=p)).path)
    out = {}
    tau, ones = np.array([0.8, 0.1, 0.05]), np.ones(3)
    for f in funcs:
        if f.name().endswith("_pinv"):
            continue
        args = {"state": np.zeros(f.size1_in(0)), "tau_cmd": tau, "mask": ones}
        if "tau_dot" in f.name_in():
            args.update(tau_dot=np.zeros(3), use_tau_dot=np.zeros(1))
        g = rt[f.name()]
        for _ in range(200):
            args["state"] = np.asarray(g(**args)["state_next"]).ravel()
        out[f.name()] = _per_call(lambda g=g, a=args: g(**a), 3000)
    return out


def main() -> None:
    p = _without_servo_limits(fleet.load("voyager"))
    dt = 0.02
    funcs = bundle_functions(p, dt=dt)
    lib = build(Bundle("voyager_alloc", funcs, params=p, meta={"layout": layout_meta(p)}))
    rt = runtime.load(lib.path)
    tau = np.array([0.8, 0.1, 0.05])
    ones = np.ones(3)
    B = configuration_matrix(p)

    # steady states to time from (warm, as in the control loop)
    states = {}
    for f in funcs:
        st = np.zeros(f.size1_in(0))
        for _ in range(200):
            args = {"state": st, "tau_cmd": tau, "mask": ones}
            if "f_pref" in f.name_in():
                args["f_pref"] = np.zeros(B.shape[1])
            if "tau_dot" in f.name_in():
                args.update(tau_dot=np.zeros(3), use_tau_dot=np.zeros(1))
            st = np.asarray(f.call(args)["state_next"]).ravel()
        args["state"] = st
        states[f.name()] = args

    res = {}
    for name, args in states.items():
        g = rt[name]
        res[name] = _per_call(lambda g=g, a=args: g(**a), 5000)
        try:
            res[name + " (C loop)"] = (
                bench_with_driver(lib.directory, name, args, n=20000).best * 1e6
            )
        except Exception as exc:
            print(f"driver bench of {name} unavailable: {exc}")

    # QP on random feasible / infeasible demands (state carried: each call warm-started from
    # an unrelated previous demand, the hard case for the warm start)
    rng = np.random.default_rng(0)
    taus = rng.uniform(-1, 1, (2000, 3)) * np.array([3.0, 1.5, 0.8])
    g_qp = rt["voyager_3dof_alloc_qp"]
    st = np.zeros(funcs[1].size1_in(0))
    t0 = time.perf_counter()
    for t in taus:
        st = g_qp(state=st, tau_cmd=t, mask=ones)["state_next"].copy()
    res["voyager_3dof_alloc_qp (random demands)"] = (time.perf_counter() - t0) / len(taus) * 1e6
    # dynamic allocator on a moving demand (transient: Newton steps up to the cap)
    g_dyn = rt["voyager_3dof_alloc_dynamic"]
    st = np.zeros(funcs[2].size1_in(0))
    zeros3, zero1 = np.zeros(3), np.zeros(1)
    t0 = time.perf_counter()
    for k in range(5000):
        tk = np.array([np.sin(0.01 * k), 0.5 * np.cos(0.013 * k), 0.1 * np.sin(0.007 * k)])
        st = g_dyn(state=st, tau_cmd=tk, tau_dot=zeros3, use_tau_dot=zero1, mask=ones)[
            "state_next"
        ].copy()
    res["voyager_3dof_alloc_dynamic (moving demand)"] = (time.perf_counter() - t0) / 5000 * 1e6

    # the onboard form: inputs written in place into the function's own buffers, evaluate()
    for name, args in states.items():
        g = rt[name]
        for k, v in args.items():
            g.inputs[k][...] = v
        res[name + " (in place)"] = _per_call(g.evaluate, 5000)
    ins, out = g_qp.inputs, g_qp.outputs
    ins["state"][:] = 0.0
    ins["mask"][:] = ones
    t0 = time.perf_counter()
    for t in taus:
        ins["tau_cmd"][:] = t
        g_qp.evaluate()
        ins["state"][:] = out["state_next"]
    res["voyager_3dof_alloc_qp (random, in place)"] = (time.perf_counter() - t0) / len(taus) * 1e6
    ins, out = g_dyn.inputs, g_dyn.outputs
    ins["state"][:] = 0.0
    ins["mask"][:] = ones
    ins["tau_dot"][:] = 0.0
    ins["use_tau_dot"][:] = 0.0
    demand = np.array(
        [[np.sin(0.01 * k), 0.5 * np.cos(0.013 * k), 0.1 * np.sin(0.007 * k)] for k in range(5000)]
    )
    t0 = time.perf_counter()
    for tk in demand:
        ins["tau_cmd"][:] = tk
        g_dyn.evaluate()
        ins["state"][:] = out["state_next"]
    res["voyager_3dof_alloc_dynamic (moving, in place)"] = (time.perf_counter() - t0) / 5000 * 1e6

    mapper = CommandMapper(layout_meta(p))
    f_cmd = np.array([0.2, 0.3, -0.4, -0.1, 0.5])
    res["CommandMapper (NumPy-only outputs)"] = _per_call(lambda: mapper(f_cmd), 5000)

    al = _skadipy(dt)
    tau6 = np.zeros((6, 1))
    tau6[[0, 1, 5], 0] = tau
    res["skadipy MinimumMagnitude"] = _per_call(lambda: al.allocate(tau6), 3000)

    prob, tau_par = _cvxpy_problem(p, QpConfig(dt=dt))
    tau_par.value = tau
    res["cvxpy + clarabel QP"] = _per_call(lambda: prob.solve(solver=cp.CLARABEL), 50)
    t0 = time.perf_counter()
    for t in taus[:200]:  # the same random (often infeasible) demands as the compiled QP
        tau_par.value = t
        prob.solve(solver=cp.CLARABEL)
    res["cvxpy + clarabel QP (random demands)"] = (time.perf_counter() - t0) / 200 * 1e6

    print("µs per call (Voyager layout without servo limits, 3 DOF, best of 3 runs)")
    for k, v in res.items():
        print(f"  {k:45s} {v:10.2f}")
    dyn = res["voyager_3dof_alloc_dynamic"]
    qp = res["voyager_3dof_alloc_qp"]
    print("ratios (runtime call)")
    target(
        "skadipy / compiled dynamic allocator",
        res["skadipy MinimumMagnitude"] / dyn,
        ">=",
        20.0,
        "x",
    )
    target("cvxpy / compiled QP allocator", res["cvxpy + clarabel QP"] / qp, ">=", 100.0, "x")
    random_ratio = (
        res["cvxpy + clarabel QP (random demands)"] / res["voyager_3dof_alloc_qp (random demands)"]
    )
    print(f"  cvxpy / compiled QP, random  {random_ratio:8.1f}x")
    moving = res["voyager_3dof_alloc_dynamic (moving demand)"]
    print(f"  skadipy / dynamic, moving    {res['skadipy MinimumMagnitude'] / moving:8.1f}x")
    sk, cv = res["skadipy MinimumMagnitude"], res["cvxpy + clarabel QP"]
    cv_random = res["cvxpy + clarabel QP (random demands)"]
    print("ratios (runtime, inputs written in place + evaluate: the onboard loop's form)")
    print(
        f"  skadipy / compiled dynamic   {sk / res['voyager_3dof_alloc_dynamic (in place)']:8.1f}x"
    )
    print(f"  cvxpy / compiled QP          {cv / res['voyager_3dof_alloc_qp (in place)']:8.1f}x")
    qp_random = res["voyager_3dof_alloc_qp (random, in place)"]
    print(f"  cvxpy / compiled QP, random  {cv_random / qp_random:8.1f}x")
    moving_ip = res["voyager_3dof_alloc_dynamic (moving, in place)"]
    print(f"  skadipy / dynamic, moving    {sk / moving_ip:8.1f}x")
    for k in ("voyager_3dof_alloc_dynamic (C loop)", "voyager_3dof_alloc_qp (C loop)"):
        if k in res:
            ref = res["skadipy MinimumMagnitude"] if "dynamic" in k else res["cvxpy + clarabel QP"]
            print(f"  (C loop) {k.split('_alloc_')[1]:20s} {ref / res[k]:8.1f}x")
    print("the fleet Voyager (azimuth slew 2 rad/s, servo range +-90 deg), runtime call [us]")
    for name, us in _servo_limited_times(dt).items():
        print(f"  {name:45s} {us:10.2f}")


if __name__ == "__main__":
    main()
