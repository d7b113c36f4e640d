"""MEAS MS5611-01BA03 barometric pressure sensor on SPI: commands, PROM, ADC timing.

Commands (one byte each, datasheet DA5611-01BA03):
- RESET 0x1E: loads the PROM into the internal register. The model requires it once after
  power-up: before the first RESET, PROM READ and ADC READ return zeros and conversions are
  not started (the datasheet requires the reset "to make sure that the calibration PROM gets
  loaded"; the 2.8 ms reset time is not modelled).
- CONVERT D1 (pressure) 0x40/0x42/0x44/0x46/0x48 and D2 (temperature) 0x50..0x58 for OSR
  256/512/1024/2048/4096; conversion times (datasheet maximum) 0.60/1.17/2.28/4.54/9.04 ms
  of simulated time. A command during a conversion is ignored.
- ADC READ 0x00: the 24-bit result, big-endian. It is 0 when no conversion was started, when
  read before the conversion time of its OSR has passed (the conversion is then spoilt: its
  result is lost, the datasheet says "the final result will be wrong"), and when read a
  second time.
- PROM READ 0xA0 + 2 k (k = 0..7): 16-bit words, big-endian: word 0 factory data, words 1..6
  the calibration coefficients C1..C6, word 7 the serial code with the CRC-4 of AN520 in its
  low 4 bits.

The ADC value is taken at the end of the conversion (the first bus access after its conversion
time) from the latest fed sample: the model
inverts the datasheet's first- and second-order compensation, so a driver running the
datasheet algorithm (in floating point) gets back the fed pressure and temperature, to the
resolution of the 24-bit codes (about 0.02 Pa and 4e-5 degC, far below the part's noise; the
OSR sets the conversion time only, its noise is the physics' sensor model's business).

D1 is encoded with the temperature the last D2 conversion reported (the current fed
temperature only while there has been no D2 since RESET), because a driver compensates each
D1 with the latest D2 it read, which comes from an earlier fed sample. Encoding D1 with its own
sample's temperature would make the driver's pressure depend on the temperature difference
between two samples, about 200 Pa/K at the example calibration: the fed temperature's
0.01 K reading noise then nearly tripled the 1.2 Pa pressure noise. A real die warms by far less
than 1 mK between the two conversions, so the model treats the fed temperature's change
between them as reading noise of D2, which the driver's pressure must not inherit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from firmware_emul.hal.clock import SimClock
from sitl.samples import BaroSample

CMD_RESET = 0x1E
CMD_CONVERT_D1 = 0x40
CMD_CONVERT_D2 = 0x50
CMD_ADC_READ = 0x00
CMD_PROM_READ = 0xA0

OSR_VALUES = (256, 512, 1024, 2048, 4096)
CONVERSION_TIME_US = {256: 600, 512: 1170, 1024: 2280, 2048: 4540, 4096: 9040}
ADC_MAX = (1 << 24) - 1


def crc4(prom: Sequence[int]) -> int:
    """CRC-4 of the eight PROM words, as AN520 computes it (the CRC nibble of word 7 is
    excluded from the calculation)."""
    if len(prom) != 8:
        raise ValueError(f"MS5611 PROM has 8 words, got {len(prom)}")
    words = [w & 0xFFFF for w in prom]
    words[7] &= 0xFF00
    rem = 0
    for cnt in range(16):
        if cnt & 1:
            rem ^= words[cnt >> 1] & 0x00FF
        else:
            rem ^= words[cnt >> 1] >> 8
        for _ in range(8):
            if rem & 0x8000:
                rem = ((rem << 1) ^ 0x3000) & 0xFFFF
            else:
                rem = (rem << 1) & 0xFFFF
    return (rem >> 12) & 0xF


@dataclass(frozen=True)
class Ms5611Calibration:
    """Factory calibration words C1..C6 (defaults: the datasheet's example part), the factory
    word 0 and the serial code (upper 12 bits of word 7; the CRC is computed)."""

    c1: int = 40127  # pressure sensitivity SENS_T1
    c2: int = 36924  # pressure offset OFF_T1
    c3: int = 23317  # temperature coefficient of pressure sensitivity TCS
    c4: int = 23282  # temperature coefficient of pressure offset TCO
    c5: int = 33464  # reference temperature T_REF
    c6: int = 28312  # temperature coefficient of the temperature TEMPSENS
    factory_word: int = 0x0A5C
    serial_code: int = 0x4D2

    def prom(self) -> tuple[int, ...]:
        """The eight PROM words with the CRC-4 in the low nibble of word 7."""
        for name in ("c1", "c2", "c3", "c4", "c5", "c6", "factory_word"):
            value = getattr(self, name)
            if not 0 <= value <= 0xFFFF:
                raise ValueError(f"MS5611 calibration {name} must be 0..65535, got {value!r}")
        if not 0 <= self.serial_code <= 0xFFF:
            raise ValueError(f"MS5611 serial code must be 12 bits, got {self.serial_code!r}")
        words = [self.factory_word, self.c1, self.c2, self.c3, self.c4, self.c5, self.c6,
                 self.serial_code << 4]
        words[7] |= crc4(words)
        return tuple(words)


def invert_compensation(pressure_pa: float, temperature_c: float,
                        c: Sequence[int]) -> tuple[int, int]:
    """The raw codes (D1, D2) for which the datasheet's compensation (first and second order,
    evaluated in floating point) gives back the pressure [Pa] and temperature [degC];
    clipped to the 24-bit ADC range. ``c`` is the PROM (C1..C6 are c[1]..c[6])."""
    if not (math.isfinite(pressure_pa) and math.isfinite(temperature_c)):
        raise ValueError(f"MS5611: pressure and temperature must be finite, got "
                         f"{pressure_pa!r} Pa, {temperature_c!r} degC")
    a = c[6] / 8388608.0
    target = temperature_c * 100.0 - 2000.0  # TEMP - 2000 after second order
    dt = target / a
    if dt < 0.0:
        # TEMP1 < 2000: TEMP = 2000 + a dT - dT^2 / 2^31; take the root near the linear one
        k = 1.0 / 2147483648.0
        dt = (a - math.sqrt(a * a - 4.0 * k * target)) / (2.0 * k)
    d2 = min(ADC_MAX, max(0, round(dt + c[5] * 256.0)))
    dt = d2 - c[5] * 256.0
    temp = 2000.0 + dt * c[6] / 8388608.0
    off = c[2] * 65536.0 + c[4] * dt / 128.0
    sens = c[1] * 32768.0 + c[3] * dt / 256.0
    if temp < 2000.0:
        off -= 5.0 * (temp - 2000.0) ** 2 / 2.0
        sens -= 5.0 * (temp - 2000.0) ** 2 / 4.0
        if temp < -1500.0:
            off -= 7.0 * (temp + 1500.0) ** 2
            sens -= 11.0 * (temp + 1500.0) ** 2 / 2.0
    d1 = round((pressure_pa * 32768.0 + off) * 2097152.0 / sens)
    return min(ADC_MAX, max(0, d1)), d2


class Ms5611:
    """The MS5611 command set over SPI; ``feed`` the latest pressure and temperature."""

    def __init__(self, clock: SimClock, calibration: Ms5611Calibration | None = None) -> None:
        self.clock = clock
        self.calibration = calibration or Ms5611Calibration()
        self._prom = self.calibration.prom()
        self._loaded = False
        self._pressure_pa: float | None = None
        self._temperature_c = 20.0
        self._d2_temperature_c: float | None = None  # what the last D2 reported [degC]
        self._conv_kind = 0  # 0 none, 1 D1, 2 D2
        self._conv_done_us = 0
        self._adc: int | None = None
        self.spoilt_reads = 0

    def feed(self, sample: BaroSample) -> None:
        """The pressure [Pa] and temperature [degC] the membrane sees now."""
        if not (math.isfinite(sample.pressure_pa) and math.isfinite(sample.temperature_c)):
            raise ValueError(f"MS5611: non-finite sample {sample!r}")
        self._pressure_pa = sample.pressure_pa
        self._temperature_c = sample.temperature_c

    def _finish_conversion(self, now_us: int) -> None:
        if self._conv_kind and now_us >= self._conv_done_us:
            if self._pressure_pa is None:
                self._adc = 0  # no sample fed yet: the model has nothing to measure
            elif self._conv_kind == 2:
                self._d2_temperature_c = self._temperature_c
                self._adc = invert_compensation(self._pressure_pa, self._temperature_c,
                                                self._prom)[1]
            else:  # D1, consistent with the D2 the driver will compensate it with
                temperature = self._d2_temperature_c
                if temperature is None:
                    temperature = self._temperature_c
                self._adc = invert_compensation(self._pressure_pa, temperature, self._prom)[0]
            self._conv_kind = 0

    def spi_transfer(self, send: bytes, recv_len: int) -> bytes:
        """One command byte, then ``recv_len`` bytes of answer."""
        if not send:
            return bytes(recv_len)
        cmd = send[0]
        now = self.clock.now_us()
        self._finish_conversion(now)
        if cmd == CMD_RESET:
            self._loaded = True
            self._conv_kind = 0
            self._adc = None
            self._d2_temperature_c = None
            return bytes(recv_len)
        if cmd & 0xF1 == CMD_PROM_READ:
            word = self._prom[(cmd >> 1) & 7] if self._loaded else 0
            return (word.to_bytes(2, "big") + bytes(max(0, recv_len - 2)))[:recv_len]
        if cmd == CMD_ADC_READ:
            if self._conv_kind:  # read during the conversion: 0, and the result is spoilt
                self._conv_kind = 0
                self.spoilt_reads += 1
                value = 0
            else:
                value = self._adc or 0
            self._adc = None
            return (value.to_bytes(3, "big") + bytes(max(0, recv_len - 3)))[:recv_len]
        kind = cmd & 0xF0
        osr_index = (cmd & 0x0F) >> 1
        if kind in (CMD_CONVERT_D1, CMD_CONVERT_D2) and cmd & 1 == 0 and osr_index < 5:
            if self._loaded and not self._conv_kind:
                self._conv_kind = 1 if kind == CMD_CONVERT_D1 else 2
                self._conv_done_us = now + CONVERSION_TIME_US[OSR_VALUES[osr_index]]
                self._adc = None
        return bytes(recv_len)
