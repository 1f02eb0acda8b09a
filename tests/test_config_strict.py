"""The strict configuration loader (`gnc.rt.configfile`) and its use by fleet, noise, gains.

Oracles: the messages must name the file, the table and the nearest valid key; every failure is
a `ConfigError` (never a traceback of another type); a typo never changes a number silently.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from gnc.design.gains import default_gains, load_gains, save_gains
from gnc.errors import ArgumentError, ConfigError
from gnc.models import fleet
from gnc.observers.noise import load_config
from gnc.rt import configfile as cf

FLEET_DIR = Path(fleet.__file__).parent / "fleet"


def _voyager_text() -> str:
    return (FLEET_DIR / "voyager.toml").read_text(encoding="utf-8")


def test_typo_in_hull_is_an_error_naming_file_key_and_hint(tmp_path: Path) -> None:
    f = tmp_path / "v.toml"
    f.write_text(_voyager_text().replace("mass = 13.7", "masss = 13.7"))
    with pytest.raises(ConfigError) as err:
        fleet.load(str(f))
    msg = str(err.value)
    assert str(f) in msg and "[hull] masss" in msg and "did you mean mass?" in msg
    assert "\n" not in msg


def test_unknown_thruster_key_and_wrong_types(tmp_path: Path) -> None:
    f = tmp_path / "v.toml"
    f.write_text(_voyager_text().replace("max_force_N = 1.0", "max_forse_N = 1.0", 1))
    with pytest.raises(ConfigError, match=r"\[thrusters\[0\]\] max_forse_N \(did you mean"):
        fleet.load(str(f))
    for old, new, field in [
        ("max_force_N = 1.0", 'max_force_N = "1.0"', "max_force_N"),
        ("max_force_N = 1.0", "max_force_N = nan", "max_force_N"),
        ("max_force_N = 1.0", "max_force_N = true", "max_force_N"),
        ("L = 0.99", "L = inf", "L"),
        ("L = 0.99", "L = -1.0", "L"),
        ("L = 0.99", "L = [0.99]", "L"),
        ('kind = "fixed"', 'kind = "fixd"', "kind"),
        ("position = [0.3875, 0.0, 0.0]", "position = [0.3875, 0.0]", "position"),
    ]:
        f.write_text(_voyager_text().replace(old, new, 1))
        with pytest.raises(ConfigError, match=field):
            fleet.load(str(f))


def test_actuator_subtable_passes_to_the_hook(tmp_path: Path, monkeypatch) -> None:
    seen = []

    def hook(vessel: str, thruster: str, table: dict) -> dict:
        seen.append((vessel, thruster, table))
        return {}

    monkeypatch.setattr(fleet, "actuator_hook", hook)
    f = tmp_path / "v.toml"
    text = (
        'name = "boat"\n[hull]\nL = 1.0\nB = 0.3\nT = 0.1\nmass = 13.7\n'
        '[[thrusters]]\nname = "tunnel"\nkind = "fixed"\nposition = [0.3, 0.0, 0.0]\n'
        '[thrusters.actuator]\ntime_constant_up_s = 0.1\nprovenance = "x"\n'
    )
    f.write_text(text)
    p = fleet.load(str(f))
    assert p.m == 13.7
    assert seen == [("boat", "tunnel", {"time_constant_up_s": 0.1, "provenance": "x"})]
    f.write_text(text.replace("time_constant_up_s", "time_constant_upp_s"))
    with pytest.raises(ConfigError, match="actuator\\] time_constant_upp_s \\(did you mean"):
        fleet.load(str(f))
    f.write_text(text.replace("time_constant_up_s = 0.1", 'time_constant_up_s = "fast"'))
    with pytest.raises(ConfigError, match="time_constant_up_s must be a finite number"):
        fleet.load(str(f))


def test_new_thruster_fields_are_accepted_from_the_dataclass() -> None:
    fields = set(fleet.SCHEMA.fields["thrusters"].item.fields)  # type: ignore[attr-defined]
    from gnc.models.params import Thruster

    assert set(Thruster.__dataclass_fields__) <= fields


@pytest.mark.parametrize(
    "content",
    [b"\xff\xfe\x00garbage", b"a = " + b"[" * 5000 + b"]" * 5000, b"[hull\nL = 1", b""],
    ids=["non-utf8", "deep", "syntax", "empty"],
)
def test_hostile_files_give_one_line_config_errors(tmp_path: Path, content: bytes) -> None:
    f = tmp_path / "x.toml"
    f.write_bytes(content)
    loaders = [fleet.load, load_gains]
    if content:  # an empty observer file is a valid (empty) override
        loaders.append(lambda p: load_config("voyager", path=p))
    for loader in loaders:
        with pytest.raises(ConfigError) as err:
            loader(str(f))
        assert "\n" not in str(err.value) and str(f) in str(err.value)


def test_paths_that_are_not_files(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)  # reading it would block forever
    for p, what in [(tmp_path, "directory"), (fifo, "regular"), (tmp_path / "no.toml", "No such")]:
        with pytest.raises(ConfigError, match=what):
            cf.read_toml(p)


def test_noise_file_typos_and_nan(tmp_path: Path) -> None:
    f = tmp_path / "n.toml"
    f.write_text("[ekf.measurment]\npose = [1, 2, 3]\n")
    with pytest.raises(ConfigError, match="did you mean measurement"):
        load_config("voyager", path=f)
    f.write_text("[ekf]\ngate_probability = nan\n")
    with pytest.raises(ConfigError, match="gate_probability"):
        load_config("voyager", path=f)


def test_gains_file_strict_and_save_creates_folder(tmp_path: Path) -> None:
    p = fleet.load("voyager")
    out = save_gains(default_gains(p), tmp_path / "new" / "deeper" / "voyager.toml")
    back = load_gains(out, params=p)
    assert back.dp.K_p.shape == (3, 3)
    text = out.read_text().replace("[los]\nlookahead", "[los]\nlookahed")
    out.write_text(text)
    with pytest.raises(ConfigError, match="did you mean lookahead"):
        load_gains(out, params=p)
    with pytest.raises(ArgumentError, match="directory"):
        save_gains(default_gains(p), tmp_path)


def test_schema_specs_directly() -> None:
    s = cf.Table(
        {"a": cf.Float(), "b": cf.Int(min=0), "c": cf.Bool(), "d": cf.FloatArray((2, None))},
        required=("a",),
    )
    ok = cf.validate({"a": 1, "b": 2, "c": False, "d": [[1, 2, 3], [4, 5, 6]]}, s, source="t")
    assert ok == {"a": 1.0, "b": 2, "c": False, "d": [[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]}
    bad = [
        {"a": True},
        {"a": 1, "b": 1.5},
        {"a": 1, "c": "false"},
        {"a": 1, "d": [[1, 2], [3]]},
        {"b": 1},
        {"a": 1, "e": 2},
    ]
    for doc in bad:
        with pytest.raises(ConfigError, match="^t: "):
            cf.validate(doc, s, source="t")


def test_scenario_schema_from_the_dataclass_accepts_every_preset() -> None:
    from gnc.sim.scenario import (
        Scenario,
        four_corner,
        four_corner_distinct_headings,
        velocity_profile,
    )

    schema = cf.schema_from_dataclass(Scenario)
    for sc in (
        four_corner("voyager", thruster_failures=((10.0, "tunnel"),)),
        four_corner_distinct_headings("saucer"),
        velocity_profile("voyager"),
    ):
        cf.validate(sc.to_dict(), schema, source=sc.name)
    doc = four_corner("voyager").to_dict()
    doc["mocap"] = {**doc["mocap"], "latency_s": float("nan")}
    with pytest.raises(ConfigError, match=r"\[mocap\] latency_s must be a finite number"):
        cf.validate(doc, schema, source="x")
