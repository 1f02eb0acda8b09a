"""Bad input raises clear typed errors; the fleet catalogue holds the published particulars."""

from __future__ import annotations

import numpy as np
import pytest

from gnc.errors import ArgumentError, DimensionError, ParameterError, SingularityError
from gnc.models import (
    RigidBody,
    Thruster,
    VesselModel,
    VesselParams,
    check_state,
    fleet,
    linearize,
    rk4,
    shoebox,
    simulate,
)

# DESIGN.md's table: m [kg], L, B, T [m].
PUBLISHED = {
    "enterprise": (14.1, 1.105, 0.248, 0.07),
    "saucer": (3.8, 0.396, 0.396, 0.03),
    "drillship": (92.7, 2.444, 0.423, 0.110),
    "voyager": (13.7, 0.99, 0.312, 0.098),
}


@pytest.mark.parametrize("vessel", sorted(PUBLISHED))
def test_fleet_particulars(vessel: str) -> None:
    p = fleet.load(vessel)
    assert (p.m, p.L, p.B, p.T) == PUBLISHED[vessel]
    m = p.m
    assert p.M_RB[3, 3] == pytest.approx(m * (p.B**2 + p.T**2) / 12)
    assert p.M_RB[5, 5] == pytest.approx(m * (p.L**2 + p.B**2) / 12)
    assert np.diag(p.M_A)[:3] / m == pytest.approx([0.2, 1.0, 1.0])
    assert np.diag(p.D)[0] == pytest.approx(0.25 * m)
    assert p.restoring.GM_T == pytest.approx(p.B**2 / (12 * p.T))


def test_fleet_lists_four_vessels_and_voyager_layout() -> None:
    assert fleet.names() == ["drillship", "enterprise", "saucer", "voyager"]
    p = fleet.load("voyager")
    tunnel = p.thruster("tunnel")
    assert tunnel.kind == "fixed" and tunnel.position.tolist() == [0.3875, 0.0, 0.0]
    assert tunnel.direction.tolist() == [0.0, 1.0, 0.0]
    assert [t.kind for t in p.thrusters] == ["fixed", "azimuth", "azimuth"]
    assert p.thruster("port").position.tolist() == [-0.4574, -0.055, 0.0]
    e = fleet.load("enterprise")
    assert e.thruster("tunnel").force_max_N == 0.5 and e.thruster("vsp_port").kind == "vectored"
    s = fleet.load("saucer")
    assert all(t.assumption for t in s.thrusters)
    assert np.allclose([np.hypot(*t.position[:2]) for t in s.thrusters], 0.15)
    with pytest.raises(ParameterError, match="unknown vessel 'titanic'; the fleet has: drillship"):
        fleet.load("titanic")


def test_user_vessel_file(tmp_path) -> None:
    f = tmp_path / "mine.toml"
    f.write_text(
        'name = "mine"\n[hull]\nL = 1.0\nB = 0.3\nT = 0.1\n[shoebox]\n'
        "damping_rates = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\n"
    )
    p = fleet.load(str(f))
    assert p.m == pytest.approx(30.0) and p.D[0, 0] == pytest.approx(15.0)
    f.write_text('name = "mine"\n[hull]\nL = 1.0\nB = 0.3\nT = 0.1\n[shoebox]\ndampign = 1\n')
    with pytest.raises(ParameterError, match="unknown key \\[shoebox\\] dampign"):
        fleet.load(str(f))


def test_negative_dimensions_are_refused() -> None:
    with pytest.raises(ParameterError, match="B must be positive, got -0.3"):
        shoebox("box", 1.0, -0.3, 0.1)
    with pytest.raises(ParameterError, match="mass must be positive"):
        shoebox("box", 1.0, 0.3, 0.1, mass=0.0)


def test_non_spd_mass_matrix_is_refused() -> None:
    p = fleet.load("voyager")
    M_A = np.array(p.M_A)
    M_A[1, 1] = -2.0 * p.m
    with pytest.raises(ParameterError, match="M_A must be positive semidefinite"):
        shoebox("box", 1.0, 0.3, 0.1, M_A=M_A)
    with pytest.raises(ParameterError, match="I_g must be positive definite"):
        RigidBody(m=1.0, r_g=np.zeros(3), I_g=np.diag([1.0, -1.0, 1.0]))
    with pytest.raises(ParameterError, match="I_g must be symmetric"):
        RigidBody(m=1.0, r_g=np.zeros(3), I_g=np.array([[1.0, 0.5, 0], [0, 1.0, 0], [0, 0, 1.0]]))
    with pytest.raises(ParameterError, match="D must be positive semidefinite"):
        VesselParams(
            name="x",
            display_name="x",
            L=1,
            B=1,
            T=1,
            rigid_body=p.rigid_body,
            M_A=p.M_A,
            D=-np.eye(6),
        )


def test_bad_thrusters_are_refused() -> None:
    with pytest.raises(
        ParameterError, match="kind must be one of 'fixed', 'azimuth', 'vectored', got 'jet'"
    ):
        Thruster(name="a", kind="jet", position=np.zeros(3))
    with pytest.raises(ParameterError, match="direction must be a unit vector"):
        Thruster(name="a", kind="fixed", position=np.zeros(3), direction=np.array([1.0, 1.0, 0.0]))
    with pytest.raises(ParameterError, match="position must have shape"):
        Thruster(name="a", kind="fixed", position=np.zeros(2))


def test_nan_and_wrong_shape_input_is_refused() -> None:
    model = VesselModel(fleet.load("voyager"), dof=3)
    with pytest.raises(ArgumentError, match="tau must be finite, got nan at index 1"):
        simulate(model, tau=[1.0, np.nan, 0.0], duration=1.0, dt=0.1)
    with pytest.raises(DimensionError, match=r"tau must be \(3,\), got \(6,\)"):
        simulate(model, tau=np.zeros(6), duration=1.0, dt=0.1)
    with pytest.raises(ArgumentError, match="not a whole number of steps"):
        simulate(model, tau=np.zeros(3), duration=1.05, dt=0.1)
    with pytest.raises(ArgumentError, match="dt must be positive"):
        rk4(model, -0.1)
    with pytest.raises(ArgumentError, match="dof must be one of 3, 6, got 4"):
        VesselModel(fleet.load("voyager"), dof=4)


def test_euler_singularity_is_guarded() -> None:
    model = VesselModel(fleet.load("voyager"), dof=6)
    x = np.zeros(12)
    x[4] = np.pi / 2
    with pytest.raises(SingularityError, match="Euler-angle singularity"):
        check_state(model, x)
    with pytest.raises(SingularityError):
        simulate(model, tau=np.zeros(6), duration=1.0, dt=0.1, x0=x)
    with pytest.raises(SingularityError):
        linearize(model, x)
    # The generated function gives NaN there, never a large wrong number.
    x[4] = np.pi / 2 - 1e-5
    assert np.all(np.isnan(np.array(model.dynamics(x, np.zeros(6), np.zeros(3)))))
    # Away from it, the same state is fine.
    x[4] = 0.3
    assert np.all(np.isfinite(np.array(model.dynamics(x, np.zeros(6), np.zeros(3)))))
    # A trajectory that pitches into the singularity stops with an error, not garbage.
    x0 = np.zeros(12)
    x0[10] = 3.0  # pitch rate [rad/s]
    p = shoebox("noflip", 0.99, 0.312, 0.098, GM_L=0.0, damping_rates=(0.0,) * 6)
    with pytest.raises(SingularityError, match="left the model's domain"):
        simulate(VesselModel(p, dof=6), tau=np.zeros(6), duration=5.0, dt=0.01, x0=x0)
