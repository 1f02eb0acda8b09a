"""Bosch BNO055 9-axis IMU with on-chip fusion, over I2C (page 0 registers).

Register map used (datasheet BST-BNO055-DS000, sec. 4.2/4.3):

==============  ======  =====================================================
register        addr    meaning
==============  ======  =====================================================
CHIP_ID         0x00    reads 0xA0
ACC_DATA_X_LSB  0x08    accel x, y, z: int16 LE (6 bytes)
GYR_DATA_X_LSB  0x14    gyro x, y, z: int16 LE (6 bytes)
EUL_DATA_X_LSB  0x1A    heading, roll, pitch: int16 LE (6 bytes)
CALIB_STAT      0x35    sys/gyr/acc/mag calibration, 2 bits each
UNIT_SEL        0x3B    bit0 acc mg, bit1 gyr rad/s, bit2 euler rad, bit7 Android
OPR_MODE        0x3D    0x00 CONFIG, 0x08 IMU, 0x0C NDOF
PWR_MODE        0x3E    0x00 normal
SYS_TRIGGER     0x3F    bit5 RST_SYS, bit7 CLK_SEL (external crystal)
PAGE_ID         0x07    register page
==============  ======  =====================================================

Units with ``UNIT_SEL = 0x06`` (m/s^2, rad/s, rad, Windows orientation): acceleration
1 m/s^2 = 100 LSB, angular rate 1 rad/s = 900 LSB, Euler angles 1 rad = 900 LSB. The
heading is ``0 .. 2 pi`` increasing clockwise seen from above (the NED yaw sense).

Sensor axes are right-handed with z out of the chip; with the chip mounted component side up
and x forward, the body frame (x forward, y starboard, z down) is ``diag(1, -1, -1)`` of the
sensor frame, the default ``R_bs``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from gnc.errors import ArgumentError, SafetyError, check_choice, check_shape
from gnc.hardware.i2c import I2CBus
from gnc.hardware.interfaces import ImuSample
from gnc.rt.angles import wrap_angle

__all__ = ["Bno055"]

CHIP_ID = 0x00
CHIP_ID_VALUE = 0xA0
PAGE_ID = 0x07
ACC_DATA = 0x08
GYR_DATA = 0x14
EUL_DATA = 0x1A
CALIB_STAT = 0x35
UNIT_SEL = 0x3B
OPR_MODE = 0x3D
PWR_MODE = 0x3E
SYS_TRIGGER = 0x3F

MODES = {"config": 0x00, "imu": 0x08, "ndof": 0x0C}
UNIT_SEL_SI = 0x06
ACC_LSB_PER_MS2 = 100.0
GYR_LSB_PER_RADS = 900.0
EUL_LSB_PER_RAD = 900.0


def _int16s(raw: list[int]) -> np.ndarray:
    return np.frombuffer(bytes(raw), dtype="<i2").astype(float)


class Bno055:
    """A BNO055 in fusion mode, read as one `ImuSample` per call.

    Parameters
    ----------
    bus : I2CBus
        ``smbus2.SMBus`` or `hardware.i2c.FakeI2CBus`.
    address : int, optional
        0x28 (COM3 low, default) or 0x29.
    mode : {'imu', 'ndof'}, optional
        Fusion mode: ``imu`` (gyro + accel, relative heading) or ``ndof`` (with magnetometer).
    R_bs : array_like, shape (3, 3), optional
        Rotation from the sensor to the body frame (default ``diag(1, -1, -1)``).
    sleep : callable, optional
        ``sleep(seconds)``, injected in tests.
    """

    def __init__(
        self,
        bus: I2CBus,
        *,
        address: int = 0x28,
        mode: str = "imu",
        R_bs: np.ndarray | None = None,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        check_choice("mode", mode, ("imu", "ndof"))
        if address not in (0x28, 0x29):
            raise ArgumentError(f"address must be 0x28 or 0x29, got {address:#x}")
        self.bus = bus
        self.address = address
        self.R_bs = check_shape(
            "R_bs", np.diag([1.0, -1.0, -1.0]) if R_bs is None else R_bs, (3, 3)
        )
        if not np.allclose(self.R_bs @ self.R_bs.T, np.eye(3), atol=1e-9):
            raise ArgumentError("R_bs must be a rotation (orthonormal) matrix")
        chip = bus.read_byte_data(address, CHIP_ID)
        if chip != CHIP_ID_VALUE:
            raise SafetyError(f"BNO055 at {address:#x}: CHIP_ID {chip:#04x}, expected 0xa0")
        w = bus.write_byte_data
        w(address, OPR_MODE, MODES["config"])
        sleep(0.025)  # any mode -> CONFIG: 19 ms
        w(address, PAGE_ID, 0)
        w(address, PWR_MODE, 0x00)
        w(address, UNIT_SEL, UNIT_SEL_SI)
        w(address, OPR_MODE, MODES[mode])
        sleep(0.010)  # CONFIG -> fusion mode: 7 ms

    def read(self, now: float) -> ImuSample:
        """One sample: Euler ``[phi, theta, psi]`` [rad], gyro [rad/s], accel [m/s^2], body
        frame.

        The chip's Euler output (heading, roll, pitch) is about the sensor axes; with the
        default mounting heading is the NED yaw and roll/pitch follow ``R_bs``.
        """
        raw = self.bus.read_i2c_block_data(self.address, ACC_DATA, 6)
        acc = _int16s(raw) / ACC_LSB_PER_MS2
        gyr_raw = self.bus.read_i2c_block_data(self.address, GYR_DATA, 12)
        gyr = _int16s(gyr_raw[0:6]) / GYR_LSB_PER_RADS
        heading, roll, pitch = _int16s(gyr_raw[6:12]) / EUL_LSB_PER_RAD
        calib = self.bus.read_byte_data(self.address, CALIB_STAT)
        psi = wrap_angle(float(heading))
        return ImuSample(
            t_rx=now,
            euler=np.array([roll, pitch, psi]),
            gyro=self.R_bs @ gyr,
            accel=self.R_bs @ acc,
            calib=int(calib),
        )
