"""Units and frames as structured metadata of the run log (`gnc.rt.log_channels` registry)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gnc.errors import ArgumentError
from gnc.rt.log_channels import FRAMES, REGISTRY, lookup, parse_unit, split_list
from gnc.rt.runlog import ChannelSpec, LogWriter, RunLog


def test_units_parse_to_si_dimensions():
    """The grammar against closed-form identities of SI units."""
    assert parse_unit("N") == (1.0, {"m": 1, "kg": 1, "s": -2})
    assert parse_unit("N m") == parse_unit("kg m^2/s^2")
    assert parse_unit("m/s^2") == (1.0, {"m": 1, "s": -2})
    assert parse_unit("rad/s") == (1.0, {"s": -1, "rad": 1})
    assert parse_unit("us") == (1e-6, {"s": 1})
    assert parse_unit("1") == (1.0, {})
    for bad in ("", "normalised", "m, m", "N (body)", "m/s/s", "m^x", "/s", "-"):
        with pytest.raises(ArgumentError):
            parse_unit(bad)


def test_every_registry_entry_is_parseable_and_in_known_frames():
    for name, entry in REGISTRY.items():
        sizes = list(entry.layouts) if entry.layouts else [0, 3]
        for n in sizes:
            shape = () if n == 0 else (n,)
            d = lookup(name, shape)
            assert d is not None and d.description, name
            size = max(n, 1)
            for u in split_list(d.unit, size):
                parse_unit(u)
            assert all(f in FRAMES for f in split_list(d.frame, size)), (name, d.frame)




def test_sim_log_units_come_from_the_registry():
    from gnc.sim.loop import channel_units

    units = channel_units({"x": np.zeros((2, 6)), "leg": np.zeros(2), "f": np.zeros((2, 5))})
    assert units == {"x": "m, m, rad, m/s, m/s, rad/s", "leg": "1", "f": "N"}
    with pytest.raises(ArgumentError, match="not in gnc.rt.log_channels.REGISTRY"):
        channel_units({"no_such_channel": np.zeros(2)})


def test_a_sim_run_log_is_fully_described(voyager_library, tmp_path):
    from gnc.rt import runtime
    from gnc.sim.loop import run
    from gnc.sim.scenario import four_corner

    log = run(four_corner("voyager", max_duration_s=2.0), runtime.load(voyager_library)).log
    assert log.missing_metadata == () and log.metadata_note() is None
    x = log.channels["x"]
    assert x.component_names() == ("north", "east", "psi", "u", "v", "r")
    assert x.component_units() == ("m", "m", "rad", "m/s", "m/s", "rad/s")
    assert x.component_frames() == ("NED",) * 3 + ("body",) * 3
    # force components named by the manifest's labels, in layout order
    assert log.channels["f"].component_names() == tuple(log.meta["force_labels"])
    log.save(tmp_path / "run.npz")
    back = RunLog.load(tmp_path / "run.npz")
    assert back.channels == log.channels


def test_the_hardware_loop_and_virtual_vessel_logs_are_fully_described(tmp_path):
    from gnc.hardware.actuators import RecordingSink
    from gnc.hardware.clock import SteppedClock
    from gnc.hardware.config import build_calibration, default_config_path, load_config
    from gnc.hardware.fake import FakeStack, ScriptedPoseSource
    from gnc.hardware.interfaces import Command, thrust_matrix_3dof
    from gnc.hardware.loop import HardwareLoop, LoopConfig
    from gnc.hardware.virtual_vessel import RuntimePlant, VirtualVessel
    from gnc.models import fleet

    cfg = load_config(default_config_path("voyager"))
    cal = build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))
    loop = HardwareLoop(
        stack=FakeStack(thrust_matrix_3dof(cal.specs), dt=0.02), calibration=cal,
        pose_source=ScriptedPoseSource([np.zeros(3)] * 10),
        actuator_sink=RecordingSink(cal.n_channels),
        config=LoopConfig(rate_hz=50.0, arm_on_start=True), clock=SteppedClock(),
        log_path=tmp_path / "loop", initial_command=Command(mode="dp", eta_ref=np.ones(3)),
    )  # fmt: skip
    loop.run(n_ticks=10)
    lg = RunLog.load(tmp_path / "loop")
    assert lg.missing_metadata == ()
    assert lg.channels["thrust_N"].component_names() == tuple(cal.names)
    assert lg.units["pose"] == "m, m, m, rad, rad, rad"  # the loop's free text replaced
    assert lg.units["thrust_command"] == "1"

    plant = RuntimePlant(lambda x, tau, nu_c: {"x_next": x}, dt=0.01, nu_c=np.zeros(2))
    vv = VirtualVessel(
        plant=plant, calibration=cal, x0=np.zeros(6), actuator_bind="127.0.0.1:0",
        pose_target="127.0.0.1:9", log_path=tmp_path / "vessel",
    )  # fmt: skip
    vv.close()
    vlog = RunLog.load(tmp_path / "vessel")
    assert vlog.missing_metadata == ()
    assert vlog.channels["tau"].component_names() == ("X", "Y", "N")


def test_an_old_log_loads_and_names_the_channels_without_metadata(tmp_path):
    """A header of the format before channel metadata (shape, unit, dtype only)."""
    log = RunLog.from_arrays(
        {"t": np.arange(4.0), "x": np.ones((4, 6)), "ok": np.ones(4, bool)},
        {"t": "s", "x": "m, m, rad, m/s, m/s, rad/s", "ok": "-"},
    )
    log.save(tmp_path / "old")
    head = tmp_path / "old" / "header.json"
    doc = json.loads(head.read_text())
    for c in doc["channels"].values():
        for key in ("frame", "description", "components"):
            c.pop(key, None)
    head.write_text(json.dumps(doc))
    old = RunLog.load(tmp_path / "old")
    np.testing.assert_array_equal(old["x"], log["x"])
    assert old.channels["x"].frame is None and old.channels["x"].component_names()[0] == "0"
    assert old.missing_metadata == ("t", "x", "ok")
    assert "3 of 3 channels lack unit/frame metadata" in old.metadata_note()
    # the new log: ``ok`` (outside the registry, free unit) is the only one undescribed
    assert RunLog.load(tmp_path / "old").units == old.units
    assert log.missing_metadata == ("ok",)


def test_writer_units_are_kept_when_they_parse_else_the_registry_s(tmp_path):
    chans = {"t": ((), "s"), "tau_cmd": ((3,), "N, N, N m (body)"), "f": ((4,), "N")}
    with LogWriter(tmp_path / "w", chans, meta={}) as w:
        w.append(t=0.0, tau_cmd=np.zeros(3), f=np.zeros(4))
    lg = RunLog.load(tmp_path / "w")
    assert lg.units["tau_cmd"] == "N, N, N m" and lg.channels["tau_cmd"].frame == "body"
    assert lg.channels["f"].component_names() == ("0", "1", "2", "3")  # no force_labels


def test_channel_spec_refuses_bad_metadata():
    with pytest.raises(ArgumentError, match="frame"):
        ChannelSpec("x", (2,), "m", frame="ENU")
    with pytest.raises(ArgumentError, match="components"):
        ChannelSpec("x", (2,), "m", frame="NED", components=("a",))
    with pytest.raises(ArgumentError, match="identifiers"):
        ChannelSpec("x", (2,), "m", frame="NED", components=("a b", "c"))
