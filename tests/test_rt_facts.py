"""One home for each run-time fact (issue 17), checked against what it must agree with.

- ``gnc.rt.modes.Mode``: each code selects, in the compiled fused tick, the controller whose
  references alone move the commanded load (a behavioural signature, not a copy of the
  codes); ``ObserverKind`` names the bundle's ticks and their observer state sizes.
- ``gnc.rt.kinematics`` / ``gnc.symbolic.Rz``: the 3 DOF rotation against its closed form
  (composition ``R(a) R(b) = R(a + b)``, orthogonality, the value at ``psi = pi/2``), the
  velocity maps against ``R(psi) nu`` and dead reckoning against the exact circle.
- ``gnc.rt.angles.wrap_angle`` and ``gnc.symbolic.ssa``: the documented ranges at the
  boundaries ``-pi, pi, 3 pi, -3 pi, 0`` and at the floats next to ``+-pi``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from gnc.errors import ArgumentError
from gnc.rt import runtime
from gnc.rt.angles import wrap_angle
from gnc.rt.kinematics import Rz, body_to_ned, dead_reckon, ned_to_body
from gnc.rt.modes import Mode, ObserverKind
from gnc.rt.stack import ControlStack
from gnc.symbolic import Rz as Rz_sx
from gnc.symbolic import ssa

PI = np.pi

# ----------------------------------------------------------------------------- modes

X_TRUE = np.array([0.1, 0.1, 0.05, 0.1, 0.0, 0.01])
#: References of every controller, each away from the state, so each moves its own load.
REFS = {
    "eta_r": np.array([0.5, -0.3, 0.2]),
    "nu_d": np.array([0.2, 0.05, 0.02]),
    "nu_d_dot": np.zeros(3),
    "tau_manual": np.array([1.2, -0.4, 0.25]),
    "wp_from": np.array([0.0, 0.0]),
    "wp_to": np.array([5.0, 2.0]),
    "U_d": np.array([0.3]),
}
#: One perturbation per reference group (the controller that reads it).
PERTURB = {
    "dp": {"eta_r": np.array([-0.4, 0.6, -0.3])},
    "velocity": {"nu_d": np.array([-0.1, 0.08, -0.03])},
    "manual": {"tau_manual": np.array([-0.9, 0.7, -0.2])},
    "path": {"wp_to": np.array([4.0, -2.0]), "U_d": np.array([0.15])},
}
#: The reference group each mode's load must follow (path: the LOS segment and speed).
FOLLOWS = {Mode.DP: "dp", Mode.VELOCITY: "velocity", Mode.MANUAL: "manual", Mode.PATH: "path"}


@pytest.fixture(scope="module")
def rt(voyager_library):
    return runtime.load(voyager_library)


def _one_tick(rt, mode: Mode, refs: dict) -> tuple[np.ndarray, float]:
    """``tau_cmd`` of one compiled tick in ``mode`` and the multiplexer's remembered code."""
    stack = ControlStack(rt, observer="truth", mode=mode.label)
    stack.reset(X_TRUE[:3], X_TRUE[3:])
    out = stack.tick(x_true=X_TRUE, commands=False, **refs)
    return out.tau_cmd.copy(), float(stack.state_part("m_mux")[0])


@pytest.mark.parametrize("mode", list(FOLLOWS))  # mpc, mpc_path: MPC bundles, test_mpc_*
def test_each_mode_code_selects_its_controller_in_the_compiled_tick(rt, mode: Mode) -> None:
    tau, remembered = _one_tick(rt, mode, REFS)
    assert remembered == float(int(mode))  # the mux's state holds the code it selected
    assert np.all(np.isfinite(tau)) and np.linalg.norm(tau) > 1e-6
    for group, change in PERTURB.items():
        tau_p, _ = _one_tick(rt, mode, {**REFS, **change})
        moved = not np.allclose(tau_p, tau, rtol=0.0, atol=1e-9)
        assert moved == (group == FOLLOWS[mode]), (mode, group, tau, tau_p)
    if mode is Mode.MANUAL:  # started in the mode: no blend offset, the load passes through
        np.testing.assert_allclose(tau, REFS["tau_manual"], rtol=0.0, atol=1e-12)


def test_bundle_modes_and_observer_kinds_are_the_enums(rt) -> None:
    from gnc.tick import OBSERVER_STATE_SIZE

    assert dict(rt.manifest.modes) == Mode.codes()
    codes = {"dp": 0, "velocity": 1, "manual": 2, "path": 3, "mpc": 4, "mpc_path": 5}
    assert Mode.codes() == codes
    assert set(OBSERVER_STATE_SIZE) == set(ObserverKind)
    for kind in ObserverKind:
        stack = ControlStack(rt, observer=kind.value)
        assert stack.tick_name == f"voyager_3dof_tick_{kind.value}"
        assert stack.state_part("obs").size == OBSERVER_STATE_SIZE[kind]
    stack = ControlStack(rt, observer="truth", mode=Mode.PATH)
    assert stack.mode == "path"
    stack.set_mode(Mode.VELOCITY)
    assert stack.mode == "velocity"


def test_mode_and_observer_names_are_parsed_with_one_line_errors(rt) -> None:
    assert [Mode.parse(n) for n in Mode.labels()] == list(Mode)
    assert [ObserverKind.parse(n) for n in ObserverKind.labels()] == list(ObserverKind)
    assert f"x_{ObserverKind.PASSIVE}" == "x_passive" == f"x_{ObserverKind.PASSIVE!s}"
    msg = (
        "mode must be one of 'dp', 'velocity', 'manual', 'path', 'mpc', 'mpc_path', "
        "got 'Velocity'"
    )
    with pytest.raises(ArgumentError, match=f"^{msg}$"):
        Mode.parse("Velocity")
    kinds = "observer must be one of 'ekf', 'passive', 'truth', got 'kalman'"
    with pytest.raises(ArgumentError, match=f"^{kinds}$"):
        ObserverKind.parse("kalman")
    with pytest.raises(ArgumentError, match=msg):
        ControlStack(rt, observer="truth").set_mode("Velocity")
    with pytest.raises(ArgumentError, match="got 1"):
        Mode.parse(1)  # type: ignore[arg-type]  # codes are not names


# ----------------------------------------------------------------------------- kinematics


def test_rotation_closed_form_composition_and_orthogonality() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-10.0, 10.0, (2, 200))
    Ra, Rb, Rab = Rz(a), Rz(b), Rz(a + b)
    assert Ra.shape == (200, 3, 3) and Rz(0.3).shape == (3, 3)
    np.testing.assert_allclose(Ra @ Rb, Rab, rtol=0.0, atol=1e-12)
    eye = np.broadcast_to(np.eye(3), Ra.shape)
    np.testing.assert_allclose(Ra @ Ra.transpose(0, 2, 1), eye, rtol=0.0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.det(Ra), 1.0, rtol=0.0, atol=1e-14)
    np.testing.assert_allclose(Rz(PI / 2), [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-16)
    np.testing.assert_allclose(Rz(-a), Ra.transpose(0, 2, 1), atol=0.0)


def test_velocity_maps_are_R_and_its_transpose() -> None:
    rng = np.random.default_rng(4)
    psi, nu = rng.uniform(-7.0, 7.0, 300), rng.normal(size=(300, 3))
    ned = body_to_ned(psi, nu)
    np.testing.assert_allclose(ned, np.einsum("nij,nj->ni", Rz(psi), nu), rtol=0.0, atol=1e-14)
    np.testing.assert_allclose(ned_to_body(psi, ned), nu, rtol=0.0, atol=1e-14)
    RT_nu = np.einsum("nji,nj->ni", Rz(psi), nu)
    np.testing.assert_allclose(ned_to_body(psi, nu), RT_nu, rtol=0.0, atol=1e-14)
    # heading east (psi = 90 deg), surge forward: the vessel moves east; sway (starboard): south
    np.testing.assert_allclose(body_to_ned(PI / 2, [1.0, 0.0, 0.0]), [0.0, 1.0, 0.0], atol=1e-16)
    np.testing.assert_allclose(body_to_ned(PI / 2, [0.0, 1.0, 0.0]), [-1.0, 0.0, 0.0], atol=1e-16)
    # one heading for many vectors broadcasts
    assert body_to_ned(0.4, nu).shape == (300, 3)


def test_symbolic_rotation_is_the_numpy_one_with_structural_zeros() -> None:
    for sym in (ca.SX, ca.MX):
        p, v = sym.sym("psi"), sym.sym("v", 3)
        R = Rz_sx(p)
        assert R.sparsity().nnz() == 5  # no stored zeros: no 0 * v terms
        f = ca.Function("f", [p, v], [R, R @ v, R.T @ v])
        for psi in (-3.0, -PI / 2, 0.0, 0.7, PI):
            Rs, bn, nb = (np.array(o) for o in f(psi, [1.0, 2.0, np.inf]))
            np.testing.assert_allclose(Rs, Rz(psi), rtol=0.0, atol=1e-16)
            np.testing.assert_allclose(bn[:2, 0], body_to_ned(psi, [1.0, 2.0, 0.0])[:2], atol=1e-15)
            np.testing.assert_allclose(nb[:2, 0], ned_to_body(psi, [1.0, 2.0, 0.0])[:2], atol=1e-15)


def test_dead_reckoning_follows_the_exact_turning_circle() -> None:
    U, r, T = 0.3, 0.2, 10.0  # [m/s], [rad/s], [s]
    t_exact = np.linspace(0.0, T, 6)
    rt_ = r * t_exact
    exact = np.column_stack([U / r * np.sin(rt_), U / r * (1 - np.cos(rt_)), rt_])
    errs = []
    for dt in (0.02, 0.01):
        n = round(T / dt) + 1
        eta = dead_reckon([0.0, 0.0, 0.0], np.tile([U, 0.0, r], (n, 1)), dt)
        assert eta.shape == (n, 3)
        errs.append(np.abs(eta[:: round(2.0 / dt)] - exact).max())
    assert errs[1] < 5e-3 and errs[0] / errs[1] == pytest.approx(2.0, rel=0.05)  # Euler: O(dt)
    line = dead_reckon([1.0, 2.0, PI / 2], np.tile([0.5, 0.0, 0.0], (5, 1)), 0.1)
    np.testing.assert_allclose(line[-1], [1.0, 2.2, PI / 2], atol=1e-15)
    with pytest.raises(ArgumentError, match="at least one sample"):
        dead_reckon([0.0, 0.0, 0.0], np.zeros((0, 3)), 0.1)


# ----------------------------------------------------------------------------- angles

BOUNDARIES = np.array([-PI, PI, 3 * PI, -3 * PI, 0.0, 5 * PI, 2 * PI])


def test_wrap_angle_ranges_at_the_boundaries() -> None:
    lower = [wrap_angle(float(a)) for a in BOUNDARIES]
    upper = [wrap_angle(float(a), upper=True) for a in BOUNDARIES]
    assert lower == [-PI, -PI, -PI, -PI, 0.0, -PI, 0.0]  # [-pi, pi)
    assert upper == [PI, PI, PI, PI, 0.0, PI, 0.0]  # (-pi, pi]
    np.testing.assert_array_equal(wrap_angle(BOUNDARIES), lower)
    np.testing.assert_array_equal(wrap_angle(BOUNDARIES, upper=True), upper)
    # the floats next to +-pi: the rounding of the modulo must not leave the range
    near = np.array([np.nextafter(-PI, -np.inf), np.nextafter(-PI, 0.0), np.nextafter(PI, 0.0),
                     np.nextafter(PI, np.inf)])  # fmt: skip
    for a in near:
        assert -PI <= wrap_angle(float(a)) < PI and -PI < wrap_angle(float(a), upper=True) <= PI


def test_wrap_angle_is_congruent_in_range_and_scalar_equals_array() -> None:
    rng = np.random.default_rng(5)
    a = np.concatenate([rng.uniform(-50.0, 50.0, 20000), rng.uniform(-1e4, 1e4, 2000)])
    for upper in (False, True):
        w = wrap_angle(a, upper=upper)
        assert w.shape == a.shape
        if upper:
            assert np.all(w > -PI) and np.all(w <= PI)
        else:
            assert np.all(w >= -PI) and np.all(w < PI)
        np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-11)
        np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-11)
        np.testing.assert_array_equal([wrap_angle(float(v), upper=upper) for v in a[:500]], w[:500])
    assert isinstance(wrap_angle(np.float64(4.0)), float)
    assert wrap_angle(np.zeros((2, 3))).shape == (2, 3)


def test_symbolic_ssa_range_and_agreement_with_wrap_angle() -> None:
    x = ca.SX.sym("x")
    f = ca.Function("ssa", [x], [ssa(x)])
    got = np.array([float(f(a)) for a in BOUNDARIES])
    # atan2's range [-pi, pi], to the rounding of sin(a) and cos(a) (exact at +-pi)
    assert np.all(np.abs(got) <= PI) and got[0] == -PI and got[1] == PI
    np.testing.assert_allclose(got, [-PI, PI, PI, -PI, 0.0, PI, 0.0], rtol=0.0, atol=1e-15)
    rng = np.random.default_rng(6)
    a = rng.uniform(-40.0, 40.0, 3000)
    s = np.array(f.map(a.size)(a)).ravel()
    assert np.all(np.abs(s) <= PI)
    np.testing.assert_allclose(s, wrap_angle(a), rtol=0.0, atol=1e-12)  # away from +-pi
