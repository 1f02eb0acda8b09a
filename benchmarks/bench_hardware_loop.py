"""Hardware-loop timing: wake-up jitter at 100 Hz and compute time per tick.

Runs the real `hardware.loop.HardwareLoop` on the monotonic clock with the voyager
calibration, a UDP actuator sink (to a socket nobody reads), the crash-safe run log in a temp
directory and the `hardware.fake.FakeStack` (``--stack pipeline`` uses ``gnc.pipeline`` once
it exists). Prints jitter and compute percentiles, with and without the final busy-wait.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_hardware_loop.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from gnc.hardware.actuators import UdpActuatorSink
from gnc.hardware.calibration import setpoints_from_f
from gnc.hardware.clock import MonotonicClock, set_realtime_priority
from gnc.hardware.config import build_calibration, default_config_path, load_config
from gnc.hardware.fake import FakeStack, ScriptedPoseSource
from gnc.hardware.interfaces import Command, thrust_matrix_3dof
from gnc.hardware.loop import HardwareLoop, LoopConfig
from gnc.hardware.netproto import udp_socket
from gnc.models import fleet

RATE = 100.0


def _cal():
    cfg = load_config(default_config_path("voyager"))
    return build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))


BUNDLE: str | None = None


def _stack(kind: str, cal):
    if kind == "fake":
        return FakeStack(thrust_matrix_3dof(cal.specs), dt=1.0 / RATE)
    # the real stack on a compiled vessel bundle; its control_dt may differ from 10 ms, which
    # does not change the cost of a tick (timing only, the poses are scripted)
    from gnc.hardware.gnc_stack import GncStackAdapter
    from gnc.rt import runtime
    from gnc.rt.stack import ControlStack

    return GncStackAdapter(ControlStack(runtime.load(BUNDLE), observer="ekf"))


def run_loop(seconds: float, *, spin_s: float, stack_kind: str, log_dir: Path) -> dict:
    cal = _cal()
    rx = udp_socket("127.0.0.1:0")  # a sink target that never reads
    host, port = rx.getsockname()
    n = int(seconds * RATE)
    pose = [np.array([0.01 * k, 0.0, 0.0]) for k in range(n + 10)]
    loop = HardwareLoop(
        stack=_stack(stack_kind, cal),
        calibration=cal,
        pose_source=ScriptedPoseSource(pose),
        actuator_sink=UdpActuatorSink(f"{host}:{port}"),
        config=LoopConfig(rate_hz=RATE, arm_on_start=True, stale_pose_s=0.05, flush_every=500),
        clock=MonotonicClock(spin_s=spin_s),
        log_path=log_dir,
        initial_command=Command(mode="dp", eta_ref=np.array([1.0, 0.0, 0.0])),
    )
    stats = loop.run(n_ticks=n)
    rx.close()
    return stats.summary()


def micro(n: int = 5000) -> dict[str, float]:
    """Per-tick cost of the pieces [us]."""
    cal = _cal()
    stack = FakeStack(thrust_matrix_3dof(cal.specs), dt=1.0 / RATE)
    cmd = Command(mode="dp", eta_ref=np.array([1.0, 0.0, 0.0]))
    out = stack.tick(0.0, np.zeros(3), None, cmd)
    res = {}
    t0 = time.perf_counter()
    for k in range(n):
        stack.tick(k / RATE, np.zeros(3), None, cmd)
    res["fake stack tick"] = (time.perf_counter() - t0) / n * 1e6
    if BUNDLE:
        gs = _stack("gnc", cal)
        t0 = time.perf_counter()
        for k in range(n):
            gs.tick(k / RATE, np.array([0.001 * k, 0.0, 0.0]), None, cmd)
        res["gnc stack tick"] = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    for _ in range(n):
        cal.apply(setpoints_from_f(cal.specs, out.f))
    res["N -> PWM (calibration)"] = (time.perf_counter() - t0) / n * 1e6
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--stack", choices=("fake", "gnc"), default="fake")
    ap.add_argument("--bundle", default=None, help="vessel bundle library (for --stack gnc)")
    args = ap.parse_args()
    global BUNDLE
    BUNDLE = args.bundle
    if args.stack == "gnc" and not args.bundle:
        ap.error("--stack gnc needs --bundle")
    print(f"hardware loop at {RATE:.0f} Hz, {args.seconds:.0f} s per run, stack={args.stack}")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, spin, fifo in (
            ("sleep + 0.5 ms spin", 5e-4, None),
            ("sleep only", 0.0, None),
            ("SCHED_FIFO 50 + spin", 5e-4, 50),
        ):
            if fifo and not set_realtime_priority(fifo):
                print(f"  {label}: not permitted here (needs root or CAP_SYS_NICE)")
                continue
            s = run_loop(
                args.seconds,
                spin_s=spin,
                stack_kind=args.stack,
                log_dir=Path(tmp) / label.replace(" ", "_"),
            )
            set_realtime_priority(None)
            results[label] = s
            j, c = s["jitter_s"], s["compute_s"]
            print(
                f"  {label:22s} jitter p50 {j['p50'] * 1e6:8.1f} us  p99 {j['p99'] * 1e6:8.1f} us  "
                f"max {j['max'] * 1e6:8.1f} us | compute p50 {c['p50'] * 1e6:7.1f} us  "
                f"p99 {c['p99'] * 1e6:7.1f} us  max {c['max'] * 1e6:8.1f} us | "
                f"overruns {s['n_overruns']}, skipped {s['n_skipped']}"
            )
    a, b = results["sleep + 0.5 ms spin"]["jitter_s"], results["sleep only"]["jitter_s"]
    print(f"  jitter p99 ratio sleep-only / spin: {b['p99'] / a['p99']:.2f}x")
    if "SCHED_FIFO 50 + spin" in results:
        c = results["SCHED_FIFO 50 + spin"]["jitter_s"]
        print(
            f"  jitter p99 ratio SCHED_OTHER / SCHED_FIFO (both spin): {a['p99'] / c['p99']:.1f}x"
        )
    share = results["sleep + 0.5 ms spin"]["compute_s"]["p99"] / 0.01 * 100
    print(f"  compute p99 as share of the 10 ms period: {share:.1f} %")
    for k, v in micro().items():
        print(f"  {k:24s} {v:7.1f} us per tick")


if __name__ == "__main__":
    main()
