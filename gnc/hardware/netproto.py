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

Command packet (operator -> loop): one UTF-8 JSON object per datagram (at most
``max_bytes``, 4096 by default), e.g.
``{"mode": "dp", "eta_ref": [1.0, 2.0, 0.5], "arm": true, "seq": 7}``; keys ``mode``
(str, one of the loop's modes), ``eta_ref`` [x m, y m, psi rad], ``nu_ref`` [u m/s, v m/s,
r rad/s] (3 JSON numbers each, inside the `gnc.rt.reference_guard.ReferenceEnvelope`), ``arm``,
``disarm`` (JSON booleans only: ``"false"`` is rejected), ``seq`` (integer, 0 <= seq < 2^63,
larger than every accepted one); missing keys keep their previous value (``arm`` /
``disarm`` are one-shot). With a shared key every datagram carries an HMAC-SHA256 trailer and
a ``seq`` (`hardware.portguard`). Try it with
``echo '{"arm": true}' | nc -u -w0 127.0.0.1 25002`` (no key configured).

Receivers (`UdpPoseSource`, `UdpCommandSource`) never raise on what arrives: every datagram is
a valid message or dropped and counted by reason in ``stats`` (`hardware.portguard.PortStats`);
an optional allow-list of sender addresses applies to both; a read drains at most
``max_per_read`` datagrams, so a flood cannot hold a tick. Poses: only a sequence number newer
than the newest accepted one is used (duplicates, replays and out-of-order packets dropped),
and the sample is stamped with the receive time ``t_rx`` (freshness is judged by it, never by
the sender's clock). Addresses without a host (``":25000"``) bind the loopback interface.
"""

from __future__ import annotations

import json
import logging
import math
import select
import socket
import struct
import time
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import replace

import numpy as np

from gnc.errors import ArgumentError, DimensionError
from gnc.hardware.interfaces import Command, PoseSample
from gnc.hardware.portguard import (
    DatagramError,
    PortStats,
    SenderFilter,
    SequenceWindow,
    sign_command,
    split_signed,
)
from gnc.rt.reference_guard import ReferenceEnvelope

__all__ = [
    "ACTUATOR_MAGIC",
    "POSE_MAGIC",
    "POSE_PACKET",
    "ActuatorPacket",
    "UdpCommandSender",
    "UdpCommandSource",
    "UdpPoseSender",
    "UdpPoseSource",
    "decode_actuators",
    "decode_pose",
    "decode_pose_checked",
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
    """``"host:port"`` -> ``(host, port)``; no host means the loopback ``127.0.0.1``."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ArgumentError(f"address must be 'host:port', got {text!r}")
    return host or "127.0.0.1", int(port)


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


def decode_pose_checked(data: bytes, *, t_rx: float) -> tuple[int, PoseSample]:
    """``(body_id, sample)`` of a pose packet.

    Raises
    ------
    DatagramError
        With the reason (``empty``, ``size``, ``crc``, ``magic``, ``version``,
        ``non_finite``: NaN/inf time stamp, or NaN/inf pose flagged valid).
    """
    if not data:
        raise DatagramError("empty", "empty datagram")
    if len(data) != POSE_SIZE:
        raise DatagramError("size", f"{len(data)} bytes, a pose packet has {POSE_SIZE}")
    if not _crc_ok(data):
        raise DatagramError("crc", "CRC-32 mismatch")
    magic, version, body_id, seq, t_src, *eta, flags = POSE_PACKET.unpack_from(data)
    if magic != POSE_MAGIC:
        raise DatagramError("magic", f"magic {magic!r}")
    if version != VERSION:
        raise DatagramError("version", f"version {version}")
    valid = bool(flags & 1)
    if not math.isfinite(t_src) or (valid and not all(math.isfinite(v) for v in eta)):
        raise DatagramError("non_finite", "NaN/inf in a valid pose or its time stamp")
    sample = PoseSample(t_rx=t_rx, t_source=t_src, eta=np.array(eta), valid=valid, seq=seq)
    return body_id, sample


def decode_pose(data: bytes, *, t_rx: float) -> tuple[int, PoseSample] | None:
    """``(body_id, sample)`` of a pose packet, or ``None`` if it is malformed
    (`decode_pose_checked` says why)."""
    try:
        return decode_pose_checked(data, t_rx=t_rx)
    except DatagramError:
        return None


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
    try:
        return json.dumps(doc, allow_nan=False).encode()
    except ValueError as exc:
        raise ArgumentError(f"command values must be finite: {exc}") from None


def _recv_all(
    sock: socket.socket, stats: PortStats, bufsize: int, max_n: int
) -> list[tuple[bytes, tuple]]:
    """Up to ``max_n`` queued datagrams with their sender address (never raises)."""
    got = []
    for _ in range(max_n):
        try:
            got.append(sock.recvfrom(bufsize))
        except BlockingIOError:
            break
        except OSError as exc:  # e.g. an ICMP error reported on the socket
            stats.n_socket_errors += 1
            log.warning("%s port: recvfrom failed: %s", stats.port, exc)
            break
    return got


class UdpPoseSource:
    """`PoseSource` receiving ``GNCP`` packets on a UDP port (module docstring).

    Parameters
    ----------
    bind : str
        ``"host:port"`` to listen on (e.g. ``"127.0.0.1:25000"``).
    body_id : int, optional
        Only packets of this body are used (others: dropped, reason ``body``).
    allow : iterable of str, optional
        Sender addresses or networks accepted (empty: any sender).
    max_abs_m : float, optional
        A valid pose with ``|x|``, ``|y|`` or ``|z|`` beyond this [m] is dropped (``range``).
    resync_after : int, optional
        Consecutive "older" sequence numbers after which the sender is taken to have
        restarted (`hardware.portguard.SequenceWindow`).
    max_per_read : int, optional
        Datagrams drained per `read` at most (the rest waits for the next tick).

    Attributes
    ----------
    stats : hardware.portguard.PortStats
        Datagrams read, valid, dropped by reason.
    """

    def __init__(
        self,
        bind: str,
        *,
        body_id: int = 0,
        allow: Iterable[str] = (),
        max_abs_m: float = 1000.0,
        resync_after: int = 50,
        max_per_read: int = 64,
    ) -> None:
        self.body_id = int(body_id)
        self.senders = SenderFilter(allow)
        self.max_abs_m = float(max_abs_m)
        self.window = SequenceWindow(resync_after=resync_after)
        self.max_per_read = int(max_per_read)
        self.stats = PortStats("pose")
        self.sock = udp_socket(bind)

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    @property
    def n_received(self) -> int:
        """Valid pose packets received."""
        return self.stats.n_valid

    @property
    def n_dropped(self) -> int:
        """Datagrams dropped (all reasons)."""
        return self.stats.n_dropped

    def _accept(self, data: bytes, sender: tuple, now: float) -> PoseSample | None:
        try:
            if not self.senders.allows(sender[0]):
                raise DatagramError("sender", f"from {sender[0]}")
            body_id, sample = decode_pose_checked(data, t_rx=now)
            if body_id != self.body_id:
                raise DatagramError("body", f"body {body_id}, not {self.body_id}")
            if sample.valid and float(np.max(np.abs(sample.eta[:3]))) > self.max_abs_m:
                raise DatagramError("range", f"position beyond {self.max_abs_m} m")
            if not self.window.accept(sample.seq):
                raise DatagramError("replay", f"seq {sample.seq} not newer")
        except DatagramError as exc:
            self.stats.drop(exc.reason, str(exc))
            return None
        except Exception:  # untrusted input: a decoder bug must not stop the loop
            log.exception("pose port: decoder failed")
            self.stats.drop("internal")
            return None
        self.stats.valid()
        return sample

    def read(self, now: float, timeout: float = 0.0) -> PoseSample | None:
        """Drain the socket; the newest valid sample, or ``None``. Waits up to ``timeout``
        seconds (real time) for a packet if none is queued."""
        if timeout > 0.0:
            select.select([self.sock], [], [], timeout)
        newest: PoseSample | None = None
        for data, sender in _recv_all(self.sock, self.stats, 2048, self.max_per_read):
            sample = self._accept(data, sender, now)
            if sample is not None:
                newest = sample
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


#: Command keys and the JSON types they take.
COMMAND_KEYS = ("mode", "eta_ref", "nu_ref", "arm", "disarm", "seq")
_MAX_BRACKETS = 8  # a valid command has 3 ('{' and two '['): bounds the nesting depth
_SEQ_MAX = 1 << 63


def _reject_constant(name: str) -> float:
    raise DatagramError("number", f"{name} is not a number")


def _finite_float(text: str) -> float:
    v = float(text)
    if not math.isfinite(v):
        raise DatagramError("number", f"{text[:20]} overflows a double")
    return v


def _small_int(text: str) -> int:
    if len(text) > 20:
        raise DatagramError("number", f"integer of {len(text)} digits")
    return int(text)


def _unique_pairs(pairs: list[tuple[str, object]]) -> dict[str, object]:
    doc = dict(pairs)
    if len(doc) != len(pairs):
        raise DatagramError("json", "duplicate key")
    return doc


def parse_command_json(data: bytes, *, max_bytes: int = 4096) -> dict[str, object]:
    """The JSON object of a command datagram (authenticated payload), checked for size,
    UTF-8, nesting, number range and duplicate keys.

    Raises
    ------
    DatagramError
        With the reason (``empty``, ``size``, ``depth``, ``utf8``, ``json``, ``number``,
        ``type``).
    """
    if not data.strip():
        raise DatagramError("empty", "empty datagram")
    if len(data) > max_bytes:
        raise DatagramError("size", f"{len(data)} bytes > {max_bytes}")
    if data.count(b"[") + data.count(b"{") > _MAX_BRACKETS:
        raise DatagramError("depth", "too many nested values")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DatagramError("utf8", str(exc)) from None
    try:
        doc = json.loads(
            text,
            parse_constant=_reject_constant,
            parse_float=_finite_float,
            parse_int=_small_int,
            object_pairs_hook=_unique_pairs,
        )
    except DatagramError:
        raise
    except RecursionError:
        raise DatagramError("depth", "nesting too deep") from None
    except ValueError as exc:
        raise DatagramError("json", str(exc)[:80]) from None
    if not isinstance(doc, dict):
        raise DatagramError("type", f"a command is a JSON object, got {type(doc).__name__}")
    return doc


def _vector(key: str, value: object) -> np.ndarray:
    if not (
        isinstance(value, list) and len(value) == 3 and all(type(v) in (int, float) for v in value)
    ):
        raise DatagramError("type", f"{key} must be 3 JSON numbers")
    return np.array(value, dtype=float)


class UdpCommandSource:
    """`CommandSource` receiving JSON command datagrams (module docstring).

    Parameters
    ----------
    bind : str
        ``"host:port"`` to listen on (e.g. ``"127.0.0.1:25002"``).
    initial : Command, optional
        State before the first command.
    allow : iterable of str, optional
        Sender addresses or networks accepted (empty: any sender).
    key : bytes, optional
        Shared HMAC-SHA256 key (`hardware.portguard.command_key`); every datagram must then
        be signed and carry a ``seq``.
    envelope : gnc.rt.reference_guard.ReferenceEnvelope, optional
        Admissible ``eta_ref`` (as ``eta_r``) and ``nu_ref`` (as ``nu_d``); default the basin.
    modes : sequence of str, optional
        Admissible ``mode`` values.
    max_bytes : int, optional
        Largest accepted datagram [bytes].
    max_per_read : int, optional
        Datagrams drained per `read` at most.

    Attributes
    ----------
    stats : hardware.portguard.PortStats
        Datagrams read, valid, dropped by reason (a dropped datagram changes nothing).
    """

    def __init__(
        self,
        bind: str,
        *,
        initial: Command | None = None,
        allow: Iterable[str] = (),
        key: bytes | None = None,
        envelope: ReferenceEnvelope | None = None,
        modes: Sequence[str] = ("safe", "idle", "dp", "velocity", "manual"),
        max_bytes: int = 4096,
        max_per_read: int = 64,
    ) -> None:
        self.state = initial or Command()
        self.senders = SenderFilter(allow)
        self.key = key
        self.envelope = envelope or ReferenceEnvelope()
        self.modes = tuple(str(m) for m in modes)
        self.max_bytes = int(max_bytes)
        self.max_per_read = int(max_per_read)
        self.last_seq: int | None = None
        self.stats = PortStats("command")
        self.sock = udp_socket(bind)

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    @property
    def n_dropped(self) -> int:
        """Datagrams dropped (all reasons)."""
        return self.stats.n_dropped

    def _fields(self, doc: dict[str, object]) -> dict[str, object]:
        kw: dict[str, object] = {}
        for key, value in doc.items():
            if key == "mode":
                if not isinstance(value, str):
                    raise DatagramError("type", "mode must be a string")
                if value not in self.modes:
                    raise DatagramError("value", f"mode {value[:20]!r} not in {self.modes}")
                kw["mode"] = value
            elif key in ("eta_ref", "nu_ref"):
                arr = _vector(key, value)
                reason = self.envelope.violation("eta_r" if key == "eta_ref" else "nu_d", arr)
                if reason is not None:
                    raise DatagramError("range", f"{key} outside the envelope")
                kw[key] = arr
            elif key in ("arm", "disarm"):
                if type(value) is not bool:
                    raise DatagramError("type", f"{key} must be true or false (JSON)")
                kw[key] = value
            elif key == "seq":
                if type(value) is not int:
                    raise DatagramError("type", "seq must be a JSON integer")
                if not 0 <= value < _SEQ_MAX:
                    raise DatagramError("range", "seq must be in [0, 2^63)")
                kw["seq"] = value
            else:
                raise DatagramError("key", f"unknown key {key[:20]!r}")
        seq = kw.get("seq")
        if seq is None and self.key is not None:
            raise DatagramError("auth", "a signed command needs a seq")
        if seq is not None and self.last_seq is not None and seq <= self.last_seq:
            raise DatagramError("replay", f"seq {seq} <= {self.last_seq}")
        return kw

    def _accept(self, data: bytes, sender: tuple, now: float) -> Command | None:
        try:
            if not self.senders.allows(sender[0]):
                raise DatagramError("sender", f"from {sender[0]}")
            if len(data) > self.max_bytes + 80:
                raise DatagramError("size", f"{len(data)} bytes > {self.max_bytes}")
            payload = split_signed(data, self.key) if self.key is not None else data
            kw = self._fields(parse_command_json(payload, max_bytes=self.max_bytes))
        except DatagramError as exc:
            self.stats.drop(exc.reason, str(exc))
            return None
        except Exception:  # untrusted input: a decoder bug must not stop the loop
            log.exception("command port: decoder failed")
            self.stats.drop("internal")
            return None
        self.stats.valid()
        if "seq" in kw:
            self.last_seq = int(kw["seq"])
        return replace(self.state, **{"arm": False, "disarm": False, "t_rx": now, **kw})

    def read(self, now: float) -> Command | None:
        """The state after every valid datagram queued since the last call (``arm`` /
        ``disarm`` true if any of them asked), or ``None`` if none was valid."""
        got: Command | None = None
        arm = disarm = False
        for data, sender in _recv_all(self.sock, self.stats, 65536, self.max_per_read):
            cmd = self._accept(data, sender, now)
            if cmd is None:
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


class UdpCommandSender:
    """Sends command datagrams to ``target`` (``"host:port"``), signed when a key is given.

    ``seq`` is the wall-clock time in microseconds (at least the previous one + 1), so a
    restarted sender stays ahead of the receiver's replay window.
    """

    def __init__(self, target: str, *, key: bytes | None = None) -> None:
        self.target = parse_address(target)
        self.key = key
        self.seq = 0
        self.sock = udp_socket()

    def datagram(self, **fields: object) -> bytes:
        """The next datagram (keys as `encode_command`, ``seq`` added)."""
        self.seq = max(self.seq + 1, time.time_ns() // 1000)
        payload = encode_command(seq=self.seq, **fields)
        return sign_command(payload, self.key) if self.key is not None else payload

    def send(self, **fields: object) -> bytes:
        """Send one command; returns the datagram."""
        data = self.datagram(**fields)
        self.sock.sendto(data, self.target)
        return data

    def close(self) -> None:
        self.sock.close()
