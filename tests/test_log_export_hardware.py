"""The hardware loop writes MCAP directly (``gnc hardware run ... --mcap FILE``): a writer
process fed through a non-blocking pipe (or, for samples too large for one atomic pipe write, a
thread behind a bounded queue); the tick never waits on either."""

from __future__ import annotations

import json
import os
import signal
import threading
import time

import numpy as np
import pytest
from mcap.reader import make_reader

from gnc.cli import main
from gnc.errors import ArgumentError
from gnc.hardware.actuators import RecordingSink
from gnc.hardware.clock import SteppedClock
from gnc.hardware.config import build_calibration, default_config_path, load_config
from gnc.hardware.fake import FakeStack, ScriptedPoseSource
from gnc.hardware.interfaces import Command, thrust_matrix_3dof
from gnc.hardware.loop import HardwareLoop, LoopConfig
from gnc.models import fleet
from gnc.rt.log_mcap import STREAM_RECORD, McapStream, read_mcap, write_mcap
from gnc.rt.log_mcap_proc import McapProcessStream, open_stream
from gnc.rt.runlog import RunLog

DT = 0.02


def _loop(tmp_path, n: int) -> HardwareLoop:
    cfg = load_config(default_config_path("voyager"))
    cal = build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))
    script = [np.array([0.01 * k, -0.02 * k, 0.001 * k]) for k in range(n)]
    return HardwareLoop(
        stack=FakeStack(thrust_matrix_3dof(cal.specs), dt=DT), calibration=cal,
        pose_source=ScriptedPoseSource(script), actuator_sink=RecordingSink(cal.n_channels),
        config=LoopConfig(rate_hz=1 / DT, arm_on_start=True, stale_pose_s=1.5 * DT),
        clock=SteppedClock(), log_path=tmp_path / "log", mcap_path=tmp_path / "run.mcap",
        meta={"vessel": "voyager"}, initial_command=Command(mode="dp", eta_ref=np.ones(3)),
    )  # fmt: skip


def test_the_loop_s_mcap_equals_its_run_log(tmp_path):
    before = time.time_ns()
    loop = _loop(tmp_path, 60)
    loop.run(n_ticks=60)
    after = time.time_ns()
    log = RunLog.load(tmp_path / "log")
    mc = read_mcap(tmp_path / "run.mcap")
    assert isinstance(loop.mcap, McapProcessStream)
    assert len(log) == len(mc) == 60 and loop.mcap.n_dropped == 0
    assert mc.channels == log.channels and dict(mc.meta) == dict(log.meta)
    for n in log.channels:
        assert mc[n].dtype == log[n].dtype
        np.testing.assert_array_equal(mc[n], log[n], err_msg=n)
    assert log["armed"].any() and np.isfinite(log["pose"][:, 0]).all()
    with open(tmp_path / "run.mcap", "rb") as f:
        reader = make_reader(f)
        stamps = [m.log_time for _s, _c, m in reader.iter_messages(topics=["/gnc/t"])]
        stream = {r.name: r.metadata for r in reader.iter_metadata()}[STREAM_RECORD]
    # log time: the Unix time of tick 0 plus t, so the run lines up with the lab's ROS bags
    epoch = stamps[0]
    assert before <= epoch <= after
    assert stamps == [epoch + round(t * 1e9) for t in log["t"]]
    assert stream == {"n_written": "60", "n_dropped": "0"}
    # the run log records that origin: its export has the same log times
    assert log.meta["t0_unix_ns"] == epoch
    write_mcap(log, tmp_path / "export.mcap")
    with open(tmp_path / "export.mcap", "rb") as f:
        again = [m.log_time for _s, _c, m in make_reader(f).iter_messages(topics=["/gnc/t"])]
    assert again == stamps


def test_a_stopped_writer_process_never_blocks_append_and_drops_are_counted(tmp_path):
    chans = {"t": ((), "s"), "x": ((6,), "m"), "ok": ((), "1", "bool"), "k": ((), "1", "int64")}
    chosen = open_stream(tmp_path / "o.mcap", chans, meta={})
    chosen.close()
    assert isinstance(chosen, McapProcessStream)
    s = McapProcessStream(tmp_path / "p.mcap", chans, meta={"run": 1}, pipe_bytes=4096)
    os.kill(s._proc.pid, signal.SIGSTOP)  # the writer hangs (a stuck SD card)
    try:
        worst = 0.0
        for k in range(3000):  # ~200 kB of rows: more than the pipe holds
            t0 = time.perf_counter()
            s.append(t=0.01 * k, x=np.full(6, 0.5 * k), ok=k % 2 == 0, k=2**60 + k)
            worst = max(worst, time.perf_counter() - t0)
    finally:
        os.kill(s._proc.pid, signal.SIGCONT)
    assert s.n_dropped > 0 and s.n_sent + s.n_dropped == 3000
    assert worst < 0.05  # never waited on the stopped writer
    s.close()
    back = read_mcap(tmp_path / "p.mcap")
    sent = np.arange(s.n_sent)  # the first rows went through, the rest were dropped
    np.testing.assert_array_equal(back["x"][:, 0], 0.5 * sent)
    np.testing.assert_array_equal(back["k"], 2**60 + sent)  # int64 beyond 2^53, exact
    assert back["ok"].dtype == bool and dict(back.meta) == {"run": 1}
    with open(tmp_path / "p.mcap", "rb") as f:
        meta = {r.name: r.metadata for r in make_reader(f).iter_metadata()}
    assert meta[STREAM_RECORD] == {"n_written": str(s.n_sent), "n_dropped": str(s.n_dropped)}


def test_samples_too_large_for_the_pipe_go_through_the_thread_stream(tmp_path):
    s = open_stream(tmp_path / "big.mcap", {"t": ((), "s"), "y": ((600,), "m")}, meta={})
    assert isinstance(s, McapStream)
    s.append(t=0.0, y=np.arange(600.0))
    s.close()
    np.testing.assert_array_equal(read_mcap(tmp_path / "big.mcap")["y"][0], np.arange(600.0))


def test_a_stalled_writer_thread_never_blocks_append_and_drops_are_counted(tmp_path):
    gate = threading.Event()
    s = McapStream(tmp_path / "s.mcap", {"t": ((), "s"), "x": ((6,), "m")}, meta={},
                   queue_size=3)  # fmt: skip
    real = s.writer.append

    def stalled(**v):
        gate.wait(10.0)
        real(**v)

    s.writer.append = stalled  # the disk hangs
    t0 = time.perf_counter()
    for k in range(10):
        s.append(t=0.1 * k, x=np.full(6, float(k)))
        time.sleep(0.005)  # the writer thread takes the first sample meanwhile
    spent = time.perf_counter() - t0 - 10 * 0.005
    assert spent < 0.05  # never waited on the stalled writer
    assert s.n_queued == 4 and s.n_dropped == 6  # one being written, three queued
    gate.set()
    s.close()
    back = read_mcap(tmp_path / "s.mcap")
    np.testing.assert_array_equal(back["x"][:, 0], [0.0, 1.0, 2.0, 3.0])
    with open(tmp_path / "s.mcap", "rb") as f:
        meta = {r.name: r.metadata for r in make_reader(f).iter_metadata()}
    assert meta[STREAM_RECORD] == {"n_written": "4", "n_dropped": "6"}


def test_a_writer_error_surfaces_in_the_loop_thread(tmp_path):
    s = McapStream(tmp_path / "e.mcap", {"t": ((), "s"), "x": ((2,), "m")}, meta={})
    s.append(t=0.0, x=np.zeros(3))  # wrong shape: found in the writer thread
    with pytest.raises(ArgumentError, match="channel x"):
        for k in range(400):  # a later append raises it, once the thread got there
            s.append(t=0.01 * (k + 1), x=np.zeros(2))
            time.sleep(0.005)
    with pytest.raises(ArgumentError, match="failed"):
        s.close()


def test_cli_hardware_run_writes_mcap(tmp_path, capsys):
    mcap = tmp_path / "run.mcap"
    argv = ["hardware", "run", "--vessel", "voyager", "--stack", "fake", "--clock", "stepped",
            "--set", 'actuators.sink="udp"', "--duration", "0.2", "--log", str(tmp_path / "log"),
            "--mcap", str(mcap)]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    log = RunLog.load(tmp_path / "log")
    assert f"MCAP {mcap}: {len(log)} samples, 0 dropped" in out
    with open(mcap, "rb") as f:
        summary = make_reader(f).get_summary()
    chans = {c.topic: c for c in summary.channels.values()}
    assert chans["/gnc/pulses_us"].metadata["unit"] == "us"
    props = json.loads(summary.schemas[chans["/gnc/pose"].schema_id].data)["properties"]
    assert props["down"]["unit"] == "m" and props["theta"]["frame"] == "NED"
    np.testing.assert_array_equal(read_mcap(mcap)["pulses_us"], log["pulses_us"])


def test_a_killed_loop_leaves_a_finished_mcap_file(tmp_path):
    """SIGKILL of the loop process: its writer process reads to the end of the pipe and
    finishes the file (summary and index), so the run up to the kill opens in Foxglove."""
    import subprocess
    import sys

    mcap = tmp_path / "run.mcap"
    argv = [sys.executable, "-m", "gnc", "hardware", "run", "--vessel", "voyager", "--stack",
            "fake", "--set", 'actuators.sink="udp"', "--set", "loop.flush_every=25",
            "--duration", "60", "--log",
            str(tmp_path / "log"), "--mcap", str(mcap)]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:  # until a chunk of the run log is on disk
            if any((tmp_path / "log").glob("chunk_*.npz")):
                break
            time.sleep(0.1)
        else:
            raise AssertionError("the loop did not start logging")
    finally:
        proc.kill()
        proc.communicate(timeout=30)
    deadline = time.monotonic() + 30.0
    while time.monotonic() < deadline:
        try:
            back = read_mcap(mcap)
            break
        except Exception:
            time.sleep(0.2)
    else:
        raise AssertionError("the MCAP file was not finished after the kill")
    log = RunLog.load(tmp_path / "log")  # crashed: its flushed chunks
    assert not log.complete and len(back) >= len(log) > 0
    np.testing.assert_array_equal(back["pulses_us"][: len(log)], log["pulses_us"])
    with open(mcap, "rb") as f:
        meta = {r.name: r.metadata for r in make_reader(f).iter_metadata()}
    assert meta[STREAM_RECORD]["n_dropped"].startswith("unknown")
