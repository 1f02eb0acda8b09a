"""The vessel side: fixed-rate loop, drivers, transports, watchdog, HIL and ROS 2 interop.

Runs on the vessel's computer with Python, NumPy and the compiled bundle (loaded through
`gnc.rt.runtime`); nothing here imports CasADi. Hardware-specific packages are imported where
used: ``smbus2`` by `hardware.i2c.open_bus`, ``cyclonedds`` by `hardware.dds`.
Wire formats and the HIL set-up: ``hardware/README.md``.
"""

from gnc.hardware.calibration import (
    ActuatorFrame,
    Calibration,
    ThrusterCalibration,
    f_from_setpoints,
    setpoints_from_f,
)
from gnc.hardware.clock import Clock, MonotonicClock, SteppedClock
from gnc.hardware.interfaces import (
    ActuatorSink,
    Command,
    CommandSource,
    ControlStack,
    ImuSample,
    ImuSource,
    PoseSample,
    PoseSource,
    ThrusterSetpoint,
    ThrusterSpec,
    TickOutput,
    thrust_matrix_3dof,
)
from gnc.hardware.loop import HardwareLoop, LoopConfig, LoopStats, TickRecord
from gnc.hardware.watchdog import SafetyReason, Watchdog, WatchdogConfig

__all__ = [
    "ActuatorFrame",
    "ActuatorSink",
    "Calibration",
    "Clock",
    "Command",
    "CommandSource",
    "ControlStack",
    "HardwareLoop",
    "ImuSample",
    "ImuSource",
    "LoopConfig",
    "LoopStats",
    "MonotonicClock",
    "PoseSample",
    "PoseSource",
    "SafetyReason",
    "SteppedClock",
    "ThrusterCalibration",
    "ThrusterSetpoint",
    "ThrusterSpec",
    "TickOutput",
    "TickRecord",
    "Watchdog",
    "WatchdogConfig",
    "f_from_setpoints",
    "setpoints_from_f",
    "thrust_matrix_3dof",
]
