"""Hostile datagrams on the pose and command ports: every byte string is a valid message or
dropped and counted, never an exception (issue 18, items 1 and 5).

The decoders are fed directly (fixed-seed hypothesis, bounded budget) and through real
loopback sockets; `tests/test_fuzz_ports_live.py` floods the ports of a running loop.
"""

from __future__ import annotations

import json
import math
import socket
import struct
import time
import zlib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gnc.hardware.interfaces import Command, PoseSample
from gnc.hardware.netproto import (
    POSE_PACKET,
    POSE_SIZE,
    UdpCommandSender,
    UdpCommandSource,
    UdpPoseSource,
    decode_actuators,
    encode_actuators,
    encode_command,
    encode_pose,
)
from gnc.hardware.portguard import DROP_REASONS, SequenceWindow, command_key, sign_command
from gnc.rt.reference_guard import ReferenceEnvelope

FUZZ = settings(
    max_examples=300,
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
LOCAL = ("127.0.0.1", 40000)
KEY = b"0123456789abcdef-test-key"


@pytest.fixture
def cmd_port():
    src = UdpCommandSource("127.0.0.1:0")
    yield src
    src.close()


@pytest.fixture
def pose_port():
    src = UdpPoseSource("127.0.0.1:0")
    yield src
    src.close()


def _check_counts(stats) -> None:
    assert stats.n_datagrams == stats.n_valid + stats.n_dropped
    assert set(stats.dropped) <= set(DROP_REASONS)


def _check_command(cmd: Command, src: UdpCommandSource) -> None:
    """What an accepted command may hold: typed, finite, inside the envelope."""
    assert cmd.mode in src.modes
    assert type(cmd.arm) is bool and type(cmd.disarm) is bool
    assert isinstance(cmd.seq, int) and 0 <= cmd.seq < 2**63
    env = src.envelope
    assert env.violation("eta_r", cmd.eta_ref) is None
    assert env.violation("nu_d", cmd.nu_ref) is None


# ---- strategies ----------------------------------------------------------------------------
_json_leaf = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.floats(allow_nan=False, allow_infinity=False),
    st.text(max_size=12),
)
_json_value = st.recursive(
    _json_leaf,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
_key = st.one_of(st.sampled_from(["mode", "eta_ref", "nu_ref", "arm", "disarm", "seq"]),
                 st.text(max_size=8))  # fmt: skip
_command_doc = st.dictionaries(_key, _json_value, max_size=6)
_raw_tokens = st.lists(
    st.sampled_from([b"{", b"}", b"[", b"]", b",", b":", b'"seq"', b'"arm"', b"1e400",
                     b"-1e999", b"NaN", b"Infinity", b"true", b'"false"', b"0" * 30, b"\xff",
                     b"\xc3(", b"\x00", b" ", b'"mode"', b'"dp"', b"1.5", b"-0"]),
    max_size=40,
).map(b"".join)  # fmt: skip


def _mutated_pose(data: bytes, pos: int, byte: int, fix_crc: bool) -> bytes:
    b = bytearray(data)
    b[pos % len(b)] = byte
    if fix_crc:
        b[-4:] = struct.pack("<I", zlib.crc32(bytes(b[:-4])))
    return bytes(b)


# ---- command port --------------------------------------------------------------------------
@FUZZ
@given(data=st.one_of(st.binary(max_size=300), _raw_tokens,
                      _command_doc.map(lambda d: json.dumps(d).encode())))  # fmt: skip
def test_any_bytes_on_the_command_port_are_valid_or_counted(cmd_port, data):
    before = cmd_port.stats.n_datagrams
    cmd = cmd_port._accept(data, LOCAL, 1.0)
    assert cmd_port.stats.n_datagrams == before + 1
    _check_counts(cmd_port.stats)
    if cmd is not None:
        _check_command(cmd, cmd_port)
        assert cmd_port.stats.n_valid >= 1
    assert "internal" not in cmd_port.stats.dropped


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b'{"seq": 1e400}', "number"),
        (b'{"eta_ref": [1e999, 0, 0]}', "number"),
        (b'{"eta_ref": [NaN, 0, 0]}', "number"),
        (b'{"seq": 1' + b"0" * 5000 + b"}", "size"),
        (b'{"seq": 1' + b"0" * 40 + b"}", "number"),
        (b"[" * 100000 + b"]" * 100000, "size"),
        (b"[" * 1000 + b"]" * 1000, "depth"),
        (b'{"a":' * 20 + b"1" + b"}" * 20, "depth"),
        (b"\xff\xfe{}", "utf8"),
        (b"", "empty"),
        (b"   \n", "empty"),
        (b"x" * 65000, "size"),
        (b"{not json", "json"),
        (b"[1, 2]", "type"),
        (b'"arm"', "type"),
        (b'{"arm": "false"}', "type"),
        (b'{"arm": 1}', "type"),
        (b'{"disarm": null}', "type"),
        (b'{"seq": 1.0}', "type"),
        (b'{"seq": true}', "type"),
        (b'{"seq": -1}', "range"),
        (b'{"seq": 9223372036854775808}', "range"),
        (b'{"mode": 3}', "type"),
        (b'{"mode": "warp"}', "value"),
        (b'{"eta_ref": [1, 2]}', "type"),
        (b'{"eta_ref": [true, 0, 0]}', "type"),
        (b'{"eta_ref": "1,2,3"}', "type"),
        (b'{"eta_ref": [1e200, 0, 0]}', "range"),
        (b'{"nu_ref": [50, 0, 0]}', "range"),
        (b'{"speed": 1}', "key"),
        (b'{"arm": true, "arm": false}', "json"),
    ],
)
def test_named_hostile_commands_are_dropped_with_their_reason(cmd_port, data, reason):
    state = cmd_port.state
    assert cmd_port._accept(data, LOCAL, 1.0) is None
    assert cmd_port.stats.dropped == {reason: 1}
    assert cmd_port.state is state  # a dropped datagram changes nothing


def test_typed_command_parsing_and_one_shot_arm(cmd_port):
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for data in (b'{"arm": "false", "seq": 1}', b'{"mode": "dp", "arm": "true"}'):
            tx.sendto(data, cmd_port.address)
        time.sleep(0.05)
        assert cmd_port.read(1.0) is None  # the string "false" never arms
        tx.sendto(b'{"mode": "dp", "eta_ref": [1, 0.5, 0.2], "arm": true, "seq": 3}\n',
                  cmd_port.address)  # fmt: skip
        tx.sendto(b'{"seq": 2, "disarm": true}', cmd_port.address)  # older seq: a replay
        time.sleep(0.05)
        c = cmd_port.read(2.0)
        assert c.arm and not c.disarm and c.mode == "dp" and c.seq == 3
        np.testing.assert_array_equal(c.eta_ref, [1.0, 0.5, 0.2])
        assert cmd_port.stats.dropped == {"type": 2, "replay": 1}
        _check_counts(cmd_port.stats)
    finally:
        tx.close()


def test_hmac_commands_signed_replayed_tampered():
    src = UdpCommandSource("127.0.0.1:0", key=KEY)
    try:
        good = sign_command(encode_command(arm=True, seq=10), KEY)
        assert src._accept(good, LOCAL, 0.0).arm
        assert src._accept(good, LOCAL, 0.0) is None  # the same datagram again: replay
        assert src._accept(encode_command(arm=True, seq=11), LOCAL, 0.0) is None  # unsigned
        other = sign_command(encode_command(arm=True, seq=12), b"another-key-of-16-bytes")
        assert src._accept(other, LOCAL, 0.0) is None
        tampered = bytearray(sign_command(encode_command(mode="dp", seq=13), KEY))
        tampered[10] ^= 0x01
        assert src._accept(bytes(tampered), LOCAL, 0.0) is None
        assert src._accept(sign_command(b'{"arm": true}', KEY), LOCAL, 0.0) is None  # no seq
        assert src.stats.dropped == {"replay": 1, "auth": 4}
        # the sender: signed, seq ahead of any earlier one, accepted
        sender = UdpCommandSender(f"127.0.0.1:{src.address[1]}", key=KEY)
        try:
            sender.send(mode="dp", arm=True)
            time.sleep(0.05)
            c = src.read(1.0)
            assert c is not None and c.arm and c.mode == "dp" and c.seq > 13
        finally:
            sender.close()
    finally:
        src.close()


def test_command_key_sources(monkeypatch):
    assert command_key("", "") is None
    monkeypatch.setenv("GNC_TEST_KEY", "k" * 20)
    assert command_key("", "GNC_TEST_KEY") == b"k" * 20
    monkeypatch.delenv("GNC_TEST_KEY")
    with pytest.raises(ValueError, match="GNC_TEST_KEY is not set"):
        command_key("", "GNC_TEST_KEY")
    with pytest.raises(ValueError, match="at least 16 bytes"):
        command_key("short", "")


def test_sender_allow_list_applies_to_both_ports():
    cmd = UdpCommandSource("127.0.0.1:0", allow=["10.0.0.0/8"])
    pose = UdpPoseSource("127.0.0.1:0", allow=["192.168.0.10"])
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        tx.sendto(b'{"arm": true}', cmd.address)
        tx.sendto(encode_pose(np.zeros(6), t_source=0.0, seq=1), pose.address)
        time.sleep(0.05)
        assert cmd.read(0.0) is None and pose.read(0.0) is None
        assert cmd.stats.dropped == {"sender": 1} and pose.stats.dropped == {"sender": 1}
        assert cmd._accept(b'{"arm": true}', ("10.1.2.3", 5), 0.0).arm
    finally:
        cmd.close()
        pose.close()
        tx.close()


def test_ports_bind_loopback_by_default():
    src = UdpCommandSource(":0")
    try:
        assert src.address[0] == "127.0.0.1"
    finally:
        src.close()


# ---- pose port -----------------------------------------------------------------------------
_valid_pose = st.builds(
    lambda eta, seq, body, flags: encode_pose(
        np.array(eta), t_source=0.5, seq=seq, body_id=body, valid=flags
    ),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=6, max_size=6),
    st.integers(0, 2**32 - 1),
    st.integers(0, 2),
    st.booleans(),
)


@FUZZ
@given(
    data=st.one_of(
        st.binary(max_size=200),
        st.binary(min_size=POSE_SIZE, max_size=POSE_SIZE),
        _valid_pose,
        st.tuples(_valid_pose, st.integers(0, 75), st.integers(0, 255), st.booleans()).map(
            lambda a: _mutated_pose(*a)
        ),
    )
)
def test_any_bytes_on_the_pose_port_are_valid_or_counted(pose_port, data):
    before = pose_port.stats.n_datagrams
    sample = pose_port._accept(data, LOCAL, 3.0)
    assert pose_port.stats.n_datagrams == before + 1
    _check_counts(pose_port.stats)
    assert "internal" not in pose_port.stats.dropped
    if sample is not None:
        assert isinstance(sample, PoseSample) and sample.t_rx == 3.0
        if sample.valid:
            assert np.all(np.isfinite(sample.eta)) and np.max(np.abs(sample.eta[:3])) <= 1000.0


def test_poses_newest_only_and_stamped_with_the_receive_time(pose_port):
    def pkt(seq: int, x: float, t_source: float = 0.0) -> bytes:
        return encode_pose(np.array([x, 0, 0, 0, 0, 0]), t_source=t_source, seq=seq)

    assert pose_port._accept(pkt(5, 1.0, t_source=-1e9), LOCAL, 7.0).t_rx == 7.0
    assert pose_port._accept(pkt(5, 2.0), LOCAL, 7.1) is None  # duplicate / replay
    assert pose_port._accept(pkt(4, 3.0), LOCAL, 7.2) is None  # out of order
    assert pose_port._accept(pkt(6, 4.0, t_source=1e9), LOCAL, 7.3).t_rx == 7.3
    assert pose_port.stats.dropped == {"replay": 2}
    # 32-bit wrap: 0 follows 2^32 - 1
    w = SequenceWindow(resync_after=3)
    assert w.accept(2**32 - 1) and w.accept(0) and not w.accept(2**32 - 2)
    # a sender restart: after resync_after older packets in a row, the next one is taken
    assert [w.accept(1) for _ in range(5)] == [True, False, False, False, True]
    assert w.n_resync == 1


def test_non_finite_or_absurd_valid_poses_are_dropped(pose_port):
    def raw(eta, valid=True, t_source=0.0, seq=1):
        body = POSE_PACKET.pack(b"GNCP", 1, 0, seq, t_source, *eta, 1 if valid else 0)
        return body + struct.pack("<I", zlib.crc32(body))

    assert pose_port._accept(raw([math.nan, 0, 0, 0, 0, 0]), LOCAL, 0.0) is None
    assert pose_port._accept(raw([0] * 6, t_source=math.inf), LOCAL, 0.0) is None
    assert pose_port._accept(raw([1e6, 0, 0, 0, 0, 0]), LOCAL, 0.0) is None
    untracked = pose_port._accept(raw([math.nan] * 6, valid=False), LOCAL, 0.0)
    assert untracked is not None and not untracked.valid  # the tracker lost the body: passed on
    assert pose_port.stats.dropped == {"non_finite": 2, "range": 1}


def test_command_envelope_is_configurable():
    env = ReferenceEnvelope(x_range=(0.0, 2.0), y_range=(0.0, 1.0))
    src = UdpCommandSource("127.0.0.1:0", envelope=env)
    try:
        assert src._accept(b'{"eta_ref": [1.0, 0.5, 0.0]}', LOCAL, 0.0) is not None
        assert src._accept(b'{"eta_ref": [-1.0, 0.5, 0.0]}', LOCAL, 0.0) is None
        assert src.stats.dropped == {"range": 1}
    finally:
        src.close()


@FUZZ
@given(
    data=st.one_of(
        st.binary(max_size=200),
        st.tuples(st.lists(st.floats(width=32), max_size=16), st.integers(0, 90),
                  st.integers(0, 255), st.booleans()).map(
            lambda a: _mutated_pose(encode_actuators(0.5, np.array(a[0], dtype=float), seq=3,
                                                     armed=True), a[1], a[2], a[3])
        ),
    )
)  # fmt: skip
def test_any_bytes_as_an_actuator_packet_decode_or_give_none(data):
    """The virtual vessel's port: `decode_actuators` never raises."""
    pkt = decode_actuators(data)
    assert pkt is None or pkt.pulses_us.size == (len(data) - 28) // 4
