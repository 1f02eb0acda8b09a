"""Designed gains reach deployment: a gains file goes into the vessel bundle (its hash covers
the gains, the manifest records the file's SHA-256), and the vessel side refuses a library that
does not hold the gains of a given ``--gains`` file.

Oracles: hashlib on the file's bytes; the gains a library holds are compared with the file's
by an independent parse (tomllib); every refusal is one line naming the file and the key."""

from __future__ import annotations

import dataclasses
import hashlib
import re
from pathlib import Path

import numpy as np
import pytest

from gnc.cli import main
from gnc.design import default_gains, design_dp_pid, dumps_gains, load_gains, save_gains
from gnc.errors import ConfigError, ParameterError, SafetyError
from gnc.models import fleet
from gnc.rt import gainsfile
from gnc.rt.cachetrust import manifest_digests


@pytest.fixture(scope="module")
def voyager():
    return fleet.load("voyager")


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _retuned(params, rate_hz: float = 50.0):
    """Default gains with a slower DP loop (a different, still stable design)."""
    g = default_gains(params, controller_rate_hz=rate_hz)
    dp = design_dp_pid(*params.matrices_3dof(), omega_n=[0.4, 0.4, 0.8], damping=0.9)
    return dataclasses.replace(g, dp=dp, source="test: slower DP")


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    return err


# ----------------------------------------------------------------------------- the file
def test_load_gains_records_the_files_sha256(tmp_path, voyager):
    f = save_gains(_retuned(voyager), tmp_path / "g.toml")
    g = load_gains(f, params=voyager, controller_rate_hz=50.0)
    assert g.file_sha256 == _sha(f)
    assert default_gains(voyager).file_sha256 is None


@pytest.mark.parametrize(
    ("old", "new", "says"),
    [
        ('vessel = "voyager"', 'vessel = "saucer"', "vessel is 'saucer', not 'voyager'"),
        ("[dp]\nmethod", "[dp]\nmethd", r"unknown key \[dp\] methd \(did you mean method\?\)"),
        ("[los]\nlookahead", "[los]\nlookahed", r"\[los\] lookahed \(did you mean lookahead\?\)"),
        ("K_p = [[", "K_p = [[1.0], [", r"\[velocity\] K_p must be an array \(3, 3\)"),
        ("controller_rate_hz = 50.0", 'controller_rate_hz = "50"', "controller_rate_hz must be"),
        ("controller_rate_hz = 50.0", "controller_rate_hz = 25.0", "controller_rate_hz is 25 Hz"),
    ],
)
def test_bad_gains_files_are_one_line_errors_through_the_cli(
    tmp_path, capsys, voyager, old, new, says
):
    f = save_gains(default_gains(voyager), tmp_path / "g.toml")
    text = f.read_text()
    assert old in text
    f.write_text(text.replace(old, new, 1))
    for argv in (
        ["codegen", "--vessel", "voyager", "--out", str(tmp_path / "out"), "--gains", str(f)],
        ["verify", "four-corner", "--vessel", "voyager", "--gains", str(f)],
        ["verify", "velocity", "--vessel", "voyager", "--gains", str(f)],
        ["verify", "scenario", str(Path(__file__).parents[1] / "examples" / "scenarios"
                                   / "four_corner.toml"), "--gains", str(f)],
    ):  # fmt: skip
        assert main(argv) == 2, argv
        err = _one_line_error(capsys)
        assert str(f) in err and re.search(says, err), (argv, err)


def test_codegen_gains_only_with_the_vessel_bundle(tmp_path, capsys, voyager):
    f = save_gains(default_gains(voyager), tmp_path / "g.toml")
    argv = ["codegen", "--contents", "model", "--out", str(tmp_path / "o"), "--gains", str(f)]
    assert main(argv) == 2
    assert "--gains needs --contents vessel" in _one_line_error(capsys)


# ----------------------------------------------------------------------------- the bundle
def test_bundle_meta_holds_the_files_gains_and_hash(tmp_path, voyager):
    """The bundle hash covers the meta digest: other gains, other hash inputs (a fast check of
    what the slow test below shows on built libraries)."""
    from gnc.bundles import vessel_bundle

    f = save_gains(_retuned(voyager), tmp_path / "g.toml")
    g = load_gains(f, params=voyager, controller_rate_hz=50.0)
    mine, default = vessel_bundle(voyager, gains=g), vessel_bundle(voyager)
    assert mine.manifest.gains_file_sha256 == _sha(f)
    assert default.manifest.gains_file_sha256 is None
    assert mine.manifest.gains_toml == dumps_gains(g)
    assert gainsfile.gains_difference(gainsfile.read_gains_file(f), _held(mine)) is None
    assert gainsfile.gains_difference(_held(default), _held(mine)) == "[dp] K_p differs"

    def digest(bundle):
        return manifest_digests({"meta": bundle.meta, "functions": [], "params": None})

    assert digest(mine) != digest(default)
    with pytest.raises(ParameterError, match="vessel is 'voyager', not 'saucer'"):
        vessel_bundle(fleet.load("saucer"), gains=g)
    with pytest.raises(ParameterError, match="controller_rate_hz is 50 Hz"):
        vessel_bundle(voyager, control_dt=0.05, gains=g)


def _held(bundle) -> dict:
    import tomllib

    text = bundle.manifest.gains_toml
    return gainsfile.cf.validate(tomllib.loads(text), gainsfile.SCHEMA, source="t")


# ----------------------------------------------------------------------------- the vessel side
def test_library_check_accepts_its_gains_and_names_what_differs(tmp_path, voyager):
    held = dumps_gains(default_gains(voyager))
    kw = {"vessel": "voyager", "gains_toml": held, "library": "lib.so"}
    same = save_gains(default_gains(voyager), tmp_path / "same.toml")
    # the recorded file: accepted by its hash, whatever the library's text says
    assert gainsfile.check_library_gains(same, gains_sha256=_sha(same), **kw) == _sha(same)
    # another file with the same values (another source line): accepted by value
    copy = tmp_path / "copy.toml"
    copy.write_text(same.read_text().replace("gnc.design.default_gains", "a copy"))
    assert gainsfile.check_library_gains(copy, gains_sha256=_sha(same), **kw) == _sha(copy)
    # other gains: refused, naming the key, both hashes and the remedy
    other = save_gains(_retuned(voyager), tmp_path / "other.toml")
    with pytest.raises(SafetyError) as err:
        gainsfile.check_library_gains(other, gains_sha256=None, **kw)
    msg = str(err.value)
    assert "holds the default gains" in msg and "[dp] K_p differs" in msg
    assert _sha(other)[:12] in msg and f"gnc codegen --gains {other}" in msg and "\n" not in msg
    # one changed entry in a section the loader fills with defaults (delta = 1 if absent)
    text = same.read_text()
    part = tmp_path / "part.toml"
    part.write_text(re.sub(r"delta = \[[^\]]*\]\n", "", text))
    assert gainsfile.check_library_gains(part, gains_sha256=None, **kw)
    part.write_text(text.replace("r_max = 0.3", "r_max = 0.31"))
    with pytest.raises(SafetyError, match=r"\[los\] r_max differs"):
        gainsfile.check_library_gains(part, gains_sha256=None, **kw)
    # a file without sections cannot be checked here (the defaults are the design side's)
    part.write_text(text.split("[velocity]")[0])
    with pytest.raises(SafetyError, match=r"lacks \[velocity\], \[dp\]"):
        gainsfile.check_library_gains(part, gains_sha256=None, **kw)
    with pytest.raises(SafetyError, match="is for 'voyager', the library for 'saucer'"):
        gainsfile.check_library_gains(same, **{**kw, "vessel": "saucer"}, gains_sha256=None)
    part.write_text(text.replace("sigma", "sigmaa"))
    with pytest.raises(ConfigError, match=r"part.toml: unknown key \[los\] sigmaa"):
        gainsfile.check_library_gains(part, gains_sha256=None, **kw)


def test_hardware_run_refuses_a_library_without_the_files_gains(
    tmp_path, capsys, voyager, voyager_library
):
    """The session's Voyager library holds the default gains: ``--gains`` of a retuned file is
    refused before anything opens; the defaults' file passes and the loop runs."""
    run = ["hardware", "run", "--vessel", "voyager", "--stack", "gnc", "--clock", "stepped",
           "--set", 'actuators.sink="udp"', "--duration", "0.1"]  # fmt: skip
    other = save_gains(_retuned(voyager), tmp_path / "other.toml")
    assert main([*run, "--bundle", str(voyager_library), "--gains", str(other)]) == 2
    err = _one_line_error(capsys)
    assert "holds the default gains" in err and "[dp] K_p differs" in err
    assert main([*run, "--gains", str(other)]) == 2
    assert "--bundle" in _one_line_error(capsys)
    vv = ["hardware", "virtual-vessel", "--vessel", "voyager", "--duration", "0.1"]
    assert main([*vv, "--bundle", str(voyager_library), "--gains", str(other)]) == 2
    assert "[dp] K_p differs" in _one_line_error(capsys)
    same = save_gains(default_gains(voyager), tmp_path / "same.toml")
    log = tmp_path / "log"
    assert main([*run, "--bundle", str(voyager_library), "--gains", str(same), "--log",
                 str(log)]) == 0  # fmt: skip


@pytest.mark.slow
def test_codegen_gains_file_gives_its_own_cached_library(tmp_path, capsys, voyager):
    """``gnc codegen --gains FILE``: a library other than the default one, the same one for the
    same file (cache hit), whose manifest records the file's hash and which ``gnc hardware run
    --gains FILE`` accepts; ``gnc verify --gains FILE`` runs on that very library."""
    from gnc.rt import runtime
    from gnc.sim.verify import build_vessel_library

    f = save_gains(_retuned(voyager), tmp_path / "gains" / "voyager.toml")
    hashes = []
    for out in ("a", "b"):
        argv = ["codegen", "--vessel", "voyager", "--out", str(tmp_path / out), "--gains", str(f)]
        assert main(argv) == 0
        text = capsys.readouterr().out
        assert f"sha256 {_sha(f)}" in text
        hashes.append(re.search(r"hash ([0-9a-f]{16})", text).group(1))
    assert hashes[0] == hashes[1]
    rt = runtime.load(tmp_path / "a" / "libgnc_voyager.so")
    assert rt.manifest.gains_file_sha256 == _sha(f)
    default = runtime.load(build_vessel_library("voyager", plant_dt=0.01, control_dt=0.02))
    assert default.hash[:16] != hashes[0] and default.manifest.gains_file_sha256 is None
    # the compiled DP law holds the file's gains: at rest, no integral state and a still
    # reference at the origin, tau_cmd = -K_p R(psi)^T eta (body frame)
    e = np.array([0.3, -0.2, 0.1])
    c, s = np.cos(e[2]), np.sin(e[2])
    e_body = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ e
    z = np.zeros(3)
    for lib, want in ((rt, load_gains(f, params=voyager)), (default, default_gains(voyager))):
        tau = lib.voyager_3dof_dp_pid(
            z=np.zeros(6), eta=e, nu=z, eta_d=z, eta_d_dot=z, eta_d_ddot=z, tau_ach=z
        )["tau_cmd"]
        np.testing.assert_allclose(tau, -want.dp.K_p @ e_body, rtol=1e-12)
    assert not np.allclose(load_gains(f).dp.K_p, default_gains(voyager).dp.K_p)
    run = ["hardware", "run", "--vessel", "voyager", "--stack", "gnc", "--clock", "stepped",
           "--set", 'actuators.sink="udp"', "--duration", "0.1", "--log", str(tmp_path / "l")]
    lib = str(tmp_path / "a" / "libgnc_voyager.so")
    assert main([*run, "--bundle", lib, "--gains", str(f)]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["verify", "four-corner", "--vessel", "voyager", "--gains", str(f)]) in (0, 1)
    text = capsys.readouterr().out
    assert f"bundle {rt.hash}" in text and f"gains {f}" in text
