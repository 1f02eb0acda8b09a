"""The fixed-rate loop and its watchdog (stepped clock, scripted sensors, fake stack)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pytest

from gnc.hardware.actuators import RecordingSink
from gnc.hardware.clock import SteppedClock
from gnc.hardware.config import build_calibration, default_config_path, load_config
from gnc.hardware.fake import FakeStack, ScriptedCommandSource, ScriptedPoseSource
from gnc.hardware.interfaces import Command, thrust_matrix_3dof
from gnc.hardware.loop import HardwareLoop, LoopConfig
from gnc.hardware.watchdog import SafetyReason
from gnc.models import fleet
from gnc.rt.runlog import RunLog

RATE = 50.0
DT = 1.0 / RATE
TARGET = Command(mode="dp", eta_ref=np.array([1.0, 0.5, 0.3]))


def _cal():
    cfg = load_config(default_config_path("voyager"))
    return build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))


def _loop(script, *, commands=None, stack=None, armed=True, log_path=None, clock=None, **cfg):
    cal = _cal()
    sink = RecordingSink(cal.n_channels)
    loop = HardwareLoop(
        stack=stack or FakeStack(thrust_matrix_3dof(cal.specs), dt=DT),
        calibration=cal,
        pose_source=ScriptedPoseSource(script),
        actuator_sink=sink,
        config=LoopConfig(
            rate_hz=RATE, stale_pose_s=cfg.pop("stale_pose_s", 1.5 * DT), arm_on_start=armed, **cfg
        ),
        command_source=ScriptedCommandSource(commands or {}),
        clock=clock or SteppedClock(),
        log_path=log_path,
        initial_command=TARGET,
    )
    return loop, sink, cal


def _neutral(cal, pulses) -> bool:
    """Every ESC at its centre pulse (zero thrust)."""
    return all(pulses[t.esc_channel] == t.pulse_us[1] for t in cal.thrusters)


def test_thrust_flows_when_armed_and_log_is_complete(tmp_path):
    script = [np.zeros(3)] * 50
    loop, sink, cal = _loop(script, log_path=tmp_path / "log")
    loop.run(n_ticks=50)
    assert all(armed for _, _, armed in sink.frames[:50])
    assert not _neutral(cal, sink.frames[10][1])
    log = RunLog.load(tmp_path / "log")
    assert log.complete and len(log) == 50
    np.testing.assert_allclose(log["t"], DT * np.arange(50))
    assert log["f"].shape == (50, 5) and log["pulses_us"].shape == (50, 16)
    assert log.units["tau_cmd"] == "N, N, N m" and log.meta["thrusters"] == list(cal.names)
    # what went to the sink is what was logged
    np.testing.assert_array_equal(log["pulses_us"][7], sink.frames[7][1])
    # the force actually applied is the calibration's inverse of the pulses
    _, force, _ = cal.decode(sink.frames[7][1])
    np.testing.assert_allclose(log["thrust_N"][7], force, atol=1e-9)


def test_stale_pose_gives_zero_thrust_within_two_ticks():
    last = 20
    script = [np.array([0.0, 0.0, 0.0])] * (last + 1)  # poses at ticks 0..20, then silence
    loop, sink, cal = _loop(script)
    recs = [loop.step() for _ in range(30)]
    assert recs[last].armed and not _neutral(cal, sink.frames[last][1])
    tripped = next(r.k for r in recs if not r.armed)
    assert tripped - last <= 2
    for r in recs[tripped:]:
        assert not r.armed and r.safe_mask & SafetyReason.NO_POSE
        assert _neutral(cal, sink.frames[r.k][1]) and np.all(r.frame.force_N == 0.0)


def test_nan_pose_gives_zero_thrust_at_once():
    script = [np.zeros(3)] * 10 + [np.array([np.nan, 0.0, 0.0])] + [np.zeros(3)] * 10
    loop, sink, cal = _loop(script)
    recs = [loop.step() for _ in range(21)]
    assert recs[9].armed
    assert not recs[10].armed and recs[10].safe_mask & SafetyReason.NON_FINITE
    assert _neutral(cal, sink.frames[10][1])
    # latched: fresh, finite poses do not re-arm by themselves
    assert not any(r.armed for r in recs[10:])


def test_rearm_needs_an_explicit_command_and_healthy_checks():
    script = [np.zeros(3)] * 5 + [None] * 5 + [np.zeros(3)] * 20
    commands = {8: Command(mode="dp", eta_ref=TARGET.eta_ref, arm=True),  # stale: refused
                15: Command(mode="dp", eta_ref=TARGET.eta_ref, arm=True)}  # fmt: skip
    loop, sink, cal = _loop(script, commands=commands)
    recs = [loop.step() for _ in range(25)]
    assert not recs[8].armed and not recs[14].armed
    assert recs[15].armed and recs[24].armed
    assert not _neutral(cal, sink.frames[20][1])
    assert loop.watchdog.n_trips == 1


def test_starts_safe_until_armed_and_operator_disarm():
    script = [np.zeros(3)] * 20
    commands = {3: Command(mode="dp", eta_ref=TARGET.eta_ref, arm=True),
                10: Command(mode="dp", eta_ref=TARGET.eta_ref, disarm=True)}  # fmt: skip
    loop, _, _ = _loop(script, commands=commands, armed=False)
    recs = [loop.step() for _ in range(15)]
    assert not recs[0].armed and recs[0].safe_mask & SafetyReason.NOT_ARMED
    assert recs[3].armed and recs[9].armed
    assert not recs[10].armed and recs[10].safe_mask & SafetyReason.OPERATOR


class _SlowStack(FakeStack):
    """Overruns its deadline on chosen ticks by advancing the stepped clock."""

    def __init__(self, clock, slow_ticks, *args, **kw):
        super().__init__(*args, **kw)
        self.clock, self.slow = clock, set(slow_ticks)

    def tick(self, t, pose, imu, command):
        if self.n_ticks in self.slow:
            self.clock.advance(1.2 * DT)
        return super().tick(t, pose, imu, command)


def test_missed_deadlines_streak_trips_safe():
    clock = SteppedClock()
    cal = _cal()
    stack = _SlowStack(clock, range(10, 20), thrust_matrix_3dof(cal.specs), dt=DT)
    loop, _, cal = _loop([np.zeros(3)] * 40, stack=stack, clock=clock, max_missed=3,
                            stale_pose_s=0.5)  # fmt: skip
    recs = [loop.step() for _ in range(30)]
    trip = next(r for r in recs if not r.armed)
    assert trip.safe_mask & SafetyReason.DEADLINES
    assert loop.stats.n_overruns >= 3
    # a single overrun does not trip
    clock2 = SteppedClock()
    stack2 = _SlowStack(clock2, [5, 9], thrust_matrix_3dof(cal.specs), dt=DT)
    loop2, _, _ = _loop(
        [np.zeros(3)] * 40, stack=stack2, clock=clock2, max_missed=3, stale_pose_s=0.5
    )
    assert all(loop2.step().armed for _ in range(20))


class _BrokenStack(FakeStack):
    def tick(self, t, pose, imu, command):
        if self.n_ticks == 5:
            raise RuntimeError("solver diverged")
        return super().tick(t, pose, imu, command)


def test_stack_exception_and_nan_output_trip_safe(caplog):
    cal = _cal()
    loop, sink, _ = _loop(
        [np.zeros(3)] * 10, stack=_BrokenStack(thrust_matrix_3dof(cal.specs), dt=DT)
    )
    recs = [loop.step() for _ in range(8)]
    assert not recs[5].armed and recs[5].safe_mask & SafetyReason.STACK_ERROR
    assert _neutral(cal, sink.frames[5][1])
    assert "solver diverged" in caplog.text


def test_safe_mode_is_passed_to_the_stack():
    seen = []

    class Spy(FakeStack):
        def tick(self, t, pose, imu, command):
            seen.append(command.mode)
            return super().tick(t, pose, imu, command)

    cal = _cal()
    loop, _, _ = _loop([np.zeros(3)] * 3 + [None] * 5, stack=Spy(thrust_matrix_3dof(cal.specs)))
    for _ in range(8):
        loop.step()
    assert seen[:3] == ["dp"] * 3 and seen[-1] == "safe"


def test_config_validation():
    with pytest.raises(Exception, match="rate_hz"):
        LoopConfig(rate_hz=0.0)


def test_stack_extras_are_logged_in_sim_names(tmp_path):
    from gnc.hardware.interfaces import TickOutput

    class WithExtras(FakeStack):
        log_units: ClassVar[dict[str, str]] = {"eta_d": "m, m, rad", "leg": "-"}

        def tick(self, t, pose, imu, command):
            out = super().tick(t, pose, imu, command)
            extras = {"eta_d": command.eta_ref * t, "leg": int(t > 0.1)}
            return TickOutput(out.tau_cmd, out.tau_ach, out.f, out.x_hat, extras=extras)

    cal = _cal()
    loop, _, _ = _loop([np.zeros(3)] * 20, stack=WithExtras(thrust_matrix_3dof(cal.specs)),
                       log_path=tmp_path / "log")  # fmt: skip
    loop.run(n_ticks=20)
    log = RunLog.load(tmp_path / "log")
    np.testing.assert_allclose(log["eta_d"], np.outer(DT * np.arange(20), TARGET.eta_ref))
    assert (
        log["leg"].dtype.kind == "i" and log["leg"][-1] == 1 and log.units["eta_d"] == "m, m, rad"
    )


def test_imu_on_the_fake_bus_reaches_the_stack_and_the_log(tmp_path):
    from gnc.hardware.bno055 import Bno055
    from gnc.hardware.i2c import FakeI2CBus

    bus = FakeI2CBus([0x28])
    bus.regs[0x28][0x00] = 0xA0
    imu = Bno055(bus, sleep=lambda s: None)
    bus.regs[0x28][0x18:0x1A] = (-450).to_bytes(2, "little", signed=True)  # gyro z: -0.5 rad/s
    seen = []

    class Spy(FakeStack):
        def tick(self, t, pose, imu, command):
            seen.append(imu)
            if t > 0.1:
                bus.regs.pop(0x28, None)  # the IMU drops off the bus
            return super().tick(t, pose, imu, command)

    cal = _cal()
    loop, _, _ = _loop([np.zeros(3)] * 20, stack=Spy(thrust_matrix_3dof(cal.specs)),
                       log_path=tmp_path / "log")  # fmt: skip
    loop.imu = imu
    loop.run(n_ticks=20)
    assert seen[0].gyro[2] == pytest.approx(0.5)  # body r = -sensor z
    assert seen[-1] is None  # a bus error gives no sample, not a crash
    log = RunLog.load(tmp_path / "log")
    assert log["imu_gyro"][0, 2] == pytest.approx(0.5) and np.isnan(log["imu_gyro"][-1]).all()
    assert log["armed"].all()


def test_nan_in_the_stack_output_trips_safe():
    from gnc.hardware.interfaces import TickOutput

    class NanStack(FakeStack):
        def tick(self, t, pose, imu, command):
            out = super().tick(t, pose, imu, command)
            if self.n_ticks == 4:
                return TickOutput(out.tau_cmd, out.tau_ach, out.f * np.nan, out.x_hat)
            return out

    cal = _cal()
    loop, sink, _ = _loop([np.zeros(3)] * 10, stack=NanStack(thrust_matrix_3dof(cal.specs)))
    recs = [loop.step() for _ in range(6)]
    assert recs[2].armed and not recs[3].armed
    assert recs[3].safe_mask & SafetyReason.NON_FINITE and _neutral(cal, sink.frames[3][1])


def test_gnc_stack_adapter_modes_and_rearm_reset():
    """The adapter of gnc.rt.stack.ControlStack: zero thrust outside 'dp', a controller restart
    from the estimate on every entry into 'dp', goals from a GoalSequencer."""
    from types import SimpleNamespace

    from gnc.hardware.gnc_stack import GncStackAdapter
    from gnc.rt.sequencer import GoalSequencer

    class StubStack:  # the interface of gnc.rt.stack.ControlStack used by the adapter
        def __init__(self):
            self.resets, self.goals, self.observed = [], [], []
            z = np.zeros(3)
            self.out = SimpleNamespace(x_hat=np.zeros(6), eta_d=z.copy(), nu_d=z.copy(),
                                       tau_cmd=z.copy(), tau_ach=z.copy(), f=np.zeros(5),
                                       alpha=np.zeros(2), commands={})  # fmt: skip

        def reset(self, eta0, nu0=None):  # as the real one: the estimate restarts at eta0
            self.resets.append(np.array(eta0))
            self.out.x_hat[:3] = eta0

        def observe(self, pose=None, tau_applied=None):  # observer alone, applied load
            self.observed.append(np.array(tau_applied))
            if pose is not None:
                self.out.x_hat[:3] = pose
            return self.out.x_hat

        mode = "dp"

        def set_mode(self, mode):
            self.mode = mode

        def tick(self, *, eta_r, pose=None):
            self.goals.append(np.array(eta_r))
            if pose is not None:
                self.out.x_hat[:3] = pose
            self.out.tau_cmd[:] = 1.0
            self.out.f[:] = 0.5
            self.out.commands = {"tunnel": {"force": 0.5, "command": 0.5},
                                 "port": {"angle": 0.3, "force": 0.2, "rotation": 0.0}}  # fmt: skip
            return self.out

    stub = StubStack()
    seq = GoalSequencer(np.array([[1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]), 0.1, 0.1, 0.0, 100.0)
    ad = GncStackAdapter(stub, sequencer=seq)
    safe = Command(mode="safe")
    dp = Command(mode="dp")
    out = ad.tick(0.0, np.array([0.5, 0.0, 0.0]), None, safe)
    assert len(stub.resets) == 1  # initialised from the first pose
    assert np.all(out.f == 0.0) and np.all(out.tau_cmd == 0.0) and out.actuator_commands is None
    # Outside 'dp' only the observer runs, with the load actually applied (zero), and the
    # controller is not ticked (nothing winds up).
    assert stub.goals == [] and len(stub.observed) == 1
    np.testing.assert_array_equal(stub.observed[-1], np.zeros(3))
    np.testing.assert_array_equal(out.extras["goal"], [0.5, 0.0, 0.0])  # holds the estimate
    out = ad.tick(0.02, np.array([0.5, 0.0, 0.0]), None, dp)
    assert len(stub.resets) == 2  # restart on entry into dp
    np.testing.assert_array_equal(out.extras["goal"], [1.0, 0.0, 0.0])
    assert out.actuator_commands["port"].angle_rad == 0.3 and np.all(out.f == 0.5)
    ad.tick(0.04, None, None, dp)
    assert len(stub.resets) == 2  # no restart while controlling
    ad.tick(0.06, None, None, safe)
    ad.tick(0.08, None, None, dp)
    assert len(stub.resets) == 3  # re-arm restarts again
    ad.tick(0.10, np.array([1.0, 0.0, 0.0]), None, dp)  # at goal 0 (hold 0 s) -> next leg
    assert ad.tick(0.12, np.array([1.0, 0.0, 0.0]), None, dp).extras["leg"] == 1


def test_gnc_stack_adapter_velocity_mode_and_bumpless_switch(voyager_library):
    """Operator velocity commands on the real stack; dp <-> velocity while armed is bumpless."""
    from gnc.hardware.gnc_stack import GncStackAdapter
    from gnc.rt import runtime
    from gnc.rt.stack import ControlStack

    rt = runtime.load(voyager_library)
    plant = rt["voyager_3dof_rk4_step"]
    B = rt.manifest.layout.B
    stack = ControlStack(rt, observer="ekf")
    ad = GncStackAdapter(stack)
    x = np.zeros(6)
    vel = Command(mode="velocity", nu_ref=np.array([0.1, 0.0, 0.0]))
    dp = Command(mode="dp", eta_ref=np.zeros(3))
    taus = []
    for n in range(750):
        cmd = vel if n < 500 else dp
        out = ad.tick(0.02 * n, x[:3].copy(), None, cmd)
        taus.append(out.tau_cmd)
        for _ in range(2):
            x = np.array(plant(x=x, tau=B @ out.f, nu_c=np.zeros(2))["x_next"])
        if n == 499:
            u_cruise = x[3]
    assert stack.mode == "dp"
    assert abs(u_cruise - 0.1) < 0.01  # the velocity command was tracked
    jumps = np.abs(np.diff(np.array(taus), axis=0)).max(axis=1)
    assert jumps[499] < 0.05  # the switch to dp did not step the commanded load
    assert abs(x[3]) < 0.05  # and DP brakes the vessel towards its goal
