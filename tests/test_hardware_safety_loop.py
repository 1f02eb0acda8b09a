"""Watchdog blind spots and stopping of the loop (issue 18, items 3 and 8).

- a tick that stalls (0.5 s, 3 s) has its outputs zeroed from the stall guard's thread
  within 2 control periods, counted as a trip, and its own late frame never reaches the sink;
- only poses the stack accepted keep the pose watchdog fresh; a run of rejected poses trips
  ``POSE_REJECTED`` (and a 5 m mocap step through the real EKF stack goes SAFE);
- a failing pose or command source trips SAFE (``INPUT_ERROR``) instead of killing the loop;
- SIGTERM and `HardwareLoop.request_stop` end a tick waiting with a huge ``pose_wait_s``.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace

import numpy as np
import pytest

from gnc.hardware.clock import MonotonicClock, SteppedClock
from gnc.hardware.config import build_calibration, default_config_path, load_config
from gnc.hardware.fake import FakeStack, ScriptedCommandSource, ScriptedPoseSource
from gnc.hardware.interfaces import Command, thrust_matrix_3dof
from gnc.hardware.loop import HardwareLoop, LoopConfig
from gnc.hardware.watchdog import SafetyReason
from gnc.models import fleet

RATE = 50.0
DT = 1.0 / RATE
TARGET = Command(mode="dp", eta_ref=np.array([1.0, 0.5, 0.3]))


def _cal():
    cfg = load_config(default_config_path("voyager"))
    return build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))


class TimedSink:
    """Every frame with its real time: ``(t_monotonic, pulses_us, armed)``."""

    def __init__(self, n_channels: int) -> None:
        self.n_channels = n_channels
        self.frames: list[tuple[float, np.ndarray, bool]] = []

    def write(self, t: float, pulses_us: np.ndarray, *, armed: bool) -> None:
        self.frames.append((time.monotonic(), np.array(pulses_us), armed))

    def close(self) -> None:
        pass


class StallingStack(FakeStack):
    """`FakeStack` whose tick ``stall_at`` sleeps ``stall_s`` real seconds (a hung call)."""

    def __init__(self, B, *, stall_at: int, stall_s: float) -> None:
        super().__init__(B, dt=DT)
        self.stall_at, self.stall_s = stall_at, stall_s

    def tick(self, t, pose, imu, command):
        if self.n_ticks == self.stall_at:
            time.sleep(self.stall_s)
        return super().tick(t, pose, imu, command)


class GatingStack(FakeStack):
    """`FakeStack` whose observer rejects every pose from tick ``reject_from`` on."""

    def __init__(self, B, *, reject_from: int) -> None:
        super().__init__(B, dt=DT)
        self.reject_from = reject_from

    def tick(self, t, pose, imu, command):
        rejecting = self.n_ticks >= self.reject_from
        out = super().tick(t, None if rejecting else pose, imu, command)
        return replace(out, pose_accepted=pose is not None and not rejecting)


def _neutral(cal, pulses) -> bool:
    return all(pulses[t.esc_channel] == t.pulse_us[1] for t in cal.thrusters)


@pytest.mark.parametrize("stall_s", [0.5, 3.0])
def test_a_stalled_tick_has_its_outputs_zeroed_within_two_periods(stall_s):
    cal = _cal()
    sink = TimedSink(cal.n_channels)
    stall_at = 25
    loop = HardwareLoop(
        stack=StallingStack(thrust_matrix_3dof(cal.specs), stall_at=stall_at, stall_s=stall_s),
        calibration=cal,
        pose_source=ScriptedPoseSource([np.zeros(3)] * 1000),
        actuator_sink=sink,
        config=LoopConfig(rate_hz=RATE, stale_pose_s=10.0, arm_on_start=True),
        clock=MonotonicClock(),
        initial_command=TARGET,
    )
    stats = loop.run(n_ticks=stall_at + 10)
    frames = sink.frames
    # the last frame before the stall is armed thrust; the next one is the guard's neutral,
    # written while the stalled tick still sleeps
    i = next(k for k, (_, _, armed) in enumerate(frames) if not armed)
    assert i == stall_at
    t_last, pulses_last, armed_last = frames[i - 1]
    assert armed_last and not _neutral(cal, pulses_last)
    t_zero, pulses_zero, _ = frames[i]
    reaction = t_zero - t_last
    assert _neutral(cal, pulses_zero) and frames[i + 1][0] - t_zero > 0.8 * stall_s
    assert reaction <= 2.0 * DT, f"outputs zeroed {reaction * 1e3:.1f} ms after the last frame"
    assert stats.n_stalls == 1 and loop.guard.reactions_s[0] == pytest.approx(reaction, abs=2e-3)
    # the stalled tick's own frame and every later one: neutral, SAFE latched with STALL
    assert all(not armed and _neutral(cal, p) for _, p, armed in frames[i:])
    assert stats.n_trips == 1 and loop.watchdog.latched & SafetyReason.STALL
    print(f"stall {stall_s} s: outputs zeroed {reaction * 1e3:.1f} ms after the last frame")


def test_a_short_stall_zeroes_the_outputs_meanwhile_but_does_not_latch():
    cal = _cal()
    sink = TimedSink(cal.n_channels)
    loop = HardwareLoop(
        stack=StallingStack(thrust_matrix_3dof(cal.specs), stall_at=25, stall_s=0.06),
        calibration=cal,
        pose_source=ScriptedPoseSource([np.zeros(3)] * 1000),
        actuator_sink=sink,
        config=LoopConfig(rate_hz=RATE, stale_pose_s=10.0, arm_on_start=True, stall_latch_s=0.5),
        clock=MonotonicClock(),
        initial_command=TARGET,
    )
    stats = loop.run(n_ticks=40)
    i = next(k for k, (_, _, armed) in enumerate(sink.frames) if not armed)
    assert i == 25 and _neutral(cal, sink.frames[i][1])  # zeroed during the 60 ms stall
    assert all(armed for _, _, armed in sink.frames[i + 1 : -1])  # then control goes on
    assert stats.n_stalls == 1 and stats.n_short_stalls == 1 and stats.n_trips == 0


def test_rejected_poses_do_not_keep_the_watchdog_fresh():
    cal = _cal()
    sink = TimedSink(cal.n_channels)
    loop = HardwareLoop(
        stack=GatingStack(thrust_matrix_3dof(cal.specs), reject_from=20),
        calibration=cal,
        pose_source=ScriptedPoseSource([np.zeros(3)] * 100),  # a pose every tick, all along
        actuator_sink=sink,
        config=LoopConfig(rate_hz=RATE, stale_pose_s=1.5 * DT, arm_on_start=True),
        clock=SteppedClock(),
        initial_command=TARGET,
    )
    recs = [loop.step() for _ in range(40)]
    assert all(r.armed and r.pose_accepted for r in recs[:20])
    tripped = next(r.k for r in recs if not r.armed)
    assert tripped <= 22  # stale within 2 ticks of the last accepted pose
    assert recs[-1].safe_mask & SafetyReason.NO_POSE
    assert loop.stats.n_poses_rejected == 20


def test_a_run_of_rejected_poses_is_a_fault_of_its_own():
    cal = _cal()
    loop = HardwareLoop(
        stack=GatingStack(thrust_matrix_3dof(cal.specs), reject_from=20),
        calibration=cal,
        pose_source=ScriptedPoseSource([np.zeros(3)] * 100),
        actuator_sink=TimedSink(cal.n_channels),
        config=LoopConfig(rate_hz=RATE, stale_pose_s=10.0, max_rejected_poses=7, arm_on_start=True),
        clock=SteppedClock(),
        initial_command=TARGET,
    )
    recs = [loop.step() for _ in range(40)]
    tripped = next(r for r in recs if not r.armed)
    assert tripped.k == 20 + 7 - 1 and tripped.safe_mask == SafetyReason.POSE_REJECTED


def test_a_mocap_step_through_the_ekf_stack_goes_safe(voyager_library):
    from gnc.hardware.gnc_stack import GncStackAdapter
    from gnc.rt import runtime
    from gnc.rt.stack import ControlStack

    cal = _cal()
    stack = GncStackAdapter(ControlStack(runtime.load(voyager_library), observer="ekf"))
    step = np.array([5.0, 0.0, 0.0])
    script = [np.zeros(3)] * 50 + [step] * 150  # the mocap jumps by 5 m and stays there
    loop = HardwareLoop(
        stack=stack,
        calibration=cal,
        pose_source=ScriptedPoseSource(script),
        actuator_sink=TimedSink(cal.n_channels),
        config=LoopConfig(rate_hz=RATE, stale_pose_s=0.1, arm_on_start=True),
        clock=SteppedClock(),
        initial_command=Command(mode="dp", eta_ref=np.zeros(3)),
    )
    recs = [loop.step() for _ in range(200)]
    assert all(r.armed for r in recs[:50])
    assert not any(r.pose_accepted for r in recs[50:55])  # the EKF's gate rejects the jump
    tripped = next(r.k for r in recs if not r.armed)
    assert 50 < tripped <= 50 + 10  # ... and the vessel goes SAFE (stale: ~5 ticks)
    assert not any(r.armed for r in recs[tripped:])  # latched until an explicit arm


class RaisingCommands:
    def __init__(self, at: int) -> None:
        self.at, self.k = at, 0

    def read(self, now):
        self.k += 1
        if self.k == self.at:
            raise RuntimeError("decoder bug")
        return None

    def close(self):
        pass


class RaisingPoses(ScriptedPoseSource):
    def read(self, now, timeout=0.0):
        if self.k == 5:
            self.k += 1
            raise ConnectionError("mocap went away")
        return super().read(now, timeout)


@pytest.mark.parametrize("which", ["command", "pose"])
def test_a_failing_source_trips_safe_and_the_loop_goes_on(which, caplog):
    cal = _cal()
    poses = [np.zeros(3)] * 30
    loop = HardwareLoop(
        stack=FakeStack(thrust_matrix_3dof(cal.specs), dt=DT),
        calibration=cal,
        pose_source=RaisingPoses(poses) if which == "pose" else ScriptedPoseSource(poses),
        actuator_sink=TimedSink(cal.n_channels),
        config=LoopConfig(rate_hz=RATE, stale_pose_s=10.0, arm_on_start=True),
        command_source=RaisingCommands(6) if which == "command" else ScriptedCommandSource({}),
        clock=SteppedClock(),
        initial_command=TARGET,
    )
    recs = [loop.step() for _ in range(20)]
    assert all(r.armed for r in recs[:5])
    assert not recs[5].armed and recs[5].safe_mask & SafetyReason.INPUT_ERROR
    assert loop.stats.n_input_errors == 1 and len(recs) == 20
    assert f"{which} source failed" in caplog.text


def test_request_stop_ends_a_long_pose_wait():
    cal = _cal()
    loop = HardwareLoop(
        stack=FakeStack(thrust_matrix_3dof(cal.specs), dt=DT),
        calibration=cal,
        pose_source=ScriptedPoseSource([]),  # never a pose
        actuator_sink=TimedSink(cal.n_channels),
        config=LoopConfig(rate_hz=RATE, pose_wait_s=1e6),
        clock=SteppedClock(),
    )
    thread = threading.Thread(target=loop.run, daemon=True)
    thread.start()
    time.sleep(0.3)
    t0 = time.monotonic()
    loop.request_stop()
    thread.join(timeout=5.0)
    assert not thread.is_alive() and time.monotonic() - t0 < 0.5


def test_sigterm_stops_gnc_hardware_run_with_a_huge_pose_wait(tmp_path):
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    cmd = [
        sys.executable, "-m", "gnc.cli", "hardware", "run", "--vessel", "voyager",
        "--stack", "fake", "--log", str(tmp_path / "log"),
        "--set", 'actuators.sink="udp"', "--set", "loop.pose_wait_s=1e6",
        "--set", 'pose.bind="127.0.0.1:0"', "--set", 'commands.bind="127.0.0.1:0"',
    ]  # fmt: skip
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env) as proc:
        try:
            line = proc.stdout.readline().decode()
            time.sleep(0.5)  # the first tick is now waiting for a pose
            t0 = time.monotonic()
            proc.send_signal(signal.SIGTERM)
            out, err = proc.communicate(timeout=10.0)
            took = time.monotonic() - t0
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert "logging to" in line, err.decode()
    assert proc.returncode == 0 and took < 2.0, f"exit {proc.returncode} after {took:.2f} s"
    assert "pose port: 0 datagrams" in out.decode()
