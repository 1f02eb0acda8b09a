"""The live view in a real browser: headless Chromium (the Debian package) driven by Playwright.

A replay of a run log whose motion is known (north along one side of the 4-corner square,
then east along the next) plays in the page; between two screenshots the hull (the page's
near-white pixels that moved) has moved, and at two seeked instants its displacement on the
canvas points north-up / east-right with one scale in both axes. The metrics panel shows the
numbers `gnc.sim.metrics.compute_metrics` gives for the log.
"""

from __future__ import annotations

import io
import math
import shutil

import numpy as np
from PIL import Image
from playwright.sync_api import sync_playwright

from gnc.rt.runlog import RunLog
from gnc.sim.metrics import compute_metrics
from gnc.view import ViewServer, replay_of

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
GOALS = [(-1.5, -1.5, 0.0), (1.5, -1.5, 0.0), (1.5, 1.5, math.pi / 2)]


def _log(path) -> dict:
    """A 40 s run at 20 Hz: hold, 3 m north in 15 s, hold, 3 m east in 15 s (turning to
    90 deg), hold; written as the sim harness writes its logs. Returns the scenario dict."""
    t = np.arange(0.0, 40.0 + 1e-9, 0.05)
    s1 = np.clip((t - 2.0) / 15.0, 0.0, 1.0)
    s2 = np.clip((t - 20.0) / 15.0, 0.0, 1.0)
    x = np.zeros((t.size, 6))
    x[:, 0] = -1.5 + 3.0 * s1
    x[:, 1] = -1.5 + 3.0 * s2
    x[:, 2] = 0.5 * math.pi * s2
    x[:, 3:5] = np.gradient(x[:, :2], t, axis=0)  # NED = body until the turn; display only
    leg = np.where(t < 17.5, 1, 2).astype(float)
    leg[t < 2.0] = 0
    goal = np.array(GOALS)[leg.astype(int)]
    f = np.zeros((t.size, 5))
    f[:, 1], f[:, 3] = 0.4 * (s1 < 1), 0.4 * (s1 < 1)  # both azimuths push forward
    f[:, 0] = 0.3 * ((s2 > 0) & (s2 < 1))  # the tunnel pushes to starboard
    scenario = {
        "name": "browser_test",
        "vessel": "voyager",
        "goals": [
            {
                "eta": list(g),
                "pos_tol_m": 0.25,
                "yaw_tol_rad": 0.1,
                "hold_s": 1.0,
                "timeout_s": 60.0,
            }
            for g in GOALS
        ],
    }
    arrays = {
        "t": t,
        "x": x,
        "x_hat": x,
        "eta_d": x[:, :3],
        "nu_d": np.zeros((t.size, 3)),
        "goal": goal,
        "leg": leg,
        "f": f,
    }
    units = dict.fromkeys(arrays, "-")
    meta = {"scenario": scenario, "vessel_display_name": "C/S Voyager"}
    RunLog.from_arrays(arrays, units, meta=meta).save(path)
    return scenario


def _hull(png: bytes) -> np.ndarray:
    """Mask of the near-white pixels (the hull's fill) of a screenshot."""
    a = np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)
    return (a.min(axis=2) > 185) & (a.max(axis=2) - a.min(axis=2) < 40)


def _moved(a: bytes, b: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Centroids [px] (column, row) of the hull pixels only in ``a`` and only in ``b``."""
    ha, hb = _hull(a), _hull(b)
    cents = []
    for m in (ha & ~hb, hb & ~ha):
        rows, cols = np.nonzero(m)
        assert rows.size > 100, "no hull found in the screenshot"
        cents.append(np.array([cols.mean(), rows.mean()]))
    return cents[0], cents[1]


def test_replay_moves_the_vessel_north_up_east_right_and_shows_the_metrics(tmp_path):
    # A missing browser is a failed set-up (.ci/run installs the Debian package), never a skip.
    assert CHROMIUM is not None, "needs chromium: apt-get install chromium (.ci/run does)"
    path = tmp_path / "run.npz"
    scenario = _log(path)
    scene, rows = replay_of(path)
    server = ViewServer(port=0)
    url = server.start()
    server.show(scene, rows)
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1600, "height": 900})
            page.goto(url + "?speed=8")
            page.wait_for_function("window.gncView && window.gncView.ready", timeout=15000)
            canvas = page.locator("#scene")
            page.wait_for_function("window.gncView.t > 3.0", timeout=15000)  # playing
            a = canvas.screenshot()
            page.wait_for_timeout(1200)
            b = canvas.screenshot()
            ca, cb = _moved(a, b)
            assert np.hypot(*(cb - ca)) > 20.0  # the vessel moved on the canvas

            def shot_at(t: float) -> bytes:
                page.evaluate(f"window.gncView.seek({t})")
                page.wait_for_function(
                    f"window.gncView.index >= 0 && Math.abs(window.gncView.t - {t}) < 1e-9"
                )
                page.wait_for_timeout(150)  # two animation frames drawn
                return canvas.screenshot()

            s5, s14, s25 = shot_at(5.0), shot_at(14.0), shot_at(30.0)
            # 5 s -> 14 s: 1.8 m north, nothing east: up on the screen
            c5, c14 = _moved(s5, s14)
            d_north = c14 - c5
            assert d_north[1] < -20.0 and abs(d_north[0]) < 0.1 * abs(d_north[1])
            # 14 s -> 30 s: 0.6 m north (to the corner) and 2 m east: right on the screen
            c14b, c30 = _moved(s14, s25)
            d = c30 - c14b
            assert d[0] > 20.0
            scale_n = -d_north[1] / 1.8
            scale_e = d[0] / (3.0 * (30.0 - 20.0) / 15.0)
            assert abs(scale_n / scale_e - 1.0) < 0.15  # one scale: the basin to scale
            text = page.locator("#metrics").inner_text()
            result = page.locator("#result").inner_text()
            title = page.locator("#title").inner_text()
            browser.close()
    finally:
        server.stop()
    log = RunLog.load(path)
    m = compute_metrics(log, scenario["goals"])
    for v in (m.vs_reference.position_rmse_m, m.vs_goal.position_rmse_m):
        assert f"{v:.4f}" in text
    assert f"{m.vs_goal.yaw_rmse_deg:.3f}" in text and f"{m.duration_s:.2f}" in text
    assert result == ("PASS" if m.passed else "FAIL")
    assert title == "C/S Voyager · browser_test"
