"""`gnc design` prints the closed-loop poles (real as real, complex pairs once with zeta and
w_n) and creates the folder of its gains file.

Oracle: python-control's ``damp`` on the same closed loop, built here from the gains the
command wrote (``A - B K`` of `gnc.design.dp_plant`, or the sampled velocity error system)."""

from __future__ import annotations

import re

import control
import numpy as np
import pytest
import tomllib

from gnc.cli import main
from gnc.design import dp_plant, load_gains, velocity_error_system_discrete
from gnc.design.poles import pole_modes
from gnc.models import fleet

LINE = re.compile(
    r"^#?\s+(real|pair)\s+[sz] = .*zeta\s+(-?[0-9.]+|nan)\s+w_n ([0-9.e+-]+) rad/s$"
)


def _printed(text: str) -> list[tuple[str, float, float]]:
    rows = []
    for line in text.splitlines():
        m = LINE.match(line)
        if m:
            rows.append((m.group(1), float(m.group(2)), float(m.group(3))))
    return rows


def _damp(A: np.ndarray, dt: float | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = A.shape[0]
    sys = control.ss(A, np.zeros((n, 1)), np.zeros((1, n)), 0.0, dt if dt else 0)
    wn, zeta, poles = control.damp(sys, doprint=False)
    return wn, zeta, poles


def _check_against_damp(rows, A: np.ndarray, dt: float | None) -> None:
    wn, zeta, poles = _damp(A, dt)
    # every real pole once, every complex pair once (its upper member)
    real = np.abs(poles.imag) <= 1e-6 * np.abs(poles)
    keep = real | (poles.imag > 0)
    assert len(rows) == int(keep.sum())
    assert sum(r[0] == "pair" for r in rows) == int((~real).sum()) // 2
    want = sorted(zip(wn[keep], zeta[keep], strict=True))
    got = sorted((w, z) for _, z, w in rows)
    for (w0, z0), (w1, z1) in zip(want, got, strict=True):
        assert w1 == pytest.approx(w0, rel=2e-3)  # printed with 4 significant digits
        assert z1 == pytest.approx(z0, abs=1e-3)


@pytest.mark.parametrize("method", ["pid", "lqr"])
def test_dp_poles_match_python_control(tmp_path, capsys, method):
    out = tmp_path / "gains" / "deeper" / "voyager.toml"  # folders that do not exist yet
    assert main(["design", "dp", "--vessel", "voyager", "--method", method, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "closed-loop poles of the DP PID loop" in text
    p = fleet.load("voyager")
    g = load_gains(out, params=p).dp
    A, B = dp_plant(*p.matrices_3dof())
    Acl = A - B @ np.hstack([g.K_i, g.K_p, g.K_d])
    _check_against_damp(_printed(text), Acl, None)


def test_lqr_design_prints_a_complex_pair_once(capsys):
    """Saucer's DP LQR has a lightly coupled pair: one line with zeta < 1, not two."""
    assert main(["design", "dp", "--vessel", "saucer", "--method", "lqr"]) == 0
    text = capsys.readouterr().out
    rows = _printed(text)
    pairs = [r for r in rows if r[0] == "pair"]
    assert pairs and all(0 < z < 1 for _, z, _ in pairs)
    assert len(rows) + len(pairs) == 9  # 9 poles of the DP loop, pairs listed once
    doc = tomllib.loads(text)  # stdout stays a valid gains file: the poles are comments
    assert doc["vessel"] == "saucer" and "dp" in doc


def test_velocity_poles_sampled_match_python_control(tmp_path, capsys):
    out = tmp_path / "v.toml"
    argv = ["design", "velocity", "--vessel", "voyager", "--omega-n", "0.8", "0.6", "1.5",
            "--damping", "0.5", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "sampled at 0.02 s" in text and "z = " in text
    p = fleet.load("voyager")
    g = load_gains(out, params=p).velocity
    Ad, Bd = velocity_error_system_discrete(*p.matrices_3dof(), 0.02)
    Acl = Ad - Bd @ np.hstack([g.K_i, g.K_p])
    rows = _printed(text)
    assert sum(r[0] == "pair" for r in rows) == 3  # zeta 0.5 in each DOF
    _check_against_damp(rows, Acl, 0.02)


def test_pole_modes_edge_cases():
    # a double real pole split by the eigen-solver counts as two real poles
    modes = pole_modes([-0.78 + 2e-8j, -0.78 - 2e-8j, -2.0])
    assert [m.real for m in modes] == [True, True, True]
    assert [m.zeta for m in modes] == [1.0, 1.0, 1.0]
    # an unstable real pole has zeta -1 (python-control's convention)
    assert pole_modes([0.5])[0].zeta == -1.0
    # a negative real z-plane pole is an oscillation at the Nyquist frequency
    (m,) = pole_modes([-0.5], dt=0.1)
    assert not m.real and m.omega_n == pytest.approx(abs(np.log(-0.5 + 0j)) / 0.1)
