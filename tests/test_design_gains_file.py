"""Gains file round trip, the `gnc design` CLI and the example script."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gnc.cli import main
from gnc.design import default_gains, dumps_gains, load_gains, save_gains
from gnc.errors import ParameterError
from gnc.models import fleet

ROOT = Path(__file__).resolve().parents[1]


def _same(a, b):
    for sec in ("velocity", "dp"):
        ga, gb = getattr(a, sec), getattr(b, sec)
        for k in ("K_p", "K_i") + (("K_d",) if sec == "dp" else ()):
            np.testing.assert_array_equal(getattr(ga, k), getattr(gb, k))
    for k in ("omega", "delta", "v_max", "a_max"):
        np.testing.assert_array_equal(getattr(a.ref_filter, k), getattr(b.ref_filter, k))
    assert a.los == b.los
    assert a.controller_rate_hz == b.controller_rate_hz


def test_round_trip(tmp_path):
    p = fleet.load("voyager")
    g = default_gains(p)
    path = save_gains(g, tmp_path / "g.toml")
    back = load_gains(path, params=p)
    _same(g, back)
    np.testing.assert_allclose(np.sort_complex(back.dp.poles), np.sort_complex(g.dp.poles))
    np.testing.assert_allclose(
        np.sort_complex(back.velocity.poles), np.sort_complex(g.velocity.poles), atol=1e-12
    )
    # without params the file must be complete, and it is
    _same(g, load_gains(path))


def test_partial_file_and_mismatch(tmp_path):
    p = fleet.load("voyager")
    text = dumps_gains(default_gains(p))
    partial = text.split("[dp]")[0]
    path = tmp_path / "partial.toml"
    path.write_text(partial)
    with pytest.raises(ParameterError, match="lacks sections"):
        load_gains(path)
    _same(load_gains(path, params=p), default_gains(p))
    with pytest.raises(ParameterError, match="not 'saucer'"):
        load_gains(path, params=fleet.load("saucer"))


def test_unstable_file_refused(tmp_path):
    p = fleet.load("voyager")
    g = default_gains(p)
    text = dumps_gains(g)
    kd = [float(v) for v in np.diag(g.dp.K_d)]
    bad_row = f"K_d = [[{-2 * kd[0]!r}, 0.0, 0.0]"
    text = text.replace(f"K_d = [[{kd[0]!r}, 0.0, 0.0]", bad_row)
    assert bad_row in text
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ParameterError, match="DP loop is not Hurwitz"):
        load_gains(path, params=p)


def test_cli_design(tmp_path, capsys):
    out = tmp_path / "v.toml"
    assert main(["design", "velocity", "--vessel", "voyager", "--out", str(out)]) == 0
    assert main(["design", "dp", "--vessel", "voyager", "--out", str(out)]) == 0
    g = load_gains(out, params=fleet.load("voyager"))
    assert np.all(np.abs(g.velocity.poles) < 1)
    assert main(["design", "dp", "--vessel", "voyager"]) == 0
    assert "[dp]" in capsys.readouterr().out


def test_example_script(tmp_path):
    out = tmp_path / "voyager_gains.toml"
    res = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "design_voyager.py"), "--out", str(out)],
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    g = load_gains(out, params=fleet.load("voyager"))
    assert g.vessel == "voyager"
