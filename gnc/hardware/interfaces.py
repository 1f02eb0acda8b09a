"""Data records and the small protocols the hardware loop is written against.

Frames and units follow gnc's conventions: NED inertial frame, body frame x forward,
y starboard, z down; SI units; angles in radians. Times ``t_rx`` are on the loop's clock
(`hardware.clock.Clock`, seconds), ``t_source`` on the sender's clock.

The loop (`hardware.loop.HardwareLoop`) talks to

- a `PoseSource` (motion capture: `hardware.mocap.UdpPoseSource`,
  `hardware.qualisys.QualisysPoseSource`),
- optionally an `ImuSource` (`hardware.bno055.Bno055`),
- a `CommandSource` (set-points and mode switch: `hardware.netproto.UdpCommandSource`),
- a `ControlStack` (observer -> controller -> allocation; the lead's ``gnc.pipeline``),
- an `ActuatorSink` (`hardware.actuators.PwmActuatorSink` on a PCA9685, or
  `hardware.actuators.UdpActuatorSink` for hardware-in-the-loop).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np

from gnc.errors import ParameterError
from gnc.rt.manifest import ThrusterEntry

__all__ = [
    "THRUSTER_KINDS",
    "ActuatorSink",
    "Command",
    "CommandSource",
    "ControlStack",
    "ImuSample",
    "ImuSource",
    "PoseSample",
    "PoseSource",
    "ThrusterSetpoint",
    "ThrusterSpec",
    "TickOutput",
    "thrust_matrix_3dof",
]

THRUSTER_KINDS = ("fixed", "azimuth", "vectored")


@dataclass(frozen=True)
class ThrusterSpec:
    """What the hardware side needs of one thruster (a casadi-free mirror of
    `gnc.models.Thruster`).

    Parameters
    ----------
    name : str
        Thruster name, e.g. ``"tunnel"``.
    kind : {'fixed', 'azimuth', 'vectored'}
        As in `gnc.models.Thruster`; ``fixed`` takes 1 force, the others 2 (Fx, Fy) [N].
    max_force_N : float
        Force at normalised command 1 [N].
    command_min, command_max : float
        Normalised command limits in ``[-1, 1]``.
    position : tuple of 3 float
        Point of attack in the body frame [m].
    direction : tuple of 3 float
        Unit force direction (fixed thrusters) in the body frame.
    """

    name: str
    kind: Literal["fixed", "azimuth", "vectored"]
    max_force_N: float = 1.0
    command_min: float = -1.0
    command_max: float = 1.0
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", tuple(float(v) for v in self.position))
        object.__setattr__(self, "direction", tuple(float(v) for v in self.direction))
        if len(self.position) != 3 or len(self.direction) != 3:
            raise ParameterError(f"thruster {self.name}: position and direction need 3 entries")
        if abs(float(np.linalg.norm(self.direction)) - 1.0) > 1e-9:
            raise ParameterError(f"thruster {self.name}: direction must be a unit vector")
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ParameterError(f"thruster name must be an identifier, got {self.name!r}")
        if self.kind not in THRUSTER_KINDS:
            raise ParameterError(
                f"thruster {self.name}: kind must be one of {THRUSTER_KINDS}, got {self.kind!r}"
            )
        if not np.isfinite(self.max_force_N) or self.max_force_N <= 0.0:
            raise ParameterError(f"thruster {self.name}: max_force_N must be positive")
        if not (-1.0 <= self.command_min < self.command_max <= 1.0):
            raise ParameterError(
                f"thruster {self.name}: need -1 <= command_min < command_max <= 1, got "
                f"{self.command_min}, {self.command_max}"
            )

    @property
    def n_forces(self) -> int:
        """Entries of this thruster in the allocated force vector ``f``."""
        return 1 if self.kind == "fixed" else 2

    @classmethod
    def from_layout(cls, entry: ThrusterEntry) -> ThrusterSpec:
        """From one thruster of a bundle's layout (``rt.manifest.layout.thrusters``,
        `gnc.rt.manifest.ThrusterEntry`), so the vessel needs neither casadi nor fleet files."""
        f_max = float(entry.force_max_N)
        return cls(
            name=entry.name,
            kind=entry.kind,
            max_force_N=f_max,
            command_min=max(-1.0, float(entry.force_min_N) / f_max),
            command_max=1.0,
            position=entry.position,
            direction=entry.direction,
        )

    @classmethod
    def from_thruster(cls, thr: object) -> ThrusterSpec:
        """From a `gnc.models.Thruster` (duck-typed, so this module imports no casadi)."""
        return cls(
            name=thr.name,
            kind=thr.kind,
            max_force_N=float(thr.max_force_N),
            command_min=float(thr.command_min),
            command_max=float(thr.command_max),
            position=tuple(np.asarray(thr.position, float)),
            direction=tuple(np.asarray(thr.direction, float)),
        )


def thrust_matrix_3dof(specs: Sequence[ThrusterSpec]) -> np.ndarray:
    """The constant extended thrust configuration matrix ``B`` (3, n_f): ``tau = B f``.

    Fixed thruster (force along ``d`` at ``(l_x, l_y)``): column ``[d_x, d_y, l_x d_y - l_y d_x]``;
    azimuth / vectored (body Fx, Fy): columns ``[1, 0, -l_y]`` and ``[0, 1, l_x]``.
    """
    cols = []
    for s in specs:
        lx, ly = s.position[0], s.position[1]
        if s.kind == "fixed":
            dx, dy = s.direction[0], s.direction[1]
            cols.append([dx, dy, lx * dy - ly * dx])
        else:
            cols += [[1.0, 0.0, -ly], [0.0, 1.0, lx]]
    return np.array(cols, dtype=float).T


@dataclass(frozen=True)
class PoseSample:
    """One motion-capture measurement.

    ``eta`` is ``[x, y, z, phi, theta, psi]`` (NED position [m], roll, pitch, yaw [rad]);
    ``valid`` is False when the tracker lost the body (``eta`` may then hold NaN).
    """

    t_rx: float
    t_source: float
    eta: np.ndarray
    valid: bool = True
    seq: int = 0

    @property
    def eta3(self) -> np.ndarray:
        """3 DOF pose ``[x, y, psi]`` [m, m, rad]."""
        return self.eta[[0, 1, 5]]


@dataclass(frozen=True)
class ImuSample:
    """One IMU reading in the body frame.

    ``euler`` ``[phi, theta, psi]`` [rad] (sensor fusion), ``gyro`` ``[p, q, r]`` [rad/s],
    ``accel`` [m/s^2] (specific force), ``calib`` the sensor's calibration status byte.
    """

    t_rx: float
    euler: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    calib: int = 0


@dataclass(frozen=True)
class Command:
    """An operator command: controller mode, set-points, arm request.

    ``mode`` is passed to the stack (e.g. ``"dp"``, ``"velocity"``, ``"idle"``); the loop
    itself only distinguishes armed / safe. ``eta_ref`` ``[x, y, psi]`` [m, m, rad] NED,
    ``nu_ref`` ``[u, v, r]`` [m/s, m/s, rad/s] body. ``arm`` requests leaving safe mode (a
    one-shot request, honoured by the watchdog only if every check passes), ``disarm`` forces
    safe mode.
    """

    mode: str = "idle"
    eta_ref: np.ndarray = field(default_factory=lambda: np.zeros(3))
    nu_ref: np.ndarray = field(default_factory=lambda: np.zeros(3))
    arm: bool = False
    disarm: bool = False
    seq: int = 0
    t_rx: float = float("nan")


@dataclass(frozen=True)
class ThrusterSetpoint:
    """Per-thruster actuator set-point: signed force along the thruster's pointing direction
    ``force_N`` [N] and, for azimuths, the angle ``angle_rad`` [rad] from body x towards
    body y (``None`` for a fixed thruster)."""

    force_N: float
    angle_rad: float | None = None


@dataclass(frozen=True)
class TickOutput:
    """What the control stack returns each tick.

    Parameters
    ----------
    tau_cmd : ndarray, shape (3,)
        Commanded generalised force ``[X, Y, N]`` [N, N, N m] (body).
    tau_ach : ndarray, shape (3,)
        Achieved force ``B(alpha) f`` after allocation [N, N, N m].
    f : ndarray, shape (n_f,)
        Allocated thruster forces [N], thrusters in order, ``n_forces`` entries each
        (fixed: along direction; azimuth/vectored: body Fx, Fy).
    x_hat : ndarray, shape (nx,)
        Observer estimate (3 DOF: ``[x, y, psi, u, v, r]``).
    actuator_commands : mapping of str to ThrusterSetpoint, optional
        Per-thruster set-points; if omitted the loop derives them from ``f``.
    extras : mapping of str to array_like, optional
        More channels to log every tick under these names (fixed shapes from the first tick),
        e.g. the sim log's ``eta_d``, ``nu_d``, ``goal``, ``leg``, ``alpha``; units from the
        channel registry (`gnc.rt.log_channels.REGISTRY`).
    pose_accepted : bool, optional
        Whether this tick's pose entered the estimate (False: rejected by the observer's
        gate). Only accepted poses keep the loop's pose watchdog fresh; None (a stack that
        does not say): every delivered pose counts as accepted.
    P_hat : ndarray, shape (nx, nx), optional
        Covariance of ``x_hat`` where the observer has one (EKF; `gnc.rt.stack.ControlStack.P_hat`),
        None: unknown (published as unknown on ROS 2, `hardware.dds`).
    """

    tau_cmd: np.ndarray
    tau_ach: np.ndarray
    f: np.ndarray
    x_hat: np.ndarray
    actuator_commands: Mapping[str, ThrusterSetpoint] | None = None
    extras: Mapping[str, object] | None = None
    pose_accepted: bool | None = None
    P_hat: np.ndarray | None = None


@runtime_checkable
class PoseSource(Protocol):
    """Motion capture. ``read(now)`` returns the newest sample received since the last call,
    or ``None`` if nothing new arrived; never blocks longer than ``timeout`` [s]."""

    def read(self, now: float, timeout: float = 0.0) -> PoseSample | None: ...

    def close(self) -> None: ...


@runtime_checkable
class ImuSource(Protocol):
    """An IMU. ``read(now)`` returns a fresh sample (a blocking bus read)."""

    def read(self, now: float) -> ImuSample: ...


@runtime_checkable
class CommandSource(Protocol):
    """Operator commands. ``read(now)`` returns the newest command received since the last
    call, or ``None``."""

    def read(self, now: float) -> Command | None: ...

    def close(self) -> None: ...


@runtime_checkable
class ActuatorSink(Protocol):
    """Where the per-channel pulse widths go. ``write(t, pulses_us)`` sends one frame;
    ``pulses_us`` is indexed by output channel (length ``n_channels``) [microseconds]."""

    n_channels: int

    def write(self, t: float, pulses_us: np.ndarray, *, armed: bool) -> None: ...

    def close(self) -> None: ...


@runtime_checkable
class ControlStack(Protocol):
    """observer -> controller -> allocation, one call per tick.

    ``pose`` is the 3 DOF measurement ``[x, y, psi]`` when a NEW valid one arrived this
    tick, else ``None`` (the observer predicts). ``command.mode == "safe"`` while the loop
    is in safe mode: the stack should keep its observer running and hold / reset controller
    integrators; the loop zeroes the actuators regardless of what the stack returns.
    """

    def tick(
        self, t: float, pose: np.ndarray | None, imu: ImuSample | None, command: Command
    ) -> TickOutput: ...
