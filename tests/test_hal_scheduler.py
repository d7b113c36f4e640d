"""Simulated clock, scheduler ordering / rates / overruns, and the SPI, I2C and UART buses."""

from __future__ import annotations

import pytest

from firmware_emul.hal.clock import SimClock
from firmware_emul.hal.i2c import I2cBus, I2cNackError
from firmware_emul.hal.scheduler import Scheduler
from firmware_emul.hal.serial import Uart
from firmware_emul.hal.spi import SpiBus


def test_clock_is_monotonic() -> None:
    clock = SimClock(10)
    clock.advance_to(10)
    clock.advance_to(25)
    assert clock.now_us() == 25
    with pytest.raises(ValueError, match="cannot go back"):
        clock.advance_to(24)
    with pytest.raises(ValueError):
        SimClock(-1)


def test_tasks_run_at_their_own_rates_in_due_order() -> None:
    sched = Scheduler(SimClock())
    log: list[tuple[str, int]] = []
    sched.add_task("fast", 1000, lambda: log.append(("fast", sched.clock.now_us())))
    sched.add_task("slow", 2500, lambda: log.append(("slow", sched.clock.now_us())))
    sched.add_task("same", 1000, lambda: log.append(("same", sched.clock.now_us())))
    for t in range(1000, 1_000_001, 1000):
        sched.run_until(t)
    runs = {s.name: s.runs for s in sched.stats()}
    assert runs == {"fast": 1000, "slow": 400, "same": 1000}
    assert sched.overruns == 0
    # equal due times: registration order; at t = 5000 slow (due 5000) runs between them
    at_5000 = [name for name, t in log if t == 5000]
    assert at_5000 == ["fast", "slow", "same"]


def test_due_time_order_across_one_call() -> None:
    sched = Scheduler(SimClock())
    order: list[str] = []
    sched.add_task("b_late", 900, lambda: order.append("b_late"))  # due 900
    sched.add_task("a_early", 300, lambda: order.append("a_early"))  # due 300
    sched.run_until(1000)
    assert order == ["a_early", "b_late"]
    assert {s.name: s.overruns for s in sched.stats()} == {"b_late": 0, "a_early": 2}


def test_slow_loop_skips_and_counts_overruns() -> None:
    sched = Scheduler(SimClock())
    sched.add_task("1kHz", 1000, lambda: None)
    for t in range(2000, 100_001, 2000):  # a 500 Hz loop cannot run a 1 kHz task
        sched.run_until(t)
    (stats,) = sched.stats()
    assert stats.runs == 50
    assert stats.overruns == 50
    assert stats.next_due_us == 101_000


def test_scheduler_rejects_bad_tasks(refused) -> None:
    sched = Scheduler(SimClock())
    sched.add_task("a", 10, lambda: None)
    with pytest.raises(ValueError, match="already registered"):
        sched.add_task("a", 10, lambda: None)
    with pytest.raises(ValueError, match="positive int"):
        sched.add_task("b", 0, lambda: None)
    with refused("positive int"):
        sched.add_task("c", 1.5, lambda: None)  # type: ignore[arg-type]


class _EchoChip:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def spi_transfer(self, send: bytes, recv_len: int) -> bytes:
        self.sent.append(send)
        return bytes(range(recv_len))


def test_spi_chip_select_and_floating_miso() -> None:
    clock = SimClock()
    sched = Scheduler(clock)
    bus = SpiBus(sched)
    chip = _EchoChip()
    bus.attach(2, chip)
    dev = bus.device(2)
    dev.set_read_flag(0x80)
    assert dev.read_registers(0x10, 3) == b"\x00\x01\x02"
    dev.write_register(0x11, 0xAB)
    assert chip.sent == [b"\x90", b"\x11\xab"]
    assert bus.device(0).read_registers(0x75, 2) == b"\x00\x00"
    assert SpiBus(sched, floating_miso=0xFF).device(0).transfer(b"\xf5", 1) == b"\xff"
    with pytest.raises(ValueError, match="already has a chip"):
        bus.attach(2, chip)
    with pytest.raises(ValueError, match="recv_len"):
        dev.transfer(b"\x00", -1)
    with pytest.raises(ValueError, match="byte"):
        dev.write_register(0x11, 256)


def test_device_periodic_callback_uses_the_scheduler() -> None:
    sched = Scheduler(SimClock())
    dev = SpiBus(sched).device(0, "imu")
    hits: list[int] = []
    name = dev.register_periodic_callback(500, lambda: hits.append(sched.clock.now_us()))
    assert name == "imu:cb0"
    sched.run_until(500)
    sched.run_until(1000)
    assert hits == [500, 1000]


class _RegChip:
    def __init__(self) -> None:
        self.pointer = 0
        self.writes: list[bytes] = []

    def i2c_write(self, data: bytes) -> None:
        self.pointer = data[0]
        self.writes.append(data)

    def i2c_read(self, n: int) -> bytes:
        return bytes((self.pointer,)) * n


def test_i2c_addresses_and_nack() -> None:
    bus = I2cBus(Scheduler(SimClock()))
    bus.attach(0x40, _RegChip())
    assert bus.probe(0x40) and not bus.probe(0x41)
    assert bus.device(0x40).read_registers(0x05, 2) == b"\x05\x05"
    with pytest.raises(I2cNackError, match="no ACK from I2C address 0x41"):
        bus.device(0x41).read_registers(0x00, 1)
    assert bus.nacks == 1
    with pytest.raises(ValueError, match="7-bit"):
        bus.device(0x80)


def test_uart_streams_and_overflow() -> None:
    uart = Uart(Scheduler(SimClock()), buffer_size=8)
    assert uart.device_write(b"abcde") == 5
    assert uart.read(2) == b"ab"
    assert uart.device_write(b"123456") == 5  # 3 + 5 = 8 fit, one dropped
    assert uart.dropped_bytes == 1
    assert uart.available() == 8
    assert uart.read() == b"cde12345"
    assert uart.read() == b""
    uart.write(b"cfg")
    assert uart.device_read() == b"cfg"
