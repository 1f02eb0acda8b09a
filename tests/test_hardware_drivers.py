"""PCA9685 and BNO055 drivers against a fake I2C bus; the calibration chain N -> PWM."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from gnc.errors import ArgumentError, ParameterError, SafetyError
from gnc.hardware.actuators import PwmActuatorSink
from gnc.hardware.bno055 import Bno055
from gnc.hardware.calibration import Calibration, ThrusterCalibration, setpoints_from_f
from gnc.hardware.config import build_calibration, default_config_path, load_config
from gnc.hardware.i2c import FakeI2CBus
from gnc.hardware.interfaces import ThrusterSetpoint, ThrusterSpec
from gnc.hardware.pca9685 import LED0_ON_L, MODE1, PRE_SCALE, Pca9685
from gnc.models import fleet

ADDR = 0x40
OSC = 25e6


def _counts_on_bus(bus: FakeI2CBus, channel: int) -> tuple[int, int]:
    regs = bus.regs[ADDR]
    base = LED0_ON_L + 4 * channel
    on = regs[base] | (regs[base + 1] << 8)
    off = regs[base + 2] | (regs[base + 3] << 8)
    return on, off


def test_pca9685_prescaler_and_startup():
    bus = FakeI2CBus([ADDR])
    pwm = Pca9685(bus, frequency_hz=50.0, sleep=lambda s: None)
    # datasheet eq. (1): prescale = round(25 MHz / (4096 * 50 Hz)) - 1 = 121 = 0x79
    assert bus.writes_to(ADDR, PRE_SCALE) == [0x79]
    # the prescaler is written while the SLEEP bit (0x10) is set, then the chip is woken
    i_pre = bus.writes.index((ADDR, PRE_SCALE, 0x79))
    mode1 = [(i, v) for i, (a, r, v) in enumerate(bus.writes) if r == MODE1]
    assert any(i < i_pre and v & 0x10 for i, v in mode1)
    assert mode1[-1][1] & 0x80 and mode1[-1][1] & 0x20 and not mode1[-1][1] & 0x10
    assert pwm.frequency_hz == pytest.approx(OSC / (4096 * 122))
    # the datasheet's worked example: 200 Hz -> 0x1E
    assert Pca9685(FakeI2CBus([ADDR]), frequency_hz=200.0, sleep=lambda s: None).prescale == 0x1E
    with pytest.raises(ArgumentError, match="outside 3..255"):
        Pca9685(FakeI2CBus([ADDR]), frequency_hz=5.0)


@pytest.mark.parametrize("pulse_us", [1300.0, 1500.0, 1700.0, 1475.0, 1575.0, 1675.0])
def test_pca9685_pulse_counts(pulse_us):
    bus = FakeI2CBus([ADDR])
    pwm = Pca9685(bus, sleep=lambda s: None)
    pwm.set_pulse_us(5, pulse_us)
    # one count is (prescale + 1) / f_osc seconds
    expected = round(pulse_us * 1e-6 * OSC / (0x79 + 1))
    assert _counts_on_bus(bus, 5) == (0, expected)


def test_pca9685_rejects_bad_channel_and_pulse():
    pwm = Pca9685(FakeI2CBus([ADDR]), sleep=lambda s: None)
    with pytest.raises(ArgumentError, match="channel"):
        pwm.set_pulse_us(16, 1500.0)
    with pytest.raises(ArgumentError, match="outside 0..4095"):
        pwm.set_pulse_us(0, 25000.0)
    with pytest.raises(OSError):
        Pca9685(FakeI2CBus([0x41]), address=ADDR)


def _voyager_cal() -> Calibration:
    cfg = load_config(default_config_path("voyager"))
    return build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))


def test_voyager_min_centre_max_on_the_bus():
    """Normalised -1 / 0 / 1 give the lab's ESC pulses on the right channels."""
    cal = _voyager_cal()
    bus = FakeI2CBus([ADDR])
    sink = PwmActuatorSink(Pca9685(bus, sleep=lambda s: None))
    lab = {
        "tunnel": (1300, 1500, 1700),
        "port": (1475, 1575, 1675),
        "starboard": (1475, 1575, 1675),
    }
    for k, force in enumerate((-1.0, 0.0, 1.0)):  # max_force_N = 1 N on Voyager
        sp = [ThrusterSetpoint(force, None if i == 0 else 0.0) for i in range(3)]
        frame = cal.apply(sp)
        sink.write(0.0, frame.pulses_us, armed=True)
        for t in cal.thrusters:
            expected = round(lab[t.spec.name][k] * 1e-6 * OSC / 122)
            assert _counts_on_bus(bus, t.esc_channel)[1] == expected, (t.spec.name, force)
    assert not cal.saturation_counts.any()


def test_clamping_is_counted_and_monotonic():
    cal = _voyager_cal()
    forces = np.linspace(-2.0, 2.0, 401)
    pulses = []
    for F in forces:
        fr = cal.apply(
            [ThrusterSetpoint(F), ThrusterSetpoint(0.0, 0.0), ThrusterSetpoint(0.0, 0.0)]
        )
        pulses.append(fr.pulses_us[0])
        assert fr.saturated[0] == (abs(F) > 1.0)
        assert abs(fr.force_N[0]) <= 1.0
    pulses = np.array(pulses)
    assert np.all(np.diff(pulses) >= 0.0)
    inside = np.abs(forces) <= 1.0
    assert np.all(np.diff(pulses[inside]) > 0.0)
    assert pulses.min() == 1300.0 and pulses.max() == 1700.0
    assert cal.saturation_counts[0] == np.count_nonzero(np.abs(forces) > 1.0)


def test_calibration_table_and_azimuth_reversal():
    spec = ThrusterSpec("az", "azimuth", max_force_N=2.0)
    cal = ThrusterCalibration(
        spec,
        esc_channel=0,
        pulse_us=(1475.0, 1575.0, 1675.0),
        table_force_N=(-1.0, 0.0, 0.5, 2.0),  # a non-linear (bollard-pull style) table
        table_command=(-1.0, 0.0, 0.5, 1.0),
        servo_channel=1,
        servo_angle_rad=(-np.pi / 2, np.pi / 2),
    )
    c, clamped = cal.command_from_force(1.25)
    assert c == pytest.approx(0.75) and not clamped
    assert cal.command_from_force(-3.0) == (-1.0, True)
    assert cal.force_from_command(cal.command_from_force(0.3)[0]) == pytest.approx(0.3)
    full = Calibration([cal], n_channels=2)
    # pointing backwards (pi) is reached by reversing the thrust at angle 0
    f = np.array([-1.0, 0.0])
    fr = full.apply(setpoints_from_f((spec,), f))
    assert fr.angle_rad[0] == pytest.approx(0.0, abs=1e-12)
    assert fr.force_N[0] == pytest.approx(-1.0)
    f_back, _, _ = full.decode(fr.pulses_us)
    np.testing.assert_allclose(f_back, f, atol=1e-9)
    # any direction round-trips within the force range
    for a in np.linspace(-np.pi, np.pi, 13):
        f = 0.4 * np.array([np.cos(a), np.sin(a)])
        np.testing.assert_allclose(
            full.decode(full.apply(setpoints_from_f((spec,), f)).pulses_us)[0], f, atol=1e-9
        )
    with pytest.raises(ParameterError, match="needs servo_channel"):
        ThrusterCalibration(spec, esc_channel=0)
    with pytest.raises(ParameterError, match="strictly increasing"):
        ThrusterCalibration(ThrusterSpec("t", "fixed"), esc_channel=0, pulse_us=(1500, 1400, 1700))


def test_zero_force_holds_the_servo_angle():
    cal = _voyager_cal()
    fr1 = cal.apply(setpoints_from_f(cal.specs, np.array([0.0, 0.0, 0.5, 0.0, 0.5])))
    fr2 = cal.apply(setpoints_from_f(cal.specs, np.zeros(5)))
    assert fr1.angle_rad[1] == pytest.approx(np.pi / 2)
    assert fr2.angle_rad[1] == fr1.angle_rad[1]  # no servo jump when the force vanishes
    assert np.all(fr2.force_N == 0.0)


def _i16(v: float) -> list[int]:
    return list(struct.pack("<h", round(v)))


def test_bno055_init_and_units():
    bus = FakeI2CBus([0x28])
    bus.regs[0x28][0x00] = 0xA0
    imu = Bno055(bus, sleep=lambda s: None)
    assert bus.writes_to(0x28, 0x3D) == [0x00, 0x08]  # CONFIG, then IMU fusion
    assert bus.writes_to(0x28, 0x3B) == [0x06]  # m/s^2, rad/s, rad
    regs = bus.regs[0x28]
    # datasheet scales: 100 LSB per m/s^2, 900 LSB per rad/s and per rad
    raw = {0x08: (0.5, 0.0, 9.81), 0x14: (0.0, 0.1, -1.0)}
    for base, vals in raw.items():
        lsb = 100.0 if base == 0x08 else 900.0
        regs[base : base + 6] = bytes(b for v in vals for b in _i16(v * lsb))
    heading, roll, pitch = 5.5, 0.05, -0.02
    regs[0x1A:0x20] = bytes(_i16(heading * 900) + _i16(roll * 900) + _i16(pitch * 900))
    regs[0x35] = 0xFF
    s = imu.read(1.0)
    # default mounting: body = diag(1, -1, -1) sensor
    np.testing.assert_allclose(s.accel, [0.5, 0.0, -9.81], atol=1e-2)
    np.testing.assert_allclose(s.gyro, [0.0, -0.1, 1.0], atol=2e-3)
    assert s.euler[2] == pytest.approx(heading - 2 * np.pi, abs=2e-3)
    assert s.euler[0] == pytest.approx(roll, abs=2e-3)
    assert s.calib == 0xFF


def test_bno055_wrong_chip():
    bus = FakeI2CBus([0x28])
    with pytest.raises(SafetyError, match="CHIP_ID"):
        Bno055(bus, sleep=lambda s: None)


def test_scalar_interpolation_matches_numpy():
    from gnc.hardware.calibration import _interp

    rng = np.random.default_rng(3)
    xp = np.sort(rng.normal(size=6))
    fp = rng.normal(size=6)
    for x in np.concatenate([rng.normal(scale=2.0, size=200), xp]):
        assert _interp(float(x), tuple(xp), tuple(fp)) == pytest.approx(
            np.interp(x, xp, fp), abs=1e-12
        )
