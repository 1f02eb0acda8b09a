"""The I2C bus protocol (the subset of ``smbus2.SMBus`` the drivers use) and a fake bus.

`FakeI2CBus` emulates byte-addressed register files per device address and records every
write, so driver tests check the exact register traffic.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

from gnc.errors import ArgumentError

__all__ = ["FakeI2CBus", "I2CBus", "open_bus"]


@runtime_checkable
class I2CBus(Protocol):
    """Register access on an I2C bus (``smbus2.SMBus`` satisfies it)."""

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None: ...

    def read_byte_data(self, i2c_addr: int, register: int) -> int: ...

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: Sequence[int]) -> None: ...

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]: ...


def open_bus(bus: int) -> I2CBus:
    """Open ``/dev/i2c-<bus>`` with smbus2 (imported here, so the rest needs no smbus2)."""
    try:
        from smbus2 import SMBus
    except ImportError as exc:  # pragma: no cover - smbus2 is a hardware extra
        raise ArgumentError("smbus2 is needed for I2C hardware (pip install smbus2)") from exc
    return SMBus(bus)


class FakeI2CBus:
    """An in-memory I2C bus: a 256-byte register file per address, auto-incrementing block
    access, and a log of writes ``(addr, register, value)`` (one entry per byte).

    Parameters
    ----------
    devices : sequence of int
        Addresses that acknowledge; access to any other raises ``OSError`` (errno 121 on a
        real bus).
    on_write : callable, optional
        ``on_write(bus, addr, register, value)`` hook after each byte write (a device model,
        e.g. a register that clears itself).
    """

    def __init__(
        self,
        devices: Sequence[int],
        *,
        on_write: Callable[[FakeI2CBus, int, int, int], None] | None = None,
    ) -> None:
        self.regs: dict[int, bytearray] = {int(a): bytearray(256) for a in devices}
        self.writes: list[tuple[int, int, int]] = []
        self.on_write = on_write

    def _dev(self, addr: int) -> bytearray:
        try:
            return self.regs[addr]
        except KeyError:
            raise OSError(121, f"no device at I2C address {addr:#04x}") from None

    def write_byte_data(self, i2c_addr: int, register: int, value: int) -> None:
        if not 0 <= value <= 0xFF:
            raise ArgumentError(f"I2C byte must be 0..255, got {value}")
        self._dev(i2c_addr)[register] = value
        self.writes.append((i2c_addr, register, value))
        if self.on_write is not None:
            self.on_write(self, i2c_addr, register, value)

    def read_byte_data(self, i2c_addr: int, register: int) -> int:
        return self._dev(i2c_addr)[register]

    def write_i2c_block_data(self, i2c_addr: int, register: int, data: Sequence[int]) -> None:
        if len(data) > 32:
            raise ArgumentError(f"SMBus block writes carry at most 32 bytes, got {len(data)}")
        for k, v in enumerate(data):
            self.write_byte_data(i2c_addr, register + k, int(v))

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int) -> list[int]:
        dev = self._dev(i2c_addr)
        return list(dev[register : register + length])

    def writes_to(self, addr: int, register: int) -> list[int]:
        """Values written to one register, in order."""
        return [v for a, r, v in self.writes if a == addr and r == register]
