"""Qualisys Track Manager real-time (QTM RT) protocol client for 6 DOF bodies.

Implemented subset (QTM RT protocol, little-endian port, default base port + 1 = 22223):

Every packet starts with an 8-byte header ``uint32 size`` (bytes, header included),
``uint32 type``: 0 error (NUL-terminated string), 1 command (string), 2 XML (string),
3 data, 4 no more data, 6 event (1 byte).

Data packet payload: ``int64 timestamp`` [us], ``uint32 frame number``,
``uint32 component count``, then per component ``uint32 component size`` (bytes, its own
8-byte header included), ``uint32 component type`` and the component data. Component type
6 (``6DEuler``) data: ``uint32 body count``, ``uint16 2D drop rate``,
``uint16 2D out-of-sync rate``, then per body 6 ``float32``: x, y, z [mm] and the three
Euler angles [deg] of QTM's Euler definition (default: rotations about X, Y, Z). Type 12
(``6DEulerRes``) adds one ``float32`` residual per body. An untracked body has NaN values.

Session: the server greets with command ``"QTM RT Interface connected"``; the client sends
``"Version 1.22"``, ``"GetParameters 6D"`` (the XML lists body names in order,
``<The_6D><Body><Name>...``) and ``"StreamFrames AllFrames 6DEuler"``.

QTM's global frame is usually z up; with ``z_up=True`` (default) the pose is mapped to NED as
``(x, -y, -z)`` [m] and angles ``(phi, -theta, -psi)``, which is the right map when QTM's x
axis is the basin's north axis. Otherwise the values pass through (mm -> m, deg -> rad).
"""

from __future__ import annotations

import logging
import select
import socket
import struct
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from gnc.errors import ArgumentError
from gnc.hardware.interfaces import PoseSample
from gnc.hardware.portguard import PortStats
from gnc.rt.angles import wrap_angle

__all__ = [
    "COMPONENT_6DEULER",
    "COMPONENT_6DEULER_RES",
    "PACKET_COMMAND",
    "PACKET_DATA",
    "Euler6D",
    "PacketReader",
    "QualisysPoseSource",
    "body_names_from_xml",
    "encode_6deuler_data",
    "encode_packet",
    "parse_data_packet",
]

log = logging.getLogger(__name__)

PACKET_ERROR, PACKET_COMMAND, PACKET_XML, PACKET_DATA, PACKET_NO_MORE_DATA = 0, 1, 2, 3, 4
PACKET_EVENT = 6
COMPONENT_6DEULER = 6
COMPONENT_6DEULER_RES = 12

_HEADER = struct.Struct("<II")
_DATA_HEAD = struct.Struct("<qII")
_COMP_HEAD = struct.Struct("<II")
_6D_HEAD = struct.Struct("<IHH")
_BODY = struct.Struct("<6f")
_BODY_RES = struct.Struct("<7f")


@dataclass(frozen=True)
class Euler6D:
    """The 6DEuler component of one data packet: ``bodies`` (n, 6) as sent (mm, deg)."""

    timestamp_us: int
    frame: int
    bodies: np.ndarray
    residuals: np.ndarray | None = None


def encode_packet(kind: int, payload: bytes) -> bytes:
    """A QTM RT packet: header (size, type) + payload."""
    return _HEADER.pack(_HEADER.size + len(payload), kind) + payload


def encode_6deuler_data(
    timestamp_us: int, frame: int, bodies: np.ndarray, *, residuals: np.ndarray | None = None
) -> bytes:
    """A complete data packet with one 6DEuler(Res) component (for tests and simulators).

    ``bodies`` (n, 6): x, y, z [mm], three Euler angles [deg].
    """
    bodies = np.asarray(bodies, dtype=float).reshape(-1, 6)
    kind = COMPONENT_6DEULER if residuals is None else COMPONENT_6DEULER_RES
    data = _6D_HEAD.pack(bodies.shape[0], 0, 0)
    for i, b in enumerate(bodies):
        data += _BODY.pack(*b) if residuals is None else _BODY_RES.pack(*b, residuals[i])
    comp = _COMP_HEAD.pack(_COMP_HEAD.size + len(data), kind) + data
    return encode_packet(PACKET_DATA, _DATA_HEAD.pack(timestamp_us, frame, 1) + comp)


def parse_data_packet(payload: bytes) -> Euler6D | None:
    """The 6DEuler component of a data packet payload (after the 8-byte header), or ``None``
    if the frame carries none. Raises `ArgumentError` on a truncated packet."""
    if len(payload) < _DATA_HEAD.size:
        raise ArgumentError(f"QTM data packet too short ({len(payload)} bytes)")
    ts, frame, n_comp = _DATA_HEAD.unpack_from(payload)
    off = _DATA_HEAD.size
    for _ in range(n_comp):
        if off + _COMP_HEAD.size > len(payload):
            raise ArgumentError("QTM data packet truncated in a component header")
        size, kind = _COMP_HEAD.unpack_from(payload, off)
        if size < _COMP_HEAD.size or off + size > len(payload):
            raise ArgumentError(f"QTM component of size {size} overruns the packet")
        if kind in (COMPONENT_6DEULER, COMPONENT_6DEULER_RES):
            body = _BODY if kind == COMPONENT_6DEULER else _BODY_RES
            n, _drop, _sync = _6D_HEAD.unpack_from(payload, off + _COMP_HEAD.size)
            start = off + _COMP_HEAD.size + _6D_HEAD.size
            if start + n * body.size > off + size:
                raise ArgumentError(f"QTM 6DEuler component too short for {n} bodies")
            vals = np.array(
                [body.unpack_from(payload, start + i * body.size) for i in range(n)], dtype=float
            ).reshape(n, body.size // 4)
            res = vals[:, 6].copy() if kind == COMPONENT_6DEULER_RES else None
            return Euler6D(ts, frame, vals[:, :6].copy(), res)
        off += size
    return None


def body_names_from_xml(text: str) -> list[str]:
    """Body names, in index order, of a ``GetParameters 6D`` XML answer."""
    try:
        root = ET.fromstring(text.rstrip("\x00"))
    except ET.ParseError as exc:
        raise ArgumentError(f"QTM 6D parameters are not valid XML: {exc}") from exc
    return [(e.text or "").strip() for e in root.iterfind(".//The_6D/Body/Name")]


class PacketReader:
    """Reassembles QTM RT packets from a byte stream: ``feed(data)`` -> list of
    ``(type, payload)``."""

    def __init__(self) -> None:
        self._buf = bytearray()

    def feed(self, data: bytes) -> list[tuple[int, bytes]]:
        self._buf += data
        out = []
        while len(self._buf) >= _HEADER.size:
            size, kind = _HEADER.unpack_from(self._buf)
            if size < _HEADER.size:
                raise ArgumentError(f"QTM packet with impossible size {size}")
            if len(self._buf) < size:
                break
            out.append((kind, bytes(self._buf[_HEADER.size : size])))
            del self._buf[:size]
        return out


def _to_ned(raw: np.ndarray, *, z_up: bool) -> np.ndarray:
    eta = np.empty(6)
    eta[:3] = raw[:3] * 1e-3
    eta[3:] = np.deg2rad(raw[3:])
    if z_up:
        eta[[1, 2, 4, 5]] *= -1.0
    eta[5] = wrap_angle(eta[5])
    return eta


class QualisysPoseSource:
    """`PoseSource` streaming one 6 DOF body from QTM over TCP.

    Parameters
    ----------
    host : str
        QTM computer.
    body : str or int
        Body name (looked up with ``GetParameters 6D``) or index.
    port : int, optional
        Little-endian RT port (default 22223).
    version : str, optional
        Protocol version requested (default ``"1.22"``).
    z_up : bool, optional
        Map QTM's z-up global frame to NED (module docstring).
    connect_timeout : float, optional
        Seconds to wait for the connection and the setup answers.
    """

    def __init__(
        self,
        host: str,
        *,
        body: str | int,
        port: int = 22223,
        version: str = "1.22",
        z_up: bool = True,
        connect_timeout: float = 5.0,
    ) -> None:
        self.sock = socket.create_connection((host, port), timeout=connect_timeout)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.reader = PacketReader()
        self.z_up = z_up
        self.n_frames = 0
        self.stats = PortStats("qualisys")  # data packets: valid or dropped by reason
        self._pending: list[tuple[int, bytes]] = []
        self._expect(PACKET_COMMAND, connect_timeout)  # greeting
        self._command(f"Version {version}")
        self._expect(PACKET_COMMAND, connect_timeout)
        if isinstance(body, int):
            self.body_index = body
        else:
            self._command("GetParameters 6D")
            names = body_names_from_xml(self._expect(PACKET_XML, connect_timeout).decode())
            if body not in names:
                raise ArgumentError(f"QTM has no 6 DOF body {body!r}; bodies are {names}")
            self.body_index = names.index(body)
        self._command("StreamFrames AllFrames 6DEuler")
        self.sock.setblocking(False)

    def _command(self, text: str) -> None:
        self.sock.sendall(encode_packet(PACKET_COMMAND, text.encode() + b"\x00"))

    def _expect(self, kind: int, timeout: float) -> bytes:
        self.sock.settimeout(timeout)
        while True:
            while self._pending:
                k, payload = self._pending.pop(0)
                if k == PACKET_ERROR:
                    text = payload.rstrip(b"\x00").decode(errors="replace")
                    raise ArgumentError(f"QTM error: {text}")
                if k == kind:
                    return payload
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("QTM closed the connection")
            self._pending += self.reader.feed(data)

    def read(self, now: float, timeout: float = 0.0) -> PoseSample | None:
        """The newest frame of the body since the last call (``valid`` False if untracked)."""
        if timeout > 0.0:
            select.select([self.sock], [], [], timeout)
        packets = []
        while True:
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                break
            if not data:
                log.warning("QTM closed the connection")
                break
            try:
                packets += self.reader.feed(data)
            except ArgumentError as exc:  # stream out of step: drop the buffer, resync
                self.stats.drop("size", str(exc))
                self.reader = PacketReader()
        newest: PoseSample | None = None
        for kind, payload in packets:
            if kind == PACKET_DATA:
                try:
                    comp = parse_data_packet(payload)
                except ArgumentError as exc:
                    self.stats.drop("size", str(exc))
                    continue
                if comp is None or self.body_index >= comp.bodies.shape[0]:
                    self.stats.drop("body", "no 6DEuler entry for the body")
                    continue
                self.stats.valid()
                raw = comp.bodies[self.body_index]
                valid = bool(np.all(np.isfinite(raw)))
                self.n_frames += 1
                newest = PoseSample(
                    t_rx=now,
                    t_source=comp.timestamp_us * 1e-6,
                    eta=_to_ned(raw, z_up=self.z_up),
                    valid=valid,
                    seq=comp.frame,
                )
            elif kind == PACKET_ERROR:
                log.warning("QTM error: %s", payload.rstrip(b"\x00").decode(errors="replace"))
        return newest

    def close(self) -> None:
        try:
            self._command("StreamFrames Stop")
        except OSError:
            pass
        self.sock.close()
