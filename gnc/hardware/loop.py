"""The fixed-rate hardware loop: sensors -> control stack -> calibration -> actuators, with
the watchdog and a crash-safe run log.

Tick ``k`` is due at ``t0 + k dt`` on the loop's `hardware.clock.Clock`. Each tick

1. waits for its deadline and records the wake-up jitter (actual - due) [s];
2. reads the pose source (new samples only; waits up to ``pose_wait_s`` real seconds, which
   makes a lock-step hardware-in-the-loop run deterministic; a stop request ends the wait),
   the IMU and the command source, each inside the safety net (a source that raises counts
   as ``INPUT_ERROR``, never a crash);
3. calls ``stack.tick(t, pose, imu, command)`` (``pose`` None unless a new valid, finite pose
   arrived; ``command.mode`` is ``"safe"`` while in SAFE);
4. runs the `hardware.watchdog.Watchdog` (stale pose: only poses the stack *accepted*
   (`TickOutput.pose_accepted`) are fresh; a run of rejected poses; NaN/inf, missed
   deadlines, stack or input error, operator disarm, a stall); an ``arm`` command re-arms
   only if every check passes;
5. armed: set-points from the stack -> `hardware.calibration.Calibration.apply` (the one place
   limits are applied, counted); SAFE: the neutral frame (zero thrust);
6. writes the pulses to the `ActuatorSink` through the `hardware.stall_guard.StallGuard`
   (whose timer thread zeroes the outputs if a tick stalls), calls the hooks (e.g. the DDS
   bridge), appends one sample to the `gnc.rt.runlog.LogWriter`.

A tick that ends after the next deadline is an overrun; if the loop falls more than a whole
period behind, the missed ticks are skipped (counted) instead of being run back to back.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from gnc.errors import ArgumentError, check_positive
from gnc.hardware.calibration import ActuatorFrame, Calibration, setpoints_from_f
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
    TickOutput,
)
from gnc.hardware.stall_guard import StallGuard
from gnc.hardware.watchdog import SafetyReason, Watchdog, WatchdogConfig, all_finite
from gnc.rt.log_channels import lookup
from gnc.rt.runlog import LogWriter

__all__ = ["HardwareLoop", "LoopConfig", "LoopStats", "TickHook", "TickRecord", "percentiles"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LoopConfig:
    """Loop settings.

    Parameters
    ----------
    rate_hz : float
        Tick rate, 10-100 Hz typical [Hz].
    stale_pose_s : float
        SAFE when the newest pose the stack accepted was received longer ago than this [s].
    max_missed : int
        Consecutive overruns that trip SAFE.
    max_rejected_poses : int
        Consecutive poses rejected by the stack's observer (gate) that trip SAFE.
    stall_timeout_s : float
        Real seconds without an output frame after an armed one at which the stall guard
        zeroes the outputs from its own thread; 0 (default): ``1.75 dt + pose_wait_s``.
    stall_latch_s : float
        A stall at least this long [s] latches SAFE; a shorter one only zeroed the outputs
        meanwhile (counted); 0 (default): ``max_missed`` periods.
    stall_guard : bool
        Run the stall guard in `HardwareLoop.run` (on a real-time clock; a
        `hardware.clock.SteppedClock` run has no real-time deadline to guard).
    pose_wait_s : float
        Real seconds a tick may wait for a pose packet (0 on the basin; > 0 for lock-step HIL).
    lockstep : bool
        HIL lock-step with the virtual vessel: the pose of tick ``k`` is the one stamped
        ``t_source = k dt``; older packets are discarded while waiting (up to ``pose_wait_s``).
    arm_on_start : bool
        Start armed (HIL tests only; on the vessel arm explicitly).
    flush_every : int
        Ticks per durable log chunk.
    modes : tuple of str
        Controller modes known to the stack; logged as the index ``mode_id`` (-1: unknown).
    """

    rate_hz: float = 50.0
    stale_pose_s: float = 0.1
    max_missed: int = 5
    pose_wait_s: float = 0.0
    arm_on_start: bool = False
    flush_every: int = 500
    lockstep: bool = False
    modes: tuple[str, ...] = ("safe", "idle", "dp", "velocity", "manual", "mpc")
    max_rejected_poses: int = 10
    stall_timeout_s: float = 0.0
    stall_latch_s: float = 0.0
    stall_guard: bool = True

    def __post_init__(self) -> None:
        check_positive("rate_hz", self.rate_hz)
        check_positive("pose_wait_s", self.pose_wait_s, strict=False)
        check_positive("stall_timeout_s", self.stall_timeout_s, strict=False)
        check_positive("stall_latch_s", self.stall_latch_s, strict=False)
        if not 1.0 <= self.rate_hz <= 1000.0:
            raise ArgumentError(f"rate_hz must be in 1..1000, got {self.rate_hz}")

    @property
    def dt(self) -> float:
        """Tick period [s]."""
        return 1.0 / self.rate_hz

    @property
    def stall_s(self) -> float:
        """The stall guard's timeout [s] (``stall_timeout_s`` or its automatic value)."""
        return self.stall_timeout_s or 1.75 * self.dt + self.pose_wait_s

    @property
    def stall_latch(self) -> float:
        """Stall length [s] that latches SAFE (``stall_latch_s`` or its automatic value)."""
        return max(self.stall_latch_s or self.max_missed * self.dt, self.stall_s)


@dataclass(frozen=True)
class TickRecord:
    """What happened in one tick (returned by `HardwareLoop.step`)."""

    k: int
    t: float
    armed: bool
    safe_mask: int
    pose: PoseSample | None
    output: TickOutput | None
    frame: ActuatorFrame
    command: Command
    jitter_s: float
    compute_s: float
    pose_accepted: bool = False


class TickHook(Protocol):
    """Called after every tick (e.g. `hardware.dds.DdsBridge`)."""

    def on_tick(self, record: TickRecord) -> None: ...


def percentiles(values: np.ndarray) -> dict[str, float]:
    """``{"p50", "p99", "max"}`` of a sample (NaN if empty)."""
    if values.size == 0:
        return {"p50": math.nan, "p99": math.nan, "max": math.nan}
    p50, p99 = np.percentile(values, [50.0, 99.0])
    return {"p50": float(p50), "p99": float(p99), "max": float(values.max())}


@dataclass
class LoopStats:
    """Timing statistics of a run: per-tick jitter and compute time [s], counters."""

    jitter_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    compute_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_ticks: int = 0
    n_overruns: int = 0
    n_skipped: int = 0
    n_trips: int = 0
    n_input_errors: int = 0
    n_stalls: int = 0
    n_short_stalls: int = 0
    n_poses_rejected: int = 0
    ports: dict[str, dict[str, Any]] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        return {
            "n_ticks": self.n_ticks,
            "n_overruns": self.n_overruns,
            "n_skipped": self.n_skipped,
            "n_trips": self.n_trips,
            "n_input_errors": self.n_input_errors,
            "n_stalls": self.n_stalls,
            "n_short_stalls": self.n_short_stalls,
            "n_poses_rejected": self.n_poses_rejected,
            "ports": self.ports,
            "jitter_s": percentiles(self.jitter_s),
            "compute_s": percentiles(self.compute_s),
        }


class _Series:
    """A growable float array without per-tick reallocation."""

    def __init__(self, capacity: int = 4096) -> None:
        self._a = np.empty(capacity)
        self._n = 0

    def append(self, v: float) -> None:
        if self._n == self._a.size:
            self._a = np.concatenate([self._a, np.empty(self._a.size)])
        self._a[self._n] = v
        self._n += 1

    def array(self) -> np.ndarray:
        return self._a[: self._n].copy()


class HardwareLoop:
    """The fixed-rate loop (module docstring).

    Parameters
    ----------
    stack : ControlStack
        Observer -> controller -> allocation.
    calibration : Calibration
        Thrusters (in allocation order) and their actuator chains.
    pose_source : PoseSource
        Motion capture.
    actuator_sink : ActuatorSink
        PCA9685 or network sink; ``n_channels`` must match the calibration.
    config : LoopConfig
        Rates, thresholds.
    command_source : CommandSource, optional
        Set-points and mode switch; without one the initial command holds.
    imu : ImuSource, optional
        Read every tick if given.
    clock : Clock, optional
        Default `MonotonicClock`; `hardware.clock.SteppedClock` for faster than real time.
    log_path : path, optional
        Run-log directory (`gnc.rt.runlog` format); no log if None.
    mcap_path : path, optional
        Also write the log's samples to this MCAP file (`gnc.rt.log_mcap_proc.open_stream`: a
        writer process fed through a non-blocking pipe, drops counted, so the tick never waits
        on it; log time = the loop's start in Unix ns + ``t``); no MCAP file if None.
    meta : mapping, optional
        Extra run-log metadata (vessel, bundle hash, config file, ...).
    initial_command : Command, optional
        Command in force until the command source sends one.
    hooks : sequence of TickHook, optional
        Called after each tick.
    """

    def __init__(
        self,
        *,
        stack: ControlStack,
        calibration: Calibration,
        pose_source: PoseSource,
        actuator_sink: ActuatorSink,
        config: LoopConfig,
        command_source: CommandSource | None = None,
        imu: ImuSource | None = None,
        clock: Clock | None = None,
        log_path: str | Path | None = None,
        mcap_path: str | Path | None = None,
        meta: Mapping[str, Any] | None = None,
        initial_command: Command | None = None,
        hooks: Sequence[TickHook] = (),
    ) -> None:
        if actuator_sink.n_channels != calibration.n_channels:
            raise ArgumentError(
                f"actuator sink has {actuator_sink.n_channels} channels, calibration "
                f"{calibration.n_channels}"
            )
        self.stack = stack
        self.cal = calibration
        self.pose_source = pose_source
        self.sink = actuator_sink
        self.config = config
        self.commands = command_source
        self.imu = imu
        self.clock = clock or MonotonicClock()
        self.log_path = None if log_path is None else Path(log_path)
        self.mcap_path = None if mcap_path is None else Path(mcap_path)
        self.mcap: Any = None  # the MCAP stream (open_stream) once the first tick answered
        self._epoch_ns = time.time_ns()
        self._shapes: tuple[int, int] | None = None
        self.meta = dict(meta or {})
        self.command = initial_command or Command()
        self.hooks = tuple(hooks)
        self.watchdog = Watchdog(
            WatchdogConfig(config.stale_pose_s, config.max_missed, config.max_rejected_poses),
            armed=config.arm_on_start,
        )
        self.guard = StallGuard(
            actuator_sink,
            calibration.neutral().pulses_us,
            timeout_s=config.stall_s,
            latch_s=config.stall_latch,
        )
        self._stop_event = threading.Event()
        self._stop_fn: Callable[[], bool] | None = None
        self._rejected_streak = 0
        self.writer: LogWriter | None = None
        self.k = 0
        self.t0: float | None = None
        self.last_pose: PoseSample | None = None
        self._last_valid_t: float | None = None
        self._overrun = False
        self._jitter = _Series()
        self._compute = _Series()
        self.stats = LoopStats()
        self._imu_errors = 0

    # -- one tick ---------------------------------------------------------------------------
    def step(self) -> TickRecord:
        """Run one tick (waits for its deadline on the clock)."""
        dt = self.config.dt
        if self.t0 is None:
            self.t0 = self.clock.now()
            self._epoch_ns = time.time_ns()  # Unix time of tick 0 (MCAP log time origin)
        due = self.t0 + self.k * dt
        self.clock.sleep_until(due)
        now = self.clock.now()
        if now - due >= dt:  # fell behind by whole periods: skip them
            skipped = int((now - due) // dt)
            self.k += skipped
            self.stats.n_skipped += skipped
            due = self.t0 + self.k * dt
        jitter = now - due
        wall0 = time.perf_counter()
        t = self.k * dt

        input_error = 0
        try:
            pose = self._read_pose(now, t)
        except Exception:  # the safety net: a failing source -> SAFE, never a crash
            log.exception("pose source failed at t=%.3f s", t)
            pose, input_error = None, SafetyReason.INPUT_ERROR
        pose_finite = True
        pose_in: np.ndarray | None = None
        if pose is not None:
            self.last_pose = pose
            pose_finite = all_finite(pose.eta) or not pose.valid
            if pose.valid and pose_finite:
                pose_in = pose.eta3
        imu: ImuSample | None = None
        if self.imu is not None:
            try:
                imu = self.imu.read(now)
            except OSError as exc:  # I2C NACK / bus error: that tick has no IMU sample
                self._imu_errors += 1
                log.warning("IMU read failed: %s", exc)
            except Exception:
                log.exception("IMU source failed at t=%.3f s", t)
                input_error = SafetyReason.INPUT_ERROR

        arm_request = False
        cmd = None
        if self.commands is not None:
            try:
                cmd = self.commands.read(now)
            except Exception:
                log.exception("command source failed at t=%.3f s", t)
                input_error = SafetyReason.INPUT_ERROR
            if cmd is not None:
                if cmd.disarm:
                    self.watchdog.trip(SafetyReason.OPERATOR)
                arm_request = cmd.arm and not cmd.disarm
                self.command = replace(cmd, arm=False, disarm=False)

        armed_before = self.watchdog.armed
        stack_cmd = self.command if armed_before else replace(self.command, mode="safe")
        out: TickOutput | None
        setpoints = None
        try:
            out = self.stack.tick(t, pose_in, imu, stack_cmd)
            finite_out = all_finite(out.tau_cmd, out.tau_ach, out.f, out.x_hat)
            if finite_out:
                setpoints = (
                    [out.actuator_commands[n] for n in self.cal.names]
                    if out.actuator_commands is not None
                    else setpoints_from_f(self.cal.specs, out.f)
                )
                finite_out = all_finite([(s.force_N, s.angle_rad or 0.0) for s in setpoints])
            stack_error = False
        except Exception:  # the safety net: any stack failure -> SAFE, never a crash
            log.exception("control stack failed at t=%.3f s", t)
            out, stack_error, finite_out = None, True, True
        accepted = False
        if pose_in is not None:  # only a pose the stack accepted is a fresh pose
            said = None if out is None else getattr(out, "pose_accepted", None)
            if out is not None and (said is None or said):
                accepted = True
                self._last_valid_t = now
                self._rejected_streak = 0
            else:
                self._rejected_streak += 1
                self.stats.n_poses_rejected += 1
        if input_error:
            self.stats.n_input_errors += 1
        finite = (
            pose_finite
            and (imu is None or all_finite(imu.euler, imu.gyro, imu.accel))
            and finite_out
        )
        mask = self.watchdog.check(
            now=now,
            pose_t_rx=self._last_valid_t,
            finite=finite,
            overrun=self._overrun,
            stack_error=stack_error,
            rejected_streak=self._rejected_streak,
            extra=input_error | (SafetyReason.STALL if self.guard.consume() else 0),
        )
        if arm_request and not self.watchdog.rearm():
            log.warning("re-arm refused: %s", SafetyReason.describe(mask))

        if self.watchdog.armed and setpoints is not None:
            frame = self.cal.apply(setpoints)
        else:
            frame = self.cal.neutral()
        if not self.guard.write(t, frame.pulses_us, armed=self.watchdog.armed):
            # the guard declared this tick stalled while it ran: its frame was not sent
            self.guard.consume()
            self.watchdog.trip(SafetyReason.STALL)
            mask |= SafetyReason.STALL
            frame = self.cal.neutral()

        record = TickRecord(
            k=self.k,
            t=t,
            armed=self.watchdog.armed,
            safe_mask=self.watchdog.latched if not self.watchdog.armed else mask,
            pose=pose,
            output=out,
            frame=frame,
            command=self.command,
            jitter_s=jitter,
            compute_s=0.0,
            pose_accepted=accepted,
        )
        for hook in self.hooks:
            hook.on_tick(record)
        compute = time.perf_counter() - wall0
        record = replace(record, compute_s=compute)
        self._log(record, now, imu)

        self._overrun = self.clock.now() > due + dt
        self.stats.n_overruns += self._overrun
        self.stats.n_ticks += 1
        self._jitter.append(jitter)
        self._compute.append(compute)
        self.k += 1
        return record

    def request_stop(self) -> None:
        """Ask `run` to stop after the current tick (safe from a signal handler or another
        thread); a tick waiting for a pose stops waiting within 50 ms."""
        self._stop_event.set()

    def _stopping(self) -> bool:
        return self._stop_event.is_set() or (self._stop_fn is not None and self._stop_fn())

    def _read_pose(self, now: float, t: float) -> PoseSample | None:
        wait = self.config.pose_wait_s
        if wait <= 0.0:
            return self.pose_source.read(now, timeout=0.0)
        half = 0.5 * self.config.dt
        deadline = time.monotonic() + wait
        while True:  # wait in slices, so that a stop request ends a long wait
            left = deadline - time.monotonic()
            pose = self.pose_source.read(now, timeout=max(0.0, min(left, 0.05)))
            if pose is not None and (not self.config.lockstep or pose.t_source > t - half):
                return pose
            if time.monotonic() >= deadline or self._stopping():
                return None

    # -- logging ----------------------------------------------------------------------------
    def _channels(self, out: TickOutput) -> dict[str, tuple]:
        n_thr = len(self.cal.names)
        chans: dict[str, tuple] = {
            "t": ((), "s"),
            "t_clock": ((), "s"),
            "jitter_s": ((), "s"),
            "compute_s": ((), "s"),
            "overrun": ((), "- (the previous tick ended after its deadline)", "bool"),
            "armed": ((), "-", "bool"),
            "safe_mask": ((), "bitmask (hardware.watchdog.SafetyReason)", "int32"),
            "mode_id": ((), "index into meta.modes", "int8"),
            "pose": ((6,), "m, m, m, rad, rad, rad (NED)"),
            "pose_new": ((), "-", "bool"),
            "pose_accepted": ((), "- (a new pose the stack accepted)", "bool"),
            "pose_age_s": ((), "s"),
            "imu_gyro": ((3,), "rad/s (body)"),
            "imu_euler": ((3,), "rad"),
            "eta_ref": ((3,), "m, m, rad"),
            "nu_ref": ((3,), "m/s, m/s, rad/s"),
            "tau_cmd": ((3,), "N, N, N m"),
            "tau_ach": ((3,), "N, N, N m"),
            "f": ((out.f.size,), "N"),
            "x_hat": ((out.x_hat.size,), "m, m, rad, m/s, m/s, rad/s"),
            "thrust_command": ((n_thr,), "normalised"),
            "thrust_angle": ((n_thr,), "rad"),
            "thrust_N": ((n_thr,), "N"),
            "saturated": ((n_thr,), "-", "bool"),
            "pulses_us": ((self.cal.n_channels,), "us"),
        }
        for name, value in (out.extras or {}).items():
            if name in chans:
                raise ArgumentError(f"stack extra channel {name!r} clashes with a loop channel")
            arr = np.asarray(value)
            dtype = arr.dtype.name if arr.dtype.kind in "biu" else "float64"
            entry = lookup(name, arr.shape)  # units of the channel registry
            chans[name] = (arr.shape, "" if entry is None else entry.unit, dtype)
        return chans

    def _log(self, r: TickRecord, now: float, imu: ImuSample | None) -> None:
        if self.log_path is None and self.mcap_path is None:
            return
        out = r.output
        if self._shapes is None:
            if out is None:
                return  # shapes unknown until the stack answered once
            meta = {
                "source": "hardware",
                "rate_hz": self.config.rate_hz,
                "thrusters": list(self.cal.names),
                "modes": list(self.config.modes),
                "t0_unix_ns": self._epoch_ns,  # wall time of tick 0 (MCAP log-time origin)
                **self.meta,
            }
            chans = self._channels(out)
            if self.log_path is not None:
                self.writer = LogWriter(
                    self.log_path, chans, meta=meta, flush_every=self.config.flush_every
                )
            if self.mcap_path is not None:
                from gnc.rt.log_mcap_proc import open_stream  # mcap only where asked for

                self.mcap = open_stream(self.mcap_path, chans, meta=meta, epoch_ns=self._epoch_ns)
            self._shapes = (out.f.size, out.x_hat.size)
            self._extras = {
                n: np.full(np.shape(v), np.nan)
                if np.asarray(v).dtype.kind == "f"
                else np.zeros(np.shape(v), np.asarray(v).dtype)
                for n, v in (out.extras or {}).items()
            }
        nan3 = np.full(3, np.nan)
        pose = self.last_pose
        mode = "safe" if not r.armed else r.command.mode
        extras = dict(self._extras)
        if out is not None and out.extras:
            extras.update(out.extras)
        sample = dict(
            **extras,
            t=r.t,
            t_clock=now,
            jitter_s=r.jitter_s,
            compute_s=r.compute_s,
            overrun=self._overrun,
            armed=r.armed,
            safe_mask=r.safe_mask,
            mode_id=self.config.modes.index(mode) if mode in self.config.modes else -1,
            pose=pose.eta if pose is not None else np.full(6, np.nan),
            pose_new=r.pose is not None,
            pose_accepted=r.pose_accepted,
            pose_age_s=math.nan if self._last_valid_t is None else now - self._last_valid_t,
            imu_gyro=imu.gyro if imu is not None else nan3,
            imu_euler=imu.euler if imu is not None else nan3,
            eta_ref=r.command.eta_ref,
            nu_ref=r.command.nu_ref,
            tau_cmd=out.tau_cmd if out is not None else nan3,
            tau_ach=out.tau_ach if out is not None else nan3,
            f=out.f if out is not None else np.full(self._shapes[0], np.nan),
            x_hat=out.x_hat if out is not None else np.full(self._shapes[1], np.nan),
            thrust_command=r.frame.command,
            thrust_angle=r.frame.angle_rad,
            thrust_N=r.frame.force_N,
            saturated=r.frame.saturated,
            pulses_us=r.frame.pulses_us,
        )
        if self.writer is not None:
            self.writer.append(**sample)
        if self.mcap is not None:
            self.mcap.append(**sample)

    # -- run --------------------------------------------------------------------------------
    def run(
        self,
        *,
        n_ticks: int | None = None,
        duration_s: float | None = None,
        stop: Callable[[], bool] | None = None,
    ) -> LoopStats:
        """Tick until ``n_ticks`` ticks, ``duration_s`` of loop time, or ``stop()`` is true
        (or `request_stop` was called); then send the neutral frame, close the log and return
        the statistics. The stall guard's thread runs meanwhile (``config.stall_guard``)."""
        self._stop_fn = stop
        if self.config.stall_guard and not isinstance(self.clock, SteppedClock):
            self.guard.start()
        try:
            while True:
                if n_ticks is not None and self.stats.n_ticks >= n_ticks:
                    break
                if duration_s is not None and self.k * self.config.dt >= duration_s:
                    break
                if self._stopping():
                    break
                self.step()
        finally:
            self.guard.stop()
            self._stop_fn = None
            self.shutdown()
        return self.stats

    def shutdown(self) -> None:
        """Neutral outputs, flush and close the log (idempotent)."""
        try:
            t = self.k * self.config.dt
            with self.guard.lock:
                self.sink.write(t, self.cal.neutral().pulses_us, armed=False)
        finally:
            if self.writer is not None:
                self.writer.close()
            self.stats.jitter_s = self._jitter.array()
            self.stats.compute_s = self._compute.array()
            self.stats.n_trips = self.watchdog.n_trips
            self.stats.n_stalls = self.guard.n_stalls
            self.stats.n_short_stalls = self.guard.n_short
            for src in (self.pose_source, self.commands):
                # a source wrapping another (hardware.ros_commands) lists every port in `ports`
                for port in getattr(src, "ports", None) or (getattr(src, "stats", None),):
                    if port is not None and hasattr(port, "summary"):
                        self.stats.ports[port.port] = port.summary()
            if self.mcap is not None:  # drains its queue, finishes the file
                self.mcap.close()
