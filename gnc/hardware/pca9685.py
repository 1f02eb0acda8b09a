"""NXP PCA9685 16-channel, 12-bit PWM driver over I2C (ESCs and servos at 50 Hz).

Register map (datasheet rev. 4, sec. 7.3): ``MODE1 = 0x00`` (bit 7 RESTART, bit 5 AI
auto-increment, bit 4 SLEEP), ``MODE2 = 0x01`` (bit 2 OUTDRV totem pole),
``LEDn_ON_L = 0x06 + 4 n`` followed by ``ON_H, OFF_L, OFF_H`` (bit 4 of ``OFF_H`` = full off),
``PRE_SCALE = 0xFE`` (writable only in sleep).

The PWM period is 4096 counts of the prescaled oscillator:
``prescale = round(f_osc / (4096 f)) - 1`` (eq. 1), so at ``f_osc = 25 MHz`` and 50 Hz the
prescaler is 121 and the real frequency ``f_osc / (4096 (prescale + 1)) = 50.03 Hz``. A pulse
of width ``w`` is ``round(w f_real 4096)`` counts with the output switched on at count 0.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from gnc.errors import ArgumentError, check_positive
from gnc.hardware.i2c import I2CBus

__all__ = [
    "LED0_ON_L",
    "MODE1",
    "MODE2",
    "PRE_SCALE",
    "Pca9685",
    "prescale_for",
]

MODE1 = 0x00
MODE2 = 0x01
LED0_ON_L = 0x06
ALL_LED_ON_L = 0xFA
PRE_SCALE = 0xFE

MODE1_RESTART = 0x80
MODE1_AI = 0x20
MODE1_SLEEP = 0x10
MODE1_ALLCALL = 0x01
MODE2_OUTDRV = 0x04

OSC_HZ = 25_000_000.0
N_CHANNELS = 16


def prescale_for(frequency_hz: float, osc_hz: float = OSC_HZ) -> int:
    """The ``PRE_SCALE`` value for a PWM frequency (datasheet eq. 1), limited to 3..255."""
    check_positive("frequency_hz", frequency_hz)
    value = round(osc_hz / (4096.0 * frequency_hz)) - 1
    if not 3 <= value <= 255:
        raise ArgumentError(
            f"frequency_hz {frequency_hz} needs prescale {value}, outside 3..255 (24-1526 Hz)"
        )
    return int(value)


class Pca9685:
    """A PCA9685 on an I2C bus.

    Parameters
    ----------
    bus : I2CBus
        ``smbus2.SMBus`` or `hardware.i2c.FakeI2CBus`.
    address : int, optional
        7-bit I2C address (default 0x40).
    frequency_hz : float, optional
        PWM frequency (default 50 Hz, servos and RC ESCs).
    osc_hz : float, optional
        Oscillator frequency [Hz]; 25 MHz nominal, calibrate per board if needed.
    sleep : callable, optional
        ``sleep(seconds)``; injected in tests.

    Notes
    -----
    Construction runs the datasheet start-up: sleep, write the prescaler, wake with
    auto-increment, wait 500 us for the oscillator, restart.
    """

    def __init__(
        self,
        bus: I2CBus,
        *,
        address: int = 0x40,
        frequency_hz: float = 50.0,
        osc_hz: float = OSC_HZ,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        self.bus = bus
        self.address = int(address)
        self.osc_hz = check_positive("osc_hz", osc_hz)
        self.prescale = prescale_for(frequency_hz, self.osc_hz)
        self.frequency_hz = self.osc_hz / (4096.0 * (self.prescale + 1))
        self.n_channels = N_CHANNELS
        bus.write_byte_data(self.address, MODE1, MODE1_SLEEP | MODE1_ALLCALL)
        bus.write_byte_data(self.address, PRE_SCALE, self.prescale)
        bus.write_byte_data(self.address, MODE2, MODE2_OUTDRV)
        bus.write_byte_data(self.address, MODE1, MODE1_AI | MODE1_ALLCALL)
        sleep(5e-4)
        bus.write_byte_data(self.address, MODE1, MODE1_RESTART | MODE1_AI | MODE1_ALLCALL)

    @property
    def period_us(self) -> float:
        """PWM period [us] at the real (prescaled) frequency."""
        return 1e6 / self.frequency_hz

    def counts_for(self, pulse_us: float) -> int:
        """12-bit OFF count of a pulse of ``pulse_us`` microseconds (0..4095)."""
        counts = round(float(pulse_us) * 1e-6 * self.frequency_hz * 4096.0)
        if not 0 <= counts <= 4095:
            raise ArgumentError(
                f"pulse_us {pulse_us} is {counts} counts, outside 0..4095 at "
                f"{self.frequency_hz:.2f} Hz"
            )
        return int(counts)

    def set_counts(self, channel: int, off: int) -> None:
        """Switch ``channel`` on at count 0 and off at ``off`` (0 = output low)."""
        if not 0 <= channel < N_CHANNELS:
            raise ArgumentError(f"channel must be 0..15, got {channel}")
        if off <= 0:
            data = [0, 0, 0, 0x10]  # full off
        else:
            data = [0, 0, off & 0xFF, (off >> 8) & 0x0F]
        self.bus.write_i2c_block_data(self.address, LED0_ON_L + 4 * channel, data)

    def set_pulse_us(self, channel: int, pulse_us: float) -> None:
        """Output a pulse of ``pulse_us`` microseconds every period on ``channel``."""
        self.set_counts(channel, self.counts_for(pulse_us))

    def write_pulses(self, channels: np.ndarray, pulses_us: np.ndarray) -> None:
        """Set several channels (NaN pulse = output off)."""
        for ch, w in zip(channels, pulses_us, strict=True):
            if np.isnan(w):
                self.set_counts(int(ch), 0)
            else:
                self.set_pulse_us(int(ch), float(w))

    def all_off(self) -> None:
        """Every output low (the ESCs then see no signal and disarm)."""
        self.bus.write_i2c_block_data(self.address, ALL_LED_ON_L, [0, 0, 0, 0x10])
