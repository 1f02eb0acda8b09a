"""The MPC tick itself (``<prefix>_tick_ekf_mpc``: EKF, the disturbance estimate, DP PID, the
MPC and the dynamic allocator in one function) built for aarch64 and run under qemu-aarch64
through the generated C test driver equals the native build to 1e-12 on the applied outputs.

Cases: the states and inputs of a closed loop on the 3 DOF model (mode ``dp``, then ``mpc``,
then ``mpc_path``), each tick evaluated by both builds from the same inputs. The deployed
horizon N = 20. Tolerances per output: `APPLIED` (the MPC's load to 1e-12; the allocator's
forces, which differed by 2.7e-11 with N = 10 before a927fc3 and 1.9e-11 with N = 20 after,
to 1e-10). FAILS (never
skips) when the cross toolchain or qemu is missing: run scripts/ensure_cross_toolchain.sh.
"""

from __future__ import annotations

import numpy as np
import pytest

from gnc import allocation, control, observers
from gnc.allocation.config import DynamicConfig
from gnc.bundles import DEFAULT_DYNAMIC_ALLOCATOR
from gnc.codegen import Bundle, build, evaluate_with_driver
from gnc.design.gains import default_gains
from gnc.models import VesselModel, fleet, rk4
from gnc.mpc import MpcConfig, mpc_functions
from gnc.observers.noise import load_ekf_noise
from gnc.rt.modes import Mode
from gnc.tick import tick_layout
from gnc.tick_mpc import mpc_tick_function

VESSEL, PREFIX, DT, N = "voyager", "voyager_3dof", 0.02, 20
#: The outputs that reach the thrusters (and the MPC's health flags) and their relative
#: tolerance aarch64 vs native: the MPC's load and flags 1e-12; the dynamic allocator's
#: outputs 1e-10 (measured 1.9e-11 on ``f`` with its semismooth Newton, a927fc3: the aarch64
#: build contracts a*b+c into fused multiply-adds and the Newton steps amplify the last bits;
#: 1e-12 held before it).
APPLIED = {"tau_cmd": 1e-12, "mpc_status": 0.0, "mpc_fallback": 0.0, "f": 1e-10,
           "tau_ach": 1e-10, "alpha": 1e-10}  # fmt: skip


def _tick():
    params = fleet.load(VESSEL)
    gains = default_gains(params, controller_rate_hz=1 / DT)
    fs = [
        *observers.bundle_functions(params, dt=DT),
        *control.bundle_functions(params, gains=gains, dt=DT, feedforward=True),
        *allocation.bundle_functions(
            params, dt=DT, dynamic=DynamicConfig(dt=DT, **dict(DEFAULT_DYNAMIC_ALLOCATOR))
        ),
    ]
    cfg = MpcConfig(N=N, dt=DT, walls=(-5.0, 5.0, -3.0, 3.0))
    by = {f.name(): f for f in fs} | mpc_functions(params, cfg)
    noise = load_ekf_noise(params, dof=3, dt=DT, bias=False)
    tick = mpc_tick_function(
        by, PREFIX, params, observer="ekf", Q=noise.Q, R_pose=noise.R_pose, gate=np.inf,
        horizon=N, dt=DT, fallback_on_cap=False,
    )  # fmt: skip
    return params, tick


def _cases(params, tick, n: int) -> list[dict]:
    """Tick inputs along a closed loop on the model in a small current (noisy poses)."""
    rng = np.random.default_rng(3)
    plant = rk4(VesselModel(params, dof=3), DT)
    B = np.asarray(allocation.configuration_matrix(params, 3))
    lay = tick_layout(tick)["state"]
    args = {p: np.zeros(tick.numel_in(p)) for p in tick.name_in()}
    x = np.array([0.3, -0.2, 0.1, 0.0, 0.0, 0.0])
    args["obs"][0:3] = x[0:3]
    args["obs"][6:42] = np.eye(6).ravel() * 1e-4
    args["x_d"][0:3] = x[0:3]
    args["mask"][:] = 1.0
    args["eta_r"] = np.array([1.0, 0.5, 0.6])
    args["wp_from"], args["wp_to"], args["U_d"] = (
        np.zeros(2),
        np.array([4.0, 1.0]),
        np.ones(1) * 0.2,
    )
    cases = []
    for k in range(n):
        mode = Mode.DP if k < 5 else Mode.MPC if k < 2 * n // 3 else Mode.MPC_PATH
        args["mode"] = np.array([float(mode)])
        args["pose"] = x[0:3] + rng.normal(0, [1e-3, 1e-3, 2e-3])
        args["pose_valid"] = np.ones(1)
        cases.append({p: np.copy(v) for p, v in args.items()})
        out = {p: np.array(v).ravel() for p, v in tick.call(args).items()}
        for port, _size, src in lay:
            args[port] = out[src]
        x = np.array(plant(x, B @ out["f"], np.array([0.03, -0.02]))).ravel()
    return cases


@pytest.mark.slow
@pytest.mark.cross
def test_mpc_tick_aarch64_under_qemu_equals_native() -> None:
    params, tick = _tick()
    bundle = Bundle("test_mpc_tick_voyager", [tick])
    native = build(bundle, target="native")
    arm = build(bundle, target="aarch64")
    assert arm.manifest["arch"] == "aarch64"
    cases = _cases(params, tick, 30)
    batch = {tick.name(): {p: np.stack([np.ravel(c[p]) for c in cases]) for p in tick.name_in()}}
    got_arm = evaluate_with_driver(arm.directory, batch)[tick.name()]  # qemu-aarch64
    got_nat = evaluate_with_driver(native.directory, batch)[tick.name()]
    statuses = got_nat["mpc_status"].ravel()
    assert np.any(statuses == 1) and not np.any(got_nat["mpc_fallback"])  # the MPC ran, healthy
    for port, tol in APPLIED.items():
        a, b = np.asarray(got_arm[port]), np.asarray(got_nat[port])
        scale = max(float(np.max(np.abs(b), initial=0.0)), 1e-300)
        err = float(np.max(np.abs(a - b), initial=0.0)) / scale
        print(f"{port}: relative error {err:.3e} aarch64 vs native")
        assert err <= tol, f"{port}: relative error {err:.3e} aarch64 vs native"
    # the native driver is the CasADi tick (the same numbers the loop ran on)
    for i in (6, len(cases) - 1):
        want = tick.call(cases[i])
        for port in APPLIED:
            np.testing.assert_allclose(
                np.ravel(got_nat[port][i]), np.array(want[port]).ravel(), rtol=0, atol=1e-12
            )
