"""Battery monitor: the BatteryMonitor frontend and the INA226 backend (I2C).

The backend checks the manufacturer (0x5449) and die (0x2260) IDs, resets the chip, sets
16-sample averaging, 1.1 ms conversions and continuous shunt + bus mode, and writes the
calibration CAL = 0.00512 / (Current_LSB * R_shunt) with Current_LSB = max_current / 2^15.
Each tick it reads Mask/Enable; when a conversion is ready (CVRF) it reads the bus voltage
(1.25 mV/LSB) and the current register (Current_LSB). Output: voltage [V], current [A].
"""

from __future__ import annotations

from dataclasses import dataclass

from firmware_emul.drivers.frontend import (
    PROBE_OK,
    ProbeResult,
    SensorBackend,
    SensorFrontend,
)
from firmware_emul.hal.bus import Device
from sitl.samples import PowerSample

_REG_CONFIG = 0x00
_REG_BUS_VOLTAGE = 0x02
_REG_CURRENT = 0x04
_REG_CALIBRATION = 0x05
_REG_MASK_ENABLE = 0x06
_REG_MANUFACTURER_ID = 0xFE
_REG_DIE_ID = 0xFF
_MANUFACTURER_ID = 0x5449
_DIE_ID = 0x2260
_CONFIG_RESET = 0x8000
_CONFIG_RUN = (0b010 << 9) | (0b100 << 6) | (0b100 << 3) | 0b111  # AVG 16, 1.1 ms, cont.
_MASK_CVRF = 0x0008
_BUS_LSB_V = 1.25e-3


@dataclass(frozen=True)
class Ina226Settings:
    """INA226 configuration: shunt [ohm] (default 0.5 milliohm, the board's), the current
    range [A] that sets Current_LSB = max_current_a / 32768 (default 163.84 A: 5 mA/LSB), and
    the tick period [us] (default 100000: 10 Hz)."""

    shunt_ohm: float = 0.0005
    max_current_a: float = 163.84
    period_us: int = 100_000

    def __post_init__(self) -> None:
        if not self.shunt_ohm > 0.0 or not self.max_current_a > 0.0:
            raise ValueError(f"INA226: shunt and max current must be > 0, got "
                             f"{self.shunt_ohm!r} ohm, {self.max_current_a!r} A")

    @property
    def current_lsb_a(self) -> float:
        """Current register LSB [A]."""
        return self.max_current_a / 32768.0

    @property
    def calibration(self) -> int:
        """The calibration register value (datasheet eq. 1)."""
        cal = int(0.00512 / (self.current_lsb_a * self.shunt_ohm))
        if not 1 <= cal <= 0x7FFF:
            raise ValueError(f"INA226: calibration {cal} out of 1..32767 for shunt "
                             f"{self.shunt_ohm} ohm and range {self.max_current_a} A")
        return cal


class Ina226Backend(SensorBackend[PowerSample]):
    """INA226 over an I2C ``Device`` (see module docstring)."""

    def __init__(self, dev: Device, settings: Ina226Settings | None = None) -> None:
        settings = settings or Ina226Settings()
        super().__init__(dev, settings.period_us)
        self.dev = dev
        self.settings = settings
        self._cal = settings.calibration
        # the register holds an integer CAL, so the effective LSB follows from it
        self._current_lsb = 0.00512 / (self._cal * settings.shunt_ohm)

    def _read16(self, reg: int) -> int:
        hi, lo = self.dev.read_registers(reg, 2)
        return (hi << 8) | lo

    def _write16(self, reg: int, value: int) -> None:
        self.dev.transfer(bytes((reg, value >> 8, value & 0xFF)), 0)

    def probe(self) -> ProbeResult:
        where = self.dev.location
        manufacturer = self._read16(_REG_MANUFACTURER_ID)
        die = self._read16(_REG_DIE_ID)
        if manufacturer != _MANUFACTURER_ID or die != _DIE_ID:
            return ProbeResult(False, f"Battery: IDs 0x{manufacturer:04X}/0x{die:04X} != "
                                      f"0x{_MANUFACTURER_ID:04X}/0x{_DIE_ID:04X} at {where}")
        self._write16(_REG_CONFIG, _CONFIG_RESET)
        self._write16(_REG_CONFIG, _CONFIG_RUN)
        self._write16(_REG_CALIBRATION, self._cal)
        if self._read16(_REG_CALIBRATION) != self._cal:
            return ProbeResult(False, f"Battery: calibration register did not take at {where}")
        return PROBE_OK

    def update(self) -> list[PowerSample]:
        if not self._read16(_REG_MASK_ENABLE) & _MASK_CVRF:
            return []
        bus = self._read16(_REG_BUS_VOLTAGE)
        current = self._read16(_REG_CURRENT)
        if current & 0x8000:
            current -= 0x10000
        return [PowerSample(self.now_us(), bus * _BUS_LSB_V, current * self._current_lsb)]


class BatteryMonitor(SensorFrontend[PowerSample]):
    """The battery frontend: terminal voltage [V] and current drawn [A]."""

    def __init__(self, backend: SensorBackend[PowerSample], stale_after_us: int = 1_000_000
                 ) -> None:
        super().__init__("Battery", backend, stale_after_us)
