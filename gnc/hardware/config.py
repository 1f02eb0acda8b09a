"""The hardware configuration file (TOML) and the factories that turn it into objects.

Sections and defaults: see ``hardware/configs/voyager.toml``. The file is read and checked
with the strict loader `gnc.rt.configfile`: unknown sections or keys are errors naming the file,
the key and the nearest valid key; every value has a type (``"false"`` is not a boolean, NaN
is not a number), so a typo never silently falls back to a default. ``--set`` overrides go
through the same schema.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from gnc.errors import ParameterError
from gnc.hardware.calibration import Calibration
from gnc.hardware.interfaces import (
    THRUSTER_KINDS,
    ActuatorSink,
    Command,
    CommandSource,
    ImuSource,
    PoseSource,
    ThrusterSpec,
)
from gnc.hardware.loop import LoopConfig
from gnc.rt import configfile as cf
from gnc.rt.reference_guard import ReferenceEnvelope

__all__ = [
    "DEFAULTS",
    "SCHEMA",
    "HardwareConfig",
    "build_actuator_sink",
    "build_calibration",
    "build_command_source",
    "build_imu",
    "build_pose_source",
    "default_config_path",
    "load_config",
]

_ENV = ReferenceEnvelope()
DEFAULTS: dict[str, dict[str, Any]] = {
    "loop": {
        "rate_hz": 50.0, "stale_pose_s": 0.1, "max_missed": 5, "pose_wait_s": 0.0,
        "arm_on_start": False, "flush_every": 500, "log_dir": "runs", "lockstep": False,
        "max_rejected_poses": 10, "stall_timeout_s": 0.0, "stall_latch_s": 0.0,
        "stall_guard": True,
    },
    "pose": {
        "source": "udp", "bind": "127.0.0.1:25000", "body_id": 0, "host": "127.0.0.1",
        "port": 22223, "body": "", "z_up": True, "allow": [], "max_abs_m": 1000.0,
        "resync_after": 50,
    },
    "imu": {"enabled": False, "bus": 1, "address": 0x28, "mode": "imu"},
    "actuators": {
        "sink": "pca9685", "bus": 1, "address": 0x40, "frequency_hz": 50.0,
        "target": "127.0.0.1:25001", "n_channels": 16,
    },
    "commands": {
        "bind": "127.0.0.1:25002", "allow": [], "hmac_key": "", "hmac_key_env": "",
        "max_bytes": 4096, "x_range": list(_ENV.x_range), "y_range": list(_ENV.y_range),
        "psi_max": _ENV.psi_max, "nu_max": list(_ENV.nu_max),
    },
    "dds": {
        "enabled": False, "namespace": "", "publish_every": 1, "frame_prefix": "",
        "commands": False,
    },
    "virtual_vessel": {
        "mode": "lockstep", "actuator_bind": "127.0.0.1:25001",
        "pose_target": "127.0.0.1:25000", "x0": [0.0] * 6, "nu_c": [0.0, 0.0],
        "plant_dt": 0.01, "log_dir": "runs", "pose_std": [0.0, 0.0, 0.0], "seed": 0,
    },
}  # fmt: skip

_POS = {"min": 0.0, "exclusive_min": True}
_ADDR = cf.ArrayOf(cf.Str(max_len=64), max_len=256)
_SECTIONS: dict[str, dict[str, cf.Spec]] = {
    "loop": {
        "rate_hz": cf.Float(min=1.0, max=1000.0), "stale_pose_s": cf.Float(**_POS),
        "max_missed": cf.Int(min=1), "pose_wait_s": cf.Float(min=0.0),
        "arm_on_start": cf.Bool(), "flush_every": cf.Int(min=1), "log_dir": cf.Str(),
        "lockstep": cf.Bool(), "max_rejected_poses": cf.Int(min=1),
        "stall_timeout_s": cf.Float(min=0.0), "stall_latch_s": cf.Float(min=0.0),
        "stall_guard": cf.Bool(),
    },
    "pose": {
        "source": cf.Str(choices=("udp", "qualisys")), "bind": cf.Str(max_len=80),
        "body_id": cf.Int(min=0, max=65535), "host": cf.Str(max_len=255),
        "port": cf.Int(min=1, max=65535), "body": cf.Str(max_len=255), "z_up": cf.Bool(),
        "allow": _ADDR, "max_abs_m": cf.Float(**_POS), "resync_after": cf.Int(min=1),
    },
    "imu": {
        "enabled": cf.Bool(), "bus": cf.Int(min=0), "address": cf.Int(min=0, max=0x7F),
        "mode": cf.Str(),
    },
    "actuators": {
        "sink": cf.Str(choices=("pca9685", "udp")), "bus": cf.Int(min=0),
        "address": cf.Int(min=0, max=0x7F), "frequency_hz": cf.Float(**_POS),
        "target": cf.Str(max_len=80), "n_channels": cf.Int(min=1, max=16),
    },
    "commands": {
        "bind": cf.Str(max_len=80), "allow": _ADDR, "hmac_key": cf.Str(max_len=1024),
        "hmac_key_env": cf.Str(max_len=255), "max_bytes": cf.Int(min=64, max=65507),
        "x_range": cf.FloatArray((2,)), "y_range": cf.FloatArray((2,)),
        "psi_max": cf.Float(**_POS), "nu_max": cf.FloatArray((3,)),
    },
    "dds": {
        "enabled": cf.Bool(), "namespace": cf.Str(max_len=255), "publish_every": cf.Int(min=1),
        "frame_prefix": cf.Str(max_len=255), "commands": cf.Bool(),
    },
    "virtual_vessel": {
        "mode": cf.Str(choices=("lockstep", "realtime")), "actuator_bind": cf.Str(max_len=80),
        "pose_target": cf.Str(max_len=80), "x0": cf.FloatArray((None,)),
        "nu_c": cf.FloatArray((2,)), "plant_dt": cf.Float(**_POS), "log_dir": cf.Str(),
        "pose_std": cf.FloatArray((3,), min=0.0), "seed": cf.Int(min=0),
    },
}  # fmt: skip
_THRUSTER = cf.Table({
    "esc_channel": cf.Int(min=0, max=15), "pulse_us": cf.FloatArray((3,)),
    "table_force_N": cf.FloatArray((None,)), "table_command": cf.FloatArray((None,)),
    "servo_channel": cf.Int(min=0, max=15), "servo_pulse_us": cf.FloatArray((3,)),
    "servo_angle_rad": cf.FloatArray((2,)), "kind": cf.Str(choices=THRUSTER_KINDS),
    "max_force_N": cf.Float(**_POS), "command_min": cf.Float(min=-1.0, max=1.0),
    "command_max": cf.Float(min=-1.0, max=1.0), "position": cf.FloatArray((3,)),
    "direction": cf.FloatArray((3,)),
})  # fmt: skip
#: The schema of a hardware configuration file (`gnc.rt.configfile`).
SCHEMA = cf.Table({
    "vessel": cf.Str(max_len=64),
    **{sec: cf.Table(fields) for sec, fields in _SECTIONS.items()},
    "thrusters": cf.Table(extra=True),
})  # fmt: skip

_SPEC_KEYS = {"kind", "max_force_N", "command_min", "command_max", "position", "direction"}


def default_config_path(vessel: str) -> Path:
    """The packaged configuration ``hardware/configs/<vessel>.toml``."""
    return Path(__file__).parent / "configs" / f"{vessel}.toml"


@dataclass(frozen=True)
class HardwareConfig:
    """A validated configuration: one mapping per section plus the thruster tables."""

    vessel: str
    sections: Mapping[str, Mapping[str, Any]]
    thrusters: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self) -> None:
        _ = self.loop  # validates the [loop] values once
        _ = self.envelope

    def __getitem__(self, section: str) -> Mapping[str, Any]:
        return self.sections[section]

    @property
    def loop(self) -> LoopConfig:
        s = self.sections["loop"]
        return LoopConfig(
            rate_hz=float(s["rate_hz"]),
            stale_pose_s=float(s["stale_pose_s"]),
            max_missed=int(s["max_missed"]),
            pose_wait_s=float(s["pose_wait_s"]),
            arm_on_start=bool(s["arm_on_start"]),
            flush_every=int(s["flush_every"]),
            lockstep=bool(s["lockstep"]),
            max_rejected_poses=int(s["max_rejected_poses"]),
            stall_timeout_s=float(s["stall_timeout_s"]),
            stall_latch_s=float(s["stall_latch_s"]),
            stall_guard=bool(s["stall_guard"]),
        )

    @property
    def envelope(self) -> ReferenceEnvelope:
        """Admissible set-points of the command path (``[commands]`` ranges)."""
        s = self.sections["commands"]
        return ReferenceEnvelope(
            x_range=tuple(s["x_range"]),
            y_range=tuple(s["y_range"]),
            psi_max=float(s["psi_max"]),
            nu_max=tuple(s["nu_max"]),
        )

    def thruster_specs(self, fleet_thrusters: Sequence[object] | None = None) -> list[ThrusterSpec]:
        """Specs from the config tables where they carry ``kind`` (and geometry), else from
        the fleet's `gnc.models.Thruster` objects (same names, fleet order)."""
        if fleet_thrusters is None:
            specs = []
            for name, t in self.thrusters.items():
                if "kind" not in t:
                    raise ParameterError(
                        f"thruster {name}: no 'kind' in the config and no fleet entry given"
                    )
                kw = {
                    k: (tuple(v) if isinstance(v, list) else v)
                    for k, v in t.items()
                    if k in _SPEC_KEYS
                }
                specs.append(ThrusterSpec(name=name, **kw))
            return specs
        specs = [ThrusterSpec.from_thruster(t) for t in fleet_thrusters]
        names = [s.name for s in specs]
        if set(names) != set(self.thrusters):
            raise ParameterError(
                f"config thrusters {sorted(self.thrusters)} differ from the vessel's {names}"
            )
        return specs

    def with_overrides(self, **sections: Mapping[str, Any]) -> HardwareConfig:
        """A copy with some keys of some sections replaced (e.g. ports in tests), checked by
        the same schema as the file."""
        checked = cf.validate(
            {k: dict(v) for k, v in sections.items()}, SCHEMA, source="override (--set)"
        )
        if "thrusters" in checked or "vessel" in checked:
            raise ParameterError("override (--set): only the settings sections can be set")
        merged = {k: dict(v) for k, v in self.sections.items()}
        for sec, values in checked.items():
            merged[sec].update(values)
        return HardwareConfig(self.vessel, _freeze(merged), self.thrusters, self.source)


def _freeze(d: Mapping[str, Mapping[str, Any]]) -> Mapping[str, Mapping[str, Any]]:
    return MappingProxyType({k: MappingProxyType(dict(v)) for k, v in d.items()})


def load_config(path: str | Path) -> HardwareConfig:
    """Read and validate a hardware TOML file (`SCHEMA`).

    Raises
    ------
    gnc.errors.ConfigError
        Unreadable file, invalid TOML, an unknown key (with the nearest valid one), a value
        of the wrong type or range.
    """
    p = Path(path)
    doc = cf.load(p, SCHEMA, what="hardware config")
    thrusters = {}
    for name, table in doc.get("thrusters", {}).items():
        thrusters[name] = MappingProxyType(
            cf.validate(table, _THRUSTER, source=f"hardware config {p} [thrusters.{name}]")
        )
    sections = {sec: {**defaults, **doc.get(sec, {})} for sec, defaults in DEFAULTS.items()}
    return HardwareConfig(
        str(doc.get("vessel", "")), _freeze(sections), MappingProxyType(thrusters), str(p)
    )


def build_calibration(cfg: HardwareConfig, specs: Sequence[ThrusterSpec]) -> Calibration:
    """The `Calibration` of the config's ``[thrusters.<name>]`` tables."""
    table = {
        n: {k: v for k, v in t.items() if k not in _SPEC_KEYS} for n, t in cfg.thrusters.items()
    }
    return Calibration.from_config(specs, table, n_channels=int(cfg["actuators"]["n_channels"]))


def build_pose_source(cfg: HardwareConfig) -> PoseSource:
    s = cfg["pose"]
    if s["source"] == "udp":
        from gnc.hardware.netproto import UdpPoseSource

        return UdpPoseSource(
            s["bind"],
            body_id=int(s["body_id"]),
            allow=s["allow"],
            max_abs_m=float(s["max_abs_m"]),
            resync_after=int(s["resync_after"]),
        )
    from gnc.hardware.qualisys import QualisysPoseSource

    body = s["body"] if s["body"] != "" else int(s["body_id"])
    return QualisysPoseSource(s["host"], body=body, port=int(s["port"]), z_up=bool(s["z_up"]))


def build_actuator_sink(cfg: HardwareConfig) -> ActuatorSink:
    s = cfg["actuators"]
    if s["sink"] == "udp":
        from gnc.hardware.actuators import UdpActuatorSink

        return UdpActuatorSink(s["target"], n_channels=int(s["n_channels"]))
    from gnc.hardware.actuators import PwmActuatorSink
    from gnc.hardware.i2c import open_bus
    from gnc.hardware.pca9685 import Pca9685

    pwm = Pca9685(
        open_bus(int(s["bus"])), address=int(s["address"]), frequency_hz=float(s["frequency_hz"])
    )
    return PwmActuatorSink(pwm, n_channels=int(s["n_channels"]))


def build_imu(cfg: HardwareConfig) -> ImuSource | None:
    s = cfg["imu"]
    if not s["enabled"]:
        return None
    from gnc.hardware.bno055 import Bno055
    from gnc.hardware.i2c import open_bus

    return Bno055(open_bus(int(s["bus"])), address=int(s["address"]), mode=str(s["mode"]))


def build_command_source(cfg: HardwareConfig, *, initial: Command | None = None) -> CommandSource:
    """The UDP command port of ``[commands]`` (sender allow-list, optional HMAC key from
    ``hmac_key`` or the variable named by ``hmac_key_env``, set-point envelope)."""
    from gnc.hardware.netproto import UdpCommandSource
    from gnc.hardware.portguard import command_key

    s = cfg["commands"]
    return UdpCommandSource(
        s["bind"],
        initial=initial,
        allow=s["allow"],
        key=command_key(s["hmac_key"], s["hmac_key_env"]),
        envelope=cfg.envelope,
        modes=cfg.loop.modes,
        max_bytes=int(s["max_bytes"]),
    )
