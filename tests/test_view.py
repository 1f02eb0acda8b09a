"""The live view's data path: frame rows, the live feed, the sim and hardware taps, the server.

Oracles: the achieved load ``tau_ach = B f`` the compiled tick logs (the per-thruster body
forces the page draws must add up to it), the run logs the sim harness and the hardware loop
write (a tap streams exactly their rows), and the websockets client library (the server's HTTP
and WebSocket answers).
"""

from __future__ import annotations

import json
import socket
import sys
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from gnc.hardware.actuators import RecordingSink
from gnc.hardware.clock import SteppedClock
from gnc.hardware.config import build_calibration, default_config_path, load_config
from gnc.hardware.fake import FakeStack, ScriptedPoseSource
from gnc.hardware.interfaces import Command, thrust_matrix_3dof
from gnc.hardware.loop import HardwareLoop, LoopConfig
from gnc.models import fleet
from gnc.rt.runlog import RunLog
from gnc.view import HardwareTap, LiveFeed, SimTap, ViewServer, frame_rows, replay_of, vessel_mark
from gnc.view.scene import BASE_COLUMNS


@pytest.fixture(scope="module")
def sim_run(voyager_library, tmp_path_factory):
    """A 25 s 4-corner run on the basin plant, streamed through a `SimTap` (unpaced)."""
    from gnc.rt import runtime
    from gnc.sim.loop import run
    from gnc.sim.presets import apply_preset
    from gnc.sim.scenario import four_corner

    scenario = apply_preset(four_corner("voyager", max_duration_s=25.0), "basin")
    rt = runtime.load(voyager_library)
    tap = SimTap(rt, scenario, speed=float("inf"), maxlen=100_000)
    result = run(scenario, rt, on_tick=tap)
    path = tmp_path_factory.mktemp("view") / "run.npz"
    result.log.save(path)
    return result, tap, path


def _equal_nan(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(np.nan_to_num(a), np.nan_to_num(b), rtol=0, atol=1e-12)


def test_thruster_forces_add_up_to_the_achieved_load(sim_run):
    result, _tap, _path = sim_run
    log = result.log
    vessel = vessel_mark("voyager")
    rows = frame_rows({n: np.asarray(log[n]) for n in log.channels}, vessel)
    col = {c: i for i, c in enumerate(BASE_COLUMNS)}
    base = len(BASE_COLUMNS)
    X = Y = N = 0.0
    for k, th in enumerate(vessel.thrusters):
        fx, fy = rows[:, base + 4 * k], rows[:, base + 4 * k + 1]
        X, Y, N = X + fx, Y + fy, N + th.x * fy - th.y * fx
    tau = np.asarray(log["tau_ach"])
    np.testing.assert_allclose(np.column_stack([X, Y, N]), tau, atol=1e-9)
    # actual forces (basin plant) are logged and differ from the commanded ones (lags)
    act = rows[:, base + 2 : base + 4]
    assert np.all(np.isfinite(act)) and np.max(np.abs(act - rows[:, base : base + 2])) > 1e-3
    # errors: the true pose against the sequencer's goal
    x, goal = np.asarray(log["x"]), np.asarray(log["goal"])
    np.testing.assert_allclose(rows[:, col["e_pos"]], np.hypot(*(x[:, :2] - goal[:, :2]).T))
    np.testing.assert_allclose(rows[:, col["x"] : col["psi"] + 1], x[:, :3])


def test_sim_tap_streams_exactly_the_rows_of_the_log(sim_run):
    result, tap, path = sim_run
    live = tap.take()
    scene, replay = replay_of(path)
    assert tap.feed.n_dropped == 0 and live.shape == replay.shape == (len(result.log), 17 + 12)
    _equal_nan(live, replay)
    assert scene.metrics is not None and scene.metrics["header"][:3] == [
        "metric",
        "vs reference",
        "vs goal",
    ]
    ref = result.metrics.vs_reference.position_rmse_m
    assert scene.metrics["rows"][0][1] == f"{ref:.4f}"


def test_sim_tap_paces_the_run_to_the_real_time_factor(voyager_library):
    from gnc.rt import runtime
    from gnc.sim.loop import run
    from gnc.sim.scenario import four_corner

    scenario = four_corner("voyager", max_duration_s=1.0)
    rt = runtime.load(voyager_library)
    tap = SimTap(rt, scenario, speed=2.0)
    t0 = time.perf_counter()
    run(scenario, rt, on_tick=tap)
    assert time.perf_counter() - t0 >= 0.5 - 0.03  # 1 s of simulated time at 2x


def test_live_feed_drops_the_oldest_and_counts():
    feed = LiveFeed(4)
    for k in range(10):
        feed.offer(k)
    assert feed.drain() == [6, 7, 8, 9]
    assert feed.n_dropped == 6 and len(feed) == 0
    feed.offer(10)
    assert feed.drain() == [10] and feed.n_dropped == 6


def test_hardware_tap_streams_exactly_the_rows_of_the_loop_log(tmp_path):
    cfg = load_config(default_config_path("voyager"))
    cal = build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))
    script = [np.array([0.01 * k, -0.02 * k, 0.003 * k]) for k in range(80)]
    script[30] = None  # a tick without a new pose keeps the last one
    tap = HardwareTap("voyager")
    loop = HardwareLoop(
        stack=FakeStack(thrust_matrix_3dof(cal.specs), dt=0.02),
        calibration=cal,
        pose_source=ScriptedPoseSource(script),
        actuator_sink=RecordingSink(cal.n_channels),
        config=LoopConfig(rate_hz=50.0, arm_on_start=True, stale_pose_s=0.2),
        clock=SteppedClock(),
        log_path=tmp_path / "log",
        initial_command=Command(mode="dp", eta_ref=np.array([1.0, 0.5, 0.3])),
        hooks=[tap],
    )
    loop.run(n_ticks=80)
    live = tap.take()
    log = RunLog.load(tmp_path / "log")
    logged = frame_rows({n: np.asarray(log[n]) for n in log.channels}, tap.vessel)
    _equal_nan(live, logged)
    col = {c: i for i, c in enumerate(BASE_COLUMNS)}
    assert np.all(live[:, col["armed"]] == 1.0)
    np.testing.assert_allclose(live[29:32, col["x"]], [0.29, 0.29, 0.31])  # tick 30: held


def _get(url: str) -> tuple[int, str, bytes]:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return r.status, r.headers["Content-Type"], r.read()
    except urllib.error.HTTPError as exc:
        return exc.code, "", b""


def test_server_serves_the_page_the_scene_and_the_rows(sim_run):
    from websockets.sync.client import connect

    _result, _tap, path = sim_run
    scene, rows = replay_of(path)
    server = ViewServer(port=0)
    url = server.start()
    try:
        assert url.startswith("http://127.0.0.1:")
        server.show(scene, rows)
        time.sleep(0.1)
        status, ctype, body = _get(url)
        assert status == 200 and ctype.startswith("text/html") and b"<canvas" in body
        status, ctype, _ = _get(url + "view.js")
        assert status == 200 and "javascript" in ctype
        assert _get(url + "..%2Fserver.py")[0] == 404 and _get(url + "nope.js")[0] == 404
        doc = json.loads(_get(url + "api/scene")[2])
        assert doc["columns"] == list(scene.columns) and doc["status"]["rows"] == len(rows)
        got = np.frombuffer(_get(url + "api/rows?from=10")[2], "<f8").reshape(
            -1, len(doc["columns"])
        )
        _equal_nan(got, rows[10:])
        with connect(url.replace("http", "ws") + "ws?from=5", open_timeout=5) as ws:
            first = json.loads(ws.recv(timeout=5))
            data = np.frombuffer(ws.recv(timeout=5), "<f8").reshape(-1, len(doc["columns"]))
            last = json.loads(ws.recv(timeout=5))
        assert first["type"] == "scene" and first["vessel"]["L"] == fleet.load("voyager").L
        _equal_nan(data, rows[5:])
        assert last == {"type": "status", "live": False, "done": True, "dropped": 0,
                        "rows": len(rows)}  # fmt: skip
    finally:
        server.stop()


class _Source:
    """A live source whose rows the test pushes (in place of a tap)."""

    def __init__(self, scene, rows):
        self.scene, self.feed = scene, LiveFeed(1000)
        self._rows = rows

    def push(self, a: int, b: int) -> None:
        self.feed.offer(self._rows[a:b])

    def take(self) -> np.ndarray:
        parts = self.feed.drain()
        return np.concatenate(parts) if parts else self._rows[:0]


def test_server_streams_a_live_source_to_a_browser_that_joins_late(sim_run):
    from websockets.sync.client import connect

    scene, rows = replay_of(sim_run[2])
    src = _Source(scene, rows)
    server = ViewServer(port=0)
    url = server.start()
    try:
        server.attach(src)
        src.push(0, 100)
        time.sleep(0.3)
        with connect(url.replace("http", "ws") + "ws", open_timeout=5) as ws:
            got = []
            src.push(100, 250)
            server.finish({"header": ["metric", "value"], "rows": [["x", "1"]], "legs": [],
                           "passed": True, "note": ""})  # fmt: skip
            deadline = time.monotonic() + 5
            metrics = None
            while time.monotonic() < deadline:
                m = ws.recv(timeout=5)
                if isinstance(m, bytes):
                    got.append(np.frombuffer(m, "<f8").reshape(-1, len(scene.columns)))
                else:
                    doc = json.loads(m)
                    if doc["type"] == "metrics":
                        metrics = doc["metrics"]
                    if doc["type"] == "status" and doc["done"]:
                        break
        _equal_nan(np.concatenate(got), rows[:250])
        assert metrics["rows"] == [["x", "1"]]
    finally:
        server.stop()


def test_server_refuses_a_port_in_use():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    try:
        from gnc.errors import ArgumentError

        with pytest.raises(ArgumentError, match="cannot serve"):
            ViewServer(port=s.getsockname()[1]).start()
    finally:
        s.close()


def test_gnc_view_command_errors_are_one_line(tmp_path, monkeypatch, capsys):
    from gnc.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["view", str(tmp_path / "none.npz")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("gnc: error:") and "not a run log" in err
    assert main(["view"]) == 2  # no LOG and no runs/ folder
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "runs/" in err


def test_without_websockets_the_view_names_its_extra(monkeypatch):
    from gnc.errors import DependencyError

    monkeypatch.setitem(sys.modules, "websockets", None)  # as on a vessel install
    with pytest.raises(DependencyError, match=r"pip install 'basin-gnc\[view\]'"):
        ViewServer(port=0).start()


def test_a_mission_scene_has_its_path_and_its_dp_goal_at_the_right_leg():
    from pathlib import Path

    from gnc.rt import configfile
    from gnc.sim.scenario import Scenario
    from gnc.view.scene import scenario_marks

    path = Path(__file__).resolve().parents[1] / "examples" / "scenarios" / "path_lap.toml"
    raw = configfile.read_toml(path, what="scenario file")  # the file itself is the oracle
    marks = scenario_marks(Scenario.from_toml(path).to_dict())
    kinds = [leg["kind"] for leg in raw["legs"]]
    assert marks["n_legs"] == len(kinds)
    assert [g.leg for g in marks["goals"]] == [k for k, kind in enumerate(kinds) if kind == "dp"]
    dp = [leg for leg in raw["legs"] if leg["kind"] == "dp"]
    assert [g.eta for g in marks["goals"]] == [tuple(float(v) for v in leg["eta"]) for leg in dp]
    wps = [leg["waypoints"] for leg in raw["legs"] if leg["kind"] == "path"]
    assert [[list(p) for p in poly] for poly in marks["paths"]] == wps
