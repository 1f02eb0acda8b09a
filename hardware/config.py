"""The hardware configuration file (TOML) and the factories that turn it into objects.

Sections and defaults: see ``hardware/configs/voyager.toml``. Unknown sections or keys are
refused with the allowed names, so a typo never silently falls back to a default.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from gnc.errors import ParameterError, check_choice
from hardware.calibration import Calibration
from hardware.interfaces import ActuatorSink, ImuSource, PoseSource, ThrusterSpec
from hardware.loop import LoopConfig

__all__ = [
    "DEFAULTS",
    "HardwareConfig",
    "build_actuator_sink",
    "build_calibration",
    "build_imu",
    "build_pose_source",
    "default_config_path",
    "load_config",
]

DEFAULTS: dict[str, dict[str, Any]] = {
    "loop": {
        "rate_hz": 50.0, "stale_pose_s": 0.1, "max_missed": 5, "pose_wait_s": 0.0,
        "arm_on_start": False, "flush_every": 500, "log_dir": "runs", "lockstep": False,
    },
    "pose": {
        "source": "udp", "bind": "0.0.0.0:25000", "body_id": 0, "host": "127.0.0.1",
        "port": 22223, "body": "", "z_up": True,
    },
    "imu": {"enabled": False, "bus": 1, "address": 0x28, "mode": "imu"},
    "actuators": {
        "sink": "pca9685", "bus": 1, "address": 0x40, "frequency_hz": 50.0,
        "target": "127.0.0.1:25001", "n_channels": 16,
    },
    "commands": {"bind": "0.0.0.0:25002"},
    "dds": {"enabled": False, "namespace": "", "publish_every": 1},
    "virtual_vessel": {
        "mode": "lockstep", "actuator_bind": "127.0.0.1:25001",
        "pose_target": "127.0.0.1:25000", "x0": [0.0] * 6, "nu_c": [0.0, 0.0],
        "plant_dt": 0.01, "log_dir": "runs", "pose_std": [0.0, 0.0, 0.0], "seed": 0,
    },
}  # fmt: skip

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
        s = self.sections
        check_choice("pose.source", s["pose"]["source"], ("udp", "qualisys"))
        check_choice("actuators.sink", s["actuators"]["sink"], ("pca9685", "udp"))
        check_choice("virtual_vessel.mode", s["virtual_vessel"]["mode"], ("lockstep", "realtime"))
        _ = self.loop  # validates the [loop] values once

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
        """A copy with some keys of some sections replaced (e.g. ports in tests)."""
        merged = {k: dict(v) for k, v in self.sections.items()}
        for sec, values in sections.items():
            _check_keys(sec, values)
            merged[sec].update(values)
        return HardwareConfig(self.vessel, _freeze(merged), self.thrusters, self.source)


def _check_keys(section: str, values: Mapping[str, Any]) -> None:
    if section not in DEFAULTS:
        raise ParameterError(f"unknown config section [{section}]; sections are {sorted(DEFAULTS)}")
    unknown = set(values) - set(DEFAULTS[section])
    if unknown:
        raise ParameterError(
            f"[{section}]: unknown keys {sorted(unknown)}; allowed {sorted(DEFAULTS[section])}"
        )


def _freeze(d: Mapping[str, Mapping[str, Any]]) -> Mapping[str, Mapping[str, Any]]:
    return MappingProxyType({k: MappingProxyType(dict(v)) for k, v in d.items()})


def load_config(path: str | Path) -> HardwareConfig:
    """Read and validate a hardware TOML file."""
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise ParameterError(f"hardware config {p} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"hardware config {p}: {exc}") from exc
    vessel = doc.pop("vessel", "")
    thrusters = doc.pop("thrusters", {})
    sections: dict[str, dict[str, Any]] = {}
    for sec, defaults in DEFAULTS.items():
        values = doc.pop(sec, {})
        _check_keys(sec, values)
        sections[sec] = {**defaults, **values}
    if doc:
        raise ParameterError(
            f"{p}: unknown sections {sorted(doc)}; sections are {sorted(DEFAULTS)}"
        )
    return HardwareConfig(str(vessel), _freeze(sections), MappingProxyType(thrusters), str(p))


def build_calibration(cfg: HardwareConfig, specs: Sequence[ThrusterSpec]) -> Calibration:
    """The `Calibration` of the config's ``[thrusters.<name>]`` tables."""
    table = {
        n: {k: v for k, v in t.items() if k not in _SPEC_KEYS} for n, t in cfg.thrusters.items()
    }
    return Calibration.from_config(specs, table, n_channels=int(cfg["actuators"]["n_channels"]))


def build_pose_source(cfg: HardwareConfig) -> PoseSource:
    s = cfg["pose"]
    if s["source"] == "udp":
        from hardware.netproto import UdpPoseSource

        return UdpPoseSource(s["bind"], body_id=int(s["body_id"]))
    from hardware.qualisys import QualisysPoseSource

    body = s["body"] if s["body"] != "" else int(s["body_id"])
    return QualisysPoseSource(s["host"], body=body, port=int(s["port"]), z_up=bool(s["z_up"]))


def build_actuator_sink(cfg: HardwareConfig) -> ActuatorSink:
    s = cfg["actuators"]
    if s["sink"] == "udp":
        from hardware.actuators import UdpActuatorSink

        return UdpActuatorSink(s["target"], n_channels=int(s["n_channels"]))
    from hardware.actuators import PwmActuatorSink
    from hardware.i2c import open_bus
    from hardware.pca9685 import Pca9685

    pwm = Pca9685(
        open_bus(int(s["bus"])), address=int(s["address"]), frequency_hz=float(s["frequency_hz"])
    )
    return PwmActuatorSink(pwm, n_channels=int(s["n_channels"]))


def build_imu(cfg: HardwareConfig) -> ImuSource | None:
    s = cfg["imu"]
    if not s["enabled"]:
        return None
    from hardware.bno055 import Bno055
    from hardware.i2c import open_bus

    return Bno055(open_bus(int(s["bus"])), address=int(s["address"]), mode=str(s["mode"]))
