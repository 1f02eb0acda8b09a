"""The hardware CLI refuses hostile settings and set-points in one line, and
``gnc hardware command`` sends typed (optionally signed) operator commands."""

from __future__ import annotations

import time

import pytest

from gnc.cli import main
from gnc.hardware.netproto import UdpCommandSource

RUN = ["hardware", "run", "--vessel", "voyager", "--stack", "fake"]


@pytest.mark.parametrize(
    ("extra", "says"),
    [
        (["--eta-ref", "1e200,0,0"], "--eta-ref"),
        (["--eta-ref", "0,0,1e9"], "--eta-ref"),
        (["--nu-ref", "50,0,0"], "--nu-ref"),
        (["--mode", "warp"], "--mode"),
        (["--set", "loop.rate_hzz=3"], "did you mean rate_hz"),
        (["--set", 'loop.arm_on_start="false"'], "true or false"),
        (["--set", "loop.pose_wait_s=nan"], "pose_wait_s"),
        (["--set", "commands.allow=[3]"], "allow"),
        (["--set", 'commands.allow=["not-an-ip"]'], "not an address"),
        (["--set", 'commands.hmac_key_env="GNC_TEST_UNSET_KEY"'], "GNC_TEST_UNSET_KEY"),
        (["--set", 'commands.hmac_key="short"'], "at least 16 bytes"),
    ],
)
def test_run_refuses_hostile_settings_in_one_line(extra, says, capsys, monkeypatch):
    monkeypatch.delenv("GNC_TEST_UNSET_KEY", raising=False)
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    assert main([*RUN, "--set", 'actuators.sink="udp"', *extra]) == 2
    err = capsys.readouterr().err
    assert says in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_command_cli_sends_typed_and_signed_commands(capsys, monkeypatch):
    key = "a-shared-key-of-some-length"
    monkeypatch.setenv("GNC_TEST_KEY", key)
    plain = UdpCommandSource("127.0.0.1:0")
    signed = UdpCommandSource("127.0.0.1:0", key=key.encode())
    try:
        to = f"127.0.0.1:{plain.address[1]}"
        assert main(["hardware", "command", "--to", to, "--arm", "--mode", "dp",
                     "--eta-ref", "1,0.5,0.2"]) == 0  # fmt: skip
        to_signed = f"127.0.0.1:{signed.address[1]}"
        assert main(["hardware", "command", "--to", to_signed, "--disarm"]) == 0  # unsigned
        assert main(["hardware", "command", "--to", to_signed, "--key-env", "GNC_TEST_KEY",
                     "--mode", "velocity", "--nu-ref", "0.1,0,0"]) == 0  # fmt: skip
        time.sleep(0.05)
        c = plain.read(1.0)
        assert c.arm and c.mode == "dp" and list(c.eta_ref) == [1.0, 0.5, 0.2]
        s = signed.read(1.0)
        assert s is not None and s.mode == "velocity" and not s.disarm
        assert signed.stats.dropped == {"auth": 1} and signed.stats.n_valid == 1
        assert main(["hardware", "command", "--to", to, "--arm", "--disarm"]) == 2
    finally:
        plain.close()
        signed.close()
    capsys.readouterr()


def test_open_ports_without_an_allow_list_are_reported(caplog):
    from gnc.cli.hardware import _check_exposure
    from gnc.hardware.config import default_config_path, load_config

    cfg = load_config(default_config_path("voyager"))
    _check_exposure(cfg)
    assert "accepts datagrams from any host" not in caplog.text  # loopback by default
    _check_exposure(cfg.with_overrides(pose={"bind": "0.0.0.0:25000"}))
    assert "[pose] bind 0.0.0.0:25000 accepts datagrams from any host" in caplog.text
    caplog.clear()
    _check_exposure(cfg.with_overrides(commands={"bind": "0.0.0.0:25002", "allow": ["10.0.0.2"]}))
    assert "accepts datagrams from any host" not in caplog.text
