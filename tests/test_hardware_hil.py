"""Hardware-in-the-loop on one machine: the loop and the virtual vessel as separate
processes talking real UDP on loopback (lock-step, faster than real time)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gnc.hardware.calibration import setpoints_from_f
from gnc.hardware.config import build_calibration, default_config_path, load_config
from gnc.hardware.fake import FakeStack
from gnc.hardware.hil import merge_hil_logs
from gnc.hardware.interfaces import Command, thrust_matrix_3dof
from gnc.models import VesselModel, fleet, rk4
from gnc.rt.angles import wrap_angle
from gnc.rt.runlog import RunLog

ENV = dict(os.environ, OPENBLAS_NUM_THREADS="1")
RATE = 50.0


def _free_ports(n: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    for s in socks:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in socks]
    for s in socks:
        s.close()
    return ports


def _settings(pose_wait_s: float, flush_every: int) -> list[str]:
    p_pose, p_act, p_cmd = _free_ports(3)
    kv = {
        "pose.bind": f'"127.0.0.1:{p_pose}"',
        "virtual_vessel.pose_target": f'"127.0.0.1:{p_pose}"',
        "actuators.target": f'"127.0.0.1:{p_act}"',
        "virtual_vessel.actuator_bind": f'"127.0.0.1:{p_act}"',
        "commands.bind": f'"127.0.0.1:{p_cmd}"',
        "actuators.sink": '"udp"',
        "loop.rate_hz": str(RATE),
        "loop.pose_wait_s": str(pose_wait_s),
        "loop.arm_on_start": "true",
        "loop.lockstep": "true",
        "loop.stale_pose_s": str(1.5 / RATE),
        "loop.flush_every": str(flush_every),
    }
    out = []
    for k, v in kv.items():
        out += ["--set", f"{k}={v}"]
    return out


def _gnc(*args: str, python: str = sys.executable, cwd: Path | None = None) -> subprocess.Popen:
    """``gnc hardware ARGS`` in a process of the interpreter ``python`` (default: this one)."""
    return subprocess.Popen(
        [python, "-m", "gnc.cli", "hardware", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=ENV,
        cwd=cwd,
    )


def _start_vessel(
    settings: list[str],
    log: Path,
    duration: float | None = None,
    python: str = sys.executable,
    cwd: Path | None = None,
) -> subprocess.Popen:
    args = ["virtual-vessel", "--vessel", "voyager", *settings, "--log", str(log)]
    if duration is not None:
        args += ["--duration", str(duration)]
    vv = _gnc(*args, python=python, cwd=cwd)
    line = vv.stdout.readline()  # the plant is built (and compiled) before it listens
    assert "listening" in line, line + vv.stdout.read() if vv.poll() is not None else line
    return vv


def _start_loop(settings: list[str], log: Path, duration: float, eta_ref: str) -> subprocess.Popen:
    return _gnc(
        "run", "--vessel", "voyager", *settings, "--stack", "fake", "--clock", "stepped",
        "--mode", "dp", "--eta-ref", eta_ref, "--log", str(log), "--duration", str(duration),
    )  # fmt: skip


def _wait_chunks(path: Path, n: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if len(list(path.glob("chunk_*.npz"))) >= n:
            return
        time.sleep(0.02)
    raise AssertionError(f"{path} did not reach {n} chunks")


def _stop(proc: subprocess.Popen, sig: int = signal.SIGTERM) -> str:
    if proc.poll() is None:
        proc.send_signal(sig)
    try:
        out, _ = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def _reference_sim(eta_ref: np.ndarray, n_ticks: int) -> np.ndarray:
    """The same closed loop without processes or sockets: stack -> calibration -> plant."""
    p = fleet.load("voyager")
    cfg = load_config(default_config_path("voyager"))
    cal = build_calibration(cfg, cfg.thruster_specs(p.thrusters))
    B = thrust_matrix_3dof(cal.specs)
    plant_dt = cfg["virtual_vessel"]["plant_dt"]
    step = rk4(VesselModel(p, dof=3), dt=plant_dt)
    sub = round(1.0 / RATE / plant_dt)
    stack = FakeStack(B, dt=1.0 / RATE)
    cmd = Command(mode="dp", eta_ref=eta_ref)
    x = np.zeros(6)
    xs = [x.copy()]
    for k in range(n_ticks):
        eta = np.array([x[0], x[1], wrap_angle(x[2])])
        out = stack.tick(k / RATE, eta, None, cmd)
        f, _, _ = cal.decode(cal.apply(setpoints_from_f(cal.specs, out.f)).pulses_us)
        tau = B @ f
        for _ in range(sub):
            x = np.array(step(x, tau, np.zeros(2))).reshape(-1)
        xs.append(x.copy())
    return np.array(xs)


@pytest.fixture(scope="module")
def bundle(tmp_path_factory) -> str:
    """A library with the 3 DOF plant and the layout meta, as the vessel bundle carries; with
    it neither process imports casadi (as on the vessel)."""
    tmp_path = tmp_path_factory.mktemp("bundle")
    from gnc.allocation.layout import layout_meta
    from gnc.codegen import Bundle, build

    p = fleet.load("voyager")
    step = rk4(VesselModel(p, dof=3), dt=0.01)
    meta = {"plant_dt": 0.01, "layout": layout_meta(p)}
    lib = build(Bundle(name="voyager", functions=(step,), params=p, meta=meta), cache_dir=tmp_path)

    return str(lib.path)


def test_hil_matches_the_in_process_simulation(tmp_path, bundle):
    """Lock-step HIL through real sockets reproduces the same closed loop run in-process;
    both processes take the plant and the thruster layout from the compiled library."""
    settings = _settings(pose_wait_s=1.0, flush_every=200)
    settings += ["--bundle", bundle]
    duration = 12.0
    vv = _start_vessel(settings, tmp_path / "vessel", duration=duration)
    loop = _start_loop(settings, tmp_path / "loop", duration, "1.0,0.5,0.5")
    try:
        out_loop = loop.communicate(timeout=120)[0]
        out_vv = vv.communicate(timeout=30)[0]
    finally:
        _stop(loop)
        _stop(vv)
    assert loop.returncode == 0, out_loop
    assert vv.returncode == 0, out_vv
    lg, vl = RunLog.load(tmp_path / "loop"), RunLog.load(tmp_path / "vessel")
    n = len(lg)
    assert n == round(duration * RATE) and lg.complete and vl.complete
    assert lg["armed"].all() and lg["pose_new"].all()  # no lost or late packet in lock-step
    x_ref = _reference_sim(np.array([1.0, 0.5, 0.5]), n)
    # the vessel logs x before each plant step: 2 plant steps per tick
    x_hil = vl["x"][::2]
    np.testing.assert_allclose(x_hil[:n], x_ref[:n], atol=1e-4)
    # the loop saw the vessel's pose of the same tick
    np.testing.assert_allclose(lg["pose"][:, 0], x_ref[:n, 0], atol=1e-4)
    assert abs(x_ref[-1, 0] - 1.0) < 0.05  # and the fake stack did reach the set-point
    merged = merge_hil_logs(lg, vl)
    assert len(merged) == n and merged.meta["source"] == "hil"
    np.testing.assert_allclose(merged["x"], x_ref[:n], atol=1e-4)
    assert lg.meta["bundle_hash"] == vl.meta["bundle_hash"]


def test_killing_the_vessel_zeroes_thrust_within_two_ticks(tmp_path, bundle):
    settings = [*_settings(pose_wait_s=0.1, flush_every=50), "--bundle", bundle]
    vv = _start_vessel(settings, tmp_path / "vessel")
    loop = _start_loop(settings, tmp_path / "loop", 3600.0, "1.0,0.0,0.0")
    try:
        _wait_chunks(tmp_path / "loop", 3)
        vv.send_signal(signal.SIGKILL)
        vv.wait(timeout=10)
        time.sleep(1.0)  # >= 5 more ticks at 0.1 s pose wait each
    finally:
        out = _stop(loop)
        _stop(vv)
    assert loop.returncode == 0, out
    lg = RunLog.load(tmp_path / "loop")
    assert lg.complete
    new = np.flatnonzero(lg["pose_new"])
    last = int(new[-1])
    assert len(lg) >= last + 4
    assert lg["armed"][last] and np.abs(lg["thrust_N"][last]).sum() > 0.0
    safe = np.flatnonzero(~lg["armed"][last:]) + last
    assert safe[0] - last <= 2
    after = slice(safe[0], None)
    assert np.all(lg["thrust_N"][after] == 0.0)
    assert np.all(lg["safe_mask"][after] & 1)  # NO_POSE
    cfg = load_config(default_config_path("voyager"))
    for name, ch in (("tunnel", 0), ("port", 1), ("starboard", 3)):
        assert np.all(lg["pulses_us"][after, ch] == cfg.thrusters[name]["pulse_us"][1])
    # the killed vessel's own log is partial but loads
    vl = RunLog.load(tmp_path / "vessel")
    assert not vl.complete


def test_log_survives_a_killed_loop_process(tmp_path, bundle):
    settings = [*_settings(pose_wait_s=1.0, flush_every=50), "--bundle", bundle]
    vv = _start_vessel(settings, tmp_path / "vessel")
    loop = _start_loop(settings, tmp_path / "loop", 3600.0, "1.0,0.0,0.0")
    try:
        _wait_chunks(tmp_path / "loop", 4)
        loop.send_signal(signal.SIGKILL)
        loop.wait(timeout=10)
    finally:
        _stop(loop)
        _stop(vv)
    assert loop.returncode == -signal.SIGKILL
    lg = RunLog.load(tmp_path / "loop")
    assert not lg.complete
    n = len(lg)
    assert n >= 200 and n % 50 == 0
    np.testing.assert_allclose(lg["t"], np.arange(n) / RATE)
    assert np.isfinite(lg["x_hat"]).all() and lg["armed"].all()
    assert lg.meta["vessel"] == "voyager" and lg.meta["stack"] == "gnc.hardware.fake.FakeStack"


@pytest.mark.parametrize("bad", ["loop.rate_hz=0", "pose.nonsense=1", "actuators.sink='i2c'"])
def test_cli_refuses_bad_settings(bad, capsys):
    from gnc.cli import main

    args = ["hardware", "run", "--vessel", "voyager", "--stack", "fake", "--set", bad]
    assert main(args) == 2
    assert "error" in capsys.readouterr().err


@pytest.mark.parametrize("bad", [["--nu-ref", "0.1,0"], ["--eta-ref", "a,b,c"]])
def test_cli_refuses_bad_set_points(bad, capsys):
    from gnc.cli import main

    args = ["hardware", "run", "--vessel", "voyager", "--stack", "fake", "--mode", "velocity"]
    assert main([*args, *bad]) == 2
    assert bad[0] in capsys.readouterr().err


def test_realtime_vessel_and_loop_in_threads(tmp_path):
    """Real-time mode: both sides on the monotonic clock (50 Hz loop, 100 Hz plant, mocap
    every 2nd step); the loop keeps receiving fresh poses and drives the vessel."""
    import threading

    from gnc.hardware.actuators import UdpActuatorSink
    from gnc.hardware.clock import MonotonicClock
    from gnc.hardware.loop import HardwareLoop, LoopConfig
    from gnc.hardware.netproto import UdpPoseSource
    from gnc.hardware.virtual_vessel import RuntimePlant, VirtualVessel

    p = fleet.load("voyager")
    cfg = load_config(default_config_path("voyager"))
    cal = build_calibration(cfg, cfg.thruster_specs(p.thrusters))
    pose_src = UdpPoseSource("127.0.0.1:0")
    host, pose_port = pose_src.address
    plant = RuntimePlant(rk4(VesselModel(p, dof=3), dt=0.01), dt=0.01, nu_c=np.zeros(2))
    vessel = VirtualVessel(
        plant=plant, calibration=cal, x0=np.zeros(6), actuator_bind="127.0.0.1:0",
        pose_target=f"{host}:{pose_port}", mode="realtime", dt_loop=0.02, mocap_every=2,
        log_path=tmp_path / "vessel",
    )  # fmt: skip
    vhost, vport = vessel.address
    stop = threading.Event()
    th = threading.Thread(target=vessel.run, kwargs={"stop": stop.is_set}, daemon=True)
    th.start()
    sink = UdpActuatorSink(f"{vhost}:{vport}")
    loop = HardwareLoop(
        stack=FakeStack(thrust_matrix_3dof(cal.specs), dt=0.02),
        calibration=cal,
        pose_source=pose_src,
        actuator_sink=sink,
        config=LoopConfig(rate_hz=50.0, stale_pose_s=0.1, arm_on_start=False),
        clock=MonotonicClock(),
        initial_command=Command(mode="dp", eta_ref=np.array([0.5, 0.0, 0.0])),
        log_path=tmp_path / "loop",
    )
    try:
        for _ in range(10):  # wait for poses, then arm as an operator would
            loop.step()
        assert loop.watchdog.current == 0
        assert loop.watchdog.rearm()
        loop.run(n_ticks=100)
    finally:
        stop.set()
        th.join(timeout=10)
        sink.close()
        pose_src.close()
    lg = RunLog.load(tmp_path / "loop")
    assert lg["armed"][15:].all()  # no stale-pose trip in real time
    assert lg["pose_new"][15:].mean() > 0.8
    assert lg["pose"][-1, 0] > 0.02  # moved towards x = 0.5 m
    assert RunLog.load(tmp_path / "vessel").complete


@pytest.fixture(scope="module")
def vessel_lib() -> str:
    """The full vessel bundle (plant, observers, controllers, allocators), cached by hash."""
    from gnc.bundles import vessel_bundle
    from gnc.codegen import build

    return str(build(vessel_bundle(fleet.load("voyager"))).path)


def check_four_corner_hil(
    tmp_path: Path, library: str, python: str = sys.executable, mode: str = "dp"
) -> RunLog:
    """The issue's check: the 4-corner test through the hardware loop against the virtual
    vessel (separate processes of ``python``, UDP on loopback, lock-step) passes and gives the
    metrics of the pure simulation run (`gnc.sim.loop.run`, in this process) within 10 %;
    noise-free mocap on both sides so that the comparison is not one of two noise
    realisations. ``mode``: the loop's DP mode (``mpc`` on an MPC bundle). Returns the merged
    HIL log."""
    from gnc.rt import runtime
    from gnc.sim.loop import run
    from gnc.sim.metrics import compute_metrics
    from gnc.sim.scenario import MocapConfig, four_corner

    sc = four_corner("voyager").with_(mocap=MocapConfig(pos_std_m=0.0, yaw_std_rad=0.0))
    sim = run(sc, runtime.load(library))
    assert sim.passed
    rate = 1.0 / sc.control_dt
    settings = _settings(pose_wait_s=2.0, flush_every=500)
    settings += ["--set", f"loop.rate_hz={rate}", "--set", f"virtual_vessel.x0={list(sc.x0)}"]
    settings += ["--set", f"virtual_vessel.plant_dt={sc.plant_dt}", "--bundle", library]
    vv = _start_vessel(settings, tmp_path / "vessel", python=python, cwd=tmp_path)
    loop = _gnc(
        "run", "--vessel", "voyager", *settings, "--stack", "gnc", "--scenario", "four_corner",
        "--mode", mode, "--clock", "stepped", "--log", str(tmp_path / "loop"),
        "--duration", str(sc.duration_s), python=python, cwd=tmp_path,
    )  # fmt: skip
    try:
        out = loop.communicate(timeout=600)[0]
    finally:
        _stop(loop)
        _stop(vv)
    assert loop.returncode == 0, out
    merged = merge_hil_logs(RunLog.load(tmp_path / "loop"), RunLog.load(tmp_path / "vessel"))
    hil = compute_metrics(merged, sc.to_dict()["goals"])
    assert hil.passed
    assert merged["armed"].all()
    for which in ("vs_reference", "vs_goal"):
        a, b = getattr(sim.metrics, which), getattr(hil, which)
        for name in ("position_rmse_m", "yaw_rmse_deg", "velocity_rmse_m_s"):
            assert getattr(b, name) == pytest.approx(getattr(a, name), rel=0.10), (which, name)
    assert abs(len(merged) - len(sim.log)) <= 5  # the same legs, within a few ticks
    return merged


@pytest.mark.slow
def test_four_corner_hil_matches_the_simulation(tmp_path, vessel_lib):
    check_four_corner_hil(tmp_path, vessel_lib)
