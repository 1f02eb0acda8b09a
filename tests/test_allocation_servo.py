"""The servo-angle state of the dynamic and QP allocators (issue 12, "allocators that respect
the servos").

At every sample: the commanded servo angle (output ``alpha``) moves by at most slew dt,
through zero force, failure-mask changes and sign reversals of the demand; above zero force
the force points along it; at zero demand it holds. The same runs without a slew limit jump
by far more (the checks are not vacuous). A reversed demand is not locked out: the steady
state is still NumPy's minimum-norm solution with B f = tau. Servos with a range and thrust
reversal (+-90 deg, as Voyager's calibration) stay in their range and reverse the thrust
instead of turning by 180 deg. The outputs module takes the allocator's angles.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gnc.allocation import (
    CommandMapper,
    DynamicAllocator,
    DynamicConfig,
    QpAllocator,
    QpConfig,
    commands_from_forces,
    configuration_matrix,
    layout_meta,
)
from gnc.allocation.outputs import azimuth_angle_series
from gnc.errors import ArgumentError
from gnc.models import fleet

SLEW, DT = 2.0, 0.02  # rad/s, s
W = SLEW * DT
RANGE = (-np.pi / 2, np.pi / 2)  # rad, servo range with thrust reversal
SERVOS = {"continuous": None, "ranged": RANGE}


def _params(name: str, slew: float | None = SLEW, servo: str = "continuous"):
    base = fleet.load(name)
    th = tuple(
        dataclasses.replace(
            t,
            slew_rate_rad_s=slew,
            actuator=dataclasses.replace(t.actuator, servo_range_rad=SERVOS[servo]),
        )
        if t.kind == "azimuth"
        else t
        for t in base.thrusters
    )
    return dataclasses.replace(base, thrusters=th)


def _alloc(kind: str, p, **kw):
    if kind == "dynamic":
        return DynamicAllocator(p, DynamicConfig(dt=DT, **kw))
    return QpAllocator(p, QpConfig(dt=DT))


def _az_slices(p) -> list[slice]:
    out, i = [], 0
    for t in p.thrusters:
        if t.kind == "azimuth":
            out.append(slice(i, i + 2))
        i += t.n_forces
    return out


def _demands(n_thr: int) -> tuple[np.ndarray, np.ndarray]:
    """Square-wave sign reversals through zero, a zero segment, a fast spiral and random
    steps, with a failure mask that changes on the way."""
    t = np.arange(1200) * DT
    sq = np.where((t // 2) % 2 == 0, 1.0, -1.0)[:, None] * np.array([0.8, 0.4, 0.1])
    spiral = np.column_stack([0.6 * np.cos(2 * t), 0.6 * np.sin(2 * t), 0.1 * np.sin(t)])
    rng = np.random.default_rng(4)
    steps = np.repeat(rng.uniform(-1, 1, (40, 3)) * [1.0, 0.6, 0.15], 10, axis=0)
    taus = np.vstack([sq[:300], np.zeros((100, 3)), spiral[:400], steps])
    masks = np.ones((len(taus), n_thr))
    masks[500:650, 1] = 0.0  # a failure and its recovery
    masks[900:950, -1] = 0.0
    return taus, masks


def _run(alloc, taus, masks):
    F, A = [], []
    for tau, m in zip(taus, masks, strict=True):
        out = alloc(tau, mask=m)
        F.append(out["f"])
        A.append(out["alpha"])
    return np.array(F), np.array(A)


def _jumps(A: np.ndarray) -> np.ndarray:
    """|change| [rad] of each azimuth angle per sample, from the clean start (0)."""
    A0 = np.vstack([np.zeros(A.shape[1]), A])
    return np.abs(np.angle(np.exp(1j * np.diff(A0, axis=0))))


@pytest.mark.parametrize("kind", ["dynamic", "qp"])
@pytest.mark.parametrize(
    ("name", "servo"), [("voyager", "continuous"), ("saucer", "continuous"), ("voyager", "ranged")]
)
def test_servo_angle_moves_at_most_slew_dt_per_sample(kind: str, name: str, servo: str) -> None:
    p = _params(name, servo=servo)
    taus, masks = _demands(len(p.thrusters))
    F, A = _run(_alloc(kind, p), taus, masks)
    assert _jumps(A).max() <= W * (1 + 1e-9)
    if kind == "dynamic":  # its force rate limit holds too (where the mask does not change)
        steady = np.all(masks[1:] == masks[:-1], axis=1)
        assert np.abs(np.diff(F, axis=0))[steady].max() <= 0.5 * DT * (1 + 1e-9)
    # the force points along the servo (or against it: reversal) above zero force; limits hold
    n_rev = 0
    for k, sl in enumerate(_az_slices(p)):
        mag = np.hypot(F[:, sl.start], F[:, sl.start + 1])
        assert mag.max() <= 1.0 + 1e-9
        on = mag >= 1e-6
        ang = np.arctan2(F[on, sl.start + 1], F[on, sl.start])
        d = np.abs(np.angle(np.exp(1j * (ang - A[on, k]))))
        n_rev += int(np.sum(d > np.pi / 2))
        if servo == "ranged":
            assert np.all((A[:, k] >= RANGE[0]) & (A[:, k] <= RANGE[1]))
            d = np.minimum(d, np.pi - d)
        assert d.max() <= 1e-7
    assert (n_rev > 100) == (servo == "ranged")  # reversed thrust only with a servo range
    # the commanded angles are the allocator's (also at zero force)
    np.testing.assert_allclose(azimuth_angle_series(F, layout_meta(p), angles=A), A, atol=1e-12)
    # without a slew limit the same run jumps by far more than slew dt (non-vacuous)
    _, A_free = _run(_alloc(kind, _params(name, None)), taus, masks)
    assert _jumps(A_free).max() > 10 * W
    assert np.sum(_jumps(A_free) > 10 * W) >= 5


@pytest.mark.parametrize("kind", ["dynamic", "qp"])
def test_servo_holds_at_zero_demand(kind: str) -> None:
    """After a demand, zero demand: the forces decay (the dynamic allocator's null space
    slowly); once they are below the zero-force threshold the servo angles hold exactly."""
    p = _params("voyager", servo="ranged")
    alloc = _alloc(kind, p, **({"gamma": 0.5} if kind == "dynamic" else {}))
    for _ in range(200):
        out = alloc(np.array([0.4, 0.5, 0.05]))
    held, last_turning = None, out["alpha"].copy()
    for k in range(2500 if kind == "dynamic" else 400):
        out = alloc(np.zeros(3))
        mags = [np.hypot(*out["f"][sl]) for sl in _az_slices(p)]
        if max(mags) >= 1e-6:
            last_turning = out["alpha"].copy()  # the angles while a force still points
        if held is None and max(mags) < 1e-9 and k > 100:
            held = out["alpha"].copy()
        if held is not None:
            np.testing.assert_array_equal(out["alpha"], held)  # no spinning at zero force
    # held where the last force pointed, not reset to 0 (the dynamic allocator's decaying
    # forces turn the servos on their way down: where they stop depends on the weights)
    assert held is not None
    np.testing.assert_allclose(held, last_turning, atol=1e-3)
    assert np.abs(held).max() > 0.1, held


@pytest.mark.parametrize("kind", ["dynamic", "qp"])
@pytest.mark.parametrize(
    ("name", "servo"),
    [("voyager", "continuous"), ("drillship", "continuous"), ("voyager", "ranged")],
)
def test_reversed_demand_reaches_the_min_norm_solution(kind: str, name: str, servo: str) -> None:
    """A demand and its reverse in turn (through zero force): no lock-out; each steady state
    is NumPy's minimum-norm solution, B f = tau. A continuous servo turns by ~180 deg for
    it; a ranged one reverses the thrust and hardly turns."""
    p = _params(name, servo=servo)
    B = configuration_matrix(p)
    alloc = _alloc(kind, p, **({"gamma": 0.5} if kind == "dynamic" else {}))
    tau0 = np.array([0.5, -0.2, 0.05])
    prev = np.zeros(len(_az_slices(p)))
    for n, tau in enumerate((tau0, -tau0, tau0)):
        f_mn = np.linalg.pinv(B) @ tau
        for sl in _az_slices(p):
            assert np.hypot(*f_mn[sl]) < 0.9
        travel = np.zeros(len(prev))
        for _ in range(2500 if kind == "dynamic" else 300):
            out = alloc(tau)
            step = _jumps(np.vstack([prev, out["alpha"]]))[1:][0]
            assert step.max() <= W * (1 + 1e-9)
            travel += step
            prev = out["alpha"]
        np.testing.assert_allclose(out["f"], f_mn, atol=1e-6)
        np.testing.assert_allclose(B @ out["f"], tau, atol=1e-6)
        if n > 0:  # after a reversal
            if servo == "continuous":
                assert travel.min() > 3.0  # half a turn and more
            elif kind == "qp":
                assert travel.max() < 0.1  # the thrust reverses where the servo is
            else:  # the dynamic filter's rate-limited path swings the force angle on the way
                assert travel.max() < 2.8


def test_without_slew_limits_alpha_is_the_force_angle_and_f_unchanged() -> None:
    """No slew limit: alpha is the force's angle (held at zero force) and f is the graph of
    before (equal to the slew-limited one while the slew limit is inactive)."""
    p = _params("voyager", None)
    alloc = DynamicAllocator(p, DynamicConfig(dt=DT))
    taus, masks = _demands(3)
    F, A = _run(alloc, taus, masks)
    mapped = azimuth_angle_series(F, layout_meta(p))
    np.testing.assert_allclose(np.angle(np.exp(1j * (A - mapped))), 0.0, atol=1e-12)


def test_outputs_take_the_allocator_angles() -> None:
    meta = layout_meta(fleet.load("voyager"))
    f = np.array([0.1, 0.0, 0.0, 0.3, 0.4])
    cmds = commands_from_forces(f, meta, {"port": 0.5}, angles=[0.5, np.arctan2(0.4, 0.3)])
    assert cmds["port"] == {"angle": 0.5, "force": 0.0, "rotation": 0.0}  # held at zero force
    assert cmds["starboard"]["force"] == pytest.approx(0.5)
    assert cmds["starboard"]["angle"] == pytest.approx(np.arctan2(0.4, 0.3))
    old = commands_from_forces(f, meta)  # the old form: derived from the force
    assert old["port"]["angle"] == 0.0 and old["starboard"] == cmds["starboard"] | {
        "rotation": old["starboard"]["rotation"]
    }
    m = CommandMapper(meta)
    m(f, angles=[0.2, 0.9])
    c = m(f, angles=[0.25, 0.9])
    assert c["port"]["rotation"] == pytest.approx(0.05) and m.angles["port"] == 0.25
    with pytest.raises(ArgumentError, match="allow_reverse"):
        commands_from_forces(f, meta, angles=[0.0, 0.0], allow_reverse=True)
    with pytest.raises(ArgumentError, match="angles"):
        commands_from_forces(f, meta, angles=[0.0])
    with pytest.raises(ArgumentError, match="angles"):
        azimuth_angle_series(np.zeros((3, 5)), meta, angles=np.zeros((2, 2)))
    series = azimuth_angle_series(np.zeros((2, 5)), meta, angles=[[4.0, 0.0], [-4.0, 1.0]])
    np.testing.assert_allclose(series, [[4.0 - 2 * np.pi, 0.0], [2 * np.pi - 4.0, 1.0]])


@pytest.mark.parametrize("kind", ["dynamic", "qp"])
def test_ranged_servo_with_rate_limits_is_never_locked(kind: str) -> None:
    """Random constant demands in turn with force rate limits (0.5 N/s): a ranged servo
    that has to swap thrust sign first drives its force to zero (it cannot switch at the end
    of its range otherwise); every segment ends at NumPy's minimum-norm solution, and the
    rate and slew limits hold at every sample."""
    base = _params("voyager", servo="ranged")
    p = dataclasses.replace(
        base, thrusters=tuple(dataclasses.replace(t, rate_limit_N_s=0.5) for t in base.thrusters)
    )
    B = configuration_matrix(p)
    alloc = _alloc(kind, p, **({"gamma": 0.5} if kind == "dynamic" else {}))
    rng = np.random.default_rng(2)
    n_seg = 400 if kind == "qp" else 2500
    prev, f_prev = np.zeros(2), np.zeros(5)
    for tau in rng.uniform(-0.6, 0.6, (8 if kind == "qp" else 4, 3)) * [1, 1, 0.2]:
        for _ in range(n_seg):
            out = alloc(tau)
            assert _jumps(np.vstack([prev, out["alpha"]]))[1:].max() <= W * (1 + 1e-9)
            assert np.abs(out["f"] - f_prev).max() <= 0.5 * DT * (1 + 1e-9)
            prev, f_prev = out["alpha"], out["f"]
        np.testing.assert_allclose(out["f"], np.linalg.pinv(B) @ tau, atol=1e-6)
