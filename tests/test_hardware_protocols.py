"""Wire formats over real loopback sockets: mocap pose, actuator pulses, commands, QTM RT."""

from __future__ import annotations

import socket
import struct
import threading
import zlib

import numpy as np
import pytest

from gnc.errors import ArgumentError
from gnc.hardware.actuators import UdpActuatorSink
from gnc.hardware.netproto import (
    UdpCommandSource,
    UdpPoseSender,
    UdpPoseSource,
    decode_actuators,
    decode_pose,
    encode_command,
    encode_pose,
    udp_socket,
)
from gnc.hardware.qualisys import (
    PacketReader,
    QualisysPoseSource,
    body_names_from_xml,
    parse_data_packet,
)


def _addr(sock_owner) -> str:
    host, port = sock_owner.address
    return f"{host}:{port}"


def test_pose_packet_layout_matches_the_spec():
    eta = np.array([1.0, -2.0, 0.1, 0.01, -0.02, 3.0])
    pkt = encode_pose(eta, t_source=12.5, seq=7, body_id=3, valid=True)
    assert len(pkt) == 76
    assert pkt[0:4] == b"GNCP"
    assert struct.unpack_from("<HHI", pkt, 4) == (1, 3, 7)
    assert struct.unpack_from("<d", pkt, 12)[0] == 12.5
    np.testing.assert_array_equal(struct.unpack_from("<6d", pkt, 20), eta)
    assert pkt[68] == 1
    assert struct.unpack_from("<I", pkt, 72)[0] == zlib.crc32(pkt[:72])
    # a packet assembled by hand from the table decodes
    body = b"GNCP" + struct.pack("<HHId6dB3x", 1, 0, 9, 1.0, *eta, 0)
    body_id, s = decode_pose(body + struct.pack("<I", zlib.crc32(body)), t_rx=2.0)
    assert body_id == 0 and s.seq == 9 and not s.valid and s.t_rx == 2.0
    np.testing.assert_array_equal(s.eta, eta)


def test_pose_udp_round_trip_and_corruption():
    src = UdpPoseSource("127.0.0.1:0", body_id=1)
    tx = UdpPoseSender(_addr(src), body_id=1)
    other = UdpPoseSender(_addr(src), body_id=2)
    try:
        assert src.read(0.0) is None
        for k in range(3):
            tx.send(np.array([k, 2.0 * k, 0, 0, 0, 0.1 * k]), t_source=0.01 * k)
        other.send(np.zeros(6), t_source=9.0)
        bad = bytearray(encode_pose(np.ones(6), t_source=1.0, seq=99, body_id=1))
        bad[30] ^= 0xFF
        tx.sock.sendto(bytes(bad), src.address)
        s = src.read(5.0, timeout=1.0)
        assert s is not None and s.t_rx == 5.0
        np.testing.assert_allclose(s.eta3, [2.0, 4.0, 0.2])  # the newest of the three
        assert src.n_received == 3 and src.n_dropped == 2
        assert src.read(6.0) is None
    finally:
        src.close()
        tx.close()
        other.close()


def test_actuator_udp_round_trip():
    rx = udp_socket("127.0.0.1:0")
    host, port = rx.getsockname()
    sink = UdpActuatorSink(f"{host}:{port}", n_channels=16)
    pulses = np.full(16, np.nan)
    pulses[:5] = [1300.0, 1575.5, 1000.0, 1675.0, 2000.0]
    try:
        sink.write(0.42, pulses, armed=True)
        import select

        select.select([rx], [], [], 1.0)
        pkt = decode_actuators(rx.recv(4096))
        assert pkt is not None and pkt.t == 0.42 and pkt.armed and pkt.seq == 1
        np.testing.assert_array_equal(pkt.pulses_us[:5], pulses[:5])
        assert np.isnan(pkt.pulses_us[5:]).all()
        assert decode_actuators(b"GNCA" + b"\x00" * 30) is None
    finally:
        rx.close()
        sink.close()


def test_command_source():
    cs = UdpCommandSource("127.0.0.1:0")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        assert cs.read(0.0) is None
        tx.sendto(encode_command(mode="dp", eta_ref=[1.0, 2.0, 0.5], seq=1), cs.address)
        tx.sendto(b"{not json", cs.address)
        tx.sendto(b'{"mode": 3}', cs.address)
        tx.sendto(encode_command(arm=True, seq=2), cs.address)
        import time

        time.sleep(0.05)
        c = cs.read(1.0)
        assert c.mode == "dp" and c.arm and c.seq == 2 and c.t_rx == 1.0
        np.testing.assert_array_equal(c.eta_ref, [1.0, 2.0, 0.5])
        assert cs.n_dropped == 2
        tx.sendto(encode_command(nu_ref=[0.1, 0, 0]), cs.address)
        time.sleep(0.05)
        c2 = cs.read(2.0)
        assert not c2.arm and c2.mode == "dp"  # arm is one-shot; other fields persist
        np.testing.assert_array_equal(c2.eta_ref, [1.0, 2.0, 0.5])
        with pytest.raises(ArgumentError, match="unknown command keys"):
            encode_command(speed=1)
    finally:
        cs.close()
        tx.close()


# ---- Qualisys RT: packets assembled by hand from the protocol description ----------------
def _qtm_packet(kind: int, payload: bytes) -> bytes:
    return struct.pack("<II", 8 + len(payload), kind) + payload


def _qtm_6deuler(
    ts_us: int, frame: int, bodies: list[list[float]], *, extra_3d: bool = False
) -> bytes:
    comps = []
    if extra_3d:  # a 3D component before the 6DEuler one: must be skipped by size
        data3d = struct.pack("<IHH", 1, 0, 0) + struct.pack("<3f", 1, 2, 3)
        comps.append(struct.pack("<II", 8 + len(data3d), 1) + data3d)
    d = struct.pack("<IHH", len(bodies), 0, 0) + b"".join(struct.pack("<6f", *b) for b in bodies)
    comps.append(struct.pack("<II", 8 + len(d), 6) + d)
    return _qtm_packet(3, struct.pack("<qII", ts_us, frame, len(comps)) + b"".join(comps))


def test_qtm_data_packet_parsing():
    bodies = [[1000.0, -2000.0, 50.0, 1.0, 2.0, 30.0], [np.nan] * 6]
    pkt = _qtm_6deuler(123456789, 42, bodies, extra_3d=True)
    kinds = PacketReader().feed(pkt[:10]) + PacketReader().feed(b"")
    assert kinds == []
    reader = PacketReader()
    out = reader.feed(pkt[:13]) + reader.feed(pkt[13:] + pkt)
    assert [k for k, _ in out] == [3, 3]
    comp = parse_data_packet(out[0][1])
    assert comp.timestamp_us == 123456789 and comp.frame == 42
    np.testing.assert_allclose(comp.bodies[0], bodies[0], rtol=1e-6)
    assert np.isnan(comp.bodies[1]).all()
    with pytest.raises(ArgumentError, match="overruns"):
        parse_data_packet(out[0][1][:-8])
    xml = (
        "<QTM_Parameters_Ver_1.22><The_6D><Bodies>2</Bodies><Body><Name>cam</Name></Body>"
        "<Body><Name>voyager</Name></Body></The_6D></QTM_Parameters_Ver_1.22>\x00"
    )
    assert body_names_from_xml(xml) == ["cam", "voyager"]


def _fake_qtm(server: socket.socket, frames: list[bytes], log: list[str]) -> None:
    conn, _ = server.accept()
    with conn:
        conn.sendall(_qtm_packet(1, b"QTM RT Interface connected\x00"))
        buf = b""
        while True:
            data = conn.recv(4096)
            if not data:
                return
            buf += data
            while len(buf) >= 8:
                size, _ = struct.unpack_from("<II", buf)
                if len(buf) < size:
                    break
                text = buf[8:size].rstrip(b"\x00").decode()
                buf = buf[size:]
                log.append(text)
                if text.startswith("Version"):
                    conn.sendall(_qtm_packet(1, b"Version set to 1.22\x00"))
                elif text == "GetParameters 6D":
                    xml = (
                        "<QTM_Parameters_Ver_1.22><The_6D><Body><Name>cam</Name></Body>"
                        "<Body><Name>voyager</Name></Body></The_6D></QTM_Parameters_Ver_1.22>"
                    )
                    conn.sendall(_qtm_packet(2, xml.encode() + b"\x00"))
                elif text.startswith("StreamFrames AllFrames"):
                    conn.sendall(b"".join(frames))
                elif text == "StreamFrames Stop":
                    return


def test_qualisys_client_against_a_fake_server():
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    frames = [
        _qtm_6deuler(
            1_000_000 + 10_000 * k, k, [[0.0] * 6, [1500.0 + k, 500.0, -20.0, 0.0, 0.0, 45.0]]
        )
        for k in range(5)
    ]
    log: list[str] = []
    th = threading.Thread(target=_fake_qtm, args=(server, frames, log), daemon=True)
    th.start()
    src = QualisysPoseSource("127.0.0.1", body="voyager", port=server.getsockname()[1])
    try:
        s = None
        for _ in range(50):
            s = src.read(3.0, timeout=0.1) or s
            if s is not None and s.seq == 4:
                break
        assert s is not None and s.seq == 4 and s.valid
        assert s.t_source == pytest.approx(1.04)
        # z-up QTM -> NED: (x, -y, -z) m, yaw negated
        np.testing.assert_allclose(s.eta, [1.504, -0.5, 0.02, 0.0, 0.0, -np.pi / 4], atol=1e-6)
        assert src.body_index == 1
    finally:
        src.close()
        th.join(timeout=5)
        server.close()
    assert log[:3] == ["Version 1.22", "GetParameters 6D", "StreamFrames AllFrames 6DEuler"]
