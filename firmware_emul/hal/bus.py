"""The device interface every bus implements (after ArduPilot's AP_HAL::Device).

A driver talks to its chip only through a :class:`Device`: ``transfer`` (send some bytes,
then clock in ``recv_len`` bytes, in one bus transaction), ``read_registers`` /
``write_register`` built on it, a read flag OR-ed into register addresses on reads (0x80 on
SPI for InvenSense parts), and ``register_periodic_callback`` which registers a task with the
scheduler the device was given. The driver never knows whether the chip behind it is real.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

from mypy_extensions import mypyc_attr

from firmware_emul.hal.scheduler import Scheduler


@mypyc_attr(native_class=False)  # compiled, an OSError subclass must stay a Python class
class BusError(OSError):
    """A bus transaction failed (for example an I2C address that does not acknowledge)."""


class Device(ABC):
    """One chip as a driver sees it: bytes in, bytes out, on one bus address or chip select."""

    __slots__ = ("name", "scheduler", "location", "_read_flag", "_callbacks")

    def __init__(self, name: str, scheduler: Scheduler, location: str) -> None:
        self.name = name
        self.scheduler = scheduler
        self.location = location  # for messages: "CS 0", "I2C address 0x40"
        self._read_flag = 0
        self._callbacks = 0

    @abstractmethod
    def transfer(self, send: bytes, recv_len: int) -> bytes:
        """One transaction: write ``send``, then read ``recv_len`` bytes; returns them."""

    def set_read_flag(self, flag: int) -> None:
        """Bits OR-ed into the register address by ``read_registers`` (0x80 on SPI)."""
        if not 0 <= flag <= 0xFF:
            raise ValueError(f"read flag must be a byte, got {flag!r}")
        self._read_flag = flag

    def read_registers(self, first_reg: int, n: int) -> bytes:
        """Read ``n`` consecutive registers starting at ``first_reg`` (the chip's
        auto-increment rules apply)."""
        return self.transfer(bytes((first_reg | self._read_flag,)), n)

    def write_register(self, reg: int, value: int) -> None:
        """Write one byte ``value`` to register ``reg``."""
        if not 0 <= value <= 0xFF:
            raise ValueError(f"{self.name}: register value must be a byte, got {value!r}")
        self.transfer(bytes((reg, value)), 0)

    def register_periodic_callback(self, period_us: int, fn: Callable[[], object]) -> str:
        """Run ``fn`` every ``period_us`` [us] of simulated time on this device's scheduler;
        returns the task name."""
        name = f"{self.name}:cb{self._callbacks}"
        self.scheduler.add_task(name, period_us, fn)
        self._callbacks += 1
        return name


def check_transfer_args(send: bytes, recv_len: int) -> None:
    """Validate the arguments of a transfer (bytes-like send, non-negative int recv_len)."""
    if not isinstance(send, (bytes, bytearray, memoryview)):
        raise ValueError(f"transfer: send must be bytes, got {type(send).__name__}")
    if not isinstance(recv_len, int) or recv_len < 0:
        raise ValueError(f"transfer: recv_len must be a non-negative int, got {recv_len!r}")
