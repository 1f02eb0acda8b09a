"""Mission scenario files: the [[legs]] format, round trips, and one-line errors for bad files.

No compiled bundle is needed: every error here is raised before the run.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from gnc.cli import main
from gnc.errors import ArgumentError, ConfigError
from gnc.rt import configfile
from gnc.sim.scenario import Goal, PathLeg, Scenario, VelocitySegment, four_corner

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "scenarios"

HEAD = 'name = "m"\nvessel = "voyager"\nx0 = [-10.0, -1.5, 0.0, 0.0, 0.0, 0.0]\n'
GOOD_LEGS = """
[[legs]]
kind = "velocity"
nu = [0.2, 0.0, 0.0]
duration_s = 20.0
[[legs]]
kind = "path"
waypoints = [[-6.0, -1.5], [3.0, -1.5], [3.0, 1.5]]
speed_m_s = 0.15
[[legs]]
kind = "dp"
eta = [3.0, 1.5, 1.5707963267948966]
"""


def test_a_mission_file_reads_and_round_trips(tmp_path: Path) -> None:
    f = tmp_path / "m.toml"
    f.write_text(HEAD + GOOD_LEGS)
    s = Scenario.from_toml(f)
    assert [type(g) for g in s.legs] == [VelocitySegment, PathLeg, Goal]
    assert s.is_mission and s.mode == "velocity"
    assert s.legs[1].waypoints[1] == (3.0, -1.5) and s.legs[1].speed_m_s == 0.15
    assert s.duration_s == 20.0 + 120.0 + 60.0  # duration + the two timeouts
    d = s.to_dict()
    assert [g["kind"] for g in d["legs"]] == ["velocity", "path", "dp"]
    assert Scenario.from_dict(d) == s
    # the strict file schema accepts the file and the logged dict
    configfile.validate(configfile.read_toml(f), Scenario.file_schema(), source="f")
    configfile.validate(d, Scenario.file_schema(), source="d")


EXAMPLE_NAMES = ["four_corner", "four_corner_basin", "transit_then_dp", "path_lap"]


@pytest.mark.parametrize("name", EXAMPLE_NAMES)
def test_example_files_pass_the_strict_schema(name: str) -> None:
    f = EXAMPLES / f"{name}.toml"
    configfile.validate(configfile.read_toml(f), Scenario.file_schema(), source=str(f))
    Scenario.from_toml(f)


P = '[[legs]]\nkind = "path"\n'
W = "waypoints = [[0.0, 0.0], [5.0, 0.0]]\n"
V = '[[legs]]\nkind = "velocity"\nnu = [0.2, 0.0, 0.0]\n'
D = '[[legs]]\nkind = "dp"\neta = [0.0, 0.0, 0.0]\n'
BAD = [
    ('[[legs]]\nkind = "pth"\n' + W, r"kind must be one of 'dp', 'velocity', 'path', got 'pth' "
     r"\(did you mean path\?\)"),
    (P + W.replace("waypoints", "waypionts"),
     r"unknown key \[legs\[0\]\] waypionts \(did you mean waypoints\?\)"),
    (P, r"\[legs\[0\]\] lacks the required key\(s\) waypoints"),
    (P + "waypoints = [[0.0, 0.0]]\n", "at least 2 pairs"),
    (P + "waypoints = [[0.0, 0.0], [0.5, 0.0]]\n", "less than twice acceptance_radius_m"),
    (P + "waypoints = [[0.0, 0.0], [5.0, 9.0]]\n",
     r"legs\[0\] \(path\): waypoint 1 at \(5.0, 9.0\) m lies outside the basin"),
    (P + W + "speed_m_s = -0.1\n", "speed_m_s must be positive"),
    (D + "pos_tol = 0.1\n", r"unknown key \[legs\[0\]\] pos_tol \(did you mean pos_tol_m\?\)"),
    (V.replace("0.2", "0.3") + "duration_s = 100.0\n", r"legs\[0\] \(velocity\) leaves the basin"),
    # a velocity leg dead-reckoned from where the path leg before it ends (x = 10, heading 0)
    (P + "waypoints = [[0.0, 0.0], [10.0, 0.0]]\n" + V + "duration_s = 40.0\n",
     r"legs\[1\] \(velocity\) leaves the basin"),
    ("[[goals]]\neta = [0.0, 0.0, 0.0]\n" + D, r"exactly one .* not both \(got goals and legs\)"),
    ("legs = 3\n", "legs must be an array of leg tables"),
]  # fmt: skip


@pytest.mark.parametrize(("body", "message"), BAD)
def test_bad_mission_files_fail_in_one_line(tmp_path: Path, body: str, message: str) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(HEAD.replace("-10.0, -1.5", "0.0, 0.0") + body)
    with pytest.raises(ArgumentError, match=message) as exc:
        Scenario.from_toml(f)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('[[legs]]\nkind = "pth"\n',
         "kind must be one of 'dp', 'velocity', 'path', got 'pth' (did you mean path?)"),
        (P + W.replace("waypoints", "waypionts"),
         "unknown key [legs[0]] waypionts (did you mean waypoints?)"),
        (P + 'waypoints = [[0.0, 0.0], [5.0, "a"]]\n', "[legs[0]] waypoints"),
        ('[[legs]]\nkind = "dp"\neta = [0.0, 0.0, nan]\n', "[legs[0]] eta"),
        (P + "waypoints = [[0.0, 0.0], [5.0, 9.0]]\n",
         "waypoint 1 at (5.0, 9.0) m lies outside the basin"),
    ],
)  # fmt: skip
def test_gnc_verify_rejects_bad_mission_files_in_one_line(
    tmp_path: Path, capsys, body: str, message: str
) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(HEAD.replace("-10.0, -1.5", "0.0, 0.0") + body)
    assert main(["verify", "scenario", str(f)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gnc: error: ") and err.count("\n") == 1, err
    assert message in err, err


def test_schema_errors_are_config_errors_naming_the_leg() -> None:
    doc = Scenario.from_toml(EXAMPLES / "path_lap.toml").to_dict()
    doc["legs"][1] = {**doc["legs"][1], "hold": 2.0}
    want = r"unknown key \[legs\[1\]\] hold \(did you mean hold_s\?\)"
    with pytest.raises(ConfigError, match=want):
        configfile.validate(doc, Scenario.file_schema(), source="x")


def test_legacy_scenarios_are_unchanged_by_the_legs_field() -> None:
    s = four_corner("voyager")
    d = s.to_dict()
    assert "legs" not in d and Scenario.from_dict(d) == s and s.mode == "dp"
    with pytest.raises(ArgumentError, match="not neither"):
        s.with_(goals=())
    # unknown top-level keys: the nearest valid one is named
    with pytest.raises(ArgumentError, match=r"did you mean legs for leg\?"):
        Scenario.from_dict({**d, "leg": []})
    assert math.isclose(s.duration_s, 360.0)
