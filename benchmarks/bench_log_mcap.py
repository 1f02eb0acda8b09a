"""MCAP from the hardware loop (``gnc hardware run ... --mcap FILE``): the writer's cost and
what it does to the loop.

Runs the real `gnc.hardware.loop.HardwareLoop` at 100 Hz on the monotonic clock (voyager
calibration, a UDP sink nobody reads, the crash-safe run log, `gnc.hardware.fake.FakeStack`),
alternately without and with ``mcap_path`` (`gnc.rt.log_mcap_proc.open_stream`: a writer
process fed through a non-blocking pipe), and prints wake-up jitter and compute percentiles of
each, the samples the stream dropped, the cost of the stream's ``append`` in the loop's thread
and of encoding one sample in the writer. Ratios come from runs of this one process; on a
machine shared with other work the writer competes with the loop for the CPUs, on the Pi it
runs on a core of its own (and ``--rt-priority`` preempts it).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_log_mcap.py [--seconds 6]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from targets import target

from gnc.hardware.actuators import UdpActuatorSink
from gnc.hardware.clock import MonotonicClock
from gnc.hardware.config import build_calibration, default_config_path, load_config
from gnc.hardware.fake import FakeStack, ScriptedPoseSource
from gnc.hardware.interfaces import Command, thrust_matrix_3dof
from gnc.hardware.loop import HardwareLoop, LoopConfig
from gnc.hardware.netproto import udp_socket
from gnc.models import fleet
from gnc.rt.log_mcap import McapLogWriter
from gnc.rt.log_mcap_proc import open_stream
from gnc.rt.runlog import RunLog

RATE = 100.0


def _cal():
    cfg = load_config(default_config_path("voyager"))
    return build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))


def run_loop(seconds: float, tmp: Path, tag: str, *, mcap: bool) -> tuple[dict, HardwareLoop]:
    cal = _cal()
    rx = udp_socket("127.0.0.1:0")
    host, port = rx.getsockname()
    n = int(seconds * RATE)
    loop = HardwareLoop(
        stack=FakeStack(thrust_matrix_3dof(cal.specs), dt=1.0 / RATE),
        calibration=cal,
        pose_source=ScriptedPoseSource([np.array([0.01 * k, 0.0, 0.0]) for k in range(n + 10)]),
        actuator_sink=UdpActuatorSink(f"{host}:{port}"),
        config=LoopConfig(rate_hz=RATE, arm_on_start=True, stale_pose_s=0.05),
        clock=MonotonicClock(spin_s=5e-4),
        log_path=tmp / f"log_{tag}",
        mcap_path=tmp / f"{tag}.mcap" if mcap else None,
        initial_command=Command(mode="dp", eta_ref=np.array([1.0, 0.0, 0.0])),
    )
    stats = loop.run(n_ticks=n)
    rx.close()
    return stats.summary(), loop


def per_sample_costs(log: RunLog, tmp: Path) -> tuple[float, float]:
    """(append in the loop's thread, encode + write in the writer thread) per sample [s]."""
    names = list(log.channels)
    rows = [{k: log[k][i] for k in names} for i in range(len(log))]
    w = McapLogWriter(tmp / "enc.mcap", dict(log.channels), meta=dict(log.meta))
    t0 = time.perf_counter()
    for r in rows:
        w.append(**r)
    encode = (time.perf_counter() - t0) / len(rows)
    w.close()
    s = open_stream(tmp / "q.mcap", dict(log.channels), meta=dict(log.meta))
    cost = []
    for r in rows:
        t0 = time.perf_counter()
        s.append(**r)
        cost.append(time.perf_counter() - t0)
        time.sleep(1.0 / RATE)
    s.close()
    return float(np.percentile(cost, 99)), encode


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=6.0)
    args = ap.parse_args()
    print(f"hardware loop at {RATE:.0f} Hz, {args.seconds:.0f} s per run, without / with --mcap")
    res: dict[bool, list[dict]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for i, mcap in enumerate((False, True, False, True)):
            s, loop = run_loop(args.seconds, tmp, f"r{i}", mcap=mcap)
            res[mcap].append(s)
            j, c = s["jitter_s"], s["compute_s"]
            extra = f", MCAP dropped {loop.mcap.n_dropped}" if mcap else ""
            print(
                f"  mcap={mcap!s:5} jitter p50 {j['p50'] * 1e6:7.1f} us  p99 {j['p99'] * 1e6:7.1f} "
                f"us | compute p50 {c['p50'] * 1e6:6.1f} us  p99 {c['p99'] * 1e6:7.1f} us | "
                f"overruns {s['n_overruns']}{extra}"
            )
            if mcap:
                dropped = loop.mcap.n_dropped
        log = RunLog.load(tmp / "log_r1")
        append_p99, encode = per_sample_costs(log, tmp)

    def med(mcap: bool, key: str, q: str) -> float:
        return float(np.median([s[key][q] for s in res[mcap]]))

    n_ch = len(log.channels)
    print(f"  writer: {encode * 1e6:.0f} us per sample of {n_ch} channels "
          f"({encode * RATE * 100:.1f} % of one core at {RATE:.0f} Hz)")  # fmt: skip
    target("MCAP stream append p99 in the loop's thread", append_p99 * 1e6, "<", 200.0, "us")
    target("MCAP samples dropped at 100 Hz (last run)", dropped, "<=", 0)
    ratio = med(True, "compute_s", "p50") / med(False, "compute_s", "p50")
    target("tick compute p50 ratio with / without --mcap", ratio, "<", 1.5)
    ratio = med(True, "jitter_s", "p99") / med(False, "jitter_s", "p99")
    target("wake-up jitter p99 ratio with / without --mcap", ratio, "<", 1.5)
    extra = (med(True, "jitter_s", "p50") - med(False, "jitter_s", "p50")) * 1e6
    target("wake-up jitter p50 added by --mcap", extra, "<", 100.0, "us")


if __name__ == "__main__":
    main()
