"""Honeywell HMC5883L three-axis magnetometer on I2C (address 0x1E).

Registers (datasheet rev E): 0x00 Configuration A (reset 0x10: 1 sample averaged, 15 Hz,
normal bias), 0x01 Configuration B (reset 0x20: gain GN = 1, 1090 LSB/gauss), 0x02 Mode
(reset 0x01: single measurement), 0x03..0x08 data X, Z, Y (that order!) as big-endian int16,
0x09 Status (bit 0 RDY), 0x0A..0x0C identification 'H', '4', '3'.

- An I2C write sets the register pointer, then writes successive registers; a read returns
  successive registers. The pointer auto-increments and wraps from 12 to 0.
- Gain by GN (config B bits 7..5): 1370, 1090, 820, 660, 440, 390, 330, 230 LSB/gauss. Outputs
  are rounded to nearest; a value outside -2048..2047 reads -4096 (the overflow code).
- Mode (bits 1..0): 0 continuous (every fed sample is a new measurement; the output rate
  bits of config A are stored, not modelled: the measurement rate is the feed rate),
  1 single (the next fed sample is measured, then the part goes idle: mode reads 3),
  2 and 3 idle (no new data). Writing the mode register with MD = 1 starts a single
  measurement, as on the part; at power-up the part is in single mode and measures the first
  fed sample.
- RDY is set by each new measurement and cleared when a data register is read. The data
  lock of the real part (outputs frozen until all six bytes are read) is not modelled.
- The chip is mounted aligned with FRD: X forward, Y right, Z down.
"""

from __future__ import annotations

import math
import struct

from sitl.samples import MagSample

I2C_ADDRESS = 0x1E
REG_CONFIG_A = 0x00
REG_CONFIG_B = 0x01
REG_MODE = 0x02
REG_DATA_X_H = 0x03
REG_STATUS = 0x09
REG_ID_A = 0x0A
IDENTIFICATION = b"H43"
GAIN_LSB_PER_GAUSS = (1370.0, 1090.0, 820.0, 660.0, 440.0, 390.0, 330.0, 230.0)
OVERFLOW_CODE = -4096
MODE_CONTINUOUS = 0
MODE_SINGLE = 1
MODE_IDLE = 3
STATUS_RDY = 0x01
_N_REGS = 13
_PACK_XZY = struct.Struct(">3h")


def _q12(value: float) -> int:
    r = round(value)
    return r if -2048 <= r <= 2047 else OVERFLOW_CODE


class Hmc5883l:
    """The HMC5883L register file; ``feed`` the field [gauss, FRD]."""

    def __init__(self) -> None:
        self.regs = bytearray(_N_REGS)
        self.regs[REG_CONFIG_A] = 0x10
        self.regs[REG_CONFIG_B] = 0x20
        self.regs[REG_MODE] = MODE_SINGLE
        self.regs[REG_ID_A:REG_ID_A + 3] = IDENTIFICATION
        self._pointer = 0

    def i2c_write(self, data: bytes) -> None:
        """Pointer byte, then values for successive registers (0x00..0x02 are writable)."""
        reg = data[0]
        for value in data[1:]:
            if reg <= REG_MODE:
                self.regs[reg] = value if reg != REG_MODE else value & 0x83
            reg = (reg + 1) % _N_REGS if reg < _N_REGS else reg + 1
        self._pointer = reg

    def i2c_read(self, n: int) -> bytes:
        """Successive registers from the pointer (registers beyond 12 read 0)."""
        out = bytearray()
        reg = self._pointer
        for _ in range(n):
            if reg < _N_REGS:
                out.append(self.regs[reg])
                if REG_DATA_X_H <= reg < REG_STATUS:
                    self.regs[REG_STATUS] &= ~STATUS_RDY
                reg = (reg + 1) % _N_REGS
            else:
                out.append(0)
                reg += 1
        self._pointer = reg
        return bytes(out)

    def feed(self, sample: MagSample) -> None:
        """A field measurement, when the mode asks for one (see module docstring)."""
        mode = self.regs[REG_MODE] & 3
        if mode not in (MODE_CONTINUOUS, MODE_SINGLE):
            return
        bx, by, bz = sample.field_gauss
        if not (math.isfinite(bx) and math.isfinite(by) and math.isfinite(bz)):
            raise ValueError(f"HMC5883L: non-finite sample {sample!r}")
        gain = GAIN_LSB_PER_GAUSS[self.regs[REG_CONFIG_B] >> 5]
        _PACK_XZY.pack_into(self.regs, REG_DATA_X_H, _q12(bx * gain), _q12(bz * gain),
                            _q12(by * gain))
        self.regs[REG_STATUS] |= STATUS_RDY
        if mode == MODE_SINGLE:
            self.regs[REG_MODE] = (self.regs[REG_MODE] & ~3) | MODE_IDLE
