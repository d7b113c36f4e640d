"""An SPI bus with chip selects.

Each chip on the bus implements :class:`SpiChip`: while its chip select is asserted it
receives the bytes sent and then clocks out ``recv_len`` bytes (ArduPilot's half-duplex
``transfer``: the send phase's MISO bytes are discarded, the receive phase sends 0x00 on
MOSI). A chip select with no chip on it returns what a floating MISO line reads, 0x00 (pulled
down, the default) or 0xFF (pulled up), so a probe at the wrong CS reads the wrong WHO_AM_I.
"""

from __future__ import annotations

from typing import Protocol

from firmware_emul.hal.bus import Device, check_transfer_args
from firmware_emul.hal.scheduler import Scheduler


class SpiChip(Protocol):
    """What a chip model implements to sit on an SPI bus."""

    def spi_transfer(self, send: bytes, recv_len: int) -> bytes:
        """One chip-select-asserted transaction: take ``send``, return ``recv_len`` bytes."""
        ...


class SpiBus:
    """An SPI bus: chips on numbered chip selects, and a floating-MISO value for empty ones."""

    __slots__ = ("name", "scheduler", "floating_miso", "_chips", "transactions")

    def __init__(self, scheduler: Scheduler, name: str = "spi0", floating_miso: int = 0x00) -> None:
        if floating_miso not in (0x00, 0xFF):
            raise ValueError(f"floating MISO reads 0x00 or 0xFF, got {floating_miso!r}")
        self.name = name
        self.scheduler = scheduler
        self.floating_miso = floating_miso
        self._chips: dict[int, SpiChip] = {}
        self.transactions = 0

    def attach(self, cs: int, chip: SpiChip) -> None:
        """Put ``chip`` on chip select ``cs``."""
        if not isinstance(cs, int) or cs < 0:
            raise ValueError(f"{self.name}: chip select must be a non-negative int, got {cs!r}")
        if cs in self._chips:
            raise ValueError(f"{self.name}: chip select {cs} already has a chip")
        self._chips[cs] = chip

    def detach(self, cs: int) -> SpiChip | None:
        """Take the chip off chip select ``cs`` (a chip that died: its CS then reads the
        floating MISO); returns it, or None if the CS was empty."""
        return self._chips.pop(cs, None)

    def device(self, cs: int, name: str | None = None) -> SpiDevice:
        """The driver's handle on chip select ``cs`` (there may be no chip behind it)."""
        if not isinstance(cs, int) or cs < 0:
            raise ValueError(f"{self.name}: chip select must be a non-negative int, got {cs!r}")
        return SpiDevice(self, cs, name or f"{self.name}.cs{cs}")

    def transfer(self, cs: int, send: bytes, recv_len: int) -> bytes:
        """Assert ``cs``, send, receive ``recv_len`` bytes, release ``cs``."""
        self.transactions += 1
        chip = self._chips.get(cs)
        if chip is None:
            return bytes((self.floating_miso,)) * recv_len
        return chip.spi_transfer(send, recv_len)


class SpiDevice(Device):
    """A driver's view of one chip select on an :class:`SpiBus`."""

    __slots__ = ("bus", "cs")

    def __init__(self, bus: SpiBus, cs: int, name: str) -> None:
        super().__init__(name, bus.scheduler, f"CS {cs}")
        self.bus = bus
        self.cs = cs

    def transfer(self, send: bytes, recv_len: int) -> bytes:
        if type(send) is not bytes or type(recv_len) is not int or recv_len < 0:
            # anything but the drivers' usual bytes and int: checked, and copied to bytes
            # (the usual case skips both: they would accept it and return it unchanged)
            check_transfer_args(send, recv_len)
            send = bytes(send)
        return self.bus.transfer(self.cs, send, recv_len)
