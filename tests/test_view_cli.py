"""``gnc verify ... --view`` and ``gnc hardware run ... --view`` stream their runs: a WebSocket
client (the websockets library) receives the frame rows of the very log the command writes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

from gnc.rt.runlog import RunLog
from gnc.view import frame_rows, vessel_mark


def _start(args: list[str], cwd) -> tuple[subprocess.Popen, str]:
    """Start ``python -m gnc ARGS``; return the process and the view's URL it prints."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "gnc", *args, "--view", "--port", "0"],
        cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if line.startswith("gnc view: http://"):
            return proc, line.split()[2]
        if not line and proc.poll() is not None:
            break
    proc.kill()
    raise AssertionError(f"no view URL printed (exit {proc.poll()})")


def _receive(url: str) -> tuple[np.ndarray, dict | None, dict]:
    """Every row, the metrics and the last status, until the run is done."""
    from websockets.sync.client import connect

    rows, metrics, status, ncols = [], None, {}, 0
    with connect(url.replace("http", "ws") + "ws", open_timeout=10) as ws:
        while True:
            m = ws.recv(timeout=60)
            if isinstance(m, bytes):
                rows.append(np.frombuffer(m, "<f8").reshape(-1, ncols))
                continue
            doc = json.loads(m)
            if doc["type"] == "scene":
                ncols = len(doc["columns"])
            elif doc["type"] == "metrics":
                metrics = doc["metrics"]
            elif doc["type"] == "status":
                status = doc
                if doc["done"]:
                    break
    return np.concatenate(rows), metrics, status


def _same(a: np.ndarray, b: np.ndarray) -> None:
    assert a.shape == b.shape
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(np.nan_to_num(a), np.nan_to_num(b), rtol=0, atol=1e-12)


def test_gnc_verify_view_streams_the_run_it_logs(voyager_library, tmp_path):
    proc, url = _start(
        ["verify", "four-corner", "--view-speed", "150", "--out", str(tmp_path / "run.npz")],
        tmp_path,
    )
    try:
        rows, metrics, status = _receive(url)
        out, _ = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 0, out
    log = RunLog.load(tmp_path / "run.npz")
    _same(rows, frame_rows({n: np.asarray(log[n]) for n in log.channels}, vessel_mark("voyager")))
    assert status["dropped"] == 0 and status["rows"] == len(log)
    assert metrics["passed"] is True and f"{len(log)} frames streamed, 0 dropped" in out


def test_gnc_hardware_run_view_streams_the_loop_log(tmp_path):
    args = ["hardware", "run", "--vessel", "voyager", "--stack", "fake", "--clock", "real",
            "--set", 'actuators.sink="udp"', "--set", 'pose.bind="127.0.0.1:0"',
            "--set", 'commands.bind="127.0.0.1:0"', "--duration", "3",
            "--log", str(tmp_path / "log"), "--view-hold", "30"]  # fmt: skip
    proc, url = _start(args, tmp_path)
    try:
        rows, _metrics, status = _receive(url)  # joins whenever: the history comes first
        proc.terminate()  # ends the hold
        proc.communicate(timeout=60)
        assert proc.returncode == -15
    finally:
        proc.kill()
    log = RunLog.load(tmp_path / "log")
    _same(rows, frame_rows({n: np.asarray(log[n]) for n in log.channels}, vessel_mark("voyager")))
    assert len(log) >= 140 and status["dropped"] == 0  # 3 s at 50 Hz (real clock)


def test_gnc_view_serves_a_log_until_ctrl_c(tmp_path):
    import signal
    import urllib.request

    t = np.arange(0.0, 2.0, 0.1)
    x = np.zeros((t.size, 6))
    x[:, 0] = t
    RunLog.from_arrays(
        {"t": t, "x": x, "f": np.zeros((t.size, 5))}, {"t": "s", "x": "m", "f": "N"},
        meta={"vessel": "voyager"},
    ).save(tmp_path / "run.npz")  # fmt: skip
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "gnc", "view", "run.npz", "--port", "0", "--exit-after", "60"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        line = proc.stdout.readline()
        assert line.startswith("gnc view: http://127.0.0.1:") and "20 frames" in line, line
        with urllib.request.urlopen(line.split()[2] + "api/scene", timeout=10) as r:
            doc = json.loads(r.read())
        assert doc["title"] == "C/S Voyager" and doc["status"]["rows"] == 20
        assert doc["metrics"] is None  # no goal, no reference: no errors to report
        proc.send_signal(signal.SIGINT)
        _out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 0 and "Traceback" not in err
