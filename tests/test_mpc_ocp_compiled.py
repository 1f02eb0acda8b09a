"""The MPC functions compiled to C (gnc.codegen) equal the CasADi Functions to 1e-12, natively
and (slow, cross) built for aarch64 and run under qemu against the native build (every output
to 1e-12 but the QP multipliers inside the warm start, see the test)."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.codegen import Bundle, build, evaluate_with_driver
from gnc.models import VesselModel, fleet, rk4
from gnc.mpc import MpcConfig, build_ocp
from gnc.mpc.solver import mpc_function
from gnc.rt import runtime

WALLS = (-3.0, 3.0, -3.0, 3.0)
SPEED = (0.4, 0.3, 0.5)


def _deployed(variant: str) -> MpcConfig:
    """The bundle's configuration: RTI, N = 20 at 50 Hz, walls and speed limits on."""
    return MpcConfig(variant=variant, walls=WALLS, speed_max=SPEED)


def _extra(F) -> dict[str, np.ndarray]:
    """Zeros for the inputs beyond the first six (the offset-free MPC's load ``d``)."""
    return {n: np.zeros(F.size1_in(n)) for n in F.name_in()[6:]}


def _samples(F, vessel: str, n: int, seed: int) -> list[dict[str, np.ndarray]]:
    """Inputs along a short closed loop (warm starts as the tick feeds them), then random
    states with cold starts, one beyond a wall."""
    N = (F.size1_in("eta_ref") // 3) - 1
    step = rk4(VesselModel(fleet.load(vessel), dof=3), 0.02)
    rng = np.random.default_rng(seed)
    goal = np.array([1.0, -0.8, 0.7])
    x = np.zeros(6)
    w = np.zeros(F.size1_in("w"))
    up = np.zeros(F.size1_in("u_prev"))
    mask = np.ones(F.size1_in("mask"))
    out = []
    for _ in range(n):
        kw = {"x0": x, "eta_ref": np.tile(goal, N + 1), "nu_ref": np.zeros(3 * (N + 1)),
              "u_prev": up, "w": w, "mask": mask, **_extra(F)}  # fmt: skip
        out.append({k: np.array(v, dtype=float) for k, v in kw.items()})
        r = {k: np.array(v).ravel() for k, v in F(**kw).items()}
        w = r["w_next"]
        up = np.concatenate([r["f"], r["alpha"]]) if F.size1_in("u_prev") != 3 else r["tau"]
        x = np.array(step(x, r["tau"], np.zeros(2))).ravel()
    for k in range(3):
        x0 = np.concatenate(
            [rng.uniform(-2.5, 2.5, 2), rng.uniform(-3, 3, 1), rng.uniform(-0.2, 0.2, 3)]
        )
        if k == 2:
            x0[0] = 3.2  # beyond the north wall: the soft constraint is active
        kw = {"x0": x0, "eta_ref": np.tile(rng.uniform(-1, 1, 3), N + 1),
              "nu_ref": np.zeros(3 * (N + 1)), "u_prev": np.zeros(F.size1_in("u_prev")),
              "w": np.zeros(F.size1_in("w")), "mask": mask, **_extra(F)}  # fmt: skip
        out.append(kw)
    return out


def _assert_close(got: dict, want: dict, tol: float, what: str) -> None:
    for port, ref in want.items():
        ref = np.asarray(ref, dtype=float).ravel()
        val = np.asarray(got[port], dtype=float).ravel()
        scale = max(float(np.max(np.abs(ref), initial=0.0)), 1e-300)
        err = float(np.max(np.abs(val - ref), initial=0.0)) / scale
        assert err <= tol, f"{what}.{port}: relative error {err:.3e} > {tol}"


def _check_native(variant: str, vessel: str) -> None:
    F = mpc_function(vessel, _deployed(variant))
    lib = build(Bundle(f"test_mpc_{vessel}_{variant}", [F]))
    fn = runtime.load(lib.path)[F.name()]
    samples = _samples(F, vessel, 25, seed=1)
    for i, kw in enumerate(samples):
        want = {k: np.array(v) for k, v in F(**kw).items()}
        _assert_close(fn(**kw), want, 1e-12, f"{F.name()} sample {i}")
    assert any(float(F(**s)["status"]) == 1 for s in samples)


def test_compiled_tau_equals_casadi() -> None:
    _check_native("tau", "voyager")


@pytest.mark.slow
def test_compiled_thruster_equals_casadi() -> None:
    _check_native("thruster", "voyager")


@pytest.mark.slow
@pytest.mark.cross
@pytest.mark.parametrize("variant", ["tau", "thruster"])
def test_aarch64_under_qemu_equals_native(variant: str) -> None:
    F = mpc_function("voyager", _deployed(variant))
    bundle = Bundle(f"test_mpc_voyager_{variant}", [F])
    native = build(bundle, target="native")
    arm = build(bundle, target="aarch64")
    assert arm.manifest["arch"] == "aarch64"
    samples = _samples(F, "voyager", 10, seed=2)
    batch = {F.name(): {k: np.stack([np.ravel(s[k]) for s in samples]) for k in F.name_in()}}
    got_arm = evaluate_with_driver(arm.directory, batch)[F.name()]  # qemu-aarch64
    got_nat = evaluate_with_driver(native.directory, batch)[F.name()]
    # w_next = [primal; QP slacks; QP multipliers]: the multipliers of degenerate active rows
    # (a rate limit and a force limit met at once) are not unique, and the two builds' rounding
    # (aarch64 contracts a*b+c into fused multiply-adds) picks different ones at ~1e-8; they
    # only seed the next QP's starting point. The same holds for the held input u_N (shifted
    # into w_next's last two stages) and its stage's QP slacks: its cost is only the rate term
    # to u_{N-1}, so when u_{N-1} sits on a bound u_N's bound row is active with a zero
    # multiplier (no strict complementarity) and the interior point leaves it determined to
    # ~1e-12 only (measured: 1.2e-12 against <= 1e-15 for every other entry). To 1e-9.
    # Everything else to 1e-12.
    ocp = build_ocp("voyager", _deployed(variant))
    N, nzw, nc, m = ocp.N, ocp.nzw, ocp.nc, ocp.m
    n_lam = nc * (N + 1)
    held = np.concatenate(
        [j * nzw + 6 + np.arange(m) for j in (N - 1, N)]
        + [ocp.nw + j * nc + np.arange(nc) for j in (N - 1, N)]
    )
    for i in range(len(samples)):
        arm_i = {k: np.ravel(v[i]) for k, v in got_arm.items()}
        nat_i = {k: np.ravel(v[i]) for k, v in got_nat.items()}
        for d in (arm_i, nat_i):
            d["lam"] = d["w_next"][-n_lam:]
            d["held"] = d["w_next"][held]
            d["w_next"] = np.delete(d["w_next"][:-n_lam], held)
        lam_arm, lam_nat = arm_i.pop("lam"), nat_i.pop("lam")
        held_arm, held_nat = arm_i.pop("held"), nat_i.pop("held")
        _assert_close(arm_i, nat_i, 1e-12, f"{F.name()} sample {i} aarch64")
        _assert_close({"held": held_arm}, {"held": held_nat}, 1e-9, f"{F.name()} sample {i}")
        _assert_close({"lam": lam_arm}, {"lam": lam_nat}, 1e-6, f"{F.name()} sample {i} aarch64")
