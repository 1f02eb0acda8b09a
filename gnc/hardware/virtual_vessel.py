"""The virtual vessel for hardware-in-the-loop on one machine.

It runs the plant from the compiled bundle (any callable with named ports
``(x, tau, nu_c) -> x_next``, e.g. ``gnc.rt.runtime`` function ``voyager_3dof_rk4_step``),
receives ``GNCA`` actuator packets on UDP (what `hardware.actuators.UdpActuatorSink` sends in
place of the PCA9685), converts the pulses back to forces with the same
`hardware.calibration.Calibration` (``tau = B f``), and sends ``GNCP`` motion-capture packets,
so the loop cannot tell it from the basin.

Two timing modes:

``lockstep`` (faster than real time, deterministic)
    Every actuator packet stamped ``t`` advances the plant from ``t`` to ``t + dt_loop``
    (``substeps`` plant steps) with that packet's forces, then the pose at ``t + dt_loop`` is
    sent. Until the first packet arrives the initial pose is re-sent every ``hello_s``.
``realtime``
    The plant runs on the monotonic clock at its own step; the newest actuator frame is held
    (zero thrust if none arrived for ``actuator_timeout_s``, an ESC's failsafe) and the pose is
    sent every ``mocap_every`` steps.
"""

from __future__ import annotations

import logging
import select
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from gnc.errors import ArgumentError, check_choice, check_positive
from gnc.hardware.calibration import Calibration
from gnc.hardware.interfaces import thrust_matrix_3dof
from gnc.hardware.netproto import UdpPoseSender, decode_actuators, udp_socket
from gnc.rt.angles import wrap_angle
from gnc.rt.runlog import LogWriter

__all__ = ["BasinPlant", "RuntimePlant", "VirtualVessel"]

log = logging.getLogger(__name__)


class RuntimePlant:
    """A plant step ``x_next = step(x, tau)`` from a function with named ports.

    Parameters
    ----------
    function : callable
        ``function(x=..., tau=..., nu_c=...)`` returning a mapping with ``"x_next"`` (a
        `gnc.rt.runtime` function; a ``casadi.Function`` works too).
    dt : float
        The step the function integrates [s] (fixed at code generation).
    nu_c : array_like
        Current ``[V_N, V_E]`` [m/s] (3 DOF) held constant.
    """

    def __init__(
        self, function: Callable[..., Mapping[str, Any]], *, dt: float, nu_c: np.ndarray
    ) -> None:
        self.function = function
        self.dt = check_positive("dt", dt)
        self.nu_c = np.asarray(nu_c, dtype=float)

    def step(self, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        out = self.function(x=x, tau=tau, nu_c=self.nu_c)
        return np.array(out["x_next"], dtype=float).reshape(-1)

    def advance(
        self, x: np.ndarray, tau: np.ndarray, f: np.ndarray, angle: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """One plant step under the decoded load ``tau = B f``: ``(x_next, f_act)``, the hull
        getting exactly the commanded forces (instantaneous actuators)."""
        return self.step(x, tau), f


class BasinPlant:
    """The compiled basin plant (`gnc.plant`) as the virtual vessel's plant: actuator states.

    The same ``<vessel>_plant_basin_step`` that the harness's ``<tick>_period_basin`` calls,
    one call per plant step: the decoded ESC forces and servo angles are the commands, the
    servo slews and the thrust lags inside, and the hull gets the forces of the actual angles
    and produced thrusts. The real pulses are already quantised, so ``p_plant`` should come
    from a plant configuration without quantisation (``ActuatorOverride(quantise=False)``).

    Parameters
    ----------
    function : callable
        ``<vessel>_plant_basin_step`` of the vessel bundle (`gnc.rt.runtime` function).
    azimuths : sequence of int
        Thruster indices (layout order) of the azimuths, whose decoded angles are the servo
        commands.
    p_plant : array_like
        The plant parameters (`sim.plant.plant_vector`).
    dt : float
        The step the function integrates [s].
    nu_c : array_like
        Current ``[V_N, V_E]`` [m/s] held constant.
    """

    def __init__(
        self,
        function: Callable[..., Mapping[str, Any]],
        *,
        azimuths: list[int],
        p_plant: np.ndarray,
        dt: float,
        nu_c: np.ndarray,
    ) -> None:
        self.function = function
        self.dt = check_positive("dt", dt)
        self.azimuths = list(azimuths)
        self.p_plant = np.asarray(p_plant, dtype=float)
        self.env = np.zeros(8)
        self.env[6:8] = np.asarray(nu_c, dtype=float)
        self.a = (
            np.zeros(int(np.asarray(function.inputs["a"]).size))
            if hasattr(function, "inputs")
            else None
        )

    def advance(
        self, x: np.ndarray, tau: np.ndarray, f: np.ndarray, angle: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """One plant step from the decoded commands: ``(x_next, f_act)``."""
        if x.size != 12:
            raise ArgumentError(f"the basin plant is 6 DOF: x0 must be (12,), got {x.shape}")
        alpha = np.nan_to_num(np.asarray(angle, dtype=float)[self.azimuths])
        if self.a is None:
            self.a = np.zeros(2 * np.asarray(angle).size)
        out = self.function(
            x=x,
            a=self.a,
            f_cmd=f,
            alpha_cmd=alpha,
            alpha_given=np.ones(1),
            env=self.env,
            p_plant=self.p_plant,
        )
        self.a = np.array(out["a_next"], dtype=float).reshape(-1)
        return (
            np.array(out["x_next"], dtype=float).reshape(-1),
            np.array(out["f_act"], dtype=float).reshape(-1),
        )


def _eta6(x: np.ndarray) -> np.ndarray:
    """Pose ``[x, y, z, phi, theta, psi]`` of a 3 DOF (6,) or 6 DOF (12,) state."""
    if x.size == 6:
        return np.array([x[0], x[1], 0.0, 0.0, 0.0, wrap_angle(x[2])])
    eta = x[:6].copy()
    eta[5] = wrap_angle(eta[5])
    return eta


class VirtualVessel:
    """Plant + network actuator decoder + motion-capture sender (module docstring).

    Parameters
    ----------
    plant : RuntimePlant or BasinPlant
        The plant step (``advance(x, tau, f, angle) -> (x_next, f_act)``).
    calibration : Calibration
        The same actuator calibration the loop uses (decodes pulses into forces).
    x0 : array_like
        Initial state (6 for 3 DOF, 12 for 6 DOF).
    actuator_bind : str
        ``"host:port"`` to receive actuator packets on.
    pose_target : str
        ``"host:port"`` of the loop's pose source.
    mode : {'lockstep', 'realtime'}
        Timing mode.
    dt_loop : float
        The loop's tick period [s] (lockstep: plant time advanced per packet).
    pose_std : tuple of 3 float, optional
        White noise std of the sent pose ``(x [m], y [m], psi [rad])`` (mocap noise).
    seed : int, optional
        Seed of that noise.
    log_path : path, optional
        Run log of the true state (`gnc.rt.runlog`: ``t``, ``x``, ``tau``, ``f``, ``pulses_us``).
    """

    def __init__(
        self,
        *,
        plant: RuntimePlant,
        calibration: Calibration,
        x0: np.ndarray,
        actuator_bind: str,
        pose_target: str,
        mode: Literal["lockstep", "realtime"] = "lockstep",
        dt_loop: float = 0.02,
        mocap_every: int = 1,
        actuator_timeout_s: float = 0.25,
        hello_s: float = 0.05,
        body_id: int = 0,
        log_path: str | Path | None = None,
        meta: Mapping[str, Any] | None = None,
        flush_every: int = 500,
        pose_std: tuple[float, float, float] = (0.0, 0.0, 0.0),
        seed: int = 0,
    ) -> None:
        check_choice("mode", mode, ("lockstep", "realtime"))
        self.plant = plant
        self.cal = calibration
        self.B = thrust_matrix_3dof(calibration.specs)
        self.x = np.array(x0, dtype=float)
        if self.x.shape not in ((6,), (12,)):
            raise ArgumentError(f"x0 must be (6,) or (12,), got {self.x.shape}")
        self.mode = mode
        self.dt_loop = check_positive("dt_loop", dt_loop)
        self.substeps = round(self.dt_loop / plant.dt)
        if self.substeps < 1 or abs(self.substeps * plant.dt - self.dt_loop) > 1e-9:
            raise ArgumentError(
                f"dt_loop {dt_loop} must be a whole multiple of the plant step {plant.dt}"
            )
        self.mocap_every = int(mocap_every)
        self.actuator_timeout_s = float(actuator_timeout_s)
        self.hello_s = float(hello_s)
        self.pose_std = np.asarray(pose_std, dtype=float)
        self.rng = np.random.default_rng(seed)
        self.sock = udp_socket(actuator_bind)
        self.sender = UdpPoseSender(pose_target, body_id=body_id)
        self.t = 0.0
        self.f = np.zeros(calibration.n_forces)
        self.n_packets = 0
        self.writer = None
        if log_path is not None:
            n_tau = 3 if self.x.size == 6 else 6
            chans = {
                "t": ((), "s"),
                "x": ((self.x.size,), "state (gnc convention)"),
                "tau": ((n_tau,), "N, N, N m"),
                "f": ((calibration.n_forces,), "N (decoded from the pulses)"),
                "f_act": ((calibration.n_forces,), "N (on the hull: actual angles and thrusts)"),
                "pulses_us": ((calibration.n_channels,), "us"),
            }
            self.writer = LogWriter(
                log_path,
                chans,
                meta={"source": "virtual_vessel", "mode": mode, **(meta or {})},
                flush_every=flush_every,
            )

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def _tau(self, f: np.ndarray) -> np.ndarray:
        tau3 = self.B @ f
        if self.x.size == 6:
            return tau3
        tau = np.zeros(6)
        tau[[0, 1, 5]] = tau3
        return tau

    def _advance(self, f: np.ndarray, angle: np.ndarray, pulses: np.ndarray, n: int) -> None:
        tau = self._tau(f)
        for _ in range(n):
            x = self.x
            self.x, f_act = self.plant.advance(x, tau, f, angle)
            if self.writer is not None:
                self.writer.append(t=self.t, x=x, tau=tau, f=f, f_act=f_act, pulses_us=pulses)
            self.t += self.plant.dt

    def _recv(self, timeout: float):
        select.select([self.sock], [], [], timeout)
        packets = []
        while True:
            try:
                data = self.sock.recv(4096)
            except BlockingIOError:
                break
            pkt = decode_actuators(data)
            if pkt is None or pkt.pulses_us.size != self.cal.n_channels:
                log.warning("dropped malformed actuator packet (%d bytes)", len(data))
                continue
            packets.append(pkt)
        return packets

    def run(
        self, *, duration_s: float | None = None, stop: Callable[[], bool] | None = None
    ) -> None:
        """Serve until ``duration_s`` of plant time or ``stop()``; closes the log."""
        try:
            if self.mode == "lockstep":
                self._run_lockstep(duration_s, stop)
            else:
                self._run_realtime(duration_s, stop)
        finally:
            self.close()

    def _run_lockstep(self, duration_s: float | None, stop: Callable[[], bool] | None) -> None:
        self._send_pose()
        started = False
        while (duration_s is None or self.t < duration_s - 1e-12) and not (stop and stop()):
            packets = self._recv(self.hello_s)
            if not packets:
                if not started:
                    self._send_pose()
                continue
            started = True
            for pkt in packets:
                self.n_packets += 1
                f, _, angle = self.cal.decode(pkt.pulses_us)
                self._advance(f, angle, pkt.pulses_us, self.substeps)
                self._send_pose()

    def _run_realtime(self, duration_s: float | None, stop: Callable[[], bool] | None) -> None:
        dt = self.plant.dt
        t0 = time.monotonic()
        last_rx = -np.inf
        pulses = self.cal.neutral().pulses_us
        f, _, angle = self.cal.decode(pulses)
        k = 0
        while (duration_s is None or self.t < duration_s) and not (stop and stop()):
            due = t0 + k * dt
            packets = self._recv(max(0.0, due - time.monotonic()))
            now = time.monotonic()
            if packets:
                pkt = packets[-1]
                self.n_packets += len(packets)
                pulses = pkt.pulses_us
                f, _, angle = self.cal.decode(pulses)
                last_rx = now
            if now < due:
                continue
            if now - last_rx > self.actuator_timeout_s:
                f = np.zeros(self.cal.n_forces)
            self._advance(f, angle, pulses, 1)
            k += 1
            if k % self.mocap_every == 0:
                self._send_pose()

    def _send_pose(self) -> None:
        eta = _eta6(self.x)
        if np.any(self.pose_std > 0.0):
            eta[[0, 1, 5]] += self.rng.normal(0.0, 1.0, 3) * self.pose_std
        self.sender.send(eta, t_source=self.t)

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        self.sock.close()
        self.sender.close()
