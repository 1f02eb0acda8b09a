"""What every receiving port of the loop shares: per-reason drop counters, the sender
allow-list, the pose sequence window and the command HMAC.

Every datagram a port receives is either a valid message or dropped and counted under one
reason (`PortStats`), so ``n_datagrams == n_valid + n_dropped`` holds at any time. Reasons:

``sender``      source address not on the allow-list
``empty``       zero bytes
``size``        wrong size (pose) or larger than the port's limit (command)
``crc``, ``magic``, ``version``, ``body``   binary pose packet checks
``non_finite``  NaN or inf where a number is required
``range``       a number outside its admissible range (set-point envelope, pose magnitude)
``replay``      sequence number not newer than the newest accepted one (duplicate, replay,
                out-of-order)
``auth``        missing or wrong HMAC (a key is configured), or no ``seq`` under a key
``utf8``, ``json``, ``depth``, ``number``, ``type``, ``key``, ``value``   command parsing
``frame``       a ROS 2 message in a frame the node cannot convert (`hardware.ros_commands`)
``internal``    the decoder itself failed (a bug; logged with its traceback)

Command authentication (optional): with a shared key, a datagram is the JSON text followed by
``"\\n#hmac-sha256:"`` and the 64 lowercase hex digits of HMAC-SHA256(key, JSON bytes); it must
carry a ``seq`` larger than every accepted one (replay protection). The key comes from the
configuration or an environment variable (`command_key`); the comparison is constant-time
(`hmac.compare_digest`).
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import logging
import os
from collections.abc import Iterable
from dataclasses import dataclass, field

from gnc.errors import ArgumentError

__all__ = [
    "DROP_REASONS",
    "MAC_MARKER",
    "DatagramError",
    "PortStats",
    "SenderFilter",
    "SequenceWindow",
    "command_key",
    "sign_command",
    "split_signed",
]

log = logging.getLogger(__name__)

DROP_REASONS = (
    "sender", "empty", "size", "crc", "magic", "version", "body", "non_finite", "range",
    "replay", "auth", "utf8", "json", "depth", "number", "type", "key", "value", "frame",
    "internal",
)  # fmt: skip
MAC_MARKER = b"\n#hmac-sha256:"
_MAC_HEX = 64


class DatagramError(ArgumentError):
    """A datagram failed one check; ``reason`` is one of `DROP_REASONS`."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass
class PortStats:
    """Counters of one receiving port.

    Attributes
    ----------
    port : str
        Name used in logs (``"pose"``, ``"command"``).
    n_datagrams : int
        Datagrams read from the socket.
    n_valid : int
        Datagrams that were valid messages.
    dropped : dict of str to int
        Dropped datagrams by reason (`DROP_REASONS`).
    n_socket_errors : int
        ``recvfrom`` failures other than "nothing queued" (no datagram was read).
    """

    port: str
    n_datagrams: int = 0
    n_valid: int = 0
    dropped: dict[str, int] = field(default_factory=dict)
    n_socket_errors: int = 0

    @property
    def n_dropped(self) -> int:
        """Dropped datagrams, all reasons."""
        return sum(self.dropped.values())

    def valid(self) -> None:
        """Count one valid datagram."""
        self.n_datagrams += 1
        self.n_valid += 1

    def drop(self, reason: str, detail: str = "") -> None:
        """Count one dropped datagram; logs the first of each reason and then every 10^k-th."""
        self.n_datagrams += 1
        n = self.dropped[reason] = self.dropped.get(reason, 0) + 1
        if n == 1 or (n % 10 == 0 and str(n).rstrip("0") == "1"):
            log.warning("%s port: dropped datagram (%s) %s [%d so far]", self.port, reason,
                        detail, n)  # fmt: skip

    def summary(self) -> dict[str, object]:
        """``{"datagrams", "valid", "dropped": {reason: n}}``."""
        return {
            "datagrams": self.n_datagrams,
            "valid": self.n_valid,
            "dropped": dict(sorted(self.dropped.items())),
        }


class SenderFilter:
    """Allow-list of sender addresses (IPv4/IPv6 addresses or networks such as
    ``"192.168.0.0/24"``); an empty list allows every sender."""

    def __init__(self, allow: Iterable[str] = ()) -> None:
        nets = []
        for a in allow:
            try:
                nets.append(ipaddress.ip_network(str(a), strict=False))
            except ValueError as exc:
                raise ArgumentError(f"allow-list entry {a!r} is not an address: {exc}") from None
        self.networks = tuple(nets)

    def __bool__(self) -> bool:
        return bool(self.networks)

    def allows(self, host: str) -> bool:
        """Whether datagrams from ``host`` are accepted."""
        if not self.networks:
            return True
        try:
            ip = ipaddress.ip_address(host)
        except ValueError:
            return False
        return any(ip in n for n in self.networks)


class SequenceWindow:
    """Newest-only acceptance of 32-bit wrapping sequence numbers (serial-number arithmetic,
    RFC 1982): ``seq`` is accepted if it is newer than the newest accepted one.

    A sender restart (its counter starts again) shows as a run of "older" numbers; after
    ``resync_after`` consecutive rejections the next packet is accepted as the new origin
    (counted in ``n_resync``).
    """

    def __init__(self, *, bits: int = 32, resync_after: int = 50) -> None:
        self.mod = 1 << bits
        self.half = 1 << (bits - 1)
        self.resync_after = int(resync_after)
        self.newest: int | None = None
        self.n_rejected_run = 0
        self.n_resync = 0

    def accept(self, seq: int) -> bool:
        """Whether ``seq`` is new; updates the window when it is."""
        if self.newest is not None:
            d = (seq - self.newest) % self.mod
            if d == 0 or d >= self.half:
                self.n_rejected_run += 1
                if self.n_rejected_run <= self.resync_after:
                    return False
                self.n_resync += 1
        self.newest = seq % self.mod
        self.n_rejected_run = 0
        return True


def command_key(key: str = "", env: str = "") -> bytes | None:
    """The shared command key: ``key`` itself, else the environment variable ``env``; None if
    neither is set (no authentication). A key shorter than 16 bytes is refused."""
    text = key or (os.environ.get(env, "") if env else "")
    if env and not key and not text:
        raise ArgumentError(f"command key variable {env} is not set (or empty)")
    if not text:
        return None
    raw = text.encode()
    if len(raw) < 16:
        raise ArgumentError(f"the command key must be at least 16 bytes, got {len(raw)}")
    return raw


def sign_command(payload: bytes, key: bytes) -> bytes:
    """``payload`` followed by its HMAC-SHA256 trailer (module docstring)."""
    mac = hmac.new(key, payload, hashlib.sha256).hexdigest().encode()
    return payload + MAC_MARKER + mac


def split_signed(data: bytes, key: bytes) -> bytes:
    """The authenticated payload of a signed datagram.

    Raises
    ------
    DatagramError
        ``auth``: no trailer, a malformed one, or a wrong MAC (constant-time comparison).
    """
    body, sep, mac = data.rstrip(b"\r\n ").rpartition(MAC_MARKER)
    if not sep or len(mac) != _MAC_HEX:
        raise DatagramError("auth", "no HMAC-SHA256 trailer")
    want = hmac.new(key, body, hashlib.sha256).hexdigest().encode()
    if not hmac.compare_digest(want, mac):
        raise DatagramError("auth", "wrong HMAC")
    return body
