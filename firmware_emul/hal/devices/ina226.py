"""Texas Instruments INA226 current / power monitor on I2C (datasheet SBOS547).

Registers (16-bit, big-endian; an I2C write sets the register pointer and optionally writes
two data bytes; a read returns the pointed register, repeating it if more than 2 bytes are
read, since the INA226 does not auto-increment):

- 0x00 Configuration: reset 0x4127; bit 15 RST resets every register; MODE bits 2..0:
  0 and 4 power-down, 1..3 triggered (one conversion at the next fed sample after the write:
  1 shunt, 2 bus, 3 both), 5..7 continuous (5 shunt, 6 bus, 7 both). The averaging and
  conversion-time bits are stored, not modelled.
- 0x01 Shunt voltage: int16, 2.5 uV/LSB, saturating at +-81.92 mV.
- 0x02 Bus voltage: 1.25 mV/LSB, 0..0x7FFF (40.96 V full scale).
- 0x03 Power: Current * Bus / 20000, LSB = 25 * Current_LSB.
- 0x04 Current: Shunt * Calibration / 2048 (truncated), LSB = Current_LSB.
- 0x05 Calibration: CAL = 0.00512 / (Current_LSB * R_shunt); reset 0, so current and power
  read 0 until it is written.
- 0x06 Mask/Enable: stored; CVRF (bit 3) is set by each conversion, cleared by reading it.
- 0x07 Alert limit: stored.
- 0xFE Manufacturer ID 0x5449 ("TI"); 0xFF Die ID 0x2260.

A positive current (drawn from the battery) gives a positive shunt voltage. The shunt is a
constructor parameter, 0.5 milliohm by default (so the 81.92 mV range spans +-163.84 A).
"""

from __future__ import annotations

import math

from sitl.samples import PowerSample

REG_CONFIG = 0x00
REG_SHUNT_VOLTAGE = 0x01
REG_BUS_VOLTAGE = 0x02
REG_POWER = 0x03
REG_CURRENT = 0x04
REG_CALIBRATION = 0x05
REG_MASK_ENABLE = 0x06
REG_ALERT_LIMIT = 0x07
REG_MANUFACTURER_ID = 0xFE
REG_DIE_ID = 0xFF

CONFIG_RESET_VALUE = 0x4127
MANUFACTURER_ID = 0x5449
DIE_ID = 0x2260
SHUNT_LSB_V = 2.5e-6  # [V]
BUS_LSB_V = 1.25e-3  # [V]
MASK_CVRF = 0x0008
DEFAULT_SHUNT_OHM = 0.0005

_WRITABLE = (REG_CONFIG, REG_CALIBRATION, REG_MASK_ENABLE, REG_ALERT_LIMIT)


def _s16(value: int) -> int:
    return value - 0x10000 if value & 0x8000 else value


class Ina226:
    """The INA226 register file; ``feed`` battery voltage [V] and current [A]."""

    def __init__(self, shunt_ohm: float = DEFAULT_SHUNT_OHM) -> None:
        if not (math.isfinite(shunt_ohm) and shunt_ohm > 0.0):
            raise ValueError(f"INA226 shunt resistance must be > 0 ohm, got {shunt_ohm!r}")
        self.shunt_ohm = shunt_ohm
        self._pointer = 0
        self._reset()

    def _reset(self) -> None:
        self.regs = {REG_CONFIG: CONFIG_RESET_VALUE, REG_SHUNT_VOLTAGE: 0, REG_BUS_VOLTAGE: 0,
                     REG_POWER: 0, REG_CURRENT: 0, REG_CALIBRATION: 0, REG_MASK_ENABLE: 0,
                     REG_ALERT_LIMIT: 0, REG_MANUFACTURER_ID: MANUFACTURER_ID,
                     REG_DIE_ID: DIE_ID}
        self._trigger_pending = False

    def i2c_write(self, data: bytes) -> None:
        """Pointer byte, then optionally MSB and LSB of the register value."""
        self._pointer = data[0]
        if len(data) < 3 or self._pointer not in _WRITABLE:
            return
        value = (data[1] << 8) | data[2]
        if self._pointer == REG_CONFIG:
            if value & 0x8000:
                self._reset()
                return
            self._trigger_pending = 1 <= (value & 7) <= 3
        elif self._pointer == REG_CALIBRATION:
            value &= 0x7FFF  # bit 15 is reserved and reads 0
        self.regs[self._pointer] = value
        if self._pointer == REG_CALIBRATION:
            self._recompute_current()

    def i2c_read(self, n: int) -> bytes:
        """The pointed register, MSB first (repeated when more than two bytes are read)."""
        value = self.regs.get(self._pointer, 0)
        if self._pointer == REG_MASK_ENABLE:
            self.regs[REG_MASK_ENABLE] = value & ~MASK_CVRF
        word = value.to_bytes(2, "big")
        return (word * ((n + 1) // 2))[:n]

    def _recompute_current(self) -> None:
        cal = self.regs[REG_CALIBRATION]
        current = int(_s16(self.regs[REG_SHUNT_VOLTAGE]) * cal / 2048)
        current = max(-32768, min(32767, current))
        power = min(0xFFFF, abs(current) * self.regs[REG_BUS_VOLTAGE] // 20000)
        self.regs[REG_CURRENT] = current & 0xFFFF
        self.regs[REG_POWER] = power

    def feed(self, sample: PowerSample) -> None:
        """One conversion, when the operating mode asks for one (see module docstring)."""
        if not (math.isfinite(sample.voltage_v) and math.isfinite(sample.current_a)):
            raise ValueError(f"INA226: non-finite sample {sample!r}")
        mode = self.regs[REG_CONFIG] & 7
        if mode & 4:
            if mode == 4:
                return
        elif not (mode and self._trigger_pending):
            return
        self._trigger_pending = False
        if mode & 1:
            shunt = round(sample.current_a * self.shunt_ohm / SHUNT_LSB_V)
            self.regs[REG_SHUNT_VOLTAGE] = max(-32768, min(32767, shunt)) & 0xFFFF
        if mode & 2:
            self.regs[REG_BUS_VOLTAGE] = max(0, min(0x7FFF, round(sample.voltage_v / BUS_LSB_V)))
        self._recompute_current()
        self.regs[REG_MASK_ENABLE] |= MASK_CVRF
