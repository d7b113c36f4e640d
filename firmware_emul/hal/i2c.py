"""An I2C bus with 7-bit addresses.

A chip implements :class:`I2cChip`: ``i2c_write`` receives the bytes of a write phase (the
first is normally the register pointer), ``i2c_read`` returns the bytes of a read phase. A
device transfer is a write followed by a repeated-start read, as on a real bus. An address
with no chip does not acknowledge: the transfer raises :class:`I2cNackError`, and
:meth:`I2cBus.probe` returns False.
"""

from __future__ import annotations

from typing import Protocol

from mypy_extensions import mypyc_attr

from firmware_emul.hal.bus import BusError, Device, check_transfer_args
from firmware_emul.hal.scheduler import Scheduler


@mypyc_attr(native_class=False)  # compiled, an OSError subclass must stay a Python class
class I2cNackError(BusError):
    """No chip acknowledged the address."""


class I2cChip(Protocol):
    """What a chip model implements to sit on an I2C bus."""

    def i2c_write(self, data: bytes) -> None:
        """Bytes of one write phase (pointer byte, then data)."""
        ...

    def i2c_read(self, n: int) -> bytes:
        """Bytes of one read phase."""
        ...


def _check_address(bus: str, address: int) -> None:
    if not isinstance(address, int) or not 0 <= address <= 0x7F:
        raise ValueError(f"{bus}: I2C address must be a 7-bit int 0x00..0x7F, got {address!r}")


class I2cBus:
    """An I2C bus: chips at 7-bit addresses."""

    __slots__ = ("name", "scheduler", "_chips", "nacks")

    def __init__(self, scheduler: Scheduler, name: str = "i2c0") -> None:
        self.name = name
        self.scheduler = scheduler
        self._chips: dict[int, I2cChip] = {}
        self.nacks = 0

    def attach(self, address: int, chip: I2cChip) -> None:
        """Put ``chip`` at 7-bit ``address``."""
        _check_address(self.name, address)
        if address in self._chips:
            raise ValueError(f"{self.name}: address 0x{address:02X} already has a chip")
        self._chips[address] = chip

    def detach(self, address: int) -> I2cChip | None:
        """Take the chip off ``address`` (a chip that died: it no longer acknowledges);
        returns it, or None if nothing was there."""
        return self._chips.pop(address, None)

    def probe(self, address: int) -> bool:
        """True when a chip acknowledges ``address``."""
        _check_address(self.name, address)
        return address in self._chips

    def device(self, address: int, name: str | None = None) -> I2cDevice:
        """The driver's handle on ``address`` (there may be no chip behind it)."""
        _check_address(self.name, address)
        return I2cDevice(self, address, name or f"{self.name}.0x{address:02X}")

    def transfer(self, address: int, send: bytes, recv_len: int) -> bytes:
        """Write ``send`` to ``address``, then read ``recv_len`` bytes (repeated start)."""
        chip = self._chips.get(address)
        if chip is None:
            self.nacks += 1
            raise I2cNackError(f"{self.name}: no ACK from I2C address 0x{address:02X}")
        if send:
            chip.i2c_write(send)
        return chip.i2c_read(recv_len) if recv_len else b""


class I2cDevice(Device):
    """A driver's view of one address on an :class:`I2cBus`."""

    __slots__ = ("bus", "address")

    def __init__(self, bus: I2cBus, address: int, name: str) -> None:
        super().__init__(name, bus.scheduler, f"I2C address 0x{address:02X}")
        self.bus = bus
        self.address = address

    def transfer(self, send: bytes, recv_len: int) -> bytes:
        check_transfer_args(send, recv_len)
        return self.bus.transfer(self.address, bytes(send), recv_len)
