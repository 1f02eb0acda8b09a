"""Actuator sinks: PWM on a PCA9685, the network sink for hardware-in-the-loop, a recorder."""

from __future__ import annotations

import logging

import numpy as np

from gnc.errors import DimensionError
from gnc.hardware.netproto import encode_actuators, parse_address, udp_socket
from gnc.hardware.pca9685 import Pca9685

__all__ = ["PwmActuatorSink", "RecordingSink", "UdpActuatorSink"]

log = logging.getLogger(__name__)


def _check(n: int, pulses_us: np.ndarray) -> np.ndarray:
    p = np.asarray(pulses_us, dtype=float)
    if p.shape != (n,):
        raise DimensionError(f"pulses_us must be ({n},), got {p.shape}")
    return p


class PwmActuatorSink:
    """Writes the used channels of each frame to a PCA9685 (NaN pulses leave the output off).

    ``close()`` leaves every output low, which disarms RC ESCs.
    """

    def __init__(self, pwm: Pca9685, *, n_channels: int = 16) -> None:
        self.pwm = pwm
        self.n_channels = int(n_channels)
        self._last: np.ndarray | None = None

    def write(self, t: float, pulses_us: np.ndarray, *, armed: bool) -> None:
        p = _check(self.n_channels, pulses_us)
        # only channels that changed: each write is an I2C transaction (~0.2 ms at 400 kHz)
        if self._last is None:
            changed = np.arange(self.n_channels)
        else:
            same = (p == self._last) | (np.isnan(p) & np.isnan(self._last))
            changed = np.flatnonzero(~same)
        self.pwm.write_pulses(changed, p[changed])
        self._last = p.copy()

    def close(self) -> None:
        self.pwm.all_off()


class UdpActuatorSink:
    """Sends each frame as a ``GNCA`` packet (`hardware.netproto`) to ``target``; the
    virtual vessel listens there and converts the pulses back to forces."""

    def __init__(self, target: str, *, n_channels: int = 16) -> None:
        self.target = parse_address(target)
        self.n_channels = int(n_channels)
        self.sock = udp_socket()
        self.seq = 0
        self.n_errors = 0

    def write(self, t: float, pulses_us: np.ndarray, *, armed: bool) -> None:
        p = _check(self.n_channels, pulses_us)
        self.seq += 1
        try:
            self.sock.sendto(encode_actuators(t, p, seq=self.seq, armed=armed), self.target)
        except OSError as exc:  # ECONNREFUSED on loopback when nobody listens
            self.n_errors += 1
            log.debug("actuator send failed: %s", exc)

    def close(self) -> None:
        self.sock.close()


class RecordingSink:
    """Keeps every frame in memory: ``frames`` list of ``(t, pulses_us, armed)`` (tests)."""

    def __init__(self, n_channels: int = 16) -> None:
        self.n_channels = int(n_channels)
        self.frames: list[tuple[float, np.ndarray, bool]] = []
        self.closed = False

    def write(self, t: float, pulses_us: np.ndarray, *, armed: bool) -> None:
        self.frames.append((t, _check(self.n_channels, pulses_us).copy(), armed))

    def close(self) -> None:
        self.closed = True
