"""Live view: the hardware loop's wake-up jitter with and without a viewer attached.

Runs the real `hardware.loop.HardwareLoop` at 100 Hz on the monotonic clock (as
`bench_hardware_loop.py`: voyager calibration, UDP sink to a socket nobody reads, the run log
in a temp folder, the fake stack) three times in one process:

1. no viewer;
2. the view attached (`gnc.view.feed.HardwareTap` hook, `gnc.view.server.ViewServer`) with a
   WebSocket client in another process reading every message (a browser on another machine);
3. the same with headless Chromium on this machine rendering the page live (Playwright on the
   system's chromium; skipped when either is missing).

Prints jitter and compute percentiles, the ticks the viewer dropped, the per-tick cost of the
hook (loop side) and of turning records into frame rows (viewer side).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_view.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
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
from gnc.view import HardwareTap, ViewServer

RATE = 100.0
CLIENT = """
import sys
from websockets.sync.client import connect
n = 0
with connect(sys.argv[1], open_timeout=10, max_size=None) as ws:
    for m in ws:
        n += 1
"""


def _cal():
    cfg = load_config(default_config_path("voyager"))
    return build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))


def run_loop(seconds: float, log_dir: Path, tap: HardwareTap | None) -> dict:
    cal = _cal()
    rx = udp_socket("127.0.0.1:0")
    host, port = rx.getsockname()
    n = int(seconds * RATE)
    pose = [np.array([0.01 * k, 0.0, 0.0]) for k in range(n + 10)]
    loop = HardwareLoop(
        stack=FakeStack(thrust_matrix_3dof(cal.specs), dt=1.0 / RATE),
        calibration=cal,
        pose_source=ScriptedPoseSource(pose),
        actuator_sink=UdpActuatorSink(f"{host}:{port}"),
        config=LoopConfig(rate_hz=RATE, arm_on_start=True, stale_pose_s=0.05, flush_every=500),
        clock=MonotonicClock(spin_s=5e-4),
        log_path=log_dir,
        initial_command=Command(mode="dp", eta_ref=np.array([1.0, 0.0, 0.0])),
        hooks=[tap] if tap is not None else [],
    )
    stats = loop.run(n_ticks=n)
    rx.close()
    return stats.summary()


def _viewed(seconds: float, log_dir: Path, browser: str | None) -> tuple[dict, int, int]:
    """A run with the view attached; (loop summary, rows served, ticks dropped)."""
    tap = HardwareTap("voyager")
    server = ViewServer(port=0)
    url = server.start()
    server.attach(tap)
    procs, pw = [], None
    try:
        if browser is None:
            ws = url.replace("http", "ws") + "ws"
            procs.append(subprocess.Popen([sys.executable, "-c", CLIENT, ws]))
        else:
            from playwright.sync_api import sync_playwright

            pw = sync_playwright().start()
            b = pw.chromium.launch(executable_path=browser, args=["--no-sandbox"])
            page = b.new_page(viewport={"width": 1920, "height": 1080})
            page.goto(url)
            page.wait_for_function("window.gncView && window.gncView.ready", timeout=20000)
        time.sleep(1.0)  # the viewer is connected
        s = run_loop(seconds, log_dir, tap)
        time.sleep(0.3)
        server.finish(None)
        time.sleep(0.3)
        return s, server.n_rows, tap.feed.n_dropped
    finally:
        for p in procs:
            p.terminate()
        if pw is not None:
            pw.stop()
        server.stop()


def micro(n: int = 20000) -> dict[str, float]:
    """Per-tick cost [us]: the hook on the loop side, the conversion on the viewer side."""
    cal = _cal()
    tap = HardwareTap("voyager", maxlen=n)
    rx = udp_socket("127.0.0.1:0")
    host, port = rx.getsockname()
    loop = HardwareLoop(
        stack=FakeStack(thrust_matrix_3dof(cal.specs), dt=1.0 / RATE), calibration=cal,
        pose_source=ScriptedPoseSource([np.zeros(3)] * 3), actuator_sink=UdpActuatorSink(
            f"{host}:{port}"), config=LoopConfig(rate_hz=RATE, arm_on_start=True),
        initial_command=Command(mode="dp", eta_ref=np.array([1.0, 0.0, 0.0])),
    )  # fmt: skip
    record = loop.step()
    rx.close()
    t0 = time.perf_counter()
    for _ in range(n):
        tap.on_tick(record)
    hook = (time.perf_counter() - t0) / n * 1e6
    t0 = time.perf_counter()
    rows = tap.take()
    take = (time.perf_counter() - t0) / n * 1e6
    assert rows.shape[0] == n
    return {"hook (loop side)": hook, "records -> rows (viewer side)": take}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    args = ap.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    try:
        import playwright  # noqa: F401
    except ImportError:
        chromium = None
    print(f"hardware loop at {RATE:.0f} Hz, {args.seconds:.0f} s per run, fake stack")
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        runs = [("no viewer", None), ("viewer: WebSocket client", "ws")]
        runs.append(("viewer: Chromium rendering", "chromium") if chromium else ("", ""))
        for label, kind in runs:
            if not label:
                print("  Chromium rendering: skipped (needs chromium and playwright)")
                continue
            log_dir = Path(tmp) / label.replace(" ", "_").replace(":", "")
            if kind is None:
                s, rows, dropped = run_loop(args.seconds, log_dir, None), 0, 0
            else:
                s, rows, dropped = _viewed(
                    args.seconds, log_dir, chromium if kind == "chromium" else None
                )
            results[label] = (s, rows, dropped)
            j, c = s["jitter_s"], s["compute_s"]
            print(
                f"  {label:28s} jitter p50 {j['p50'] * 1e6:7.1f} us  p99 {j['p99'] * 1e6:8.1f} us"
                f"  max {j['max'] * 1e6:8.1f} us | compute p99 {c['p99'] * 1e6:7.1f} us | "
                f"overruns {s['n_overruns']}, skipped {s['n_skipped']} | rows served {rows}, "
                f"dropped {dropped}"
            )
    base = results["no viewer"][0]
    for label, (s, _rows, dropped) in results.items():
        if label == "no viewer":
            continue
        ratio = s["jitter_s"]["p99"] / base["jitter_s"]["p99"]
        short = label.split(": ")[1]
        target(f"view: jitter p99 with a viewer ({short}) / without", ratio, "<=", 2.0, "x")
        target(f"view: ticks dropped ({short})", dropped, "<=", 0)
        extra = s["n_overruns"] - base["n_overruns"]
        target(f"view: overruns added by a viewer ({short})", extra, "<=", 0.01 * s["n_ticks"])
    for k, v in micro().items():
        print(f"  {k:32s} {v:7.2f} us per tick")
    hook = micro()["hook (loop side)"]
    target("view: hook cost per tick (loop side)", hook, "<=", 5.0, "us")


if __name__ == "__main__":
    main()
