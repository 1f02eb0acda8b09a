"""Wind loads (gnc.hydro.wind) against the closed form, and in the hifi plant's dynamics.

Oracles: the constant-coefficient model evaluated by hand for head, beam and quartering winds
and for a hull moving through still air (Fossen 2021, sec. 10.1); in the plant, the change of
the acceleration equals ``(M_RB + M_A)^-1 tau_wind`` (the load enters linearly).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gnc.errors import ArgumentError
from gnc.hydro.wind import WIND_SIZE, WindState, wind_load

WIND = WindState(speed=2.0, direction=0.0, A_F=0.06, A_L=0.35, L_oa=2.6, c_x=0.7, c_y=0.8,
                 c_n=0.1)  # fmt: skip
RHO_A = 1.225


def test_head_beam_and_quartering_winds():
    V = WIND.speed
    q = 0.5 * RHO_A * V**2
    # head wind: bow south, wind blowing north (from ahead): pushed aft, no side load
    X, Y, N = wind_load(WIND.vector(), math.pi, 0.0, 0.0)
    assert X == pytest.approx(-q * 0.7 * 0.06) and abs(Y) < 1e-12 and abs(N) < 1e-12
    head = WindState(**{**WIND.__dict__, "direction": math.pi})  # bow north, blowing south
    assert wind_load(head.vector(), 0.0, 0.0, 0.0) == pytest.approx((X, Y, N), abs=1e-12)
    # from astern (bow north, blowing north): pushed ahead
    X, Y, N = wind_load(WIND.vector(), 0.0, 0.0, 0.0)
    assert X == pytest.approx(q * 0.7 * 0.06) and abs(Y) < 1e-12 and abs(N) < 1e-12
    # beam wind from port (blowing east, bow north): pushed to starboard, no yaw moment
    beam = WindState(**{**WIND.__dict__, "direction": math.pi / 2})
    X, Y, N = wind_load(beam.vector(), 0.0, 0.0, 0.0)
    assert abs(X) < 1e-12 and Y == pytest.approx(q * 0.8 * 0.35) and abs(N) < 1e-12
    # from the port bow (blowing south-east): gamma = 45 deg, the full closed form
    quarter = WindState(**{**WIND.__dict__, "direction": 3 * math.pi / 4})
    X, Y, N = wind_load(quarter.vector(), 0.0, 0.0, 0.0)
    g = math.pi / 4
    np.testing.assert_allclose(
        [X, Y, N],
        [-q * 0.7 * math.cos(g) * 0.06, q * 0.8 * math.sin(g) * 0.35,
         q * 0.1 * math.sin(2 * g) * 0.35 * 2.6],
        rtol=1e-12,
    )  # fmt: skip


def test_relative_wind_of_a_moving_hull():
    """A hull moving ahead at u through still air feels a head wind of speed u."""
    calm = WindState(**{**WIND.__dict__, "speed": 0.0})
    X, Y, N = wind_load(calm.vector(), 0.3, 0.5, 0.0)
    assert X == pytest.approx(-0.5 * RHO_A * 0.5**2 * 0.7 * 0.06) and abs(Y) + abs(N) < 1e-12
    assert wind_load(calm.vector(), 0.3, 0.0, 0.0) == (0.0, 0.0, 0.0)


def test_wind_checks_and_scenario():
    with pytest.raises(ArgumentError, match="wind.A_F"):
        WindState(speed=1.0, direction=0.0, A_F=0.0, A_L=0.3, L_oa=2.0)
    with pytest.raises(ArgumentError, match="wind.speed"):
        WindState(speed=-1.0, direction=0.0, A_F=0.1, A_L=0.3, L_oa=2.0)
    from gnc.sim.plant import PlantConfig
    from gnc.sim.scenario import Scenario, four_corner

    base = four_corner("drillship")
    with pytest.raises(ArgumentError, match="hifi"):
        base.with_(wind=WIND)
    s = base.with_(plant=PlantConfig(kind="hifi"), wind=WIND)
    assert Scenario.from_dict(s.to_dict()) == s


def test_wind_table_of_a_scenario_file(tmp_path):
    from pathlib import Path

    from gnc.sim.scenario import Scenario

    example = Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "dp_in_sea.toml"
    text = example.read_text() + (
        "\n[wind]\nspeed = 2.0\ndirection = 0.0\nA_F = 0.06\nA_L = 0.35\nL_oa = 2.6\n"
        "c_x = 0.7\nc_y = 0.8\nc_n = 0.1\n"
    )
    (tmp_path / "windy.toml").write_text(text)
    assert Scenario.from_toml(tmp_path / "windy.toml").wind == WIND
    (tmp_path / "typo.toml").write_text(text.replace("A_F =", "A_f ="))
    with pytest.raises(Exception, match="A_F"):
        Scenario.from_toml(tmp_path / "typo.toml")


def test_the_wave_input_ends_with_the_wind():
    from gnc.rt.manifest import HifiRecord
    from gnc.sim.hifi_inputs import wave_vector

    rec = HifiRecord(step="s", n_r=0, n_waves=3, heading=(0.0, 2 * math.pi), drift_dofs=(0,),
                     interpolation="polar", A_inf=np.eye(6), C=np.eye(6), M_RB=None,
                     a_inf_source="database", database="d", database_sha256="0")  # fmt: skip
    assert rec.wave_size == 5 * 3 + 13 * 3 * 2 + WIND_SIZE
    v = wave_vector(None, rec, WIND)
    np.testing.assert_array_equal(v[-WIND_SIZE:], WIND.vector())
    assert np.all(wave_vector(None, rec)[-WIND_SIZE:] == 0.0)


def test_plant_acceleration_changes_by_the_wind_load():
    import casadi as ca

    from gnc.models import fleet
    from gnc.models.hull_params import hull_parameter_vector
    from gnc.plant_hifi import hifi_dynamics_function

    p = fleet.load("drillship")
    f = hifi_dynamics_function("drillship")
    assert int(f.numel_in("wind")) == WIND_SIZE
    rng = np.random.default_rng(7)
    x = np.concatenate([[0.3, -0.2, 0.0, 0.0, 0.0, 0.7], rng.normal(size=6) * 0.05, [1.0]])
    ph = hull_parameter_vector(p, 6)
    args = {"x": x, "tau": np.zeros(6), "nu_c": np.zeros(3), "p_hull": ph}
    calm = np.array(f(**args, wind=np.zeros(WIND_SIZE))["x_dot"]).ravel()
    windy = np.array(f(**args, wind=WIND.vector())["x_dot"]).ravel()
    X, Y, N = wind_load(WIND.vector(), x[5], x[6], x[7])
    want = np.linalg.solve(p.M, np.array([X, Y, 0.0, 0.0, 0.0, N]))
    np.testing.assert_allclose(windy[6:12] - calm[6:12], want, rtol=1e-9, atol=1e-12)
    assert np.abs(want).max() > 1e-4  # a real change
    assert np.all(windy[:6] == calm[:6])
    _ = ca  # CasADi Functions evaluated, nothing compiled
