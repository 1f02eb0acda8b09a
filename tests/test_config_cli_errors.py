"""Every configuration file kind through the ``gnc`` command: a typo or a wrong type is one line
on stderr naming the file, the key (and the nearest valid key for a typo), exit code 2, never a
traceback; the API readers give the same messages (one loader, `gnc.rt.configfile`).

File kinds: vessel (fleet) file, gains file, hardware config, scenario / mission file (the
observer noise file has no command-line path; its API is covered in test_config_strict.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from gnc.cli import main
from gnc.errors import ArgumentError

ROOT = Path(__file__).resolve().parents[1]
FLEET = ROOT / "gnc" / "models" / "fleet" / "voyager.toml"
HARDWARE = ROOT / "gnc" / "hardware" / "configs" / "voyager.toml"
SCENARIO = ROOT / "examples" / "scenarios" / "four_corner.toml"


def _copy(src: Path, dst: Path, old: str, new: str) -> Path:
    text = src.read_text(encoding="utf-8")
    assert old in text, (src, old)
    dst.write_text(text.replace(old, new, 1), encoding="utf-8")
    return dst


def _fails_in_one_line(argv: list[str], capsys, *says: str) -> str:
    assert main(argv) == 2, argv
    err = capsys.readouterr().err
    assert err.startswith("gnc: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for s in says:
        assert s in err, (s, err)
    return err


@pytest.mark.parametrize(
    "command",
    [
        ["vessels", "{f}"],
        ["design", "dp", "--vessel", "{f}"],
        ["allocate", "--vessel", "{f}", "--tau", "1,0,0"],
        ["codegen", "--vessel", "{f}", "--out", "{tmp}/out"],
    ],
    ids=["vessels", "design", "allocate", "codegen"],
)
def test_fleet_file_typo_and_wrong_type(tmp_path, capsys, command):
    """The issue's example: ``masss = 13.7`` in ``[hull]`` of a copied fleet file."""
    typo = _copy(FLEET, tmp_path / "typo.toml", "mass = 13.7", "masss = 13.7")
    argv = [a.format(f=typo, tmp=tmp_path) for a in command]
    _fails_in_one_line(argv, capsys, str(typo), "[hull] masss", "did you mean mass?")
    wrong = _copy(FLEET, tmp_path / "wrong.toml", "mass = 13.7", 'mass = "13.7"')
    argv = [a.format(f=wrong, tmp=tmp_path) for a in command]
    _fails_in_one_line(argv, capsys, str(wrong), "[hull] mass must be", "(string)")


@pytest.mark.parametrize("action", ["run", "virtual-vessel"])
def test_hardware_config_typo_and_wrong_type(tmp_path, capsys, action):
    base = ["hardware", action, "--vessel", "voyager", "--duration", "0.1"]
    base += ["--stack", "fake"] if action == "run" else []
    typo = _copy(HARDWARE, tmp_path / "typo.toml", "rate_hz", "rate_hzz")
    _fails_in_one_line(
        [*base, "--config", str(typo)], capsys, str(typo), "rate_hzz", "did you mean rate_hz?"
    )
    text = HARDWARE.read_text(encoding="utf-8")
    line = next(ln for ln in text.splitlines() if ln.startswith("rate_hz"))
    wrong = _copy(HARDWARE, tmp_path / "wrong.toml", line, 'rate_hz = "fast"')
    _fails_in_one_line([*base, "--config", str(wrong)], capsys, str(wrong), "rate_hz must be")


def test_gains_file_read_by_design_is_strict(tmp_path, capsys):
    """``gnc design --out FILE`` keeps an existing file's other sections: it reads the file
    strictly first (and writes nothing when the file is bad)."""
    f = tmp_path / "g.toml"
    assert main(["design", "velocity", "--vessel", "voyager", "--out", str(f)]) == 0
    capsys.readouterr()
    good = f.read_text()
    f.write_text(good.replace("[dp]\nmethod", "[dp]\nmethd"))
    _fails_in_one_line(
        ["design", "dp", "--vessel", "voyager", "--out", str(f)], capsys,
        str(f), "[dp] methd", "did you mean method?",
    )  # fmt: skip
    f.write_text(good.replace("K_d = [[", 'K_d = "x"\nK_dd = [[', 1))
    _fails_in_one_line(
        ["design", "dp", "--vessel", "voyager", "--out", str(f)], capsys, str(f), "[dp] K_d"
    )
    assert 'K_d = "x"' in f.read_text()  # untouched


@pytest.mark.parametrize(
    ("old", "new", "says"),
    [
        ('observer = "ekf"', 'observr = "ekf"', ("observr", "did you mean observer?")),
        ('observer = "ekf"', "observer = 3", ("observer must be a string", "(integer)")),
        ("[[goals]]", "[[goal]]", ("goal", "did you mean goals?")),
        ("eta = [-1.5, -1.5, 0.0]", "eta = [-1.5, -1.5]", ("[goals[0]] eta",)),
        ('observer = "ekf"', 'observer = "kalman"', ("observer must be one of",)),
    ],
)
def test_scenario_file_cli_and_api_give_the_same_line(tmp_path, capsys, old, new, says):
    from gnc.sim.scenario import Scenario

    f = _copy(SCENARIO, tmp_path / "s.toml", old, new)
    err = _fails_in_one_line(["verify", "scenario", str(f)], capsys, str(f), *says)
    with pytest.raises(ArgumentError) as exc:  # ConfigError (schema) or the fields' own check
        Scenario.from_toml(f)
    assert f"gnc: error: {exc.value}\n" == err  # the API raises what the command prints
