"""Barometer: the Barometer frontend and the MS5611 backend (SPI).

The backend resets the chip, reads the eight PROM words and checks the AN520 CRC-4, then
alternates D1 (pressure) and D2 (temperature) conversions, one per tick: each tick reads the
ADC result of the conversion started on the previous tick and starts the next one (a tick
that comes before the conversion time of the OSR has passed does nothing), so the tick
period must cover the conversion time. A pressure sample is computed after
every D1 with the datasheet's first- and second-order compensation (in floating point, as
ArduPilot does) from the latest D2. Output: static pressure [Pa], temperature [degC].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from firmware_emul.drivers.frontend import (
    PROBE_OK,
    ProbeResult,
    SensorBackend,
    SensorFrontend,
    SensorReadError,
)
from firmware_emul.hal.bus import Device
from sitl.samples import BaroSample

_CMD_RESET = 0x1E
_CMD_CONVERT_D1 = 0x40
_CMD_CONVERT_D2 = 0x50
_CMD_ADC_READ = 0x00
_CMD_PROM_READ = 0xA0
_OSR_CODE = {256: 0, 512: 2, 1024: 4, 2048: 6, 4096: 8}
_CONVERSION_TIME_US = {256: 600, 512: 1170, 1024: 2280, 2048: 4540, 4096: 9040}  # datasheet max


def prom_crc4(prom: Sequence[int]) -> int:
    """AN520 CRC-4 over the eight PROM words (the CRC nibble of word 7 excluded)."""
    words = [w & 0xFFFF for w in prom]
    words[7] &= 0xFF00
    rem = 0
    for cnt in range(16):
        rem ^= (words[cnt >> 1] & 0xFF) if cnt & 1 else (words[cnt >> 1] >> 8)
        for _ in range(8):
            rem = ((rem << 1) ^ 0x3000) & 0xFFFF if rem & 0x8000 else (rem << 1) & 0xFFFF
    return (rem >> 12) & 0xF


def compensate(d1: int, d2: int, prom: Sequence[int]) -> tuple[float, float]:
    """Datasheet first- and second-order compensation, floating point.

    ``prom`` holds words 0..7 (C1..C6 are prom[1]..prom[6]). Returns (pressure [Pa],
    temperature [degC]).
    """
    dt = d2 - prom[5] * 256.0
    temp = 2000.0 + dt * prom[6] / 8388608.0
    off = prom[2] * 65536.0 + prom[4] * dt / 128.0
    sens = prom[1] * 32768.0 + prom[3] * dt / 256.0
    if temp < 2000.0:  # second order, below 20 degC
        t2 = dt * dt / 2147483648.0
        off2 = 5.0 * (temp - 2000.0) ** 2 / 2.0
        sens2 = 5.0 * (temp - 2000.0) ** 2 / 4.0
        if temp < -1500.0:  # below -15 degC
            off2 += 7.0 * (temp + 1500.0) ** 2
            sens2 += 11.0 * (temp + 1500.0) ** 2 / 2.0
        temp -= t2
        off -= off2
        sens -= sens2
    pressure = (d1 * sens / 2097152.0 - off) / 32768.0
    return pressure, temp / 100.0


@dataclass(frozen=True)
class Ms5611Settings:
    """MS5611 configuration: OSR 256..4096 for both conversions (default 4096) and the tick
    period [us] (default 10000: one conversion per 10 ms, a pressure sample at 50 Hz)."""

    osr: int = 4096
    period_us: int = 10_000

    def __post_init__(self) -> None:
        if self.osr not in _OSR_CODE:
            raise ValueError(f"MS5611 OSR must be one of {sorted(_OSR_CODE)}, got {self.osr!r}")
        if self.period_us < _CONVERSION_TIME_US[self.osr]:
            raise ValueError(f"MS5611 period {self.period_us} us is shorter than the OSR "
                             f"{self.osr} conversion time {_CONVERSION_TIME_US[self.osr]} us")


class Ms5611Backend(SensorBackend[BaroSample]):
    """MS5611 over an SPI ``Device`` (see module docstring)."""

    def __init__(self, dev: Device, settings: Ms5611Settings | None = None) -> None:
        settings = settings or Ms5611Settings()
        super().__init__(dev, settings.period_us)
        self.dev = dev
        self.settings = settings
        self.prom: tuple[int, ...] = ()
        self._osr_code = _OSR_CODE[settings.osr]
        self._converting_d1 = False
        self._conversion_started_us = 0
        self._d2: int | None = None

    def probe(self) -> ProbeResult:
        dev = self.dev
        dev.transfer(bytes((_CMD_RESET,)), 0)
        prom = tuple(int.from_bytes(dev.transfer(bytes((_CMD_PROM_READ + 2 * k,)), 2), "big")
                     for k in range(8))
        if all(w == 0 for w in prom) or all(w == 0xFFFF for w in prom):
            return ProbeResult(False, f"Baro: PROM reads all 0x{prom[0]:04X} on {dev.location}")
        crc = prom_crc4(prom)
        if crc != prom[7] & 0xF:
            return ProbeResult(False, f"Baro: PROM CRC 0x{crc:X} != 0x{prom[7] & 0xF:X} on "
                                      f"{dev.location}")
        self.prom = prom
        self._d2 = None
        self._start(d1=False)
        return PROBE_OK

    def _start(self, d1: bool) -> None:
        cmd = (_CMD_CONVERT_D1 if d1 else _CMD_CONVERT_D2) + self._osr_code
        self.dev.transfer(bytes((cmd,)), 0)
        self._converting_d1 = d1
        self._conversion_started_us = self.now_us()

    def update(self) -> list[BaroSample]:
        if self.now_us() - self._conversion_started_us < _CONVERSION_TIME_US[self.settings.osr]:
            return []  # a tick came early: let the conversion finish
        dev = self.dev
        raw = int.from_bytes(dev.transfer(bytes((_CMD_ADC_READ,)), 3), "big")
        was_d1 = self._converting_d1
        self._start(d1=not was_d1)
        if raw == 0:
            raise SensorReadError(f"Baro: ADC read 0 ({'D1' if was_d1 else 'D2'} conversion "
                                  f"not complete)")
        if not was_d1:
            self._d2 = raw
            return []
        if self._d2 is None:
            return []
        pressure, temperature = compensate(raw, self._d2, self.prom)
        return [BaroSample(self.now_us(), pressure, temperature)]


class Barometer(SensorFrontend[BaroSample]):
    """The barometer frontend: pressure [Pa] and temperature [degC]."""

    def __init__(self, backend: SensorBackend[BaroSample], stale_after_us: int = 100_000) -> None:
        super().__init__("Baro", backend, stale_after_us)
