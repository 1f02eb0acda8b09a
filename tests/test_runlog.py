"""Tests of gnc.rt.runlog: round trip, validation, crash safety (SIGKILL of a writer process)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from gnc.errors import ArgumentError, DimensionError
from gnc.rt.runlog import LogWriter, RunLog

CHANNELS = {
    "t": ((), "s"),
    "x": ((6,), "m, m, rad, m/s, m/s, rad/s"),
    "f": ((3, 2), "N"),
    "mode": ((), "-", "int8"),
}


def _sample(k: int) -> dict[str, object]:
    return {
        "t": 0.01 * k,
        "x": np.arange(6.0) + k,
        "f": np.full((3, 2), -k, dtype=float),
        "mode": k % 3,
    }


def test_round_trip_closed_log(tmp_path):
    path = tmp_path / "run"
    n = 1234
    with LogWriter(
        path, CHANNELS, meta={"scenario": "four_corner", "hash": "abc"}, flush_every=100
    ) as w:
        for k in range(n):
            w.append(**_sample(k))
        assert len(w) == n
    log = RunLog.load(path)
    assert log.complete
    assert len(log) == n
    assert log["x"].shape == (n, 6)
    assert log["f"].shape == (n, 3, 2)
    assert log["t"].shape == (n,)
    assert log["mode"].dtype == np.int8
    k = np.arange(n)
    np.testing.assert_array_equal(log["t"], 0.01 * k)
    np.testing.assert_array_equal(log["x"], np.arange(6.0)[None, :] + k[:, None])
    np.testing.assert_array_equal(log["f"][:, 1, 1], -k.astype(float))
    np.testing.assert_array_equal(log["mode"], k % 3)
    assert log.units["f"] == "N"
    assert log.meta == {"scenario": "four_corner", "hash": "abc"}
    assert set(log.channels) == set(CHANNELS)
    assert log.channels["f"].shape == (3, 2)
    # 13 chunks: 12 full + 1 partial
    assert len(list(path.glob("chunk_*.npz"))) == 13


def test_validation(tmp_path):
    w = LogWriter(tmp_path / "a", CHANNELS, meta={})
    with pytest.raises(ArgumentError, match="unknown \\['y'\\]"):
        w.append(**_sample(0), y=1.0)
    s = _sample(0)
    del s["f"]
    with pytest.raises(ArgumentError, match="missing \\['f'\\]"):
        w.append(**s)
    s = _sample(0)
    s["x"] = np.zeros(3)
    with pytest.raises(DimensionError, match=r"x must be \(6,\), got \(3,\)"):
        w.append(**s)
    assert len(w) == 0
    w.close()
    with pytest.raises(ArgumentError, match="closed"):
        w.append(**_sample(0))
    with pytest.raises(ArgumentError, match="not empty"):
        LogWriter(tmp_path / "a", CHANNELS, meta={})
    with pytest.raises(ArgumentError, match="JSON"):
        LogWriter(tmp_path / "b", CHANNELS, meta={"bad": object()})
    with pytest.raises(ArgumentError, match="flush_every"):
        LogWriter(tmp_path / "c", CHANNELS, meta={}, flush_every=0)
    with pytest.raises(ArgumentError, match="not a run log"):
        RunLog.load(tmp_path / "nothing")
    with pytest.raises(ArgumentError, match="no channel 'y'"):
        RunLog.load(tmp_path / "a")["y"]


def test_from_arrays_save_load(tmp_path):
    rng = np.random.default_rng(0)
    arrays = {"t": np.arange(50) * 0.1, "x": rng.normal(size=(50, 6)), "ok": np.ones(50, bool)}
    units = {"t": "s", "x": "m", "ok": "-"}
    log = RunLog.from_arrays(arrays, units, meta={"scenario": "s"})
    log.save(tmp_path / "mem")
    back = RunLog.load(tmp_path / "mem")
    assert back.complete and len(back) == 50
    for n in arrays:
        np.testing.assert_array_equal(back[n], arrays[n])
        assert back[n].dtype == arrays[n].dtype
    assert dict(back.units) == units
    assert back.meta["scenario"] == "s"
    with pytest.raises(DimensionError, match="same length"):
        RunLog.from_arrays({"a": np.zeros(3), "b": np.zeros(4)}, {"a": "", "b": ""})


def test_empty_log(tmp_path):
    LogWriter(tmp_path / "e", CHANNELS, meta={}).close()
    log = RunLog.load(tmp_path / "e")
    assert len(log) == 0 and log["f"].shape == (0, 3, 2)


def test_unclosed_log_is_partial(tmp_path):
    w = LogWriter(tmp_path / "p", CHANNELS, meta={}, flush_every=10)
    for k in range(25):
        w.append(**_sample(k))
    # not closed: 20 samples are on disk, 5 in the buffer
    log = RunLog.load(tmp_path / "p")
    assert not log.complete
    assert len(log) == 20
    np.testing.assert_array_equal(log["t"], 0.01 * np.arange(20))


_WRITER = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from gnc.rt.runlog import LogWriter
    w = LogWriter(sys.argv[1], {"k": ((), "-", "int64"), "v": ((4,), "m")}, meta={"pid": 1},
                  flush_every=int(sys.argv[2]))
    k = 0
    while True:
        w.append(k=k, v=np.full(4, float(k)))
        if w.n_flushed:
            print(w.n_flushed, flush=True)
        k += 1
        time.sleep(0.0002)
    """
)


def test_log_survives_sigkill(tmp_path):
    """A writer killed with SIGKILL leaves every flushed chunk loadable and consistent."""
    path = tmp_path / "killed"
    flush_every = 50
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(
        [sys.executable, "-c", _WRITER, str(path), str(flush_every)],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        deadline = time.monotonic() + 30.0
        reported = 0
        while reported < 4 * flush_every and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            reported = int(line)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    assert reported >= 4 * flush_every
    log = RunLog.load(path)
    assert not log.complete
    n = len(log)
    # every flushed sample (what the writer reported before dying) is there, in order
    assert n >= reported and n % flush_every == 0
    np.testing.assert_array_equal(log["k"], np.arange(n))
    np.testing.assert_array_equal(log["v"], np.repeat(np.arange(n, dtype=float)[:, None], 4, 1))
    assert json.loads((path / "header.json").read_text())["meta"] == {"pid": 1}


def test_single_file_npz_round_trip(tmp_path) -> None:
    """The harness's `--out FILE.npz`: one file with every channel, units and meta."""
    log = RunLog.from_arrays(
        {"t": np.arange(4) * 0.1, "x": np.ones((4, 6))}, {"t": "s", "x": "m"}, meta={"seed": 3}
    )
    f = tmp_path / "new_folder" / "run.npz"
    log.save(f)
    back = RunLog.load(f)
    assert f.is_file() and len(back) == 4 and back.units["x"] == "m" and back.meta["seed"] == 3
    assert np.array_equal(back["x"], log["x"])
    with pytest.raises(ArgumentError, match="exists"):
        log.save(f)
    np.savez(tmp_path / "foreign.npz", a=np.zeros(3))
    with pytest.raises(ArgumentError, match="not a single-file gnc run log"):
        RunLog.load(tmp_path / "foreign.npz")
