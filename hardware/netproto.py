"""UDP wire formats of the loop: motion-capture pose, actuator pulses, operator commands.

All binary packets are little-endian, fixed-size, with a 4-byte magic, a version and a
trailing CRC-32 (``zlib.crc32``) of every preceding byte; a packet with a wrong magic,
version, size or CRC is dropped and counted.

Pose packet ``GNCP`` (motion capture -> loop), 76 bytes::

    offset  type        field
    0       char[4]     magic b"GNCP"
    4       uint16      version (1)
    6       uint16      body_id
    8       uint32      seq (sender's counter)
    12      float64     t_source [s] (sender's clock)
    20      float64[6]  x, y, z [m] NED; phi, theta, psi [rad]
    68      uint8       flags: bit 0 valid (body tracked)
    69      pad[3]
    72      uint32      crc32 of bytes 0..71

Actuator packet ``GNCA`` (loop -> vessel / virtual vessel), ``24 + 4 n + 4`` bytes::

    0       char[4]     magic b"GNCA"
    4       uint16      version (1)
    6       uint16      n channels
    8       uint32      seq
    12      float64     t [s] (loop clock, the tick's time)
    20      uint8       flags: bit 0 armed
    21      pad[3]
    24      float32[n]  pulse width per PWM channel [us] (NaN: output off)
    24+4n   uint32      crc32

Command packet (operator -> loop): one UTF-8 JSON object per datagram, e.g.
``{"mode": "dp", "eta_ref": [1.0, 2.0, 0.5], "arm": true, "seq": 7}``; keys ``mode``
(str), ``eta_ref`` [x m, y m, psi rad], ``nu_ref`` [u m/s, v m/s, r rad/s], ``arm``,
``disarm`` (bool), ``seq`` (int); missing keys keep their previous value (``arm`` /
``disarm`` are one-shot). Try it with ``echo '{"arm": true}' | nc -u -w0 127.0.0.1 25002``.
"""

from __future__ import annotations

import json
import logging
import select
import socket
import struct
import zlib
from dataclasses import replace

import numpy as np

from gnc.errors import ArgumentError, DimensionError
from hardware.interfaces import Command, PoseSample

__all__ = [
    "ACTUATOR_MAGIC",
    "POSE_MAGIC",
    "POSE_PACKET",
    "ActuatorPacket",
    "UdpCommandSource",
    "UdpPoseSender",
    "UdpPoseSource",
    "decode_actuators",
    "decode_pose",
    "encode_actuators",
    "encode_command",
    "encode_pose",
    "parse_address",
    "udp_socket",
]

log = logging.getLogger(__name__)

VERSION = 1
POSE_MAGIC = b"GNCP"
ACTUATOR_MAGIC = b"GNCA"
POSE_PACKET = struct.Struct("<4sHHId6dB3x")
_CRC = struct.Struct("<I")
_ACT_HEAD = struct.Struct("<4sHHIdB3x")
POSE_SIZE = POSE_PACKET.size + _CRC.size


def parse_address(text: str) -> tuple[str, int]:
    """``"host:port"`` -> ``(host, port)``."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ArgumentError(f"address must be 'host:port', got {text!r}")
    return host or "0.0.0.0", int(port)


def udp_socket(bind: str | None = None) -> socket.socket:
    """A non-blocking UDP socket, bound to ``"host:port"`` if given."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    if bind is not None:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(parse_address(bind))
    sock.setblocking(False)
    return sock


def _with_crc(body: bytes) -> bytes:
    return body + _CRC.pack(zlib.crc32(body))


def _crc_ok(data: bytes) -> bool:
    return len(data) >= 4 and _CRC.unpack_from(data, len(data) - 4)[0] == zlib.crc32(data[:-4])


def encode_pose(
    eta: np.ndarray, *, t_source: float, seq: int, body_id: int = 0, valid: bool = True
) -> bytes:
    """A pose packet of ``eta = [x, y, z, phi, theta, psi]`` (NED [m], [rad])."""
    eta = np.asarray(eta, dtype=float)
    if eta.shape != (6,):
        raise DimensionError(f"eta must be (6,), got {eta.shape}")
    body = POSE_PACKET.pack(
        POSE_MAGIC, VERSION, body_id, seq & 0xFFFFFFFF, t_source, *eta, 1 if valid else 0
    )
    return _with_crc(body)


def decode_pose(data: bytes, *, t_rx: float) -> tuple[int, PoseSample] | None:
    """``(body_id, sample)`` of a pose packet, or ``None`` if it is malformed."""
    if len(data) != POSE_SIZE or not _crc_ok(data):
        return None
    magic, version, body_id, seq, t_src, *eta, flags = POSE_PACKET.unpack_from(data)
    if magic != POSE_MAGIC or version != VERSION:
        return None
    sample = PoseSample(
        t_rx=t_rx, t_source=t_src, eta=np.array(eta), valid=bool(flags & 1), seq=seq
    )
    return body_id, sample


class ActuatorPacket:
    """A decoded actuator packet: ``t`` [s], ``seq``, ``armed``, ``pulses_us`` (n,) [us]."""

    __slots__ = ("armed", "pulses_us", "seq", "t")

    def __init__(self, t: float, seq: int, armed: bool, pulses_us: np.ndarray) -> None:
        self.t, self.seq, self.armed, self.pulses_us = t, seq, armed, pulses_us


def encode_actuators(t: float, pulses_us: np.ndarray, *, seq: int, armed: bool) -> bytes:
    """An actuator packet carrying one pulse width [us] per PWM channel."""
    p = np.asarray(pulses_us, dtype="<f4")
    head = _ACT_HEAD.pack(ACTUATOR_MAGIC, VERSION, p.size, seq & 0xFFFFFFFF, t, 1 if armed else 0)
    return _with_crc(head + p.tobytes())


def decode_actuators(data: bytes) -> ActuatorPacket | None:
    """The `ActuatorPacket` in ``data``, or ``None`` if it is malformed."""
    if len(data) < _ACT_HEAD.size + 4 or not _crc_ok(data):
        return None
    magic, version, n, seq, t, flags = _ACT_HEAD.unpack_from(data)
    if magic != ACTUATOR_MAGIC or version != VERSION or len(data) != _ACT_HEAD.size + 4 * n + 4:
        return None
    pulses = np.frombuffer(data, dtype="<f4", count=n, offset=_ACT_HEAD.size).astype(float)
    return ActuatorPacket(t, seq, bool(flags & 1), pulses)


def encode_command(**fields: object) -> bytes:
    """A command datagram (JSON); keys as in the module docstring."""
    allowed = {"mode", "eta_ref", "nu_ref", "arm", "disarm", "seq"}
    unknown = set(fields) - allowed
    if unknown:
        raise ArgumentError(f"unknown command keys {sorted(unknown)}; allowed {sorted(allowed)}")
    doc = {
        k: (np.asarray(v, float).tolist() if k in ("eta_ref", "nu_ref") else v)
        for k, v in fields.items()
    }
    return json.dumps(doc).encode()


class UdpPoseSource:
    """`PoseSource` receiving ``GNCP`` packets on a UDP port.

    Parameters
    ----------
    bind : str
        ``"host:port"`` to listen on.
    body_id : int, optional
        Only packets of this body are used.
    """

    def __init__(self, bind: str, *, body_id: int = 0) -> None:
        self.sock = udp_socket(bind)
        self.body_id = int(body_id)
        self.n_received = 0
        self.n_dropped = 0

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def read(self, now: float, timeout: float = 0.0) -> PoseSample | None:
        """Drain the socket; the newest valid sample, or ``None``. Waits up to ``timeout``
        seconds (real time) for a packet if none is queued."""
        if timeout > 0.0:
            select.select([self.sock], [], [], timeout)
        newest: PoseSample | None = None
        while True:
            try:
                data = self.sock.recv(2048)
            except BlockingIOError:
                break
            out = decode_pose(data, t_rx=now)
            if out is None or out[0] != self.body_id:
                self.n_dropped += 1
                continue
            self.n_received += 1
            newest = out[1]
        return newest

    def close(self) -> None:
        self.sock.close()


class UdpPoseSender:
    """Sends ``GNCP`` pose packets to ``target`` (``"host:port"``)."""

    def __init__(self, target: str, *, body_id: int = 0) -> None:
        self.target = parse_address(target)
        self.body_id = int(body_id)
        self.sock = udp_socket()
        self.seq = 0

    def send(self, eta: np.ndarray, *, t_source: float, valid: bool = True) -> None:
        self.seq += 1
        pkt = encode_pose(eta, t_source=t_source, seq=self.seq, body_id=self.body_id, valid=valid)
        try:
            self.sock.sendto(pkt, self.target)
        except OSError as exc:  # e.g. ECONNREFUSED on loopback: nobody listening yet
            log.debug("pose send failed: %s", exc)

    def close(self) -> None:
        self.sock.close()


class UdpCommandSource:
    """`CommandSource` receiving JSON command datagrams (module docstring).

    Malformed datagrams are dropped, counted in ``n_dropped`` and logged.
    """

    def __init__(self, bind: str, *, initial: Command | None = None) -> None:
        self.sock = udp_socket(bind)
        self.state = initial or Command()
        self.n_dropped = 0

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def _merge(self, doc: dict, now: float) -> Command:
        kw: dict[str, object] = {"arm": False, "disarm": False, "t_rx": now}
        for key, value in doc.items():
            if key == "mode":
                if not isinstance(value, str):
                    raise ArgumentError(f"mode must be a string, got {value!r}")
                kw["mode"] = value
            elif key in ("eta_ref", "nu_ref"):
                arr = np.asarray(value, dtype=float)
                if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                    raise ArgumentError(f"{key} must be 3 finite numbers, got {value!r}")
                kw[key] = arr
            elif key in ("arm", "disarm"):
                kw[key] = bool(value)
            elif key == "seq":
                kw["seq"] = int(value)
            else:
                raise ArgumentError(f"unknown command key {key!r}")
        return replace(self.state, **kw)

    def read(self, now: float) -> Command | None:
        got: Command | None = None
        arm = disarm = False
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                break
            try:
                doc = json.loads(data.decode())
                if not isinstance(doc, dict):
                    raise ArgumentError("a command must be a JSON object")
                cmd = self._merge(doc, now)
            except (ValueError, TypeError, UnicodeDecodeError) as exc:
                self.n_dropped += 1
                log.warning("dropped command datagram: %s", exc)
                continue
            arm |= cmd.arm
            disarm |= cmd.disarm
            self.state = replace(cmd, arm=False, disarm=False)
            got = cmd
        if got is None:
            return None
        return replace(got, arm=arm, disarm=disarm)

    def close(self) -> None:
        self.sock.close()
