"""The typed bundle contract (`gnc.rt.manifest`): round trip, version check, strict schema, and
every field the run-time readers use present and consistent with the functions, for the fleet."""

from __future__ import annotations

import json
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gnc.bundles import vessel_bundle
from gnc.codegen import Bundle, build, casadi_runtime
from gnc.errors import ArgumentError, CodegenError, ConfigError
from gnc.models import fleet
from gnc.rt import runtime
from gnc.rt.manifest import SCHEMA_VERSION, Manifest, ThrusterLayout
from gnc.rt.modes import Mode, ObserverKind
from gnc.rt.stack import ControlStack

FLEET = ("voyager", "enterprise", "drillship", "saucer")


@pytest.fixture(scope="module")
def bundles() -> dict[str, Bundle]:
    return {v: vessel_bundle(fleet.load(v)) for v in FLEET}


def _toy(meta: object) -> Bundle:
    x = ca.SX.sym("x", 2)
    return Bundle("toy_manifest", [ca.Function("toy_manifest_f", [x], [2 * x], ["x"], ["y"])],
                  meta=meta)  # fmt: skip


def check_reader_fields(m: Manifest, rt) -> None:
    """Every field `ControlStack`, the harness, the hardware CLI and the allocation outputs read,
    checked against the functions' own ports (an independent source for every size)."""
    p = fleet.load(m.vessel)
    assert m.display_name == p.display_name and m.require_vessel() is m
    assert m.plant_dt > 0 and m.control_dt > 0
    lay = m.layout
    n_f = sum(t.n_forces for t in p.thrusters)
    assert lay.n_forces == n_f == len(lay.labels) and lay.B.shape == (3, n_f)
    assert lay.names == tuple(t.name for t in p.thrusters)
    assert lay.azimuth_names == tuple(t.name for t in p.thrusters if t.kind == "azimuth")
    assert m.B6.shape == (6, n_f)
    np.testing.assert_array_equal(m.B6[[0, 1, 5]], lay.B)  # the 3 DOF rows of the 6 DOF B
    assert dict(m.modes) == Mode.codes()
    assert m.ekf.Q.shape == m.ekf.P0.shape == (6, 6) and m.ekf.R_pose.shape == (3, 3)
    assert np.all(np.linalg.eigvalsh(m.ekf.P0) > 0)
    assert m.gains_toml and isinstance(m.feedforward, bool)
    for obs in ObserverKind:
        name = f"{m.vessel}_3dof_tick_{obs}"
        t = m.ticks[name]
        tick = rt.functions[name]
        for port, size, source in t.state:
            assert tick.inputs[port] == (size,) and tick.outputs[source] == (size,)
        for port, size in t.ref:
            assert tick.inputs[port] == (size,)
        assert sum(s for _n, s in t.row) == rt.functions[t.period["basin"]].outputs["row"][0]
        assert set(t.period) == {"6", "3", "basin"} and all(f in rt for f in t.period.values())
        assert t.observe in rt
        assert rt.functions[t.period["basin"]].inputs["s"] == (t.state_size,)
    basin = rt.functions[m.plant.basin_step]
    assert basin.inputs["p_plant"] == (sum(s for _n, s in m.plant.p_layout),)
    assert basin.inputs["a"] == (m.plant.actuator_state_size,)
    stack = ControlStack(rt, observer="ekf")
    assert stack.n_f == n_f and stack.dt == m.control_dt


@pytest.mark.parametrize("vessel", FLEET)
def test_fleet_bundle_contract_round_trips_and_holds_every_read_field(bundles, vessel) -> None:
    b = bundles[vessel]
    m = b.manifest
    back = Manifest.from_json(json.loads(json.dumps(b.meta)))
    assert back == m and back.to_json() == b.meta and b.meta["schema_version"] == SCHEMA_VERSION
    check_reader_fields(back, casadi_runtime(b))


def test_compiled_voyager_carries_the_same_contract(bundles, voyager_library) -> None:
    rt = runtime.load(voyager_library)
    assert rt.manifest == bundles["voyager"].manifest
    assert rt.manifest_json["meta"]["schema_version"] == SCHEMA_VERSION
    check_reader_fields(rt.manifest, rt)


@pytest.mark.slow
@pytest.mark.parametrize("vessel", FLEET[1:])
def test_compiled_fleet_carries_the_contract(bundles, vessel) -> None:
    rt = runtime.load(build(bundles[vessel]).path)
    assert rt.manifest == bundles[vessel].manifest
    check_reader_fields(rt.manifest, rt)


def test_version_mismatch_names_both_versions(tmp_path: Path, monkeypatch) -> None:
    meta = {"schema_version": SCHEMA_VERSION + 1, "dt": 0.01}
    with pytest.raises(CodegenError, match=rf"schema version {SCHEMA_VERSION + 1}.*reads "
                       rf"schema version {SCHEMA_VERSION}: rebuild"):  # fmt: skip
        Manifest.from_json(meta)
    with pytest.raises(CodegenError, match="has no schema version"):
        Manifest.from_json({"dt": 0.01})
    # a library built by a gnc of another schema version is refused at load, before it opens
    import gnc.codegen.bundle as bundle_mod
    import gnc.rt.manifest as manifest_mod

    monkeypatch.setattr(manifest_mod, "SCHEMA_VERSION", SCHEMA_VERSION + 1)
    monkeypatch.setattr(bundle_mod, "SCHEMA_VERSION", SCHEMA_VERSION + 1)
    lib = build(_toy({"dt": 0.01}), cache_dir=tmp_path)
    assert lib.manifest["meta"]["schema_version"] == SCHEMA_VERSION + 1
    monkeypatch.undo()
    with pytest.raises(CodegenError, match=rf"schema version {SCHEMA_VERSION + 1}, this gnc"):
        runtime.load(lib.path)


def test_unknown_keys_are_one_line_errors_with_the_nearest_key(bundles) -> None:
    with pytest.raises(ConfigError, match=r"unknown key contol_dt \(did you mean control_dt\?\)"):
        Manifest.from_json({"schema_version": SCHEMA_VERSION, "contol_dt": 0.02})
    meta = json.loads(json.dumps(bundles["voyager"].meta))
    meta["layout"]["thrusters"][1]["max_forc_N"] = 1.0
    with pytest.raises(ConfigError) as err:
        Manifest.from_json(meta)
    msg = str(err.value)
    assert "[layout.thrusters[1]] max_forc_N (did you mean max_force_N?)" in msg
    assert "\n" not in msg
    # a bad bundle fails when it is made, not on the vessel
    with pytest.raises(ArgumentError, match="unknown key note"):
        _toy({"dt": 0.01, "note": "x"})
    assert _toy({"extra": {"note": "x"}}).manifest.extra["note"] == "x"  # free data has a home


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda m: m.update(control_dt="0.02"), r"control_dt must be a finite number > 0"),
        (lambda m: m["ekf"].update(gate="inf"), r"\[ekf\] gate must be"),
        (lambda m: m["modes"].update(dp=0.5), r"\[modes\] dp must be an integer"),
        (lambda m: m["ticks"]["voyager_3dof_tick_ekf"]["state"][0].__setitem__(1, "43"),
         r"must be \[name, size, source\]|must be an integer"),
        (lambda m: m["layout"].update(B=[[1.0, 2.0], [3.0]]), r"rectangular|entries"),
        (lambda m: m["layout"].update(n_forces=7), r"B must be \(3, 7\)"),
    ],
)  # fmt: skip
def test_wrong_types_are_one_line_errors(bundles, edit, match) -> None:
    meta = json.loads(json.dumps(bundles["voyager"].meta))
    edit(meta)
    with pytest.raises(ConfigError, match=match) as err:
        Manifest.from_json(meta, source="manifest.json")
    assert str(err.value).startswith("manifest.json: ") and "\n" not in str(err.value)


def test_the_record_is_read_only(bundles) -> None:
    m = bundles["voyager"].manifest
    with pytest.raises(ValueError):
        m.layout.B[0, 0] = 1.0
    with pytest.raises(ValueError):
        m.ekf.Q[0, 0] = 1.0
    with pytest.raises(TypeError):
        m.modes["dp"] = 3  # type: ignore[index]
    with pytest.raises(AttributeError):
        m.control_dt = 1.0  # type: ignore[misc]
    extra = _toy({"extra": {"a": [1, {"b": 2}]}}).manifest.extra
    with pytest.raises(TypeError):
        extra["a"][1]["b"] = 3  # type: ignore[index]


def test_layout_json_form_is_layout_meta(bundles) -> None:
    from gnc.allocation import layout_meta

    lay = bundles["enterprise"].manifest.layout
    assert lay.to_json() == json.loads(json.dumps(layout_meta(fleet.load("enterprise"), 3)))
    assert ThrusterLayout.from_json(lay.to_json()) == lay
