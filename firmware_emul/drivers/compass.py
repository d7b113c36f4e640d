"""Compass: the Compass frontend and the HMC5883L backend (I2C).

The backend checks the identification registers ('H', '4', '3'), sets configuration A
(1 sample averaged, 75 Hz, normal bias), the gain of configuration B and continuous mode;
each tick it reads the status register and, when RDY is set, the six data bytes (X, Z, Y,
big-endian, in that order). A channel reading -4096 (ADC overflow) fails the read. Output:
the field [gauss] in the body FRD frame (the chip is mounted aligned with FRD).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from firmware_emul.drivers.frontend import (
    PROBE_OK,
    ProbeResult,
    SensorBackend,
    SensorFrontend,
    SensorReadError,
)
from firmware_emul.hal.bus import Device
from sitl.samples import MagSample

_REG_CONFIG_A = 0x00
_REG_CONFIG_B = 0x01
_REG_MODE = 0x02
_REG_DATA_X_H = 0x03
_REG_STATUS = 0x09
_REG_ID_A = 0x0A
_IDENTIFICATION = b"H43"
_CONFIG_A_75HZ = 0x18
_MODE_CONTINUOUS = 0x00
_GAIN_LSB_PER_GAUSS = (1370.0, 1090.0, 820.0, 660.0, 440.0, 390.0, 330.0, 230.0)
_XZY = struct.Struct(">3h")
_OVERFLOW = -4096


@dataclass(frozen=True)
class Hmc5883lSettings:
    """HMC5883L configuration: gain code GN 0..7 (default 1: 1090 LSB/gauss, +-1.3 gauss)
    and the tick period [us] (default 20000: 50 Hz)."""

    gain_code: int = 1
    period_us: int = 20_000

    def __post_init__(self) -> None:
        if not 0 <= self.gain_code <= 7:
            raise ValueError(f"HMC5883L gain code must be 0..7, got {self.gain_code!r}")


class Hmc5883lBackend(SensorBackend[MagSample]):
    """HMC5883L over an I2C ``Device`` (see module docstring)."""

    def __init__(self, dev: Device, settings: Hmc5883lSettings | None = None) -> None:
        settings = settings or Hmc5883lSettings()
        super().__init__(dev, settings.period_us)
        self.dev = dev
        self.settings = settings
        self._gauss_per_lsb = 1.0 / _GAIN_LSB_PER_GAUSS[settings.gain_code]

    def probe(self) -> ProbeResult:
        dev = self.dev
        ident = dev.read_registers(_REG_ID_A, 3)
        if ident != _IDENTIFICATION:
            return ProbeResult(False, f"Compass: ID {ident!r} != {_IDENTIFICATION!r} at "
                                      f"{dev.location}")
        dev.write_register(_REG_CONFIG_A, _CONFIG_A_75HZ)
        dev.write_register(_REG_CONFIG_B, self.settings.gain_code << 5)
        dev.write_register(_REG_MODE, _MODE_CONTINUOUS)
        if dev.read_registers(_REG_MODE, 1)[0] & 3 != _MODE_CONTINUOUS:
            return ProbeResult(False, f"Compass: mode register did not take at {dev.location}")
        return PROBE_OK

    def update(self) -> list[MagSample]:
        dev = self.dev
        if not dev.read_registers(_REG_STATUS, 1)[0] & 1:
            return []
        x, z, y = _XZY.unpack(dev.read_registers(_REG_DATA_X_H, 6))
        if _OVERFLOW in (x, y, z):
            raise SensorReadError(f"Compass: ADC overflow (raw X {x}, Y {y}, Z {z})")
        k = self._gauss_per_lsb
        return [MagSample(self.now_us(), (x * k, y * k, z * k))]


class Compass(SensorFrontend[MagSample]):
    """The compass frontend: magnetic field [gauss, FRD]."""

    def __init__(self, backend: SensorBackend[MagSample], stale_after_us: int = 200_000) -> None:
        super().__init__("Compass", backend, stale_after_us)
