"""A UART: two byte streams between a chip (for example a GPS receiver) and its driver.

The chip writes bytes with :meth:`Uart.device_write`; the driver reads whatever has arrived
with :meth:`Uart.read`. Bytes written by the driver go to the chip's side
(:meth:`Uart.device_read`). Bytes arrive at once, with no baud-rate pacing; each direction
has a bounded receive buffer, and bytes that do not fit are dropped and counted, as a UART
FIFO that the firmware does not empty in time.
"""

from __future__ import annotations

from collections.abc import Callable

from firmware_emul.hal.scheduler import Scheduler


class Uart:
    """A serial port with a chip on one end and a driver on the other."""

    __slots__ = ("name", "location", "scheduler", "buffer_size", "_to_driver", "_to_device",
                 "dropped_bytes", "_callbacks")

    def __init__(self, scheduler: Scheduler, name: str = "uart0", buffer_size: int = 4096) -> None:
        if not isinstance(buffer_size, int) or buffer_size <= 0:
            raise ValueError(f"{name}: buffer size must be a positive int, got {buffer_size!r}")
        self.name = name
        self.location = name
        self.scheduler = scheduler
        self.buffer_size = buffer_size
        self._to_driver = bytearray()
        self._to_device = bytearray()
        self.dropped_bytes = 0
        self._callbacks = 0

    # --- chip side ---
    def device_write(self, data: bytes) -> int:
        """The chip transmits ``data``; returns how many bytes fitted in the driver's buffer."""
        room = self.buffer_size - len(self._to_driver)
        taken = min(room, len(data))
        self._to_driver += data[:taken]
        self.dropped_bytes += len(data) - taken
        return taken

    def device_read(self) -> bytes:
        """Everything the driver has sent to the chip since the last call."""
        out = bytes(self._to_device)
        self._to_device.clear()
        return out

    # --- driver side ---
    def available(self) -> int:
        """Bytes waiting for the driver."""
        return len(self._to_driver)

    def read(self, n: int | None = None) -> bytes:
        """Up to ``n`` waiting bytes (all of them when ``n`` is None)."""
        if n is not None and (not isinstance(n, int) or n < 0):
            raise ValueError(f"{self.name}: read length must be a non-negative int, got {n!r}")
        if n is None or n >= len(self._to_driver):
            out = bytes(self._to_driver)
            self._to_driver.clear()
            return out
        out = bytes(self._to_driver[:n])
        del self._to_driver[:n]
        return out

    def write(self, data: bytes) -> int:
        """The driver transmits ``data`` to the chip; returns bytes accepted."""
        room = self.buffer_size - len(self._to_device)
        taken = min(room, len(data))
        self._to_device += data[:taken]
        return taken

    def register_periodic_callback(self, period_us: int, fn: Callable[[], object]) -> str:
        """Run ``fn`` every ``period_us`` [us] on this port's scheduler; returns the task name."""
        name = f"{self.name}:cb{self._callbacks}"
        self.scheduler.add_task(name, period_us, fn)
        self._callbacks += 1
        return name
